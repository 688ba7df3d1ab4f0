#!/usr/bin/env bash
# A luxrl training run as one heterogeneous Slurm job (deploy/slurm/README.md).
# Component 0: the learner ranks, one task per GPU, on GPU nodes; this script runs on its
# first node and starts the league server there. Component 1: the actors on CPU nodes.
#
#   sbatch [LEARNER OPTIONS] [: ACTOR OPTIONS] deploy/slurm/luxrl.sbatch RUN_DIR \
#       [--config FILE] [--set FIELD=VALUE]...
#
# The options below are the defaults; options given to sbatch replace them (before ':'
# for the learners, after it for the actors; without ':' for both). RUN_DIR must be on a
# file system that every node sees at the same path, as must the repository and its build.
#
#SBATCH --job-name=luxrl
#SBATCH --output=luxrl-%j.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:USR1@180
#SBATCH --time=04:00:00 --nodes=1 --ntasks-per-node=1 --gpus-per-task=1 --cpus-per-task=4
#SBATCH hetjob
#SBATCH --time=04:00:00 --nodes=1 --ntasks-per-node=8 --cpus-per-task=1
#
# Environment (set when submitting; sbatch passes it on):
#   LUXRL_REPO_DIR   the repository (default: the one this script was submitted from)
#   LUXRL_BUILD_DIR  its build folder (default <repo>/build)
#   LUXRL_BIND       what the servers bind: loopback (default; every component on one
#                    machine), host (each node's address, getent ahostsv4 $(hostname);
#                    sets cluster.allow_public_bind) or an IPv4 address
#   LUXRL_CURVE      1: ZeroMQ CURVE on loopback too (it is always on off loopback; the
#                    keys go to RUN_DIR/keys, deploy/keys.sh)
#   LUXRL_REQUEUE    1 (default): at the --signal warning before the time limit, stop the
#                    run (the learner writes its checkpoint) and requeue the job, which
#                    then resumes; also when the learner ranks fail (a rank died), at most
#                    LUXRL_MAX_RESTARTS (default 3) times; 0: just stop
#   MASTER_PORT      rank 0's rendezvous port (default 20000 + job id % 10000)
#   LUXRL_ENDPOINTS_SECONDS  how long the actors wait for the learner ranks (default 900)
set -euo pipefail

log() { echo "[luxrl.sbatch $(date +%H:%M:%S)] $*"; }
die() { log "error: $*" >&2; exit 1; }

[[ -n "${SLURM_JOB_ID:-}" ]] || die "submit this script with sbatch (deploy/slurm/README.md)"
[[ $# -ge 1 && "$1" != -* ]] ||
  die "usage: sbatch [...] luxrl.sbatch RUN_DIR [--config FILE] [--set FIELD=VALUE]..."
[[ -n "${SLURM_HET_SIZE:-}" && "${SLURM_HET_SIZE}" -ge 2 ]] ||
  die "this is not a heterogeneous job (learners : actors); keep the 'hetjob' lines"

# Slurm runs a copy of this script; the repository is where it was submitted from:
# the job's Command is the script's path and its arguments, separated by spaces.
if [[ -z "${LUXRL_REPO_DIR:-}" ]]; then
  command_line="$(scontrol show job "${SLURM_JOB_ID}" 2>/dev/null | sed -n 's/^ *Command=//p' | head -n 1)"
  script="" prefix=""
  read -ra words <<<"${command_line}"
  for word in "${words[@]+"${words[@]}"}"; do
    prefix="${prefix:+${prefix} }${word}"
    if [[ -f "${prefix}" && -f "$(dirname "${prefix}")/task.sh" ]]; then script="${prefix}"; break; fi
  done
  if [[ -n "${script}" ]]; then
    LUXRL_REPO_DIR="$(cd "$(dirname "${script}")/../.." && pwd)"
  elif [[ -f "${SLURM_SUBMIT_DIR}/deploy/slurm/task.sh" ]]; then
    LUXRL_REPO_DIR="${SLURM_SUBMIT_DIR}"
  else
    die "cannot find the repository; set LUXRL_REPO_DIR"
  fi
fi
REPO_DIR="${LUXRL_REPO_DIR}"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
TASK="${REPO_DIR}/deploy/slurm/task.sh"
for binary in league/league_server learner/learner actor/actor; do
  [[ -x "${BUILD_DIR}/${binary}" ]] || die "${BUILD_DIR}/${binary} not found (deploy/setup.sh)"
done
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"

mkdir -p "$1"
RUN_DIR="$(cd "$1" && pwd)"
shift
config_args=() sets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --config)
      [[ $# -ge 2 && -r "$2" ]] || die "--config needs a readable file"
      # A copy in RUN_DIR: every node reads the same file, also after a requeue.
      cp "$2" "${RUN_DIR}/config.textproto.new"
      mv "${RUN_DIR}/config.textproto.new" "${RUN_DIR}/config.textproto"
      config_args=(--config "${RUN_DIR}/config.textproto")
      shift 2 ;;
    --set) [[ $# -ge 2 ]] || die "--set needs FIELD=VALUE"; sets+=(--set "$2"); shift 2 ;;
    *) die "unknown argument '$1'" ;;
  esac
done
run_args=("${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}")
bind="${LUXRL_BIND:-loopback}"
mkdir -p "${RUN_DIR}/logs" "${RUN_DIR}/pids"

# Checked before anything starts: a bad --set fails here, once, clearly.
"${BUILD_DIR}/learner/learner" "${run_args[@]+"${run_args[@]}"}" --print_config >/dev/null ||
  die "the run config does not load (above)"

# The learner ranks' rendezvous: SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID and the first
# node of the step's SLURM_JOB_NODELIST, read by the learner; the port from the job id.
export MASTER_PORT="${MASTER_PORT:-$((20000 + SLURM_JOB_ID % 10000))}"
resume=()
if [[ -f "${RUN_DIR}/learner/checkpoints/LATEST" ]]; then
  resume=(--resume)
  log "resuming from ${RUN_DIR}/learner/checkpoints ($(cat "${RUN_DIR}/learner/checkpoints/LATEST"))"
fi
# A requeued job finds the files of its last start.
rm -f "${RUN_DIR}/league.endpoint" "${RUN_DIR}/learner/learner.endpoints" \
  "${RUN_DIR}/learner/learner.rendezvous" "${RUN_DIR}/endpoints"
log "job ${SLURM_JOB_ID}: learners on ${SLURM_JOB_NODELIST_HET_GROUP_0} (${SLURM_NTASKS_HET_GROUP_0} ranks), actors on ${SLURM_JOB_NODELIST_HET_GROUP_1} (${SLURM_NTASKS_HET_GROUP_1}), run ${RUN_DIR}, bind ${bind}, MASTER_PORT ${MASTER_PORT}"

league_pid="" learners_pid="" actors_pid=""
# Stops a process with signal $3 and waits for it: the league with SIGTERM, an srun with
# SIGUSR2, which it forwards to its tasks (task.sh turns it into SIGTERM; a SIGTERM to
# srun would kill the tasks).
stop_one() {
  local name="$1" pid="$2" signal="$3"
  [[ -n "${pid}" ]] || return 0
  kill -0 "${pid}" 2>/dev/null || { wait "${pid}" 2>/dev/null || true; return 0; }
  log "stopping ${name}"
  kill "-${signal}" "${pid}" 2>/dev/null || true
  local code=0
  wait "${pid}" || code=$?
  log "${name} stopped (exit ${code})"
}
stopping=0
# Actors first, then the learner ranks (all at once, through their srun), the league last.
stop_all() {
  [[ "${stopping}" == 0 ]] || return 0
  stopping=1
  stop_one actors "${actors_pid}" USR2
  stop_one "learner ranks" "${learners_pid}" USR2
  stop_one league_server "${league_pid}" TERM
}
# shellcheck disable=SC2317  # the traps' handlers
on_warning() {
  log "the time limit is near (SIGUSR1)"
  stop_all
  if [[ "${LUXRL_REQUEUE:-1}" == 1 ]]; then
    log "requeueing job ${SLURM_JOB_ID}; it resumes from the last checkpoint"
    scontrol requeue "${SLURM_JOB_ID}" || log "scontrol requeue failed"
  fi
  exit 0
}
# shellcheck disable=SC2317
on_term() {
  log "SIGTERM (scancel or the time limit)"
  stop_all
  exit 0
}
trap on_warning USR1
trap on_term TERM INT

addr="127.0.0.1"
league_bind=()
case "${bind}" in
  loopback) ;;
  host)
    addr="$(getent ahostsv4 "$(hostname)" | awk '{print $1; exit}')"
    [[ -n "${addr}" ]] || die "cannot resolve $(hostname) to an IPv4 address"
    league_bind=(--allow_public_bind) ;;
  *) addr="${bind}"; [[ "${addr}" == 127.0.0.1 ]] || league_bind=(--allow_public_bind) ;;
esac
# Off loopback (or with LUXRL_CURVE=1) every socket uses ZeroMQ CURVE: the run's keys are
# made once in RUN_DIR/keys (the shared file system carries them to every node; a
# requeued job keeps them) and every process gets their folder.
if [[ "${addr}" != 127.0.0.1 || "${LUXRL_CURVE:-0}" == 1 ]]; then
  LUXRL_BUILD_DIR="${BUILD_DIR}" bash "${LUXRL_REPO_DIR}/deploy/keys.sh" "${RUN_DIR}" ||
    die "could not make the run's CURVE keys"
  run_args+=(--set "cluster.curve_keys_dir=${RUN_DIR}/keys")
  log "CURVE on: keys ${RUN_DIR}/keys"
fi
"${BUILD_DIR}/league/league_server" --league_dir "${RUN_DIR}/league" \
  --endpoint "tcp://${addr}:0" --endpoint_file "${RUN_DIR}/league.endpoint" \
  "${league_bind[@]+"${league_bind[@]}"}" "${run_args[@]+"${run_args[@]}"}" \
  >>"${RUN_DIR}/logs/league_server.log" 2>&1 </dev/null &
league_pid=$!
echo "${league_pid}" >"${RUN_DIR}/pids/league_server.pid"

# Waits until file $1 is written while pid $2 runs, at most $3 s.
wait_for_file() {
  local i
  for ((i = 0; i < $3 * 5; ++i)); do
    [[ -s "$1" ]] && return 0
    kill -0 "$2" 2>/dev/null || return 1
    sleep 0.2
  done
  return 1
}
wait_for_file "${RUN_DIR}/league.endpoint" "${league_pid}" 60 || {
  tail -n 5 "${RUN_DIR}/logs/league_server.log" >&2; stop_all; die "league_server did not start"; }
log "league_server: $(head -n 1 "${RUN_DIR}/league.endpoint")"

# srun does not pass sbatch's --cpus-per-task on to its steps (Slurm 22.05).
srun --het-group=0 --kill-on-bad-exit=1 \
  --cpus-per-task="${SLURM_CPUS_PER_TASK_HET_GROUP_0:-1}" \
  bash "${TASK}" learner "${RUN_DIR}" "${BUILD_DIR}" "${bind}" -- \
  "${run_args[@]+"${run_args[@]}"}" "${resume[@]+"${resume[@]}"}" </dev/null &
learners_pid=$!

# The actors need every rank's segment endpoint: rank 0 writes them once all joined.
endpoints_seconds="${LUXRL_ENDPOINTS_SECONDS:-900}"
wait_for_file "${RUN_DIR}/learner/learner.endpoints" "${learners_pid}" "${endpoints_seconds}" || {
  tail -n 5 "${RUN_DIR}/logs/learner.log" >&2 || true; stop_all
  die "the learner ranks wrote no ${RUN_DIR}/learner/learner.endpoints"; }
{
  echo "league=$(head -n 1 "${RUN_DIR}/league.endpoint")"
  cat "${RUN_DIR}/learner/learner.endpoints"
} >"${RUN_DIR}/endpoints"
log "learner ranks joined: $(sed -n 's/^segments=//p' "${RUN_DIR}/learner/learner.endpoints")"

srun --het-group=1 --cpus-per-task="${SLURM_CPUS_PER_TASK_HET_GROUP_1:-1}" \
  bash "${TASK}" actor "${RUN_DIR}" "${BUILD_DIR}" "${bind}" -- \
  "${run_args[@]+"${run_args[@]}"}" </dev/null &
actors_pid=$!
log "actors started; logs in ${RUN_DIR}/logs"

# Until the learner ranks end (their limit, or a failure); `sleep & wait` so that a
# signal's trap runs at once.
while kill -0 "${learners_pid}" 2>/dev/null; do
  sleep 2 &
  wait $! || true
done
code=0
wait "${learners_pid}" || code=$?
log "the learner ranks finished (exit ${code})"
learners_pid=""
stop_all
# A rank that died (or a failed collective) ends the ranks with an error: the job is
# requeued and resumes from the last checkpoint, at most LUXRL_MAX_RESTARTS times
# (counted in RUN_DIR/failure_restarts; requeues at the time limit do not count).
max_restarts="${LUXRL_MAX_RESTARTS:-3}"
if [[ "${code}" != 0 && "${LUXRL_REQUEUE:-1}" == 1 &&
      -f "${RUN_DIR}/learner/checkpoints/LATEST" ]]; then
  used="$(cat "${RUN_DIR}/failure_restarts" 2>/dev/null || echo 0)"
  [[ "${used}" =~ ^[0-9]+$ ]] || used=0
  if [[ "${used}" -lt "${max_restarts}" ]]; then
    echo "$((used + 1))" >"${RUN_DIR}/failure_restarts"
    log "requeueing job ${SLURM_JOB_ID} after the failure (restart $((used + 1)) of ${max_restarts}); it resumes from the last checkpoint"
    scontrol requeue "${SLURM_JOB_ID}" && exit 0
    log "scontrol requeue failed"
  else
    log "not requeued: ${max_restarts} restarts after failures used (LUXRL_MAX_RESTARTS; RUN_DIR/failure_restarts)"
  fi
fi
exit "${code}"

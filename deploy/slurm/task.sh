#!/usr/bin/env bash
# One task of deploy/slurm/luxrl.sbatch's job steps (srun runs it once per task):
#
#   task.sh learner|actor RUN_DIR BUILD_DIR BIND -- RUN_ARGS...
#
# learner: learner rank SLURM_PROCID (the learner reads its rendezvous from Slurm's
# environment), log RUN_DIR/logs/learner.log for rank 0, learner-R.log for rank R.
# actor: actor SLURM_PROCID of the actor step, log RUN_DIR/logs/actor-N.log.
# BIND: loopback, host (this node's address) or an IPv4 address; the servers bind it
# with port 0. The program's pid goes to RUN_DIR/pids/NAME.pid; SIGUSR2 to this task
# stops the program with SIGTERM (below).
set -euo pipefail

die() { echo "task.sh: $*" >&2; exit 1; }
[[ $# -ge 5 && "$5" == -- ]] || die "usage: task.sh learner|actor RUN_DIR BUILD_DIR BIND -- RUN_ARGS..."
role="$1" run_dir="$2" build_dir="$3" bind="$4"
shift 5
id="${SLURM_PROCID:?task.sh runs under srun}"

addr=127.0.0.1
case "${bind}" in
  loopback) ;;
  host)
    addr="$(getent ahostsv4 "$(hostname)" | awk '{print $1; exit}')"
    [[ -n "${addr}" ]] || die "cannot resolve $(hostname) to an IPv4 address" ;;
  *) addr="${bind}" ;;
esac
public=()
[[ "${addr}" == 127.0.0.1 ]] || public=(--set cluster.allow_public_bind=true)
value_of() { sed -n "s/^$2=//p" "$1" | head -n 1; }
league="$(head -n 1 "${run_dir}/league.endpoint")"

case "${role}" in
  learner)
    name=learner
    [[ "${id}" == 0 ]] || name="learner-${id}"
    command=("${build_dir}/learner/learner" "$@" "${public[@]+"${public[@]}"}"
      --set "logging.run_dir=${run_dir}/learner" --set "league.endpoint=${league}"
      --set "cluster.segment_endpoint=tcp://${addr}:0"
      --set "cluster.parameter_endpoint=tcp://${addr}:0"
      --set "cluster.parameter_request_endpoint=tcp://${addr}:0") ;;
  actor)
    name="actor-${id}"
    endpoints="${run_dir}/learner/learner.endpoints"
    command=("${build_dir}/actor/actor" "$@" "${public[@]+"${public[@]}"}"
      --actor_id "${id}" --set "league.endpoint=${league}"
      --set "cluster.segment_endpoint=$(value_of "${endpoints}" segments)"
      --set "cluster.parameter_endpoint=$(value_of "${endpoints}" parameters)"
      --set "cluster.parameter_request_endpoint=$(value_of "${endpoints}" parameter_requests)") ;;
  *) die "unknown role '${role}'" ;;
esac
mkdir -p "${run_dir}/logs" "${run_dir}/pids"
log="${run_dir}/logs/${name}.log"
echo "[task.sh] ${name} on $(hostname) (job ${SLURM_JOB_ID:-?} step ${SLURM_STEP_ID:-?})" >>"${log}"

# A SIGTERM to srun kills its tasks (SIGKILL), so luxrl.sbatch asks for a graceful stop
# with SIGUSR2, which srun forwards: this shell turns it into the SIGTERM the program
# stops on. Slurm signals every process of a step, so the program ignores SIGUSR2
# itself; a SIGTERM (scancel, the time limit) reaches it directly, and again from here.
( trap '' USR2; exec "${command[@]}" ) >>"${log}" 2>&1 </dev/null &
child=$!
echo "${child}" >"${run_dir}/pids/${name}.pid"
# shellcheck disable=SC2317  # the trap's handler
stop_child() { kill -TERM "${child}" 2>/dev/null || true; }
trap stop_child USR2 TERM INT
code=0
while true; do
  code=0
  wait "${child}" || code=$?
  kill -0 "${child}" 2>/dev/null || break  # else a signal ended the wait
done
exit "${code}"

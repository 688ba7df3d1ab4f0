#!/usr/bin/env bash
# Starts, queries and stops a distributed training run on this machine: the
# league server, the learner and N actors, on loopback with free ports.
#
#   deploy/launch.sh local RUN_DIR [--actors N] [--config FILE] [--set F=V]...
#   deploy/launch.sh status RUN_DIR     # which processes live, last lines, league stats
#   deploy/launch.sh stop RUN_DIR       # SIGTERM all, wait, report exit codes
#   deploy/launch.sh wait RUN_DIR       # wait for the learner to finish, then stop the rest
#
# RUN_DIR gets league/ (the league server's pool), learner/ (the learner's run folder:
# metrics.csv, checkpoints/, learner.endpoints), logs/ (one log per process), pids/
# (one pid file per process) and endpoints (the league's and the learner's bound
# endpoints). --set overrides go to every process (the same run config for all).
# local refuses a RUN_DIR whose processes still run; a finished run is resumed (the
# learner's --resume) when RUN_DIR/learner holds a checkpoint. Binaries come from
# $LUXRL_BUILD_DIR or <repo>/build (run deploy/setup.sh first).
# stop and status only act on pids that still run the program their pid file names.
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
LEAGUE_SERVER="${BUILD_DIR}/league/league_server"
LEAGUE_CTL="${BUILD_DIR}/league/league_ctl"
LEARNER="${BUILD_DIR}/learner/learner"
ACTOR="${BUILD_DIR}/actor/actor"

# Several processes share the cores: OpenMP threads that spin while they wait
# (libgomp's default) take CPU from the others; measured on 2 cores, the
# passive policy raised the run's consumed steps/s by about 18% (README
# "Performance"). A value set by the caller is kept.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"

usage() { sed -n '2,17p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "launch.sh: $*" >&2; exit 1; }

[[ $# -ge 2 ]] || { usage >&2; exit 2; }
command="$1"
run_dir="$2"
shift 2

# The program name of a running process ("" when there is none).
process_name() {
  cat "/proc/$1/comm" 2>/dev/null || ps -o comm= -p "$1" 2>/dev/null || true
}

# The pid in pid file $1 if it runs the program named in the file's name
# (league_server.pid, learner.pid, actor-3.pid); else nothing (and rc 1).
live_pid() {
  local file="$1" pid="" base program
  [[ -f "${file}" ]] || return 1
  read -r pid < <(head -c 64 "${file}") || true
  [[ "${pid}" =~ ^[1-9][0-9]{0,9}$ ]] || return 1
  base="$(basename "${file}" .pid)"
  program="${base%%-*}"
  kill -0 "${pid}" 2>/dev/null || return 1
  [[ "$(process_name "${pid}")" == "${program}" ]] || return 1
  echo "${pid}"
}

# Starts "$@" in the background as process NAME ($1): its output appended to
# logs/NAME.log, its pid in pids/NAME.pid, and its exit code, once it ends,
# in pids/NAME.exit (a watcher subshell waits for it: a later launch.sh
# cannot wait for a process it did not start).
spawn() {
  local name="$1"
  shift
  rm -f "${run_dir}/pids/${name}.exit"
  (
    trap '' HUP
    "$@" >>"${run_dir}/logs/${name}.log" 2>&1 </dev/null &
    child=$!
    echo "${child}" >"${run_dir}/pids/${name}.pid"
    wait "${child}"
    echo "$?" >"${run_dir}/pids/${name}.exit"
  ) >/dev/null 2>&1 &  # not holding launch.sh's output open
  local i
  for ((i = 0; i < 50; ++i)); do
    [[ -s "${run_dir}/pids/${name}.pid" ]] && break
    sleep 0.1
  done
  SPAWNED_PID="$(cat "${run_dir}/pids/${name}.pid" 2>/dev/null || true)"
}

# Waits until file $1 is non-empty while pid $2 runs (at most $3 s).
wait_for_file() {
  local file="$1" pid="$2" seconds="$3" i
  for ((i = 0; i < seconds * 10; ++i)); do
    [[ -s "${file}" ]] && return 0
    kill -0 "${pid}" 2>/dev/null || return 1
    sleep 0.1
  done
  return 1
}

# The value of key $2 in a key=value file $1.
value_of() { sed -n "s/^$2=//p" "$1" | head -n 1; }

start_local() {
  local actors=2 config="" sets=() arg
  while [[ $# -gt 0 ]]; do
    arg="$1"
    case "${arg}" in
      --actors) [[ $# -ge 2 ]] || die "--actors needs a number"; actors="$2"; shift 2 ;;
      --actors=*) actors="${arg#*=}"; shift ;;
      --config) [[ $# -ge 2 ]] || die "--config needs a file"; config="$2"; shift 2 ;;
      --config=*) config="${arg#*=}"; shift ;;
      --set) [[ $# -ge 2 ]] || die "--set needs FIELD=VALUE"; sets+=(--set "$2"); shift 2 ;;
      --set=*) sets+=(--set "${arg#*=}"); shift ;;
      *) die "unknown argument '${arg}' (see deploy/launch.sh --help)" ;;
    esac
  done
  [[ "${actors}" =~ ^[0-9]+$ && "${actors}" -ge 1 && "${actors}" -le 256 ]] ||
    die "--actors must be a number in 1..256, got '${actors}'"
  for binary in "${LEAGUE_SERVER}" "${LEARNER}" "${ACTOR}"; do
    [[ -x "${binary}" ]] || die "${binary} not found; run deploy/setup.sh first"
  done
  local config_args=()
  if [[ -n "${config}" ]]; then
    [[ -r "${config}" ]] || die "cannot read config ${config}"
    config_args=(--config "$(cd "$(dirname "${config}")" && pwd)/$(basename "${config}")")
  fi
  mkdir -p "${run_dir}/logs" "${run_dir}/pids"
  run_dir="$(cd "${run_dir}" && pwd)"
  local f
  for f in "${run_dir}"/pids/*.pid; do
    [[ -e "${f}" ]] || continue
    if pid="$(live_pid "${f}")"; then
      die "$(basename "${f}" .pid) of this run still runs (pid ${pid}); deploy/launch.sh stop ${run_dir}"
    fi
    rm -f "${f}"
  done
  rm -f "${run_dir}"/pids/*.exit
  # Checked before anything starts: a bad --set fails here, once, clearly.
  "${LEARNER}" "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
    --print_config >/dev/null || die "the run config does not load (above)"

  local league_file="${run_dir}/league.endpoint"
  rm -f "${league_file}" "${run_dir}/learner/learner.endpoints" "${run_dir}/endpoints"
  spawn league_server "${LEAGUE_SERVER}" --league_dir "${run_dir}/league" \
    --endpoint tcp://127.0.0.1:0 --endpoint_file "${league_file}" \
    "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}"
  wait_for_file "${league_file}" "${SPAWNED_PID}" 20 || {
    tail -n 5 "${run_dir}/logs/league_server.log" >&2; die "league_server did not start"; }
  local league
  league="$(head -n 1 "${league_file}")"

  local resume=()
  if [[ -f "${run_dir}/learner/checkpoints/LATEST" ]]; then
    resume=(--resume)
    echo "[launch] resuming the learner from ${run_dir}/learner/checkpoints"
  fi
  spawn learner "${LEARNER}" "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
    --set "logging.run_dir=${run_dir}/learner" --set "league.endpoint=${league}" \
    --set cluster.segment_endpoint=tcp://127.0.0.1:0 \
    --set cluster.parameter_endpoint=tcp://127.0.0.1:0 \
    --set cluster.parameter_request_endpoint=tcp://127.0.0.1:0 \
    "${resume[@]+"${resume[@]}"}"
  local endpoints="${run_dir}/learner/learner.endpoints"
  wait_for_file "${endpoints}" "${SPAWNED_PID}" 60 || {
    tail -n 5 "${run_dir}/logs/learner.log" >&2; stop_all; die "the learner did not start"; }
  {
    echo "league=${league}"
    cat "${endpoints}"
  } >"${run_dir}/endpoints"

  local a
  for ((a = 0; a < actors; ++a)); do
    spawn "actor-${a}" "${ACTOR}" "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
      --actor_id "${a}" --set "league.endpoint=${league}" \
      --set "cluster.segment_endpoint=$(value_of "${endpoints}" segments)" \
      --set "cluster.parameter_endpoint=$(value_of "${endpoints}" parameters)" \
      --set "cluster.parameter_request_endpoint=$(value_of "${endpoints}" parameter_requests)"
  done
  echo "[launch] league_server, learner and ${actors} actor(s) started in ${run_dir}"
  echo "[launch] logs: ${run_dir}/logs; status: deploy/launch.sh status ${run_dir}"
}

# SIGTERM to every live process of the run (actors first, the league last),
# then waits and reports each exit code (from the wait when it is our child,
# else "exited").
stop_all() {
  local order=() f pid name
  for f in "${run_dir}"/pids/actor-*.pid; do [[ -e "${f}" ]] && order+=("${f}"); done
  order+=("${run_dir}/pids/learner.pid" "${run_dir}/pids/league_server.pid")
  local failed=0
  for f in "${order[@]}"; do
    [[ -e "${f}" ]] || continue
    name="$(basename "${f}" .pid)"
    if ! pid="$(live_pid "${f}")"; then
      local exit_file="${f%.pid}.exit"
      if [[ -s "${exit_file}" ]]; then
        echo "${name}: had exited (exit $(cat "${exit_file}"))"
        [[ "$(cat "${exit_file}")" == 0 ]] || failed=1
      else
        echo "${name}: not running"
      fi
      rm -f "${f}"
      continue
    fi
    kill -TERM "${pid}" 2>/dev/null || true
    local i
    for ((i = 0; i < 300; ++i)); do kill -0 "${pid}" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "${pid}" 2>/dev/null; then
      echo "${name}: pid ${pid} did not stop within 30 s; killing it"
      kill -KILL "${pid}" 2>/dev/null || true
      failed=1
    else
      # The watcher writes the code right after the process ends.
      local exit_file="${f%.pid}.exit" code="unknown"
      for ((i = 0; i < 50; ++i)); do [[ -s "${exit_file}" ]] && break; sleep 0.1; done
      [[ -s "${exit_file}" ]] && code="$(cat "${exit_file}")"
      echo "${name}: stopped (exit ${code})"
      [[ "${code}" == 0 ]] || failed=1
    fi
    rm -f "${f}"
  done
  return "${failed}"
}

show_status() {
  local f name pid any=0
  [[ -d "${run_dir}/pids" ]] || die "${run_dir} has no run (no pids/)"
  for f in "${run_dir}"/pids/*.pid; do
    [[ -e "${f}" ]] || continue
    name="$(basename "${f}" .pid)"
    if pid="$(live_pid "${f}")"; then
      echo "${name}: running (pid ${pid})"
      any=1
    elif [[ -s "${f%.pid}.exit" ]]; then
      echo "${name}: exited (exit $(cat "${f%.pid}.exit"))"
    else
      echo "${name}: not running"
    fi
    tail -n 2 "${run_dir}/logs/${name}.log" 2>/dev/null | sed 's/^/    /'
  done
  if [[ -s "${run_dir}/league.endpoint" && -x "${LEAGUE_CTL}" ]] &&
     live_pid "${run_dir}/pids/league_server.pid" >/dev/null; then
    echo "league:"
    "${LEAGUE_CTL}" --endpoint "$(head -n 1 "${run_dir}/league.endpoint")" stats 2>&1 |
      sed 's/^/    /' || true
  fi
  [[ "${any}" == 1 ]]
}

case "${command}" in
  local) start_local "$@" ;;
  status) show_status ;;
  stop) stop_all ;;
  wait)
    pid="$(live_pid "${run_dir}/pids/learner.pid")" || { echo "the learner is not running"; stop_all; exit 0; }
    while kill -0 "${pid}" 2>/dev/null; do sleep 1; done
    echo "[launch] the learner finished"
    stop_all
    ;;
  -h|--help|help) usage ;;
  *) usage >&2; exit 2 ;;
esac

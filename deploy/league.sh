#!/usr/bin/env bash
# Starts, stops and queries the league server of a run folder.
#
#   deploy/league.sh start RUN_DIR [league_server flags...]   # in the background
#   deploy/league.sh stop RUN_DIR                             # SIGTERM, waits
#   deploy/league.sh status RUN_DIR                           # pid + stats
#   deploy/league.sh ctl RUN_DIR COMMAND...                   # league_ctl against it
#
# The league lives in RUN_DIR/league/; the server's log, pid and bound endpoint go to
# RUN_DIR/league.log, RUN_DIR/league.pid and RUN_DIR/league.endpoint. Settings come from
# the run config (pass --config deploy/configs/small.textproto, --set league.trueskill_tau=...);
# the endpoint is $LUXRL_LEAGUE_ENDPOINT if set, else the config's league.endpoint
# (tcp://127.0.0.1:5557); pass --endpoint to change it, e.g. tcp://127.0.0.1:0 for any free
# port. Binaries come from $LUXRL_BUILD_DIR or <repo>/build (run deploy/setup.sh first).
# stop and status only act on the pid in league.pid if it is a running league_server; a
# stale pid file is removed (with a message) and its pid never signalled.
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
SERVER="${BUILD_DIR}/league/league_server"
CTL="${BUILD_DIR}/league/league_ctl"

usage() { sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "league.sh: $*" >&2; exit 1; }

[[ $# -ge 2 ]] || { usage >&2; exit 2; }
command="$1"
run_dir="$2"
shift 2
pid_file="${run_dir}/league.pid"
endpoint_file="${run_dir}/league.endpoint"

# The program name of a running process ("" when there is none).
process_name() {
  if [[ -r "/proc/$1/comm" ]]; then
    cat "/proc/$1/comm" 2>/dev/null || true
  else
    ps -o comm= -p "$1" 2>/dev/null || true
  fi
}

# Prints the pid of the league server the pid file names, if it is running.
# A pid file that names nothing running, or something that is not a
# league_server (a stale file whose pid was reused, or garbage), is removed
# with a message on stderr: nothing but a league_server is ever signalled.
running_pid() {
  [[ -f "${pid_file}" ]] || return 1
  local pid="" name
  # The first line, without surrounding blanks, of at most 64 bytes.
  read -r pid < <(head -c 64 "${pid_file}") || true
  if [[ ! "${pid}" =~ ^[1-9][0-9]{0,9}$ ]]; then
    echo "league.sh: ${pid_file} holds no pid ('${pid}'); removing it" >&2
    rm -f "${pid_file}"
    return 1
  fi
  if ! kill -0 "${pid}" 2>/dev/null; then
    echo "league.sh: pid ${pid} from ${pid_file} is not running; removing the stale pid file" >&2
    rm -f "${pid_file}"
    return 1
  fi
  name="$(process_name "${pid}")"
  if [[ "${name}" != "league_server" ]]; then
    echo "league.sh: pid ${pid} from ${pid_file} is '${name}', not a league_server;" \
      "not signalling it, removing the stale pid file" >&2
    rm -f "${pid_file}"
    return 1
  fi
  echo "${pid}"
}

case "${command}" in
  start)
    [[ -x "${SERVER}" ]] || die "${SERVER} not found; run deploy/setup.sh first"
    mkdir -p "${run_dir}"
    if pid="$(running_pid)"; then die "already running (pid ${pid})"; fi
    rm -f "${endpoint_file}"
    endpoint_flag=()
    if [[ -n "${LUXRL_LEAGUE_ENDPOINT:-}" ]]; then
      endpoint_flag=(--endpoint "${LUXRL_LEAGUE_ENDPOINT}")
    fi
    nohup "${SERVER}" --league_dir "${run_dir}/league" "${endpoint_flag[@]}" \
      --endpoint_file "${endpoint_file}" "$@" >>"${run_dir}/league.log" 2>&1 &
    echo $! >"${pid_file}"
    # The server writes the endpoint file once it is bound (or exits on an error).
    for _ in $(seq 1 100); do
      [[ -s "${endpoint_file}" ]] && break
      kill -0 "$(cat "${pid_file}")" 2>/dev/null || {
        tail -n 5 "${run_dir}/league.log" >&2; die "league_server failed to start"; }
      sleep 0.1
    done
    [[ -s "${endpoint_file}" ]] || die "league_server did not bind within 10 s"
    echo "league server pid $(cat "${pid_file}") on $(cat "${endpoint_file}")"
    ;;
  stop)
    pid="$(running_pid)" || { echo "not running"; exit 0; }
    kill -TERM "${pid}"
    for _ in $(seq 1 100); do kill -0 "${pid}" 2>/dev/null || break; sleep 0.1; done
    kill -0 "${pid}" 2>/dev/null && die "pid ${pid} did not stop within 10 s"
    rm -f "${pid_file}"
    echo "stopped"
    ;;
  status)
    pid="$(running_pid)" || { echo "not running"; exit 1; }
    echo "league server pid ${pid} on $(cat "${endpoint_file}")"
    "${CTL}" --endpoint "$(cat "${endpoint_file}")" stats
    ;;
  ctl)
    [[ -s "${endpoint_file}" ]] || die "no ${endpoint_file}: is the server running?"
    "${CTL}" --endpoint "$(cat "${endpoint_file}")" "$@"
    ;;
  -h|--help|help) usage ;;
  *) usage >&2; exit 2 ;;
esac

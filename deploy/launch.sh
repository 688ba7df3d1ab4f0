#!/usr/bin/env bash
# Starts, queries and stops a distributed training run: the league server,
# W learner ranks and N actors, on this machine (local: loopback, free ports)
# or on several machines over ssh (hosts: a hosts file says what runs where).
#
#   deploy/launch.sh local RUN_DIR [--actors N] [--learners W] [--curve] [--config FILE] [--set F=V]...
#   deploy/launch.sh hosts HOSTS_FILE RUN_DIR [--config FILE] [--set F=V]...
#   deploy/launch.sh status RUN_DIR     # which processes live, last lines, league stats;
#                                       # draws RUN_DIR/curves.png (luxrl_plot)
#   deploy/launch.sh stop RUN_DIR       # SIGTERM actors, then all learner ranks, then the league
#   deploy/launch.sh wait RUN_DIR [--restarts N]
#                                       # wait for learner rank 0 to finish, then stop the rest;
#                                       # local runs: a learner that fails (a rank died) is
#                                       # restarted from its last checkpoint up to N times
#   deploy/launch.sh collect RUN_DIR    # hosts runs: copy every host's logs to RUN_DIR/hosts/HOST/
#
# local: RUN_DIR gets league/ (the league server's pool), learner/ (the learner's run
# folder: metrics.csv, checkpoints/, learner.endpoints; rank r > 0 under learner/rank<r>/),
# logs/ (NAME.log per process), pids/ (NAME.pid; learner = rank 0, learner-R = rank R) and
# endpoints (the league's and the learner's bound endpoints). --set overrides go to every
# process (the same run config for all). A RUN_DIR whose processes still run is refused; a
# stopped run is resumed (--resume to every learner rank) when RUN_DIR/learner holds a
# checkpoint. --curve: every socket uses ZeroMQ CURVE with the run's keys (RUN_DIR/keys,
# made by deploy/keys.sh; loopback runs need none). Binaries come from $LUXRL_BUILD_DIR or
# <repo>/build (deploy/setup.sh).
# hosts: the hosts file format, ssh settings and the layout are described below
# (parse_hosts) and in README.md "Several machines (ssh)". status, stop, wait and collect
# work the same way for both (wait --restarts: local runs); a hosts run is recognised by
# RUN_DIR/hosts.conf.
# stop and status only act on pids that still run the program their pid file names.
set -euo pipefail

SELF="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/$(basename "${BASH_SOURCE[0]}")"
REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
[[ "${BUILD_DIR}" == /* ]] || BUILD_DIR="$(pwd)/${BUILD_DIR}"
LEAGUE_SERVER="${BUILD_DIR}/league/league_server"
LEAGUE_CTL="${BUILD_DIR}/league/league_ctl"
LEARNER="${BUILD_DIR}/learner/learner"
ACTOR="${BUILD_DIR}/actor/actor"
# How long a stopped group (the actors, the learner ranks, the league) may take to exit
# after its SIGTERM before it is killed.
STOP_SECONDS="${LUXRL_STOP_SECONDS:-30}"

# Several processes share the cores: OpenMP threads that spin while they wait
# (libgomp's default) take CPU from the others; measured on 2 cores, the
# passive policy raised the run's consumed steps/s by about 18% (README
# "Performance"). A value set by the caller is kept.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"

usage() { sed -n '2,30p' "${SELF}" | sed 's/^# \{0,1\}//'; }
die() { echo "launch.sh: $*" >&2; exit 1; }

case "${1:-}" in
  -h|--help|help) usage; exit 0 ;;
esac
[[ $# -ge 2 ]] || { usage >&2; exit 2; }
command="$1"
shift
if [[ "${command}" == hosts ]]; then
  [[ $# -ge 2 ]] || { usage >&2; exit 2; }
  hosts_file="$1"
  shift
fi
# For the internal commands (_spawn, _status, ...) run over ssh on a host of a hosts run,
# this is that host's folder RUN_DIR/hosts/HOST: its logs/ and pids/.
run_dir="$1"
shift

# ---------------------------------------------------------------------------------------
# Processes of one folder (RUN_DIR for a local run, RUN_DIR/hosts/HOST on each host of a
# hosts run): logs/NAME.log, pids/NAME.pid, pids/NAME.exit.

# The program name of a running process ("" when there is none).
process_name() {
  cat "/proc/$1/comm" 2>/dev/null || ps -o comm= -p "$1" 2>/dev/null || true
}

# The pid in pid file $1 if it runs the program named in the file's name
# (league_server.pid, learner.pid, learner-2.pid, actor-3.pid); else nothing (and rc 1).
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

# Runs "$@" as process NAME ($1) of the folder: its output appended to logs/NAME.log, its
# pid in pids/NAME.pid and, once it ends, its exit code in pids/NAME.exit (this shell
# waits for it: a later launch.sh cannot wait for a process it did not start).
watch_process() {
  local name="$1"
  shift
  trap '' HUP
  "$@" >>"${run_dir}/logs/${name}.log" 2>&1 </dev/null &
  local child=$!
  echo "${child}" >"${run_dir}/pids/${name}.pid"
  local code=0
  wait "${child}" || code=$?
  echo "${code}" >"${run_dir}/pids/${name}.exit"
}

# Starts "$@" in the background as process NAME ($1) (watch_process); SPAWNED_PID is its
# pid. With SPAWN_SESSION=1 (the hosts run's remote processes) the watcher runs in a
# session of its own (setsid), so that nothing of the ssh session that started it
# reaches it; a local run's processes stay in launch.sh's process group.
spawn() {
  local name="$1"
  shift
  rm -f "${run_dir}/pids/${name}".{exit,pid,term}
  if [[ "${SPAWN_SESSION:-0}" == 1 ]]; then
    setsid bash "${SELF}" _watch "${run_dir}" "${name}" "$@" >/dev/null 2>&1 </dev/null &
  else
    ( watch_process "${name}" "$@" ) >/dev/null 2>&1 </dev/null &  # not holding our output
  fi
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
    kill -0 "${pid}" 2>/dev/null || { [[ -s "${file}" ]]; return; }
    sleep 0.1
  done
  return 1
}

# The value of key $2 in a key=value file $1.
value_of() { sed -n "s/^$2=//p" "$1" | head -n 1; }

# The pid files of the folder whose process names match one of the glob patterns "$@".
pid_files() {
  local pattern f
  for pattern in "$@"; do
    for f in "${run_dir}"/pids/${pattern}.pid; do [[ -e "${f}" ]] && echo "${f}"; done
  done
  return 0
}

# SIGTERM to every live process of the folder whose name matches a pattern in "$@", all
# at once (term_group; pids/NAME.term marks it), then wait for each and report its exit
# code (reap_group): the group has STOP_SECONDS in all, then what still runs is killed.
# rc 1 when one did not exit 0.
term_group() {
  local f pid files=()
  mapfile -t files < <(pid_files "$@")
  for f in "${files[@]+"${files[@]}"}"; do
    if pid="$(live_pid "${f}")"; then
      : >"${f%.pid}.term"
      kill -TERM "${pid}" 2>/dev/null || true
    fi
  done
}
reap_group() {
  local f pid name failed=0 deadline=$((SECONDS + STOP_SECONDS)) files=()
  mapfile -t files < <(pid_files "$@")
  for f in "${files[@]+"${files[@]}"}"; do
    name="$(basename "${f}" .pid)"
    local exit_file="${f%.pid}.exit" term_file="${f%.pid}.term"
    if ! pid="$(live_pid "${f}")" && [[ ! -e "${term_file}" ]]; then
      if [[ -s "${exit_file}" ]]; then
        echo "${name}: had exited (exit $(cat "${exit_file}"))"
        [[ "$(cat "${exit_file}")" == 0 ]] || failed=1
      else
        echo "${name}: not running"
      fi
      rm -f "${f}"
      continue
    fi
    # Signalled by term_group: it may have ended already.
    [[ -n "${pid}" ]] || pid="$(head -c 64 "${f}")"
    rm -f "${term_file}"
    while live_pid "${f}" >/dev/null && ((SECONDS < deadline)); do sleep 0.1; done
    if live_pid "${f}" >/dev/null; then
      echo "${name}: pid ${pid} did not stop within ${STOP_SECONDS} s; killing it"
      kill -KILL "${pid}" 2>/dev/null || true
      failed=1
    else
      # The watcher writes the code right after the process ends.
      local code="unknown" i
      for ((i = 0; i < 50; ++i)); do [[ -s "${exit_file}" ]] && break; sleep 0.1; done
      [[ -s "${exit_file}" ]] && code="$(cat "${exit_file}")"
      echo "${name}: stopped (exit ${code})"
      [[ "${code}" == 0 ]] || failed=1
    fi
    rm -f "${f}"
  done
  return "${failed}"
}

# The groups in the order stop ends them (each a list of name patterns): actors first,
# then every learner rank (at the same time, so that they agree on the update to stop
# at), the league last.
STOP_GROUPS=("actor-*" "learner learner-*" "league_server")

# wait for a local run: until learner rank 0 ends; with --restarts N, a learner that
# ended with an error while a checkpoint exists (a rank died, a collective failed) makes
# the whole run stop and start again from RUN_DIR/launch.args (which resumes it), at most
# N times. Then the rest is stopped.
wait_local() {
  local restarts=0 used=0 pid code i
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --restarts) [[ $# -ge 2 && "$2" =~ ^[0-9]+$ ]] || die "--restarts needs a number"
        restarts="$2"; shift 2 ;;
      --restarts=*) restarts="${1#*=}"
        [[ "${restarts}" =~ ^[0-9]+$ ]] || die "--restarts needs a number"; shift ;;
      *) die "unknown argument '$1' of wait" ;;
    esac
  done
  while true; do
    # Rank 0 may have ended (and failed) before this wait began.
    if pid="$(live_pid "${run_dir}/pids/learner.pid")"; then
      while kill -0 "${pid}" 2>/dev/null; do sleep 1; done
    elif [[ ! -s "${run_dir}/pids/learner.exit" ]]; then
      echo "the learner is not running"
      break
    fi
    code="unknown"
    for ((i = 0; i < 50; ++i)); do
      if [[ -s "${run_dir}/pids/learner.exit" ]]; then
        code="$(cat "${run_dir}/pids/learner.exit")"
        break
      fi
      sleep 0.1
    done
    if [[ "${code}" != 0 && "${used}" -lt "${restarts}" &&
          ! -e "${run_dir}/pids/stop_requested" &&
          -f "${run_dir}/learner/checkpoints/LATEST" && -f "${run_dir}/launch.args" ]]; then
      used=$((used + 1))
      echo "[launch] the learner failed (exit ${code}); restart ${used} of ${restarts} from its last checkpoint"
      stop_folder || true
      local args=()
      mapfile -d '' args <"${run_dir}/launch.args"
      "${SELF}" local "${run_dir}" "${args[@]+"${args[@]}"}" || die "the restart failed"
      continue
    fi
    echo "[launch] the learner finished (exit ${code})"
    break
  done
  stop_folder
}

# Stops the folder's processes group by group (STOP_GROUPS).
stop_folder() {
  local group patterns failed=0
  for group in "${STOP_GROUPS[@]}"; do
    read -ra patterns <<<"${group}"
    term_group "${patterns[@]}"
    reap_group "${patterns[@]}" || failed=1
  done
  return "${failed}"
}

# Whether any process of the folder runs; dies naming it when $1 = refuse.
any_live() {
  local f pid
  for f in "${run_dir}"/pids/*.pid; do
    [[ -e "${f}" ]] || continue
    if pid="$(live_pid "${f}")"; then
      [[ "${1:-}" == refuse ]] &&
        die "$(basename "${f}" .pid) of this run still runs (pid ${pid}); deploy/launch.sh stop RUN_DIR"
      return 0
    fi
  done
  return 1
}

# Each process of the folder: running or its exit code, and its last log lines; the
# league's counters when $1 names league_ctl and the league runs here. rc 0 when one runs.
folder_status() {
  local league_ctl="${1:-}" keys="${2:-}" f name pid any=0
  local key_args=()
  [[ -n "${keys}" && -f "${keys}/client.key" ]] && key_args=(--curve_keys_dir "${keys}")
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
  if [[ -n "${league_ctl}" && -x "${league_ctl}" && -s "${run_dir}/league.endpoint" ]] &&
     live_pid "${run_dir}/pids/league_server.pid" >/dev/null; then
    echo "league:"
    "${league_ctl}" --endpoint "$(head -n 1 "${run_dir}/league.endpoint")" \
      "${key_args[@]+"${key_args[@]}"}" stats 2>&1 |
      sed 's/^/    /' || true
  fi
  [[ "${any}" == 1 ]]
}

# The learner's curves: RUN_DIR/curves.png drawn by luxrl_plot from RUN_DIR/learner/metrics.csv
# (where that file is on this machine), and its path. A missing luxrl_plot or a failure is a
# one-line warning, never a failed status.
plot_curves() {
  local plot="${BUILD_DIR}/common/plot/luxrl_plot" out
  [[ -f "${run_dir}/learner/metrics.csv" ]] || return 0
  if [[ ! -x "${plot}" ]]; then
    echo "[launch] warning: no curves.png: ${plot} is not built" >&2
    return 0
  fi
  if out="$("${plot}" "${run_dir}" -o "${run_dir}/curves.png" 2>&1)"; then
    echo "curves: ${run_dir}/curves.png"
  else
    echo "[launch] warning: no curves.png: $(tail -n 1 <<<"${out}")" >&2
  fi
  return 0
}

# --config FILE, --set F=V and the options named in $1 ("--actors --learners", or "");
# sets CONFIG (absolute path or ""), SETS (--set F=V ...), ACTORS and LEARNERS.
parse_run_args() {
  local allowed="$1" arg
  shift
  CONFIG="" SETS=() ACTORS=2 LEARNERS=1 CURVE=0
  while [[ $# -gt 0 ]]; do
    arg="$1"
    case "${arg}" in
      --curve)
        [[ " ${allowed} " == *" --curve "* ]] || die "--curve is not an option of ${command}"
        CURVE=1; shift ;;
      --actors|--learners|--actors=*|--learners=*)
        local option="${arg%%=*}" value
        [[ " ${allowed} " == *" ${option} "* ]] || die "${option} is not an option of ${command}"
        if [[ "${arg}" == *=* ]]; then value="${arg#*=}"; shift
        else [[ $# -ge 2 ]] || die "${option} needs a number"; value="$2"; shift 2; fi
        [[ "${value}" =~ ^[0-9]+$ && "${value}" -ge 1 && "${value}" -le 256 ]] ||
          die "${option} must be a number in 1..256, got '${value}'"
        if [[ "${option}" == --actors ]]; then ACTORS="${value}"; else LEARNERS="${value}"; fi ;;
      --config) [[ $# -ge 2 ]] || die "--config needs a file"; CONFIG="$2"; shift 2 ;;
      --config=*) CONFIG="${arg#*=}"; shift ;;
      --set) [[ $# -ge 2 ]] || die "--set needs FIELD=VALUE"; SETS+=(--set "$2"); shift 2 ;;
      --set=*) SETS+=(--set "${arg#*=}"); shift ;;
      *) die "unknown argument '${arg}' (see deploy/launch.sh --help)" ;;
    esac
  done
  if [[ -n "${CONFIG}" ]]; then
    [[ -r "${CONFIG}" ]] || die "cannot read config ${CONFIG}"
    CONFIG="$(cd "$(dirname "${CONFIG}")" && pwd)/$(basename "${CONFIG}")"
  fi
}

# The learner's rendezvous flags for rank $1 of $2 (local rank $3) with rank 0's store at
# $4:$5 (port 0: rank 0 picks one and writes learner.rendezvous); none for one rank.
rank_flags() {
  RANK_FLAGS=()
  [[ "$2" -gt 1 ]] || return 0
  RANK_FLAGS=(--rank "$1" --world_size "$2" --local_rank "$3" --master_addr "$4" --master_port "$5")
}

# ---------------------------------------------------------------------------------------
# local

start_local() {
  local launch_args=("$@")
  parse_run_args "--actors --learners --curve" "$@"
  local actors="${ACTORS}" learners="${LEARNERS}"
  for binary in "${LEAGUE_SERVER}" "${LEARNER}" "${ACTOR}"; do
    [[ -x "${binary}" ]] || die "${binary} not found; run deploy/setup.sh first"
  done
  local config_args=()
  [[ -n "${CONFIG}" ]] && config_args=(--config "${CONFIG}")
  local sets=("${SETS[@]+"${SETS[@]}"}")
  mkdir -p "${run_dir}/logs" "${run_dir}/pids"
  run_dir="$(cd "${run_dir}" && pwd)"
  rm -f "${run_dir}/curve.on"
  if [[ "${CURVE}" == 1 ]]; then
    LUXRL_BUILD_DIR="${BUILD_DIR}" bash "${REPO_DIR}/deploy/keys.sh" "${run_dir}" ||
      die "could not make the run's CURVE keys"
    sets+=(--set "cluster.curve_keys_dir=${run_dir}/keys")
    : >"${run_dir}/curve.on"  # for status: league_ctl needs the keys
  fi
  [[ ! -e "${run_dir}/hosts.conf" ]] ||
    die "${run_dir} is a hosts run (hosts.conf); start it with deploy/launch.sh hosts"
  any_live refuse || true
  rm -f "${run_dir}"/pids/*.pid "${run_dir}"/pids/*.exit "${run_dir}/pids/stop_requested"
  # For `wait --restarts`: the same start again, NUL-separated, with the config's
  # absolute path.
  local a saved=()
  for ((a = 0; a < ${#launch_args[@]}; ++a)); do
    case "${launch_args[a]}" in
      --config) saved+=(--config "${CONFIG}"); a=$((a + 1)) ;;
      --config=*) saved+=(--config "${CONFIG}") ;;
      *) saved+=("${launch_args[a]}") ;;
    esac
  done
  : >"${run_dir}/launch.args"
  if [[ ${#saved[@]} -gt 0 ]]; then printf '%s\0' "${saved[@]}" >"${run_dir}/launch.args"; fi
  # Checked before anything starts: a bad --set fails here, once, clearly.
  "${LEARNER}" "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
    --print_config >/dev/null || die "the run config does not load (above)"

  local league_file="${run_dir}/league.endpoint"
  local learner_dir="${run_dir}/learner"
  rm -f "${league_file}" "${learner_dir}/learner.endpoints" \
    "${learner_dir}/learner.rendezvous" "${run_dir}/endpoints"
  spawn league_server "${LEAGUE_SERVER}" --league_dir "${run_dir}/league" \
    --endpoint tcp://127.0.0.1:0 --endpoint_file "${league_file}" \
    "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}"
  wait_for_file "${league_file}" "${SPAWNED_PID}" 20 || {
    tail -n 5 "${run_dir}/logs/league_server.log" >&2; stop_folder || true
    die "league_server did not start"; }
  local league
  league="$(head -n 1 "${league_file}")"

  local resume=()
  if [[ -f "${learner_dir}/checkpoints/LATEST" ]]; then
    resume=(--resume)
    echo "[launch] resuming the learner from ${learner_dir}/checkpoints"
  fi
  local learner_args=("${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}"
    --set "logging.run_dir=${learner_dir}" --set "league.endpoint=${league}"
    --set cluster.segment_endpoint=tcp://127.0.0.1:0
    --set cluster.parameter_endpoint=tcp://127.0.0.1:0
    --set cluster.parameter_request_endpoint=tcp://127.0.0.1:0
    "${resume[@]+"${resume[@]}"}")
  rank_flags 0 "${learners}" 0 127.0.0.1 0
  spawn learner "${LEARNER}" "${learner_args[@]}" "${RANK_FLAGS[@]+"${RANK_FLAGS[@]}"}"
  local rank0="${SPAWNED_PID}"
  if [[ "${learners}" -gt 1 ]]; then
    wait_for_file "${learner_dir}/learner.rendezvous" "${rank0}" 60 || {
      tail -n 5 "${run_dir}/logs/learner.log" >&2; stop_folder || true
      die "learner rank 0 wrote no ${learner_dir}/learner.rendezvous"; }
    local port r
    port="$(value_of "${learner_dir}/learner.rendezvous" master_port)"
    for ((r = 1; r < learners; ++r)); do
      rank_flags "${r}" "${learners}" "${r}" 127.0.0.1 "${port}"
      spawn "learner-${r}" "${LEARNER}" "${learner_args[@]}" "${RANK_FLAGS[@]}"
    done
  fi
  local endpoints="${learner_dir}/learner.endpoints"
  wait_for_file "${endpoints}" "${rank0}" 60 || {
    tail -n 5 "${run_dir}/logs/learner.log" >&2; stop_folder || true
    die "the learner did not start"; }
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
  if [[ "${learners}" -gt 1 ]]; then
    echo "[launch] league_server, ${learners} learner ranks and ${actors} actor(s) started in ${run_dir}"
  else
    echo "[launch] league_server, learner and ${actors} actor(s) started in ${run_dir}"
  fi
  echo "[launch] logs: ${run_dir}/logs; status: deploy/launch.sh status ${run_dir}"
}

# ---------------------------------------------------------------------------------------
# hosts

# The hosts file: one line per machine, "HOST WORD...", '#' starts a comment. HOST is
# what ssh connects to (host or user@host; it also names the host's folder
# RUN_DIR/hosts/HOST on that machine and here). Words:
#   league        the league server runs here (exactly one line)
#   learner       one learner rank runs here; learners=N: N ranks. Ranks are numbered in
#                 file order; rank 0 (the first) holds the checkpoints and the endpoints.
#   actors=N      N actors run here (ids numbered in file order)
#   bind=ADDR     the IPv4 address this host's servers bind (port 0 = a free port, read
#                 back from the files they write); default 127.0.0.1. Other machines
#                 connect to it, so a multi-machine run binds a routable address.
#   public        needed for a bind= outside 127.0.0.0/8: then the processes on this host
#                 get cluster.allow_public_bind=true (league_server --allow_public_bind).
#                 A run with a public line uses ZeroMQ CURVE on every socket (as does
#                 any run with LUXRL_CURVE=1): the keys are made here (deploy/keys.sh
#                 RUN_DIR), copied to RUN_DIR/keys on every host (owner-only) and passed
#                 as cluster.curve_keys_dir.
#   repo=PATH     the repository on this host (default: this one's path)
#   build=PATH    its build folder (default <repo>/build when repo= is given, else this
#                 launcher's build folder)
#   gpu=N         the first GPU of this line's learner ranks (recorded; the ranks get
#                 --local_rank N, N+1, ..., else 0, 1, ...)
# Sets H_* (per line) and R_* (per rank) arrays, ACTOR_TOTAL and LEAGUE_HOST.
parse_hosts() {
  local file="$1" line_no=0 line word host
  H_HOST=() H_ACTORS=() H_BIND=() H_PUBLIC=() H_REPO=() H_BUILD=() H_GPU=() H_FIRST_ACTOR=() R_HOST=() R_LOCAL=() ACTOR_TOTAL=0 LEAGUE_HOST=""
  [[ -r "${file}" ]] || die "cannot read hosts file ${file}"
  while IFS= read -r line || [[ -n "${line}" ]]; do
    line_no=$((line_no + 1))
    line="${line%%#*}"
    read -ra words <<<"${line}"
    [[ ${#words[@]} -gt 0 ]] || continue
    local where="${file}:${line_no}"
    host="${words[0]}"
    [[ "${host}" =~ ^[A-Za-z0-9._@:-]+$ && "${host}" != .* ]] ||
      die "${where}: '${host}' is not a host name"
    local i=${#H_HOST[@]} j
    for ((j = 0; j < i; ++j)); do
      [[ "${H_HOST[j]}" != "${host}" ]] ||
        die "${where}: ${host} is on two lines; give each host one line"
    done
    local league=0 learners=0 actors=0 bind=127.0.0.1 public=0 repo="" build="" gpu=""
    for word in "${words[@]:1}"; do
      case "${word}" in
        league) league=1 ;;
        learner) learners=$((learners + 1)) ;;
        learners=*) learners="${word#*=}" ;;
        actors=*) actors="${word#*=}" ;;
        bind=*) bind="${word#*=}" ;;
        public) public=1 ;;
        repo=*) repo="${word#*=}" ;;
        build=*) build="${word#*=}" ;;
        gpu=*) gpu="${word#*=}" ;;
        *) die "${where}: unknown word '${word}' (league, learner, learners=N, actors=N, bind=ADDR, public, repo=PATH, build=PATH, gpu=N)" ;;
      esac
    done
    [[ "${learners}" =~ ^[0-9]+$ && "${learners}" -le 64 ]] ||
      die "${where}: learners must be a number in 0..64"
    [[ "${actors}" =~ ^[0-9]+$ && "${actors}" -le 256 ]] ||
      die "${where}: actors must be a number in 0..256"
    [[ -z "${gpu}" || "${gpu}" =~ ^[0-9]+$ ]] || die "${where}: gpu must be a number"
    [[ "${bind}" =~ ^[0-9]{1,3}(\.[0-9]{1,3}){3}$ ]] ||
      die "${where}: bind=${bind} is not an IPv4 address"
    if [[ ! "${bind}" =~ ^127\. && "${public}" != 1 ]]; then
      die "${where}: bind=${bind} is not a loopback address; add the word 'public' to that line to serve other machines from it (cluster.allow_public_bind)"
    fi
    [[ -z "${repo}" || "${repo}" == /* ]] || die "${where}: repo= must be an absolute path"
    [[ -z "${build}" || "${build}" == /* ]] || die "${where}: build= must be an absolute path"
    if [[ "${league}" == 1 ]]; then
      [[ -z "${LEAGUE_HOST}" ]] || die "${where}: a second league line (one league per run)"
      LEAGUE_HOST="${i}"
    fi
    if [[ -z "${build}" && -n "${repo}" ]]; then build="${repo}/build"; fi
    [[ -n "${build}" ]] || build="${BUILD_DIR}"
    H_HOST[i]="${host}" H_ACTORS[i]="${actors}" H_BIND[i]="${bind}" H_PUBLIC[i]="${public}"
    H_REPO[i]="${repo:-${REPO_DIR}}" H_BUILD[i]="${build}" H_GPU[i]="${gpu}"
    H_FIRST_ACTOR[i]="${ACTOR_TOTAL}"
    ACTOR_TOTAL=$((ACTOR_TOTAL + actors))
    for ((j = 0; j < learners; ++j)); do
      R_HOST+=("${i}")
      R_LOCAL+=($(( ${gpu:-0} + j )))
    done
  done <"${file}"
  [[ ${#H_HOST[@]} -gt 0 ]] || die "${file} names no host"
  [[ -n "${LEAGUE_HOST}" ]] || die "${file}: no line says league"
  [[ ${#R_HOST[@]} -gt 0 ]] || die "${file}: no line says learner"
  [[ "${ACTOR_TOTAL}" -gt 0 ]] || die "${file}: no line says actors=N"
}

# The ssh command (LUXRL_SSH, default ssh) with LUXRL_SSH_OPTS (words, e.g. "-p 2222 -i
# KEY -o StrictHostKeyChecking=accept-new") and then BatchMode and a connect timeout
# (ssh takes an option's first value, so LUXRL_SSH_OPTS can override these). A hosts run
# remembers the values it started with (RUN_DIR/ssh.env); set ones win.
ssh_setup() {
  if [[ -f "${run_dir}/ssh.env" ]]; then
    local saved_ssh saved_opts
    saved_ssh="$(sed -n 's/^LUXRL_SSH=//p' "${run_dir}/ssh.env")"
    saved_opts="$(sed -n 's/^LUXRL_SSH_OPTS=//p' "${run_dir}/ssh.env")"
    LUXRL_SSH="${LUXRL_SSH-${saved_ssh}}"
    LUXRL_SSH_OPTS="${LUXRL_SSH_OPTS-${saved_opts}}"
  fi
  local ssh_words opt_words
  read -ra ssh_words <<<"${LUXRL_SSH:-ssh}"
  read -ra opt_words <<<"${LUXRL_SSH_OPTS:-}"
  SSH_CMD=("${ssh_words[@]}" "${opt_words[@]+"${opt_words[@]}"}"
    -o BatchMode=yes -o ConnectTimeout=10)
}

# Quotes "$@" for the remote shell (bash: printf %q).
quoted() {
  local out="" a
  for a in "$@"; do out+="$(printf '%q' "${a}") "; done
  printf '%s' "${out}"
}

# Runs "$@" (program and arguments) on host index $1 over ssh; stdin from
# ON_HOST_INPUT (default /dev/null).
on_host() {
  local i="$1"
  shift
  "${SSH_CMD[@]}" "${H_HOST[i]}" "$(quoted "$@")" <"${ON_HOST_INPUT:-/dev/null}"
}

# Runs this script's internal command $2 on host index $1 for that host's folder.
launch_on() {
  local i="$1" sub="$2"
  shift 2
  on_host "${i}" bash "${H_REPO[i]}/deploy/launch.sh" "${sub}" "$(host_dir "${i}")" "$@"
}

host_dir() { echo "${run_dir}/hosts/${H_HOST[$1]}"; }

# The run config and bind settings of host index $1's processes: HOST_ARGS.
host_args() {
  local i="$1"
  HOST_ARGS=()
  [[ -n "${CONFIG}" ]] && HOST_ARGS+=(--config "$(host_dir "${i}")/config.textproto")
  HOST_ARGS+=("${SETS[@]+"${SETS[@]}"}")
  [[ "${HOSTS_CURVE:-0}" == 1 ]] && HOST_ARGS+=(--set "cluster.curve_keys_dir=${run_dir}/keys")
  # The binaries bind 127.0.0.0/8 freely; another address was declared public.
  if [[ "${H_PUBLIC[i]}" == 1 ]]; then
    HOST_ARGS+=(--set cluster.allow_public_bind=true)
  fi
}

# Runs the commands "$1 ARGS" for every host index (in parallel), then prints their
# outputs in host order, each after a line "[HOST]" (none for a host that printed
# nothing and succeeded); rc 1 when one failed.
each_host() {
  local fn="$1" i failed=0 tmp
  shift
  tmp="$(mktemp -d)"
  local pids=()
  for i in "${!H_HOST[@]}"; do
    "${fn}" "${i}" "$@" >"${tmp}/${i}" 2>&1 &
    pids[i]=$!
  done
  for i in "${!H_HOST[@]}"; do
    local rc=0
    wait "${pids[i]}" || rc=$?
    [[ -s "${tmp}/${i}" || "${rc}" != 0 ]] || continue
    echo "[${H_HOST[i]}]"
    sed 's/^/  /' "${tmp}/${i}"
    if [[ "${rc}" != 0 ]]; then
      failed=1
      [[ "${rc}" == 255 ]] && echo "  ${H_HOST[i]}: ssh failed (exit 255)"
    fi
  done
  rm -rf "${tmp}"
  return "${failed}"
}

start_hosts() {
  parse_run_args "" "$@"
  parse_hosts "${hosts_file}"
  mkdir -p "${run_dir}"
  run_dir="$(cd "${run_dir}" && pwd)"
  [[ -e "${run_dir}/hosts.conf" || ! -d "${run_dir}/pids" ]] ||
    die "${run_dir} is a local run (pids/); start it with deploy/launch.sh local"
  ssh_setup
  local i world=${#R_HOST[@]}

  # Each host: its folder, no process of this run still running, the binaries, the config.
  local prepare_failed=0
  for i in "${!H_HOST[@]}"; do
    local input=/dev/null
    [[ -n "${CONFIG}" ]] && input="${CONFIG}"
    ON_HOST_INPUT="${input}" launch_on "${i}" _prepare "${H_BUILD[i]}" \
      "$([[ -n "${CONFIG}" ]] && echo config || echo -)" ||
      { echo "launch.sh: host ${H_HOST[i]} is not ready (above)" >&2; prepare_failed=1; }
  done
  [[ "${prepare_failed}" == 0 ]] || exit 1
  cp "${hosts_file}" "${run_dir}/hosts.conf.new" && mv "${run_dir}/hosts.conf.new" "${run_dir}/hosts.conf"
  printf 'LUXRL_SSH=%s\nLUXRL_SSH_OPTS=%s\n' "${LUXRL_SSH:-ssh}" "${LUXRL_SSH_OPTS:-}" \
    >"${run_dir}/ssh.env"
  {
    echo "# rank host local_rank gpu"
    local r
    for r in "${!R_HOST[@]}"; do
      echo "${r} ${H_HOST[R_HOST[r]]} ${R_LOCAL[r]} ${H_GPU[R_HOST[r]]:--}"
    done
  } >"${run_dir}/ranks"
  rm -f "${run_dir}/endpoints"

  # CURVE: a public line, or asked for. The keys go to every host before any process
  # starts (over ssh's stdin; written owner-only, replaced atomically).
  HOSTS_CURVE="${LUXRL_CURVE:-0}"
  for i in "${!H_HOST[@]}"; do [[ "${H_PUBLIC[i]}" == 1 ]] && HOSTS_CURVE=1; done
  rm -f "${run_dir}/curve.on"
  if [[ "${HOSTS_CURVE}" == 1 ]]; then
    LUXRL_BUILD_DIR="${BUILD_DIR}" bash "${REPO_DIR}/deploy/keys.sh" "${run_dir}" ||
      die "could not make the run's CURVE keys"
    : >"${run_dir}/curve.on"
    # The servers' secret only where a server runs (the league's host, the
    # learner ranks' hosts); the others get its public half.
    local key_file serves=() r
    serves[LEAGUE_HOST]=1
    for r in "${!R_HOST[@]}"; do serves[R_HOST[r]]=1; done
    for i in "${!H_HOST[@]}"; do
      local files=(server.pub client.key)
      [[ "${serves[i]:-0}" == 1 ]] && files+=(server.key)
      for key_file in "${files[@]}"; do
        ON_HOST_INPUT="${run_dir}/keys/${key_file}" on_host "${i}" bash -c \
          'umask 077 && mkdir -p "$1" && chmod 700 "$1" && cat >"$1/.$2.new" && mv -f "$1/.$2.new" "$1/$2"' \
          _ "${run_dir}/keys" "${key_file}" ||
          die "could not copy the CURVE keys to ${H_HOST[i]}"
      done
    done
    echo "[launch] CURVE on: keys ${run_dir}/keys on every host"
  fi

  # Checked before anything starts: a bad --set fails here, once, clearly.
  local h0="${R_HOST[0]}"
  host_args "${h0}"
  on_host "${h0}" "${H_BUILD[h0]}/learner/learner" "${HOST_ARGS[@]+"${HOST_ARGS[@]}"}" \
    --print_config >/dev/null || die "the run config does not load on ${H_HOST[h0]} (above)"

  local lh="${LEAGUE_HOST}" league public_flag=()
  host_args "${lh}"
  if [[ "${H_PUBLIC[lh]}" == 1 ]]; then public_flag=(--allow_public_bind); fi
  league="$(launch_on "${lh}" _spawn league_server \
      --await "$(host_dir "${lh}")/league.endpoint" 20 -- \
      "${H_BUILD[lh]}/league/league_server" --league_dir "${run_dir}/league" \
      --endpoint "tcp://${H_BIND[lh]}:0" --endpoint_file "$(host_dir "${lh}")/league.endpoint" \
      "${HOST_ARGS[@]+"${HOST_ARGS[@]}"}" "${public_flag[@]+"${public_flag[@]}"}")" ||
    abort_hosts "league_server did not start on ${H_HOST[lh]}"
  league="$(head -n 1 <<<"${league}")"

  local learner_dir="${run_dir}/learner" resume=()
  if on_host "${h0}" test -f "${learner_dir}/checkpoints/LATEST"; then
    resume=(--resume)
    echo "[launch] resuming the learner from ${H_HOST[h0]}:${learner_dir}/checkpoints"
  fi
  learner_command() {  # rank r, master port: LEARNER_COMMAND
    local r="$1" port="$2" h="${R_HOST[$1]}"
    host_args "${h}"
    rank_flags "${r}" "${world}" "${R_LOCAL[r]}" "${H_BIND[h0]}" "${port}"
    LEARNER_COMMAND=("${H_BUILD[h]}/learner/learner" "${HOST_ARGS[@]+"${HOST_ARGS[@]}"}"
      --set "logging.run_dir=${learner_dir}" --set "league.endpoint=${league}"
      --set "cluster.segment_endpoint=tcp://${H_BIND[h]}:0"
      --set "cluster.parameter_endpoint=tcp://${H_BIND[h]}:0"
      --set "cluster.parameter_request_endpoint=tcp://${H_BIND[h]}:0"
      "${resume[@]+"${resume[@]}"}" "${RANK_FLAGS[@]+"${RANK_FLAGS[@]}"}")
  }
  learner_command 0 0
  local await_rank0=(--await "${learner_dir}/learner.endpoints" 90)
  [[ "${world}" -gt 1 ]] && await_rank0=(--await "${learner_dir}/learner.rendezvous" 60)
  local rendezvous
  rendezvous="$(launch_on "${h0}" _spawn learner \
      --remove "${learner_dir}/learner.endpoints" --remove "${learner_dir}/learner.rendezvous" \
      "${await_rank0[@]}" -- "${LEARNER_COMMAND[@]}")" ||
    abort_hosts "learner rank 0 did not start on ${H_HOST[h0]}"
  local endpoints_text="${rendezvous}"
  if [[ "${world}" -gt 1 ]]; then
    local port r
    port="$(sed -n 's/^master_port=//p' <<<"${rendezvous}" | head -n 1)"
    [[ "${port}" =~ ^[1-9][0-9]*$ ]] ||
      abort_hosts "learner rank 0 wrote no master_port in learner.rendezvous"
    for ((r = 1; r < world; ++r)); do
      learner_command "${r}" "${port}"
      launch_on "${R_HOST[r]}" _spawn "learner-${r}" -- "${LEARNER_COMMAND[@]}" >/dev/null ||
        abort_hosts "learner rank ${r} did not start on ${H_HOST[R_HOST[r]]}"
    done
    endpoints_text="$(launch_on "${h0}" _await learner "${learner_dir}/learner.endpoints" 120)" ||
      abort_hosts "the learner ranks did not all join (logs above)"
  fi
  printf 'league=%s\n%s\n' "${league}" "${endpoints_text}" >"${run_dir}/endpoints"
  local endpoints="${run_dir}/endpoints"

  start_actors() {  # host index: its actors, one after the other
    local h="$1" a
    host_args "${h}"
    for ((a = H_FIRST_ACTOR[h]; a < H_FIRST_ACTOR[h] + H_ACTORS[h]; ++a)); do
      launch_on "${h}" _spawn "actor-${a}" -- "${H_BUILD[h]}/actor/actor" \
        "${HOST_ARGS[@]+"${HOST_ARGS[@]}"}" --actor_id "${a}" --set "league.endpoint=${league}" \
        --set "cluster.segment_endpoint=$(value_of "${endpoints}" segments)" \
        --set "cluster.parameter_endpoint=$(value_of "${endpoints}" parameters)" \
        --set "cluster.parameter_request_endpoint=$(value_of "${endpoints}" parameter_requests)" \
        >/dev/null || return 1
    done
  }
  each_host start_actors >/dev/null ||
    abort_hosts "an actor did not start (see deploy/launch.sh status ${run_dir})"
  echo "[launch] league_server, ${world} learner rank(s) and ${ACTOR_TOTAL} actor(s) started on ${#H_HOST[@]} host(s) in ${run_dir}"
  echo "[launch] logs: RUN_DIR/hosts/HOST/logs on each host (deploy/launch.sh collect ${run_dir}); status: deploy/launch.sh status ${run_dir}"
}

# A hosts run's hosts (from RUN_DIR/hosts.conf) and ssh settings.
load_hosts_run() {
  CONFIG="" SETS=()
  parse_hosts "${run_dir}/hosts.conf"
  ssh_setup
}

status_host() {
  local keys=""
  [[ -e "${run_dir}/curve.on" ]] && keys="${run_dir}/keys"
  launch_on "$1" _status "${H_BUILD[$1]}/league/league_ctl" "${keys}"
}
term_host() { local i="$1"; shift; launch_on "${i}" _term "$@"; }
reap_host() { local i="$1"; shift; launch_on "${i}" _reap "$@"; }

# Every group (STOP_GROUPS) on all hosts: SIGTERM on every host, then the reports; then
# the logs are collected.
stop_hosts() {
  local group patterns failed=0
  for group in "${STOP_GROUPS[@]}"; do
    read -ra patterns <<<"${group}"
    each_host term_host "${patterns[@]}" >/dev/null || true
    each_host reap_host "${patterns[@]}" || failed=1
  done
  collect_logs || failed=1
  return "${failed}"
}

# Stops what a failed start began, then dies with message "$@".
abort_hosts() {
  stop_hosts >&2 || true
  die "$@"
}

# Copies each host's folder (logs, pid and exit files, endpoint files) into
# RUN_DIR/hosts/HOST here, unless it is already this folder (the same machine or a
# shared file system: a probe file made here is seen there).
collect_logs() {
  local i failed=0
  for i in "${!H_HOST[@]}"; do
    local dir probe
    dir="$(host_dir "${i}")"
    mkdir -p "${dir}"
    probe="$(mktemp "${dir}/.probe-XXXXXX")"
    if on_host "${i}" test -e "${probe}"; then
      rm -f "${probe}"
      continue
    fi
    rm -f "${probe}"
    if on_host "${i}" tar -C "${dir}" -cf - . | tar -C "${dir}" -xf -; then
      echo "[launch] ${H_HOST[i]}: logs copied to ${dir}/logs"
    else
      echo "[launch] ${H_HOST[i]}: could not copy its logs" >&2
      failed=1
    fi
  done
  return "${failed}"
}

# Waits for learner rank 0 (on its host) to end.
wait_hosts() {
  local h0="${R_HOST[0]}"
  while launch_on "${h0}" _live learner; do sleep 2; done
}

# ---------------------------------------------------------------------------------------
# Internal commands, run by launch.sh over ssh on a host of a hosts run; run_dir is that
# host's folder RUN_DIR/hosts/HOST.

# _prepare BUILD_DIR config|-: makes the folder, refuses if a process of it runs, checks
# the binaries, and with "config" stores stdin as config.textproto.
internal_prepare() {
  local build="$1" config="$2" binary
  mkdir -p "${run_dir}/logs" "${run_dir}/pids"
  any_live refuse || true
  rm -f "${run_dir}"/pids/*.pid "${run_dir}"/pids/*.exit
  for binary in league/league_server learner/learner actor/actor; do
    [[ -x "${build}/${binary}" ]] || die "$(hostname): ${build}/${binary} not found; run deploy/setup.sh there"
  done
  if [[ "${config}" == config ]]; then
    cat >"${run_dir}/config.textproto.new"
    mv "${run_dir}/config.textproto.new" "${run_dir}/config.textproto"
  fi
}

# _spawn NAME [--remove FILE]... [--await FILE SECONDS] -- PROGRAM ARGS...: starts the
# process (in a session of its own); with --await prints FILE once the process wrote it.
internal_spawn() {
  local name="$1" await="" seconds=0
  shift
  while [[ $# -gt 0 && "$1" != -- ]]; do
    case "$1" in
      --remove) rm -f "$2"; shift 2 ;;
      --await) await="$2" seconds="$3"; shift 3 ;;
      *) die "_spawn: unknown argument $1" ;;
    esac
  done
  shift
  mkdir -p "${run_dir}/logs" "${run_dir}/pids"
  [[ -z "${await}" ]] || rm -f "${await}"
  SPAWN_SESSION=1 spawn "${name}" "$@"
  [[ -n "${SPAWNED_PID}" ]] || die "$(hostname): ${name} did not start"
  [[ -n "${await}" ]] || return 0
  internal_await "${name}" "${await}" "${seconds}"
}

# _await NAME FILE SECONDS: prints FILE once it is written while NAME runs.
internal_await() {
  local name="$1" file="$2" seconds="$3" pid
  pid="$(cat "${run_dir}/pids/${name}.pid" 2>/dev/null || true)"
  if [[ -n "${pid}" ]] && wait_for_file "${file}" "${pid}" "${seconds}"; then
    cat "${file}"
    return 0
  fi
  tail -n 5 "${run_dir}/logs/${name}.log" >&2 || true
  die "${name} wrote no ${file} within ${seconds} s"
}

case "${command}" in
  local) start_local "$@" ;;
  hosts) start_hosts "$@" ;;
  status)
    if [[ -f "${run_dir}/hosts.conf" ]]; then
      load_hosts_run
      # rc 0 when a process runs on some host (each_host's rc says whether all do).
      report="$(each_host status_host || true)"
      echo "${report}"
      plot_curves
      grep -q ': running (pid ' <<<"${report}"
      exit
    fi
    [[ -d "${run_dir}/pids" ]] || die "${run_dir} has no run (no pids/ or hosts.conf)"
    # rc 0 when a process runs (folder_status's), whatever the curves do.
    rc=0
    folder_status "${LEAGUE_CTL}" "$([[ -e "${run_dir}/curve.on" ]] && echo "${run_dir}/keys")" ||
      rc=$?
    plot_curves
    exit "${rc}"
    ;;
  stop)
    if [[ -f "${run_dir}/hosts.conf" ]]; then load_hosts_run; stop_hosts; exit; fi
    # A `wait --restarts` must not take the learner's exit for a failure.
    [[ -d "${run_dir}/pids" ]] && : >"${run_dir}/pids/stop_requested"
    stop_folder
    ;;
  wait)
    if [[ -f "${run_dir}/hosts.conf" ]]; then
      load_hosts_run
      wait_hosts
      echo "[launch] the learner finished"
      stop_hosts
      exit
    fi
    wait_local "$@"
    ;;
  collect)
    [[ -f "${run_dir}/hosts.conf" ]] || { echo "${run_dir} is a local run: its logs are in logs/"; exit 0; }
    load_hosts_run
    collect_logs
    ;;
  _watch) watch_process "$@" ;;
  _prepare) internal_prepare "$@" ;;
  _spawn) internal_spawn "$@" ;;
  _await) internal_await "$@" ;;
  _status) folder_status "${1:-}" "${2:-}" ;;
  _term) term_group "$@" ;;
  _reap) reap_group "$@" ;;
  _live) live_pid "${run_dir}/pids/$1.pid" >/dev/null ;;
  *) usage >&2; exit 2 ;;
esac

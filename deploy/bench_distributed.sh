#!/usr/bin/env bash
# End-to-end learner throughput of a distributed run on this machine against train_local,
# with the same run config and the same number of updates, one after the other (never at
# the same time).
#
#   deploy/bench_distributed.sh [--updates N] [--actors N] [--config FILE] [--set F=V]...
#                               [--keep]
#
#   --updates N   updates of each run (default 12; at least 2: the first is left out)
#   --actors N    actors of the distributed run (default 2)
#   --config FILE run config (default: proto defaults); --set overrides go to both runs
#   --keep        keep the temporary run folders (their path is printed)
#
# First `train_local --set max_updates=N`, then `deploy/launch.sh local RUN --actors N
# --set max_updates=N` and `deploy/launch.sh wait RUN`. Both are read from their
# metrics.csv, steady state only: the first update (start-up, actors connecting, the
# first snapshot) is left out. An update's wall time is its steps / its sps column
# (train_local: rollout + update + snapshot/checkpoint; the learner: from the end of the
# previous update, waiting for segments included). Printed: updates, env steps, wall
# seconds and consumed learner steps/s of each, the ratio distributed / train_local,
# and the learner's bytes per step, policy lag (p50: mean of the updates' p50; max),
# replay cost per step and its wait / replay / update seconds.
# Binaries come from $LUXRL_BUILD_DIR or <repo>/build (run deploy/setup.sh first).
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
TRAIN_LOCAL="${BUILD_DIR}/learner/train_local"
LAUNCH="${REPO_DIR}/deploy/launch.sh"

usage() { sed -n '2,22p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "bench_distributed.sh: $*" >&2; exit 1; }

updates=12 actors=2 config="" keep=0 sets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --updates) [[ $# -ge 2 ]] || die "--updates needs a number"; updates="$2"; shift 2 ;;
    --updates=*) updates="${1#*=}"; shift ;;
    --actors) [[ $# -ge 2 ]] || die "--actors needs a number"; actors="$2"; shift 2 ;;
    --actors=*) actors="${1#*=}"; shift ;;
    --config) [[ $# -ge 2 ]] || die "--config needs a file"; config="$2"; shift 2 ;;
    --config=*) config="${1#*=}"; shift ;;
    --set) [[ $# -ge 2 ]] || die "--set needs FIELD=VALUE"; sets+=(--set "$2"); shift 2 ;;
    --set=*) sets+=(--set "${1#*=}"); shift ;;
    --keep) keep=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
done
[[ "${updates}" =~ ^[0-9]+$ && "${updates}" -ge 2 ]] ||
  die "--updates must be a number >= 2 (the first update is left out), got '${updates}'"
[[ "${actors}" =~ ^[0-9]+$ && "${actors}" -ge 1 ]] ||
  die "--actors must be a number >= 1, got '${actors}'"
config_args=()
if [[ -n "${config}" ]]; then
  [[ -r "${config}" ]] || die "cannot read config ${config}"
  config="$(cd "$(dirname "${config}")" && pwd)/$(basename "${config}")"
  config_args=(--config "${config}")
fi
for binary in "${TRAIN_LOCAL}" "${BUILD_DIR}/learner/learner" "${BUILD_DIR}/actor/actor" \
              "${BUILD_DIR}/league/league_server"; do
  [[ -x "${binary}" ]] || die "${binary} not found; run deploy/setup.sh first (or set LUXRL_BUILD_DIR)"
done

work="$(mktemp -d "${TMPDIR:-/tmp}/luxrl-bench-distributed.XXXXXX")"
local_dir="${work}/train_local"
dist_dir="${work}/distributed"
child=""  # the child being waited for (train_local, launch.sh)
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  if [[ -n "${child}" ]] && kill -0 "${child}" 2>/dev/null; then
    kill -TERM "${child}" 2>/dev/null || true
    wait "${child}" 2>/dev/null || true
  fi
  if [[ -d "${dist_dir}/pids" ]]; then
    LUXRL_BUILD_DIR="${BUILD_DIR}" "${LAUNCH}" stop "${dist_dir}" >/dev/null 2>&1 || true
  fi
  if [[ "${keep}" == 1 ]]; then
    echo "run folders kept in ${work}"
  else
    rm -rf "${work}"
  fi
  exit "${rc}"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# A bad config fails here, once, clearly.
"${TRAIN_LOCAL}" "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
  --print_config >/dev/null || die "the run config does not load (above)"

# Steady-state figures of a metrics.csv (rows after the first update) as key=value lines.
summarize() {
  awk -F, '
    function num(x) { return x ~ /^-?[0-9.]+([eE][-+]?[0-9]+)?$/ }
    NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
    { ++n; u[n] = $col["update"] + 0; s[n] = $col["env_steps"] + 0; sps[n] = $col["sps"]
      for (k in col) v[n, k] = $col[k] }
    END {
      if (n < 2) { print "error=only " n " update(s) in metrics.csv"; exit }
      per = (s[n] - s[1]) / (u[n] - u[1])   # steps per update (the csv has 6 digits)
      wall = 0
      for (i = 2; i <= n; ++i) {
        if (!num(sps[i]) || sps[i] <= 0) { print "error=update " u[i] " has sps " sps[i]; exit }
        wall += per / sps[i]
      }
      printf "updates=%d\nall_updates=%d\nenv_steps=%.0f\nall_env_steps=%.0f\nwall=%.3f\nsps=%.1f\n",
        n - 1, u[n], per * (n - 1), s[n], wall, per * (n - 1) / wall
      split("rollout_seconds update_seconds wait_seconds replay_seconds", sums, " ")
      for (j in sums) {
        k = sums[j]; if (!(k in col)) continue; t = 0
        for (i = 2; i <= n; ++i) if (num(v[i, k])) t += v[i, k]
        printf "%s=%.3f\n", k, t
      }
      split("bytes_per_step lag_p50 replay_us_per_step", means, " ")
      for (j in means) {
        k = means[j]; if (!(k in col)) continue; t = 0; m = 0
        for (i = 2; i <= n; ++i) if (num(v[i, k])) { t += v[i, k]; ++m }
        if (m > 0) printf "%s=%.3f\n", k, t / m; else printf "%s=nan\n", k
      }
      if ("lag_max" in col) {
        t = -1
        for (i = 2; i <= n; ++i) if (num(v[i, "lag_max"]) && v[i, "lag_max"] + 0 > t) t = v[i, "lag_max"] + 0
        if (t >= 0) printf "lag_max=%g\n", t; else print "lag_max=nan"
      }
    }' "$1"
}
# Runs "$@" in the background and waits for it, so that a signal to this script is handled
# at once (bash runs traps only between foreground commands).
run_child() {
  local rc=0
  "$@" &
  child=$!
  wait "${child}" || rc=$?
  child=""
  return "${rc}"
}
value() { sed -n "s/^$2=//p" <<<"$1" | head -n 1; }
# summarize's output for $1 (a metrics.csv), or die naming the run $2.
summary_of() {
  [[ -s "$1" ]] || die "$2: no $1"
  local s
  s="$(summarize "$1")"
  [[ -z "$(value "${s}" error)" ]] || die "$2: $(value "${s}" error)"
  echo "${s}"
}

echo "[bench] ${updates} updates each; config ${config:-(defaults)} ${sets[*]+${sets[*]}}"
echo "[bench] binaries: ${BUILD_DIR}; run folders: ${work}"

echo "[bench] train_local ..."
t0=${SECONDS}
if ! run_child "${TRAIN_LOCAL}" "${config_args[@]+"${config_args[@]}"}" \
     "${sets[@]+"${sets[@]}"}" --set "max_updates=${updates}" \
     --set "logging.run_dir=${local_dir}" >"${work}/train_local.log" 2>&1 </dev/null; then
  tail -n 20 "${work}/train_local.log" >&2
  keep=1
  die "train_local failed (log above: ${work}/train_local.log)"
fi
echo "[bench] train_local done in $((SECONDS - t0)) s"
local_summary="$(summary_of "${local_dir}/metrics.csv" train_local)" || { keep=1; exit 1; }

echo "[bench] distributed: league_server, learner, ${actors} actor(s) ..."
t0=${SECONDS}
export LUXRL_BUILD_DIR="${BUILD_DIR}"
run_child "${LAUNCH}" local "${dist_dir}" --actors "${actors}" \
  "${config_args[@]+"${config_args[@]}"}" "${sets[@]+"${sets[@]}"}" \
  --set "max_updates=${updates}" >"${work}/launch.log" 2>&1 </dev/null || {
    cat "${work}/launch.log" >&2; keep=1; die "deploy/launch.sh local failed"; }
if ! run_child "${LAUNCH}" wait "${dist_dir}" >>"${work}/launch.log" 2>&1 </dev/null; then
  cat "${work}/launch.log" >&2
  tail -n 10 "${dist_dir}/logs/learner.log" >&2 || true
  keep=1
  die "a process of the distributed run failed (logs: ${dist_dir}/logs)"
fi
echo "[bench] distributed done in $((SECONDS - t0)) s"
learner_exit="$(cat "${dist_dir}/pids/learner.exit" 2>/dev/null || echo unknown)"
[[ "${learner_exit}" == 0 ]] || { keep=1; die "the learner exited with ${learner_exit} (logs: ${dist_dir}/logs)"; }
dist_summary="$(summary_of "${dist_dir}/learner/metrics.csv" distributed)" || { keep=1; exit 1; }

echo
echo "steady state (update 1 of ${updates} left out):"
printf "  %-24s %7s %10s %9s %10s  %s\n" "run" "updates" "env_steps" "wall_s" "steps/s" "split (s)"
printf "  %-24s %7s %10s %9s %10s  rollout %s, update %s\n" "train_local" \
  "$(value "${local_summary}" updates)" "$(value "${local_summary}" env_steps)" \
  "$(value "${local_summary}" wall)" "$(value "${local_summary}" sps)" \
  "$(value "${local_summary}" rollout_seconds)" "$(value "${local_summary}" update_seconds)"
printf "  %-24s %7s %10s %9s %10s  wait %s, replay %s, update %s\n" \
  "distributed (${actors} actors)" \
  "$(value "${dist_summary}" updates)" "$(value "${dist_summary}" env_steps)" \
  "$(value "${dist_summary}" wall)" "$(value "${dist_summary}" sps)" \
  "$(value "${dist_summary}" wait_seconds)" "$(value "${dist_summary}" replay_seconds)" \
  "$(value "${dist_summary}" update_seconds)"
awk -v d="$(value "${dist_summary}" sps)" -v l="$(value "${local_summary}" sps)" \
  'BEGIN { printf "  ratio distributed / train_local: %.2f\n", d / l }'
printf "  learner: %s bytes/step, policy lag p50 %s (mean over updates), max %s, replay %s us/step\n" \
  "$(value "${dist_summary}" bytes_per_step)" "$(value "${dist_summary}" lag_p50)" \
  "$(value "${dist_summary}" lag_max)" "$(value "${dist_summary}" replay_us_per_step)"

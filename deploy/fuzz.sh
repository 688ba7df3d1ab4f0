#!/usr/bin/env bash
# Builds the fuzz targets (fuzz/) with clang, libFuzzer, AddressSanitizer and
# UndefinedBehaviorSanitizer, and runs each for SECONDS (default 60) on a seed
# corpus made from real data (make_fuzz_seeds) plus the committed regression
# inputs (fuzz/corpus/<target>/). Prints each target's executions and the
# total. A crash stops that target; its input is kept in
# FUZZ_DIR/crashes/<target>/ and the script exits 1 (commit the input under
# fuzz/corpus/<target>/ once fixed: the normal tests replay it).
#
#   deploy/fuzz.sh [SECONDS] [--jobs N] [--only TARGET]
#
# Build folders: $LUXRL_FUZZ_BUILD_DIR (default <repo>/build-fuzz, clang) and
# the normal build ($LUXRL_BUILD_DIR or <repo>/build) for make_fuzz_seeds.
# Work folder (corpora, logs, crashes): $LUXRL_FUZZ_DIR (default
# <repo>/build-fuzz/work).
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FUZZ_BUILD="${LUXRL_FUZZ_BUILD_DIR:-${REPO_DIR}/build-fuzz}"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
WORK="${LUXRL_FUZZ_DIR:-${FUZZ_BUILD}/work}"
TARGETS=(segment_fuzzer league_request_fuzzer action_json_fuzzer obs_json_fuzzer
         run_config_fuzzer planes_fuzzer game_codec_fuzzer)

SECONDS_EACH=60
JOBS=1
ONLY=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --jobs) [[ $# -ge 2 ]] || { echo "fuzz.sh: --jobs needs a value" >&2; exit 2; }
            JOBS="$2"; shift 2 ;;
    --only) [[ $# -ge 2 ]] || { echo "fuzz.sh: --only needs a value" >&2; exit 2; }
            ONLY="$2"; shift 2 ;;
    -h|--help) sed -n 2,17p "${BASH_SOURCE[0]}"; exit 0 ;;
    [0-9]*) SECONDS_EACH="$1"; shift ;;
    *) echo "fuzz.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
[[ "${SECONDS_EACH}" =~ ^[0-9]+$ && "${SECONDS_EACH}" -gt 0 ]] || {
  echo "fuzz.sh: SECONDS must be a positive number" >&2; exit 2; }
if [[ -n "${ONLY}" ]]; then
  [[ " ${TARGETS[*]} " == *" ${ONLY} "* ]] || {
    echo "fuzz.sh: unknown target ${ONLY} (${TARGETS[*]})" >&2; exit 2; }
  TARGETS=("${ONLY}")
fi
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (deploy/setup.sh installs it)" >&2; exit 1; }

log() { echo "[fuzz] $*"; }

log "building ${TARGETS[*]} in ${FUZZ_BUILD} (clang, libFuzzer, ASan + UBSan)"
mkdir -p "${FUZZ_BUILD}"
cmake -S "${REPO_DIR}" -B "${FUZZ_BUILD}" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_COMPILER=clang++ -DLUXRL_FUZZ=ON -DLUXRL_SANITIZE=ON > "${FUZZ_BUILD}/configure.log" 2>&1 \
  || { cat "${FUZZ_BUILD}/configure.log" >&2; exit 1; }
ninja -C "${FUZZ_BUILD}" "${TARGETS[@]}"

log "seed corpora from real data (make_fuzz_seeds in ${BUILD_DIR})"
ninja -C "${BUILD_DIR}" make_fuzz_seeds > /dev/null
rm -rf "${WORK}/seeds"
"${BUILD_DIR}/fuzz/make_fuzz_seeds" "${WORK}/seeds" "${REPO_DIR}"/deploy/configs/*.textproto

export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
total=0
failed=0
for target in "${TARGETS[@]}"; do
  corpus="${WORK}/corpus/${target}"
  crashes="${WORK}/crashes/${target}"
  mkdir -p "${corpus}" "${crashes}"
  seeds=("${WORK}/seeds/${target}")
  [[ -d "${REPO_DIR}/fuzz/corpus/${target}" ]] && seeds+=("${REPO_DIR}/fuzz/corpus/${target}")
  log "${target}: ${SECONDS_EACH} s"
  parallel=()
  [[ "${JOBS}" -gt 1 ]] && parallel=(-fork="${JOBS}")
  set +e
  (cd "${WORK}" && "${FUZZ_BUILD}/fuzz/${target}" "${corpus}" "${seeds[@]}" \
    -max_total_time="${SECONDS_EACH}" -print_final_stats=1 "${parallel[@]}" \
    -artifact_prefix="${crashes}/" -max_len=262144 -rss_limit_mb=4096 \
    > "${WORK}/${target}.log" 2>&1)
  rc=$?
  set -e
  # The last report counts the whole run (a crash prints one more before it);
  # with --jobs (-fork) there is none, and the last "#N: cov: ..." line counts
  # every job's executions.
  runs="$( (grep -h 'stat::number_of_executed_units' "${WORK}/${target}.log" || true) |
    tail -1 | awk '{print $2 + 0}')"
  if [[ -z "${runs}" ]]; then
    runs="$( (grep -hE '^#[0-9]+: cov:' "${WORK}/${target}.log" || true) | tail -1 |
      sed -E 's/^#([0-9]+):.*/\1/')"
  fi
  runs="${runs:-0}"
  total=$((total + runs))
  if [[ "${rc}" -ne 0 ]]; then
    failed=1
    log "${target}: FAILED (exit ${rc}) after ${runs} executions; inputs in ${crashes}/, log ${WORK}/${target}.log"
    grep -m 5 -E "ERROR|SUMMARY|runtime error|CHECK failed" "${WORK}/${target}.log" >&2 || true
  else
    log "${target}: ${runs} executions, no crash ($(ls "${corpus}" | wc -l) corpus inputs)"
  fi
done
log "total: ${total} executions over ${#TARGETS[@]} targets"
exit "${failed}"

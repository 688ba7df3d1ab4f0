#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the
# engine-side checks and benchmarks: the map-generation and RL benchmarks, the
# conformance checks of the map generator and the engine (lux_map --check,
# lux_trace_check) and the engine benchmark (bench_engine).
#
# The shared data folder defaults to <repo>/../shared; override it with the
# environment variable LUXRL_SHARED_DIR.
#
# Usage: deploy/run_checks.sh [--build-dir DIR] [--sanitize] [--no-install] [--help]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
luxrl_setup "Then runs the benchmarks and the conformance checks of the main job." "$@"

SHARED_DIR="${LUXRL_SHARED_DIR:-${REPO_DIR}/../shared}"
TRACE_DIR="${SHARED_DIR}/conformance/lux/traces"
MAPS="${SHARED_DIR}/conformance/lux/maps-public.jsonl.gz"
LUX="${BUILD_DIR}/common/lux"

# Benchmarks that need no recorded data.
echo "[run_checks] map generation: $("${LUX}/lux_map" 42 | head -n 1)"
"${LUX}/bench_mapgen"
echo "[run_checks] RL interface benchmark"
LUXRL_SHARED_DIR="${SHARED_DIR}" "${BUILD_DIR}/common/rl/bench_rl"

if [[ ! -d "${SHARED_DIR}" ]]; then
  echo "[run_checks] shared folder ${SHARED_DIR} not found (set LUXRL_SHARED_DIR);" \
       "skipping the conformance checks and the engine benchmark"
  exit 0
fi

if [[ -f "${MAPS}" ]]; then
  echo "[run_checks] checking map generation against ${MAPS}"
  "${LUX}/lux_map" --check "${MAPS}"
fi

shopt -s nullglob
traces=("${TRACE_DIR}"/*.jsonl.gz)
shopt -u nullglob
if [[ ${#traces[@]} -eq 0 ]]; then
  echo "[run_checks] no traces (*.jsonl.gz) in ${TRACE_DIR};" \
       "skipping the trace check and the engine benchmark"
  exit 0
fi

echo "[run_checks] checking ${#traces[@]} traces from ${TRACE_DIR}"
"${LUX}/lux_trace_check" "${traces[@]}"

echo "[run_checks] benchmarking the engine on ${TRACE_DIR}"
"${LUX}/bench_engine" "${TRACE_DIR}"

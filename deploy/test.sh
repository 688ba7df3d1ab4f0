#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the
# test suite with ctest, and with LUXRL_FUZZ_SECONDS=S (CI: 20) also every fuzz
# target for S seconds (deploy/fuzz.sh). Exits non-zero when either fails.
#
# Usage: deploy/test.sh [--build-dir DIR] [--sanitize] [--no-install] [--help]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
luxrl_setup "Then runs ctest in the build directory." "$@"

echo "[test] running ctest in ${BUILD_DIR}"
status=0
ctest --test-dir "${BUILD_DIR}" --output-on-failure -j "$(nproc)" || status=$?
if [[ -n "${LUXRL_FUZZ_SECONDS:-}" && "${LUXRL_FUZZ_SECONDS}" != 0 ]]; then
  echo "[test] fuzzing each target for ${LUXRL_FUZZ_SECONDS} s (deploy/fuzz.sh)"
  LUXRL_BUILD_DIR="${BUILD_DIR}" bash "${REPO_DIR}/deploy/fuzz.sh" "${LUXRL_FUZZ_SECONDS}" \
    || status=1
fi
exit "${status}"

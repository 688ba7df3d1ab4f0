#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the
# test suite with ctest. Exits with ctest's status.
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
exit "${status}"

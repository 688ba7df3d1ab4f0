#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the
# test suite with ctest. Exits with ctest's status.
#
# Usage: deploy/test.sh [--build-dir DIR] [--sanitize] [--no-install] [--help]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

for arg in "$@"; do
  case "${arg}" in
    -h|--help)
      bash "${REPO_DIR}/deploy/setup.sh" --help
      echo "Then runs ctest in the build directory."
      exit 0 ;;
  esac
done

bash "${REPO_DIR}/deploy/setup.sh" "$@"

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
BUILD_DIR="$(luxrl_build_dir "$@")"

echo "[test] running ctest in ${BUILD_DIR}"
status=0
ctest --test-dir "${BUILD_DIR}" --output-on-failure -j "$(nproc)" || status=$?
exit "${status}"

#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the
# test suite with ctest. Exits with ctest's status.
#
# Usage: deploy/test.sh [--build-dir DIR] [--sanitize] [--no-install] [--help]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

BUILD_DIR=""
SANITIZE=0
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[i]}" in
    --build-dir) BUILD_DIR="${args[i + 1]:-}" ;;
    --build-dir=*) BUILD_DIR="${args[i]#*=}" ;;
    --sanitize) SANITIZE=1 ;;
    -h|--help)
      bash "${REPO_DIR}/deploy/setup.sh" --help
      echo "Then runs ctest in the build directory."
      exit 0 ;;
  esac
done

bash "${REPO_DIR}/deploy/setup.sh" "$@"

if [[ -z "${BUILD_DIR}" ]]; then
  if [[ "${SANITIZE}" -eq 1 ]]; then
    BUILD_DIR="${REPO_DIR}/build-asan"
  else
    BUILD_DIR="${REPO_DIR}/build"
  fi
fi
case "${BUILD_DIR}" in
  /*) ;;
  *) BUILD_DIR="$(pwd)/${BUILD_DIR}" ;;
esac

echo "[test] running ctest in ${BUILD_DIR}"
status=0
ctest --test-dir "${BUILD_DIR}" --output-on-failure -j "$(nproc)" || status=$?
exit "${status}"

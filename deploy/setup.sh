#!/usr/bin/env bash
# Installs the build dependencies (Debian/Ubuntu, only those missing), then
# configures and builds luxrl with CMake + Ninja. Safe to run repeatedly.
#
# Usage: deploy/setup.sh [--build-dir DIR] [--sanitize] [--no-install] [--help]
set -euo pipefail

# Debian packages needed to build and test. Later modules extend this list.
PACKAGES="build-essential cmake ninja-build ccache git pkg-config libabsl-dev \
libgtest-dev libgmock-dev googletest nlohmann-json3-dev zlib1g-dev \
libprotobuf-dev protobuf-compiler libzmq3-dev cppzmq-dev libtorch-dev libgloo-dev \
openssh-server openssh-client slurmctld slurmd slurm-client munge python3 \
clang libclang-rt-14-dev"

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  cat <<USAGE
Usage: $(basename "$0") [options]

Installs missing Debian packages, then configures and builds luxrl.

Options:
  --build-dir DIR  build directory (default: <repo>/build, or <repo>/build-asan
                   with --sanitize)
  --sanitize       build with AddressSanitizer + UndefinedBehaviorSanitizer
                   (-DLUXRL_SANITIZE=ON, RelWithDebInfo)
  --no-install     do not install packages (skip apt-get)
  --help           show this help
USAGE
}

log() { echo "[setup] $*"; }

ALL_ARGS=("$@")
SANITIZE=0
INSTALL=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build-dir)
      [[ $# -ge 2 ]] || { echo "setup.sh: --build-dir needs a value" >&2; exit 2; }
      shift 2 ;;
    --build-dir=*) shift ;;
    --sanitize) SANITIZE=1; shift ;;
    --no-install) INSTALL=0; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "setup.sh: unknown option: $1" >&2; usage >&2; exit 2 ;;
  esac
done

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
BUILD_DIR="$(luxrl_build_dir "${ALL_ARGS[@]}")"

if [[ "${INSTALL}" -eq 1 ]]; then
  missing=()
  for pkg in ${PACKAGES}; do
    if ! dpkg-query -W -f='${Status}' "${pkg}" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("${pkg}")
    fi
  done
  if [[ ${#missing[@]} -gt 0 ]]; then
    log "installing missing packages: ${missing[*]}"
    SUDO=()
    if [[ "$(id -u)" -ne 0 ]]; then
      if command -v sudo >/dev/null 2>&1; then
        SUDO=(sudo)
      else
        echo "setup.sh: not root and sudo not found; install: ${missing[*]}" >&2
        exit 1
      fi
    fi
    "${SUDO[@]}" apt-get update
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive \
      apt-get install -y --no-install-recommends "${missing[@]}"
  else
    log "all packages present"
  fi
else
  log "skipping package installation (--no-install)"
fi

if [[ "${SANITIZE}" -eq 1 ]]; then
  CMAKE_ARGS=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DLUXRL_SANITIZE=ON)
else
  CMAKE_ARGS=(-DCMAKE_BUILD_TYPE=Release)
fi

log "configuring ${BUILD_DIR}"
cmake -S "${REPO_DIR}" -B "${BUILD_DIR}" -G Ninja "${CMAKE_ARGS[@]}"
log "building with $(nproc) jobs"
cmake --build "${BUILD_DIR}" -j "$(nproc)"
log "build done: ${BUILD_DIR}"

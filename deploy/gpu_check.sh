#!/usr/bin/env bash
# Builds luxrl on a GPU node against the node's CUDA PyTorch and checks the
# learner on the GPU, in under 10 minutes, with nothing from the network.
#
#   deploy/gpu_check.sh fetch-debs DIR     # beforehand, on a Debian 12 machine
#                                          # with network: the -dev packages the
#                                          # build needs (and their dependencies)
#                                          # as .deb files in DIR
#   deploy/gpu_check.sh check [--debs DIR] [--build-dir DIR] [--minutes M]
#                                          # on the GPU node (DIR carried there)
#
# check: (1) finds python3's torch (a CUDA build, a GPU visible) and its CMake
# prefix; (2) unpacks the carried .deb files with dpkg -x into
# <build-dir>/debroot (when the node lacks the packages); (3) configures
# against that LibTorch and builds bench_nn, learner, actor, league_server,
# league_ctl; (4) runs bench_nn on cuda (small and paper nets); (5) runs the
# small preset for M minutes (default 2) with the learner on cuda
# (deploy/launch.sh local, --set device=cuda) and prints its last progress
# lines. Every step has its own time limit; the whole script stops at 570 s.
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# What the build needs besides LibTorch (deploy/setup.sh has the full list).
DEV_PACKAGES="libabsl-dev libgtest-dev libgmock-dev nlohmann-json3-dev \
zlib1g-dev libprotobuf-dev protobuf-compiler libprotoc-dev libzmq3-dev \
cppzmq-dev ninja-build cmake"

die() { echo "gpu_check.sh: $*" >&2; exit 1; }
log() { echo "[gpu_check] $*"; }
START=$(date +%s)
left() { echo $((570 - ($(date +%s) - START))); }
# Runs "$@" with at most min($1, time left) seconds.
bounded() {
  local limit="$1" l
  shift
  l="$(left)"
  ((l > 5)) || die "out of time before: $*"
  ((limit < l)) || limit="${l}"
  timeout --kill-after=10 "${limit}" "$@"
}

fetch_debs() {
  local dir="$1"
  mkdir -p "${dir}"
  command -v apt-get >/dev/null || die "fetch-debs needs apt-get (Debian 12)"
  # The packages and everything they depend on; a node that already has
  # some of them ignores those (dpkg -x of a duplicate is harmless).
  local all
  all="$(apt-cache depends --recurse --no-recommends --no-suggests \
    --no-conflicts --no-breaks --no-replaces --no-enhances ${DEV_PACKAGES} |
    grep -E '^[a-z0-9]' | sort -u)"
  (cd "${dir}" && apt-get download ${all})
  log "$(ls "${dir}"/*.deb | wc -l) packages in ${dir}; carry it to the GPU node"
}

check() {
  local debs="" build_dir="${REPO_DIR}/build-gpu" minutes=2
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --debs) debs="$2"; shift 2 ;;
      --build-dir) build_dir="$2"; shift 2 ;;
      --minutes) minutes="$2"; shift 2 ;;
      *) die "unknown argument '$1'" ;;
    esac
  done
  [[ "${minutes}" =~ ^[0-9]+$ && "${minutes}" -ge 1 && "${minutes}" -le 4 ]] ||
    die "--minutes must be 1..4 (the script's budget is 10 minutes)"

  log "1/5 PyTorch"
  local info
  info="$(bounded 60 python3 -c '
import torch
print(torch.utils.cmake_prefix_path)
print(torch.__version__, torch.version.cuda, torch.cuda.is_available(),
      torch.cuda.device_count(), int(torch._C._GLIBCXX_USE_CXX11_ABI))
')" || die "python3 cannot import torch"
  local torch_prefix version cuda available count abi
  torch_prefix="$(sed -n 1p <<<"${info}")"
  read -r version cuda available count abi < <(sed -n 2p <<<"${info}")
  log "torch ${version}, CUDA ${cuda}, GPU visible: ${available} (${count}), C++11 ABI ${abi}"
  [[ "${cuda}" != "None" ]] || die "this torch has no CUDA"
  [[ "${available}" == "True" ]] || die "torch sees no GPU"
  # Debian's Abseil and protobuf use the C++11 ABI; a torch without it
  # cannot link with them.
  [[ "${abi}" == 1 ]] || die "this torch uses the old C++ ABI (_GLIBCXX_USE_CXX11_ABI=0); use a torch >= 2.7 wheel or a cxx11-abi LibTorch"

  log "2/5 build dependencies"
  mkdir -p "${build_dir}"
  local prefix_path="${torch_prefix}"
  if [[ -n "${debs}" ]]; then
    local root="${build_dir}/debroot" deb
    mkdir -p "${root}"
    for deb in "${debs}"/*.deb; do
      [[ -e "${deb}" ]] || die "no .deb files in ${debs} (deploy/gpu_check.sh fetch-debs)"
      dpkg -x "${deb}" "${root}"
    done
    export PATH="${root}/usr/bin:${PATH}"
    export LD_LIBRARY_PATH="${root}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:${LD_LIBRARY_PATH}}"
    prefix_path="${prefix_path};${root}/usr;${root}/usr/lib/x86_64-linux-gnu/cmake"
    log "unpacked $(ls "${debs}"/*.deb | wc -l) packages into ${root}"
  fi
  command -v cmake >/dev/null || die "no cmake (carry it: fetch-debs includes it)"

  log "3/5 configure and build (against ${torch_prefix})"
  local generator=()
  command -v ninja >/dev/null && generator=(-G Ninja)
  bounded 120 cmake -S "${REPO_DIR}" -B "${build_dir}" "${generator[@]}" \
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="${prefix_path}" >/dev/null
  bounded 300 cmake --build "${build_dir}" -j "$(nproc)" --target bench_nn \
    learner actor league_server league_ctl

  log "4/5 bench_nn on cuda"
  bounded 90 "${build_dir}/common/nn/bench_nn" --devices cuda \
    --presets small,paper --batches 64,256

  log "5/5 a ${minutes}-minute run with the learner on cuda"
  local run="${build_dir}/gpu-run-$(date +%s)"
  local actors=$(( $(nproc) > 4 ? $(nproc) - 2 : 2 ))
  LUXRL_BUILD_DIR="${build_dir}" bounded 60 "${REPO_DIR}/deploy/launch.sh" \
    local "${run}" --actors "${actors}" \
    --config "${REPO_DIR}/deploy/configs/small.textproto" \
    --set device=cuda --set "max_minutes=${minutes}"
  LUXRL_BUILD_DIR="${build_dir}" bounded $((minutes * 60 + 90)) \
    "${REPO_DIR}/deploy/launch.sh" wait "${run}" ||
    LUXRL_BUILD_DIR="${build_dir}" "${REPO_DIR}/deploy/launch.sh" stop "${run}" || true
  grep -E '^update ' "${run}/logs/learner.log" | tail -n 3 || true
  grep -E 'learner: (done|stopped)|Error|error' "${run}/logs/learner.log" | tail -n 3 || true
  log "done in $(( $(date +%s) - START )) s; the run is in ${run}"
}

case "${1:-}" in
  fetch-debs) [[ $# -eq 2 ]] || die "usage: gpu_check.sh fetch-debs DIR"; fetch_debs "$2" ;;
  check) shift; check "$@" ;;
  *) sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac

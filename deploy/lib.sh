# Shared by the deploy scripts (source it; do not run it).
#
# luxrl_build_dir ARGS...: prints the absolute build directory that the setup options in ARGS
# select: --build-dir DIR (relative to the caller's cwd), else <repo>/build-asan with
# --sanitize, else <repo>/build.
luxrl_build_dir() {
  local repo_dir build_dir="" sanitize=0
  repo_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --build-dir) build_dir="${2:-}"; shift ;;
      --build-dir=*) build_dir="${1#*=}" ;;
      --sanitize) sanitize=1 ;;
    esac
    shift
  done
  if [[ -z "${build_dir}" ]]; then
    if [[ "${sanitize}" -eq 1 ]]; then
      build_dir="${repo_dir}/build-asan"
    else
      build_dir="${repo_dir}/build"
    fi
  fi
  case "${build_dir}" in
    /*) ;;
    *) build_dir="$(pwd)/${build_dir}" ;;
  esac
  echo "${build_dir}"
}

# luxrl_setup WHAT_NEXT ARGS...: for the scripts that build first and then run something.
# With --help among ARGS, prints setup.sh's help and WHAT_NEXT and exits 0; otherwise runs
# setup.sh with ARGS (install, configure, build) and sets BUILD_DIR.
luxrl_setup() {
  local what_next="$1" repo_dir arg
  shift
  repo_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  for arg in "$@"; do
    case "${arg}" in
      -h|--help)
        bash "${repo_dir}/deploy/setup.sh" --help
        echo "${what_next}"
        exit 0 ;;
    esac
  done
  bash "${repo_dir}/deploy/setup.sh" "$@"
  BUILD_DIR="$(luxrl_build_dir "$@")"
}

#!/usr/bin/env bash
# deploy/chaos.sh [DIR] [luxrl_chaos OPTIONS]: a local run (league server,
# learner, 3 actors) under kill -9 of actors (every ~20 s), of the learner
# and of the league (once each), with the checks that it survived them
# (tests/chaos/chaos_main.cc): stalls, acknowledged checkpoints and league
# results kept, foreign segments dropped, every actor back on the current
# version. Default: 3 minutes in a fresh folder under /tmp.
#
#   deploy/chaos.sh                        # 3 minutes, seed 1
#   deploy/chaos.sh /tmp/c --minutes 10 --seed 5 --actors 3
#
# Exit 0 when every check held. The binary comes from $LUXRL_BUILD_DIR or
# <repo>/build (deploy/setup.sh builds it).
set -euo pipefail
REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
CHAOS="${BUILD_DIR}/tests/chaos/luxrl_chaos"
[[ -x "${CHAOS}" ]] || { echo "chaos.sh: ${CHAOS} not found; build first (deploy/setup.sh)" >&2; exit 1; }
if [[ $# -gt 0 && "$1" != -* ]]; then
  dir="$1"
  shift
else
  dir="$(mktemp -d /tmp/luxrl-chaos.XXXXXX)"
fi
echo "chaos: run folder ${dir}"
exec "${CHAOS}" --dir "${dir}" "$@"

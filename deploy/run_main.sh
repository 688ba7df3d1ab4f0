#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the main
# job: a short local self-play PPO run (train_local) with the small CPU model
# (deploy/configs/small.textproto: 8 games, 60 updates, about 4 minutes on 2
# cores), printing one progress line per update. The run folder is
# runs/main-<date> (metrics.csv, checkpoints/, league/, config.textproto).
#
# Extra train_local arguments go after "--", e.g.
#   deploy/run_main.sh -- --set max_minutes=30 --set max_updates=0
#
# Usage: deploy/run_main.sh [--build-dir DIR] [--sanitize] [--no-install]
#                           [--help] [-- TRAIN_LOCAL_ARGS...]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

setup_args=()
train_args=()
while [[ $# -gt 0 ]]; do
  if [[ "$1" == "--" ]]; then
    shift
    train_args=("$@")
    break
  fi
  setup_args+=("$1")
  shift
done

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
luxrl_setup "Then runs a short train_local with deploy/configs/small.textproto." \
  "${setup_args[@]+"${setup_args[@]}"}"

RUN_DIR="${REPO_DIR}/runs/main-$(date +%Y%m%d-%H%M%S)"
echo "[run_main] training into ${RUN_DIR}"
"${BUILD_DIR}/learner/train_local" \
  --config "${REPO_DIR}/deploy/configs/small.textproto" \
  --set "logging.run_dir=${RUN_DIR}" \
  "${train_args[@]+"${train_args[@]}"}"
echo "[run_main] metrics: ${RUN_DIR}/metrics.csv; resume with:"
echo "  ${BUILD_DIR}/learner/train_local --config deploy/configs/small.textproto" \
     "--set logging.run_dir=${RUN_DIR} --resume --set max_updates=120"

#!/usr/bin/env bash
# Sets up and builds luxrl (deploy/setup.sh, same options), then runs the main
# job: a short distributed self-play PPO run on this machine with the small
# CPU model (deploy/configs/small.textproto): the league server, the learner
# and 2 actor processes (deploy/launch.sh local), for at most 4 minutes of
# training, printing the learner's progress line per update. The run folder
# is runs/main-<date> (learner/metrics.csv, learner/tb/ for TensorBoard,
# learner/checkpoints/, league/, logs/, curves.png). --train-local runs the
# single-process train_local instead (60 updates, about 4 minutes on 2 cores).
#
# Extra arguments for every process after "--", e.g.
#   deploy/run_main.sh -- --set max_minutes=30 --set max_updates=0
#
# Usage: deploy/run_main.sh [--build-dir DIR] [--sanitize] [--no-install]
#                           [--train-local] [--help] [-- RUN_ARGS...]
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

setup_args=()
train_args=()
train_local=0
while [[ $# -gt 0 ]]; do
  if [[ "$1" == "--" ]]; then
    shift
    train_args=("$@")
    break
  fi
  if [[ "$1" == "--train-local" ]]; then
    train_local=1
  else
    setup_args+=("$1")
  fi
  shift
done

# shellcheck source=deploy/lib.sh
source "${REPO_DIR}/deploy/lib.sh"
luxrl_setup "Then runs a short distributed run (league, learner, 2 actors) with deploy/configs/small.textproto." \
  "${setup_args[@]+"${setup_args[@]}"}"

RUN_DIR="${REPO_DIR}/runs/main-$(date +%Y%m%d-%H%M%S)"
# The run's curves as a picture (luxrl_plot) and where TensorBoard finds them.
draw_curves() {
  if "${BUILD_DIR}/common/plot/luxrl_plot" "$1" -o "$1/curves.png" >/dev/null; then
    echo "[run_main] curves: $1/curves.png (TensorBoard: tensorboard --logdir $2)"
  else
    echo "[run_main] warning: no curves drawn (luxrl_plot failed)" >&2
  fi
}
CONFIG="${REPO_DIR}/deploy/configs/small.textproto"
if [[ "${train_local}" == 1 ]]; then
  echo "[run_main] train_local into ${RUN_DIR}"
  "${BUILD_DIR}/learner/train_local" --config "${CONFIG}" \
    --set "logging.run_dir=${RUN_DIR}" "${train_args[@]+"${train_args[@]}"}"
  echo "[run_main] metrics: ${RUN_DIR}/metrics.csv"
  draw_curves "${RUN_DIR}" "${RUN_DIR}/tb"
  exit 0
fi

echo "[run_main] distributed run into ${RUN_DIR}"
export LUXRL_BUILD_DIR="${BUILD_DIR}"
stop_run() { "${REPO_DIR}/deploy/launch.sh" stop "${RUN_DIR}" || true; }
trap 'stop_run; exit 130' INT TERM
"${REPO_DIR}/deploy/launch.sh" local "${RUN_DIR}" --actors 2 --config "${CONFIG}" \
  --set max_minutes=4 "${train_args[@]+"${train_args[@]}"}"
# The learner's progress as it comes, until it finishes (limits of the config).
learner_pid="$(cat "${RUN_DIR}/pids/learner.pid")"
tail -n +1 -f --pid="${learner_pid}" "${RUN_DIR}/logs/learner.log" &
tail_pid=$!
while kill -0 "${learner_pid}" 2>/dev/null; do sleep 1; done
wait "${tail_pid}" 2>/dev/null || true
trap - INT TERM
echo "[run_main] the learner finished; stopping the actors and the league"
status=0
"${REPO_DIR}/deploy/launch.sh" stop "${RUN_DIR}" || status=$?
echo "[run_main] actors' last lines:"
tail -q -n 1 "${RUN_DIR}"/logs/actor-*.log | sed 's/^/  /'
echo "[run_main] metrics: ${RUN_DIR}/learner/metrics.csv; league: ${RUN_DIR}/league"
draw_curves "${RUN_DIR}" "${RUN_DIR}/learner/tb"
echo "[run_main] continue it with: deploy/launch.sh local ${RUN_DIR} --actors 2 --config ${CONFIG} --set max_minutes=30"
exit "${status}"

#!/usr/bin/env bash
# Evaluates an agent against the scripted baselines with lux_match and prints one table: the
# win rate and the survival (a factory alive at the end) against each, with Wilson 95% intervals.
#
#   deploy/evaluate.sh CHECKPOINT|AGENT [--games N] [--seeds FROM] [--threads T] [--config FILE]
#                      [--opponents A,B,...] [--deterministic] [--out DIR]
#
# CHECKPOINT is a checkpoint folder or its model.pt (the run config is found beside it, or given
# with --config); AGENT any other lux_match spec (a scripted agent's name). N games per opponent
# (default 100; both sides of each seed, seeds FROM.. (default 500, far from the map seeds that
# training and behaviour cloning use), T game threads (default 2), opponents random,ice_miner,
# lichen_grower by default. Each opponent's lux_match output and per-game CSV are kept in DIR
# (default: eval-<time> under the current folder). Exit codes: 0 done, 1 a match failed,
# 2 bad arguments.
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
LUX_MATCH="${BUILD_DIR}/common/agents/lux_match"

usage() {
  echo "usage: deploy/evaluate.sh CHECKPOINT|AGENT [--games N] [--seeds FROM] [--threads T]" \
       "[--config FILE] [--opponents A,B,...] [--deterministic] [--out DIR]" >&2
  exit 2
}

[[ $# -ge 1 ]] || usage
AGENT="$1"
shift
GAMES=100
SEEDS=500
THREADS=2
CONFIG=()
OPPONENTS="random,ice_miner,lichen_grower"
DETERMINISTIC=()
OUT="eval-$(date +%Y%m%d-%H%M%S)"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --games) [[ $# -ge 2 ]] || usage; GAMES="$2"; shift 2 ;;
    --seeds) [[ $# -ge 2 ]] || usage; SEEDS="$2"; shift 2 ;;
    --threads) [[ $# -ge 2 ]] || usage; THREADS="$2"; shift 2 ;;
    --config) [[ $# -ge 2 ]] || usage; CONFIG=(--a_config "$2"); shift 2 ;;
    --opponents) [[ $# -ge 2 ]] || usage; OPPONENTS="$2"; shift 2 ;;
    --deterministic) DETERMINISTIC=(--deterministic); shift ;;
    --out) [[ $# -ge 2 ]] || usage; OUT="$2"; shift 2 ;;
    *) echo "deploy/evaluate.sh: unknown argument: $1" >&2; usage ;;
  esac
done
for n in "$GAMES" "$SEEDS" "$THREADS"; do
  [[ "$n" =~ ^[0-9]+$ ]] || { echo "deploy/evaluate.sh: not a number: $n" >&2; exit 2; }
done
[[ "$GAMES" -ge 1 && "$THREADS" -ge 1 ]] || { echo "deploy/evaluate.sh: --games and --threads must be at least 1" >&2; exit 2; }
[[ -x "$LUX_MATCH" ]] || { echo "deploy/evaluate.sh: no lux_match at $LUX_MATCH (build first, or set LUXRL_BUILD_DIR)" >&2; exit 1; }
mkdir -p "$OUT"

ROWS=()
IFS=',' read -r -a OPPONENT_LIST <<< "$OPPONENTS"
for opponent in "${OPPONENT_LIST[@]}"; do
  [[ -n "$opponent" ]] || continue
  log="${OUT}/vs_${opponent}.txt"
  start=$(date +%s)
  if ! "$LUX_MATCH" --a "$AGENT" "${CONFIG[@]}" --b "$opponent" --games "$GAMES" \
      --seeds "$SEEDS" --threads "$THREADS" "${DETERMINISTIC[@]}" --no_progress \
      --csv "${OUT}/vs_${opponent}.csv" > "$log" 2> "${OUT}/vs_${opponent}.err"; then
    echo "deploy/evaluate.sh: lux_match against ${opponent} failed:" >&2
    cat "${OUT}/vs_${opponent}.err" >&2
    exit 1
  fi
  seconds=$(( $(date +%s) - start ))
  # lux_match's summary lines: "wins W  draws D  losses L", "win rate R  (Wilson 95%: LO - HI;",
  # "mean turns T |", "... survived S of N games (F, Wilson 95%: LO - HI; ...), K of them to turn".
  record=$(sed -n 's/^  wins \([0-9]*\)  draws \([0-9]*\)  losses \([0-9]*\)$/\1-\2-\3/p' "$log")
  win=$(sed -n 's/^  win rate \([0-9.]*\)  (Wilson 95%: \([0-9.]*\) - \([0-9.]*\);.*/\1 [\2, \3]/p' "$log")
  turns=$(sed -n 's/^  mean turns \([0-9.]*\) |.*/\1/p' "$log")
  survival=$(sed -n 's/.* survived [0-9]* of [0-9]* games (\([0-9.]*\), Wilson 95%: \([0-9.]*\) - \([0-9.]*\);.*/\1 [\2, \3]/p' "$log")
  if [[ -z "$record" || -z "$win" || -z "$survival" ]]; then
    echo "deploy/evaluate.sh: cannot read lux_match's summary in $log" >&2
    exit 1
  fi
  ROWS+=("$(printf '| %-14s | %5s | %-9s | %-21s | %-21s | %6s | %5s |' "$opponent" "$GAMES" \
    "$record" "$win" "$survival" "$turns" "$seconds")")
done

echo "${AGENT}${DETERMINISTIC:+ (deterministic)}: seeds ${SEEDS}.., both sides; logs in ${OUT}"
echo "| opponent       | games | W-D-L     | win rate [95%]        | survival [95%]        | turns  | s     |"
echo "|----------------|-------|-----------|-----------------------|-----------------------|--------|-------|"
printf '%s\n' "${ROWS[@]}"

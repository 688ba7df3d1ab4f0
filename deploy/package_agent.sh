#!/usr/bin/env bash
# Packs a competition submission: lux_agent with a checkpoint (or a scripted agent), started the
# way the official runner and Kaggle start agents.
#
#   deploy/package_agent.sh CHECKPOINT|ensemble:CKPT,CKPT,...|AGENT_NAME OUT.tar.gz
#                           [--config FILE] [--deterministic] [--no-libs]
#
# CHECKPOINT is a checkpoint folder or its model.pt (the run config is found beside or above it,
# as the learner and a BC run's epochs/ leave it, or given with --config); ensemble:... several
# checkpoints of one model played as one policy (their averaged logits, as lux_match plays them;
# the config is the first one's); AGENT_NAME a scripted agent (random, idle, ice_miner, ...). The
# archive holds, at its root:
#   main.py            `python main.py` (the runner starts .py files so) execs agent.out;
#                      imported (Kaggle), its agent_fn feeds the same agent process line by line
#   agent.out          the runner's other way in (.out files are executed): runs lux_agent with
#                      lib/ on the library path
#   lux_agent          the binary (from $LUXRL_BUILD_DIR or <repo>/build)
#   model.pt, config.textproto   the checkpoint's weights and run config (checkpoints only; an
#                      ensemble's members are model.pt, model-1.pt, model-2.pt, ...)
#   lib/               every shared library lux_agent loads except the C library's own (ldd),
#                      so the agent runs on a machine without our packages; --no-libs leaves it
#                      out (the target has the same Debian packages), which is far smaller
# Exit codes: 0 written, 1 a step failed, 2 bad arguments.
set -euo pipefail

REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
LUX_AGENT="${BUILD_DIR}/common/agents/lux_agent"

usage() {
  echo "usage: deploy/package_agent.sh CHECKPOINT|ensemble:CKPT,...|AGENT_NAME OUT.tar.gz [--config FILE]" \
       "[--deterministic] [--no-libs]" >&2
  exit 2
}

[[ $# -ge 2 ]] || usage
SOURCE="$1"
OUT="$2"
shift 2
CONFIG=""
DETERMINISTIC=""
LIBS=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --config) [[ $# -ge 2 ]] || usage; CONFIG="$2"; shift 2 ;;
    --deterministic) DETERMINISTIC=" --deterministic"; shift ;;
    --no-libs) LIBS=0; shift ;;
    *) echo "package_agent: unknown argument $1" >&2; usage ;;
  esac
done
[[ "${OUT}" == *.tar.gz ]] || { echo "package_agent: OUT must end in .tar.gz" >&2; exit 2; }
[[ -x "${LUX_AGENT}" ]] || { echo "package_agent: no ${LUX_AGENT} (build first)" >&2; exit 1; }

STAGE="$(mktemp -d)"
trap 'rm -rf "${STAGE}"' EXIT

# Exits 1 unless lux_agent starts with these arguments (run in DIR): a model the binary cannot
# load is refused now, not in the competition.
must_start() {
  local dir="$1"
  shift
  if ! (cd "${dir}" && "${LUX_AGENT}" "$@" < /dev/null > /dev/null 2> "${STAGE}/.check"); then
    echo "package_agent: lux_agent $* does not start:" >&2
    cat "${STAGE}/.check" >&2
    exit 1
  fi
  rm -f "${STAGE}/.check"
}

# The model.pt of a checkpoint folder or file.
model_of() {
  local model="$1"
  [[ -d "${model}" ]] && model="${model%/}/model.pt"
  [[ -f "${model}" ]] || { echo "package_agent: no model at ${model}" >&2; exit 1; }
  echo "${model}"
}

# The run config of a model.pt, as lux_agent finds it: config.textproto in its checkpoint folder
# or up to three folders above (<run_dir>/checkpoints/ckpt-N, <run_dir>/epochs/epoch-NN/ckpt-N).
config_of() {
  local dir
  dir="$(dirname "$1")"
  for _ in 1 2 3 4; do
    [[ -f "${dir}/config.textproto" ]] && { echo "${dir}/config.textproto"; return; }
    dir="$(dirname "${dir}")"
  done
  echo "package_agent: no run config beside or above $1 (give --config)" >&2
  exit 1
}

if [[ "${SOURCE}" == ensemble:* || -d "${SOURCE}" || "${SOURCE}" == *.pt ]]; then
  MEMBERS=("${SOURCE}")
  if [[ "${SOURCE}" == ensemble:* ]]; then
    IFS=',' read -r -a MEMBERS <<< "${SOURCE#ensemble:}"
    [[ ${#MEMBERS[@]} -ge 1 ]] || { echo "package_agent: ensemble: needs checkpoints" >&2; exit 2; }
  fi
  MODELS=()
  for member in "${MEMBERS[@]}"; do MODELS+=("$(model_of "${member}")"); done
  [[ -n "${CONFIG}" ]] || CONFIG="$(config_of "${MODELS[0]}")"
  [[ -f "${CONFIG}" ]] || { echo "package_agent: no run config at ${CONFIG}" >&2; exit 1; }
  # Where they lie, the members' own configs must be the first one's model (lux_agent checks).
  if [[ ${#MODELS[@]} -gt 1 ]]; then
    must_start "${PWD}" --model "ensemble:$(IFS=','; echo "${MODELS[*]}")" --config "${CONFIG}"
  fi
  NAMES=()
  for i in "${!MODELS[@]}"; do
    name="model.pt"
    [[ "${i}" == 0 ]] || name="model-${i}.pt"
    cp "${MODELS[${i}]}" "${STAGE}/${name}"
    NAMES+=("${name}")
  done
  cp "${CONFIG}" "${STAGE}/config.textproto"
  MODEL_SPEC="model.pt"
  [[ ${#NAMES[@]} -eq 1 ]] || MODEL_SPEC="ensemble:$(IFS=','; echo "${NAMES[*]}")"
  AGENT_ARGS="--model ${MODEL_SPEC} --config config.textproto${DETERMINISTIC}"
else
  [[ "${SOURCE}" =~ ^[a-z_]+$ ]] || { echo "package_agent: ${SOURCE} is neither a checkpoint nor an agent name" >&2; exit 1; }
  AGENT_ARGS="--agent ${SOURCE}"
fi
# The packed agent must start (an unknown agent name is refused here too).
# shellcheck disable=SC2086  # AGENT_ARGS is a list of words without spaces
must_start "${STAGE}" ${AGENT_ARGS}

cp "${LUX_AGENT}" "${STAGE}/lux_agent"
if [[ "${LIBS}" == 1 ]]; then
  mkdir "${STAGE}/lib"
  # Everything the loader resolves, less the C library's own parts (they must match the
  # target's kernel interface and loader).
  ldd "${LUX_AGENT}" | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | while read -r lib; do
    case "$(basename "${lib}")" in
      libc.so.*|libm.so.*|libpthread.so.*|libdl.so.*|librt.so.*|libresolv.so.*|ld-linux*) ;;
      *) cp -L "${lib}" "${STAGE}/lib/" ;;
    esac
  done
fi

cat > "${STAGE}/agent.out" <<EOF
#!/bin/sh
# Started by the runner (a .out file is executed) or by main.py.
HERE="\$(cd "\$(dirname "\$0")" && pwd)"
cd "\${HERE}"
export LD_LIBRARY_PATH="\${HERE}/lib\${LD_LIBRARY_PATH:+:\${LD_LIBRARY_PATH}}"
exec "\${HERE}/lux_agent" ${AGENT_ARGS}
EOF
chmod +x "${STAGE}/agent.out" "${STAGE}/lux_agent"

cat > "${STAGE}/main.py" <<'EOF'
# A Lux AI S2 submission: lux_agent (C++) behind the kits' main.py.
# `python main.py` (the official runner) hands this process over to agent.out, which speaks the
# runner's stdin/stdout protocol itself. Kaggle imports this file and calls agent_fn once per
# step; it feeds the same JSON lines to one agent.out process per player and returns its answers.
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
AGENT = os.path.join(HERE, "agent.out")
_processes = {}


def agent_fn(observation, configuration):
    player = observation.player
    step = observation.step
    if step == 0 or player not in _processes:
        old = _processes.pop(player, None)
        if old is not None:
            old.kill()
        _processes[player] = subprocess.Popen(
            [AGENT], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=sys.stderr, text=True, bufsize=1)
    process = _processes[player]
    obs = observation.obs
    line = {
        "obs": json.loads(obs) if isinstance(obs, str) else obs,
        "step": step,
        "remainingOverageTime": observation.remainingOverageTime,
        "player": player,
        "reward": float(getattr(observation, "reward", 0) or 0),
        "info": {"env_cfg": configuration["env_cfg"]} if step == 0 else {},
    }
    process.stdin.write(json.dumps(line) + "\n")
    process.stdin.flush()
    answer = process.stdout.readline()
    return json.loads(answer) if answer else {}


if __name__ == "__main__":
    os.execv(AGENT, [AGENT])
EOF

mkdir -p "$(dirname "${OUT}")"
tar -czf "${OUT}" -C "${STAGE}" .
echo "package_agent: wrote ${OUT} ($(du -h "${OUT}" | cut -f1); lux_agent ${AGENT_ARGS}$([[ "${LIBS}" == 1 ]] && echo ", $(ls "${STAGE}/lib" | wc -l) libraries"))"

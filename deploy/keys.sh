#!/usr/bin/env bash
# deploy/keys.sh RUN_DIR: makes the run's ZeroMQ CURVE keys in RUN_DIR/keys
# (server.key, server.pub and client.key, mode 600, folder mode 700). Every process of
# the run then takes the folder: --set cluster.curve_keys_dir=RUN_DIR/keys
# (learner, actors), --curve_keys_dir (league_server, league_ctl). With keys
# every socket is encrypted and admits only the run's processes; servers bind
# off loopback only with them. An existing key folder is kept (exit 0 with a
# note): the keys of a running run must not change under it.
#
# The binary comes from $LUXRL_BUILD_DIR or <repo>/build.
set -euo pipefail

if [[ $# -ne 1 || "$1" == -* ]]; then
  echo "usage: deploy/keys.sh RUN_DIR" >&2
  exit 2
fi
REPO_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${LUXRL_BUILD_DIR:-${REPO_DIR}/build}"
KEYGEN="${BUILD_DIR}/common/net/luxrl_keys"
RUN_DIR="$1"
KEYS="${RUN_DIR}/keys"

if [[ -f "${KEYS}/server.key" && -f "${KEYS}/client.key" ]]; then
  echo "keys: ${KEYS} exists, kept"
  exit 0
fi
if [[ ! -x "${KEYGEN}" ]]; then
  echo "keys.sh: ${KEYGEN} not found; build first (deploy/setup.sh) or set LUXRL_BUILD_DIR" >&2
  exit 1
fi
mkdir -p "${RUN_DIR}"
exec "${KEYGEN}" "${KEYS}"

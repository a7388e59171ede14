#!/usr/bin/env bash
# Browser tests of the operator HMI: installs what they need (Debian's chromium if missing, npm packages from the
# lock file), builds the binaries they start, and runs them with node's test runner. Screenshots go to
# docs/screenshots/. Needs the Python venv with rclpy (tests/run_all.sh makes it) for the scripted gateway.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(cd ../.. && pwd)

if [ ! -x /usr/bin/chromium ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
npm ci --no-audit --no-fund --silent

export RCP_BIN_DIR=${RCP_BIN_DIR:-${CARGO_TARGET_DIR:-$ROOT/target}/release}
(cd "$ROOT" && cargo build --release --bin joint_state_sim --bin rcp_hmi)
VENV=${RCP_VENV:-.venv}
case "$VENV" in /*) ;; *) VENV="$ROOT/$VENV" ;; esac   # an absolute RCP_VENV is taken as it is
export RCP_PYTHON=${RCP_PYTHON:-$VENV/bin/python}
node --test --test-concurrency=1 hmi.test.mjs

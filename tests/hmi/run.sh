#!/usr/bin/env bash
# Browser tests of the operator HMI: installs what they need (Debian's chromium if missing, npm packages from the
# lock file), builds the binaries they start, and runs them with node's test runner. Screenshots go to
# docs/screenshots/.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(cd ../.. && pwd)

if [ ! -x /usr/bin/chromium ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
npm ci --no-audit --no-fund --silent

export RCP_BIN_DIR=${RCP_BIN_DIR:-${CARGO_TARGET_DIR:-$ROOT/target}/release}
(cd "$ROOT" && cargo build --release --bin joint_state_sim --bin gait_planner --bin arm_planner --bin rcp_gateway \
    --bin delay_relay --bin rcp_hmi)
node --test --test-concurrency=1 hmi.test.mjs

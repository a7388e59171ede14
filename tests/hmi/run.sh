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
# The very build tests/run_all.sh makes, so that after it this is a no-op: a build of only the binaries the page
# needs unifies the crates' features differently (no examples, no dev-dependencies) and rebuilt nine crates
# (about 3 min in CI).
(cd "$ROOT" && cargo build --release --workspace --bins --examples)
node --test --test-concurrency=1 hmi.test.mjs

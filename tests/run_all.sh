#!/usr/bin/env bash
# Runs every test of the project: the Rust unit and integration tests, then the interop tests against real peers
# (rclpy over Fast DDS, Pinocchio, the PyPI bag readers), installed into .venv from the pinned requirements, and
# the HMI's browser tests in headless Chromium.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${RCP_VENV:-.venv}
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install --quiet --disable-pip-version-check -r tests/interop/requirements.txt

# The terminal client's interactive test runs it in a real terminal: tmux; the TLS tests make their certificates
# with openssl (scripts/rcp_certs.sh). Debian's, when missing.
missing=()
command -v tmux >/dev/null || missing+=(tmux)
command -v openssl >/dev/null || missing+=(openssl)
if [ ${#missing[@]} -gt 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# One release build serves the cargo tests and the binaries the interop tests start.
cargo build --release --workspace --bins --examples
cargo test --release --workspace

"$VENV/bin/python" -m pytest -q tests/interop "$@"

# The operator HMI in a real headless Chromium (installs Debian's chromium and the npm lock if missing).
RCP_VENV="$VENV" bash tests/hmi/run.sh

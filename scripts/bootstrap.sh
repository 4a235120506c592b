#!/bin/sh
# Create ./.venv and install lasertherm (editable, with test tools) into it.
# Idempotent: re-installs only when pyproject.toml changed. Sourced by scripts/test and scripts/lasertherm.
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
VENV="$ROOT/.venv"
PY=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
    if ! "$PY" -m venv "$VENV" >/dev/null 2>&1; then
        rm -rf "$VENV"
        # Debian's python3 ships venv/ensurepip separately.
        if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
            echo "bootstrap: installing python3-venv with apt-get" >&2
            apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
            "$PY" -m venv "$VENV"
        else
            echo "bootstrap: '$PY -m venv' failed; install python3-venv (sudo apt-get install python3-venv) and retry" >&2
            exit 1
        fi
    fi
fi
STAMP="$VENV/.lasertherm-installed"
if [ ! -f "$STAMP" ] || [ "$ROOT/pyproject.toml" -nt "$STAMP" ]; then
    echo "bootstrap: installing lasertherm and its dependencies into .venv (first run only)" >&2
    "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
    "$VENV/bin/python" -m pip install -q -e "$ROOT[test]"
    touch "$STAMP"
fi
# Bytecode of our own sources (pip writes it for the dependencies, an editable install has none): with
# PYTHONDONTWRITEBYTECODE set, as on many CI machines, every command would otherwise compile its ~70
# modules anew (≈ 0.1-0.25 s of each start). Up-to-date files are skipped (≈ 0.05 s).
"$VENV/bin/python" -m compileall -q "$ROOT/src/lasertherm" >/dev/null || true

#!/usr/bin/env bash
# Create the virtual environment (if absent) and install the pinned lock plus tacdata.
# uv resolves nothing here: requirements.lock pins every package, so a fresh machine gets
# the same versions every time. Needs only python3.11 and network access to PyPI.
set -euo pipefail
VENV="${1:-.venv}"
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if ! command -v uv >/dev/null 2>&1; then
    "$PYTHON" -m pip install --quiet --disable-pip-version-check uv
fi
UV="$(command -v uv || echo "$PYTHON -m uv")"
if [ ! -x "$VENV/bin/python" ]; then
    $UV venv --quiet --python "$PYTHON" "$VENV"
fi
$UV pip install --quiet --compile-bytecode --python "$VENV/bin/python" -r requirements.lock
$UV pip install --quiet --python "$VENV/bin/python" --no-deps -e .
touch "$VENV/bin/tacdata"

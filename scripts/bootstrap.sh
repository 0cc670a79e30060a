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
# --compile-bytecode: where PYTHONDONTWRITEBYTECODE is set (CI machines set it) Python never
# caches what it compiles, so without it every process (each CLI subprocess, each worker)
# compiled torch and LeRobot again: the suite took 3 minutes longer.
$UV pip install --quiet --compile-bytecode --python "$VENV/bin/python" -r requirements.lock
$UV pip install --quiet --python "$VENV/bin/python" --no-deps -e .
# tacdata's own bytecode too, for the same reason (an editable install is not compiled by uv)
"$VENV/bin/python" -m compileall -q tacdata >/dev/null
touch "$VENV/bin/tacdata"
# LeRobot's default decoder (torchcodec) on the FFmpeg 7 of PyAV's wheel: symlinks under their
# plain sonames, put on LD_LIBRARY_PATH by the venv's bin/activate (docs/dataset.md). Not fatal:
# without it tacdata decodes with PyAV.
"$VENV/bin/tacdata" torchcodec --install >/dev/null \
    || echo "warning: torchcodec cannot use PyAV's FFmpeg; LeRobot tools need video_backend=pyav" >&2

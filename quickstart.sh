#!/usr/bin/env bash
# Set everything up on a fresh machine with Python 3.11 and run the main job, as any user (no
# root, no system packages): a virtual environment in .venv, the package and its test tools,
# the FMUs where the master finds them (the per-user cache, see master/paths.py), then
# `python -m master run` (the thesis's test case 1 in the moving frame) into runs/.
# Optional system packages for two tests: scripts/install-optional-system-deps.sh.
# Running it again reuses .venv and rebuilds only what changed.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test]"
# build_fmus.sh builds into the folder `python -m master run` uses (python -m master.paths);
# building also compiles the catenary's numba kernels once (a few seconds) into
# fmus/catenary/__pycache__ and into catenary.fmu, so that no run compiles them
PATH="$PWD/.venv/bin:$PATH" ./build_fmus.sh
# the master's co-simulation loop in C (master/cosim/_loop.c; without gcc the Python loop runs)
.venv/bin/python -c "from master.cosim import cloop; cloop.library()"
# byte-compile the sources once (no interpreter then compiles them at every start, also where
# PYTHONDONTWRITEBYTECODE is set)
.venv/bin/python -m compileall -q master fmus benchmarks tests >/dev/null
.venv/bin/python -m master run "$@"

#!/usr/bin/env bash
# Set everything up on a fresh machine with Python 3.11 and run the main job:
# a virtual environment in .venv, the package and its test tools, the FMUs in build/fmus,
# then `python -m master run` (the thesis's test case 1 in the moving frame) into runs/.
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test]"
# the ecos command-line FMI host in the ecospy wheel (a test's independent C++ importer)
# needs Debian's libtbb12; install it where we may, else that one test is skipped
if ! ldconfig -p 2>/dev/null | grep -q libtbb.so.12; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    (apt-get update -qq && apt-get install -y -qq libtbb12 >/dev/null) \
      || echo "libtbb12 not installed: the ecos host test will be skipped" >&2
  else
    echo "libtbb12 missing (apt-get install libtbb12): the ecos host test will be skipped" >&2
  fi
fi
# building the FMUs also compiles the catenary's numba kernels once (a few seconds) into
# fmus/catenary/__pycache__ and into catenary.fmu, so that no run compiles them
PATH="$PWD/.venv/bin:$PATH" ./build_fmus.sh
# the master's co-simulation loop in C (master/_loop.c; without gcc the Python loop runs)
.venv/bin/python -c "from master import cloop; cloop.library()"
# byte-compile the sources once (no interpreter then compiles them at every start, also where
# PYTHONDONTWRITEBYTECODE is set)
.venv/bin/python -m compileall -q master fmus benchmarks tests >/dev/null
.venv/bin/python -m master run "$@"

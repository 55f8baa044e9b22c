#!/usr/bin/env bash
# Build every FMU (fmus/build.py's table) into OUT_DIR, or where `python -m master run` looks
# for them (--fmu-dir / PANTOCAT_FMU_DIR / the per-user cache folder, see master/paths.py),
# and validate them with fmpy. Run it in the project's Python environment.
# Usage: ./build_fmus.sh [OUT_DIR]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
py="${PYTHON:-python}"
export PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}"
out="${1:-$("$py" -m master.paths)}"
"$py" -m fmus.build --out "$out"

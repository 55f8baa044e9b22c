#!/usr/bin/env bash
# Optional system packages, for tests that skip without them (none is needed to install, run
# or test the package otherwise). Debian/Ubuntu, as root; CI (.ci/run) runs it before the
# quick start.
#
#   libtbb12   Intel TBB, needed by the `ecos` C++ FMI host in the ecospy wheel; without it
#              the two ecos tests (tests/test_pantograph_fmu.py, tests/test_ssp.py) skip.
#
# Usage: sudo scripts/install-optional-system-deps.sh
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libtbb\.so\.12'; then
  echo "libtbb12 already installed"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "run as root (sudo $0) to install libtbb12; without it the ecos tests skip" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "no apt-get: install Intel TBB (libtbb.so.12) with your package manager" >&2
  exit 1
fi
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libtbb12 >/dev/null
echo "libtbb12 installed"

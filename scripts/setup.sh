#!/usr/bin/env bash
# Set up a fresh machine: Debian's libusb (open3d needs it to import), a virtual environment
# in .venv, and the project installed from its declared dependencies (with EXTRAS).
# Usage: scripts/setup.sh [extras]      e.g. scripts/setup.sh peers,test
set -euo pipefail
cd "$(dirname "$0")/.."
extras=${1:-peers}
venv=${VENV:-.venv}
python=${PYTHON:-python3}

if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing Debian's libusb-1.0-0 (open3d needs it)" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0) >/dev/null
  else
    echo "setup: libusb-1.0 is missing; install it (Debian/Ubuntu: sudo apt-get install libusb-1.0-0)" >&2
    exit 1
  fi
fi

"$python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "setup: Python >= 3.11 is required, got " + sys.version.split()[0])'
[ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
stamp="$venv/.hpec-installed-$extras"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing the project into $venv (extras: $extras)" >&2
  "$venv/bin/python" -m pip install -q --upgrade pip 2> >(grep -v '^WARNING: Location' >&2)
  "$venv/bin/python" -m pip install -q -e ".[$extras]" 2> >(grep -v '^WARNING: Location' >&2)
  touch "$stamp"
fi

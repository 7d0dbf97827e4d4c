#!/usr/bin/env bash
# The system tools `make setup` needs before it can build anything: Python's venv module and
# headers (the interface build compiles a C extension), CMake and a C/C++ compiler. Whatever is
# missing is installed with apt-get (as root, or through sudo) on Debian/Ubuntu; elsewhere the
# script names what to install and fails.
#
#   tools/system_packages.sh [python]     (default python3)
set -euo pipefail
python=${1:-python3}

missing=()
command -v "$python" > /dev/null || missing+=(python3)
# the pinned ROS 2 Kilted wheels exist for CPython 3.11 and 3.12 only (requirements.lock)
if command -v "$python" > /dev/null \
    && ! "$python" -c 'import sys; raise SystemExit(sys.version_info[:2] not in ((3, 11), (3, 12)))'
then
  echo "make setup: error: $python is Python $("$python" -c 'import platform
print(platform.python_version())'); the ROS 2 Kilted wheels need 3.11 or 3.12:" \
       "install one and run make PYTHON=python3.12 (or python3.11)" >&2
  exit 1
fi
if command -v "$python" > /dev/null; then
  "$python" -c 'import ensurepip, venv' 2> /dev/null || missing+=(python3-venv)
  "$python" -c 'import os, sysconfig
raise SystemExit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
    || missing+=(python3-dev)
fi
command -v cmake > /dev/null || missing+=(cmake)
command -v cc > /dev/null || missing+=(gcc)
command -v c++ > /dev/null || missing+=(g++)
[ ${#missing[@]} -eq 0 ] && exit 0

echo "make setup: installing the missing system packages: ${missing[*]}" >&2
if command -v apt-get > /dev/null; then
  sudo=()
  [ "$(id -u)" -eq 0 ] || sudo=(sudo -n)
  if "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q > /dev/null \
      && "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
           --no-install-recommends "${missing[@]}" > /dev/null; then
    exit 0
  fi
fi
echo "make setup: error: install ${missing[*]} (Debian/Ubuntu: sudo apt-get install" \
     "${missing[*]}), then run make again" >&2
exit 1

#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# Set up a virtualenv with a pinned bpy module, numpy and pytest.
#
#   tools/setup.sh [4.5|4.2|5.3]     default 4.5; prints the venv's python
#
# bpy 4.2 and 4.5 need Python 3.11, bpy 5.3 needs Python 3.13. The Mesa/EGL
# system libraries that headless GPU drawing needs are installed with
# apt-get when missing (as root), or named for you to install.
set -euo pipefail

VERSION=${1:-4.5}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
case $VERSION in
  4.2) PY=3.11; PINS="bpy==4.2.23 numpy==2.4.6 pytest==9.2.0" ;;
  4.5) PY=3.11; PINS="bpy==4.5.15 numpy==1.26.4 pytest==9.2.0" ;;
  5.3) PY=3.13; PINS="bpy==5.3.0 numpy==2.5.5 pytest==9.2.0" ;;
  *) echo "setup: unknown bpy version '$VERSION'; choose 4.2, 4.5 or 5.3" >&2; exit 2 ;;
esac
VENV=$ROOT/.venv/bpy-$VERSION
MARKER=$VENV/.cgr-pins

find_python() {
  local candidate
  for candidate in "python$PY" /usr/bin/python$PY /usr/local/bin/python$PY \
                   "$HOME"/.pyenv/versions/$PY*/bin/python /root/.pyenv/versions/$PY*/bin/python python3; do
    if command -v "$candidate" >/dev/null 2>&1 &&
       "$candidate" -c "import sys; sys.exit(0 if sys.version_info[:2] == tuple(map(int, '$PY'.split('.'))) else 1)" 2>/dev/null; then
      command -v "$candidate"
      return 0
    fi
  done
  return 1
}

system_libraries() {
  local missing=""
  for lib in libEGL.so.1 libGL.so.1 libX11.so.6 libXi.so.6 libXxf86vm.so.1 libXfixes.so.3 libXrender.so.1 libxkbcommon.so.0 libSM.so.6; do
    ldconfig -p 2>/dev/null | grep -q "$lib" || missing="$missing $lib"
  done
  [ -z "$missing" ] && return 0
  local packages="libegl1 libgl1 libgl1-mesa-dri libegl-mesa0 libx11-6 libxi6 libxxf86vm1 libxfixes3 libxrender1 libxkbcommon0 libsm6"
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing system libraries for headless GPU drawing:$missing" >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $packages >&2 ||
      { apt-get update >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $packages >&2; }
  else
    echo "setup: missing system libraries:$missing. Install them with: sudo apt-get install $packages" >&2
    exit 1
  fi
}

system_libraries
if [ -f "$MARKER" ] && [ "$(cat "$MARKER")" = "$PINS" ] && [ -x "$VENV/bin/python" ]; then
  echo "$VENV/bin/python"
  exit 0
fi
if ! PYTHON=$(find_python); then
  echo "setup: bpy $VERSION needs Python $PY, which was not found. Install it (e.g. 'apt-get install python$PY' or 'pyenv install $PY') and run again." >&2
  exit 1
fi
echo "setup: creating $VENV with $PYTHON ($PINS)" >&2
"$PYTHON" -m venv "$VENV" >&2
"$VENV/bin/pip" install --disable-pip-version-check --no-cache-dir -q $PINS >&2
echo "$PINS" > "$MARKER"
echo "$VENV/bin/python"

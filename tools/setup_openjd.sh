#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# Set up a virtualenv with a pinned Open Job Description CLI (openjd), for the
# farm tests that run a written job bundle locally (tests/test_farm.py).
#
#   tools/setup_openjd.sh        prints the path of the openjd executable
#
# CGR_OPENJD_VENV puts the venv elsewhere (default .venv/openjd).
#
# Its own venv: openjd-cli brings pydantic and PyYAML, which the bpy venvs
# need not carry.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
PINS="openjd-cli==0.8.0 openjd-model==0.13.0 openjd-sessions==0.13.0"
VENV=${CGR_OPENJD_VENV:-$ROOT/.venv/openjd}
MARKER=$VENV/.cgr-pins

if [ -f "$MARKER" ] && [ "$(cat "$MARKER")" = "$PINS" ] && [ -x "$VENV/bin/openjd" ]; then
  echo "$VENV/bin/openjd"
  exit 0
fi
PYTHON=$(command -v python3.11 || command -v python3 || true)
if [ -z "$PYTHON" ]; then
  echo "setup_openjd: no python3 found; install Python 3.9 or newer and run again" >&2
  exit 1
fi
echo "setup_openjd: creating $VENV with $PYTHON ($PINS)" >&2
"$PYTHON" -m venv "$VENV" >&2
"$VENV/bin/pip" install --disable-pip-version-check -q $PINS >&2
echo "$PINS" > "$MARKER"
echo "$VENV/bin/openjd"

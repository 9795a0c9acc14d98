#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# Build / validate the extension package with Blender's own extension tool.
#
#   tools/blender_ext.sh build OUTDIR      build OUTDIR/<id>-<version>.zip
#   tools/blender_ext.sh validate OUTDIR   build it, then validate the source
#                                          tree and the zip
#
# Both print the zip path as the last line of stdout.
#
# The tool is blender_ext.py from a bpy wheel venv in <repo>/.venv/bpy-*
# (bpy-4.5 preferred, else the newest), run with that venv's python.
# Override with CGR_BLENDER_EXT_PYTHON=/path/to/python (a python with bpy
# installed). Without any bpy venv it falls back to a real Blender:
# `blender --command extension build|validate` (blender from
# tools/provision_blender.sh, i.e. $BLENDER or the provisioned chroot).

set -euo pipefail

PROG=blender_ext
die() { echo "$PROG: error: $*" >&2; exit 1; }

usage() { echo "usage: $0 build|validate OUTDIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
CMD=$1
case $CMD in build|validate) ;; *) usage ;; esac

SCRIPT_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)
REPO=$(cd "$SCRIPT_DIR/.." && pwd -P)
[ -f "$REPO/blender_manifest.toml" ] || die "no blender_manifest.toml in $REPO"
mkdir -p "$2"
OUTDIR=$(cd "$2" && pwd -P)

# Locate blender_ext.py inside a bpy venv: prints "PYTHON<TAB>SCRIPT".
find_tool() {
    local py script venv
    if [ -n "${CGR_BLENDER_EXT_PYTHON:-}" ]; then
        py=$CGR_BLENDER_EXT_PYTHON
        [ -x "$py" ] || die "CGR_BLENDER_EXT_PYTHON='$py' is not executable"
        script=$("$py" - <<'EOF'
import glob, os, importlib.util
spec = importlib.util.find_spec("bpy")
hits = []
if spec and spec.submodule_search_locations:
    for loc in spec.submodule_search_locations:
        hits += glob.glob(os.path.join(loc, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))
print(sorted(hits)[-1] if hits else "")
EOF
)
        [ -n "$script" ] || die "no bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py for $py"
        printf '%s\t%s\n' "$py" "$script"; return 0
    fi
    local venvs=()
    [ -d "$REPO/.venv/bpy-4.5" ] && venvs+=("$REPO/.venv/bpy-4.5")
    while IFS= read -r venv; do venvs+=("$venv"); done \
        < <(ls -d "$REPO"/.venv/bpy-* 2>/dev/null | sort -rV)
    for venv in "${venvs[@]}"; do
        py="$venv/bin/python"
        [ -x "$py" ] || continue
        script=$(ls "$venv"/lib/python*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py \
            2>/dev/null | sort -V | tail -n1 || true)
        if [ -n "$script" ]; then printf '%s\t%s\n' "$py" "$script"; return 0; fi
    done
    return 1
}

# Expected zip name from the manifest (id-version.zip, the tool's default).
ZIPNAME=$(sed -n -E \
    -e 's/^id[[:space:]]*=[[:space:]]*"([^"]+)".*/id=\1/p' \
    -e 's/^version[[:space:]]*=[[:space:]]*"([^"]+)".*/version=\1/p' \
    "$REPO/blender_manifest.toml" | awk -F= '
        $1 == "id" && !id { id = $2 } $1 == "version" && !v { v = $2 }
        END { if (id && v) print id "-" v ".zip" }')
[ -n "$ZIPNAME" ] || die "could not read id/version from $REPO/blender_manifest.toml"
ZIP="$OUTDIR/$ZIPNAME"

if TOOL=$(find_tool); then
    PY=${TOOL%%$'\t'*}
    SCRIPT=${TOOL#*$'\t'}
    run_tool() { "$PY" "$SCRIPT" "$@"; }
    echo "$PROG: using $SCRIPT" >&2
else
    BLENDER_BIN=$("$SCRIPT_DIR/provision_blender.sh" | tail -n1) \
        || die "no bpy venv with blender_ext.py under $REPO/.venv/bpy-* and no Blender available"
    run_tool() { (cd "$REPO" && "$BLENDER_BIN" -b --factory-startup --command extension "$@"); }
    echo "$PROG: no bpy venv found, using $BLENDER_BIN --command extension" >&2
fi

rm -f "$ZIP"
# The tool's progress goes to stderr so stdout carries only the zip path.
run_tool build --source-dir "$REPO" --output-dir "$OUTDIR" >&2 \
    || die "build failed"
[ -f "$ZIP" ] || die "build reported success but $ZIP does not exist"

if [ "$CMD" = validate ]; then
    run_tool validate "$REPO" >&2 || die "validation of the source tree $REPO failed"
    run_tool validate "$ZIP" >&2 || die "validation of $ZIP failed"
fi
echo "$ZIP"

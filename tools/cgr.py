"""Run the add-on's command line under the bpy module, without a Blender binary.

    python tools/cgr.py render FILE.blend --frames 1-12 --out DIR

is the same as `blender -b --command curved_glass render FILE.blend ...`.
"""

import hashlib
import os
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = "curved_glass_reflections"


def import_addon():
    """Import the repository as the add-on package, whatever the clone's name."""
    # One link folder per clone, so that clones (and processes running at
    # once) never replace each other's link.
    digest = hashlib.sha1(str(ROOT).encode()).hexdigest()[:12]
    link_dir = pathlib.Path(tempfile.gettempdir()) / f"cgr-cli-{os.getuid()}-{digest}"
    link_dir.mkdir(exist_ok=True)
    link = link_dir / PACKAGE
    if not link.exists():
        try:
            link.symlink_to(ROOT, target_is_directory=True)
        except FileExistsError:
            pass  # another process made it first
    if str(link_dir) not in sys.path:
        sys.path.insert(0, str(link_dir))
    import curved_glass_reflections

    return curved_glass_reflections


def end_process(code):
    """End this bpy process with exit status code, as the add-on's compat.end_process does."""
    import_addon()
    from curved_glass_reflections import compat

    compat.end_process(code)


if __name__ == "__main__":
    try:
        import bpy  # noqa: F401
    except ImportError:
        sys.exit("cgr: the bpy module is missing: run `make setup` (or pip install bpy) first")
    addon = import_addon()
    from curved_glass_reflections import cli_commands

    # The entry point registers the add-on (in a real Blender the extension already is).
    if not hasattr(bpy.types.Scene, "curved_glass"):
        addon.register()
    code = cli_commands.main(sys.argv[1:])
    # Leave Blender as it was found: the bpy module crashes at exit with
    # add-on classes still registered.
    if hasattr(bpy.types.Scene, "curved_glass"):
        addon.unregister()
    end_process(code)  # the bpy module can deadlock in its static destructors at exit

"""Command line: `blender -b --command curved_glass <subcommand> ...`.

Under the bpy module the same commands run through `main(argv)`.
"""

import bpy

from .cli_commands import main


def _cli_handler(argv):
    return main(argv)


_cli_handle = None


def register():
    global _cli_handle
    if hasattr(bpy.utils, "register_cli_command") and _cli_handle is None:
        _cli_handle = bpy.utils.register_cli_command("curved_glass", _cli_handler)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None

"""The part of Blender's command line that farm jobs use, under the bpy module.

    python tools/bpy_blender.py -b --command curved_glass bake FILE.blend ...
    python tools/bpy_blender.py -b FILE.blend -o OUT/frame_#### -F PNG -s 1 -e 4 -a

behave like `blender` with the same arguments, so a farm job written for a
real Blender runs unchanged on a machine that has only the bpy module (the
tests, a worker without a Blender install). tools/bpy-blender is the
executable to give a job as its Blender command. Only these options are
understood; anything else is refused, never ignored.

A render here (-a, -f) is a farm worker's without the add-on: glass that
shows a bake renders its frames, but live glass shows its reflection as the
file saved it on every frame. Render live glass with `cgr.py render` or
a Blender that has the extension installed.
"""

import os
import sys

import bpy
import cgr

USAGE = ("usage: bpy_blender.py -b [--command curved_glass ARGS...] | "
         "-b FILE.blend [-o PATH] [-F FORMAT] [-s N] [-e N] [-j N] (-a | -f N)")


class UsageError(Exception):
    pass


def _value(argv, index, option):
    if index + 1 >= len(argv):
        raise UsageError(f"{option} needs a value")
    return argv[index + 1]


def render_from_arguments(argv):
    """Blender's rule: options act in the order given, -a and -f render at once."""
    rendered = False
    index = 0
    while index < len(argv):
        arg = argv[index]
        scene = bpy.context.scene
        if arg in ("-b", "--background", "-y", "--enable-autoexec"):
            index += 1
            continue
        if arg in ("-o", "--render-output"):
            scene.render.filepath = _value(argv, index, arg)
        elif arg in ("-F", "--render-format"):
            scene.render.image_settings.file_format = _value(argv, index, arg)
        elif arg in ("-s", "--frame-start"):
            scene.frame_start = int(_value(argv, index, arg))
        elif arg in ("-e", "--frame-end"):
            scene.frame_end = int(_value(argv, index, arg))
        elif arg in ("-j", "--frame-jump"):
            scene.frame_step = int(_value(argv, index, arg))
        elif arg in ("-a", "--render-anim"):
            bpy.ops.render.render(animation=True)
            rendered = True
            index += 1
            continue
        elif arg in ("-f", "--render-frame"):
            scene.frame_set(int(_value(argv, index, arg)))
            bpy.ops.render.render(write_still=True)
            rendered = True
        elif arg.endswith(".blend") and not arg.startswith("-"):
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(arg))
            index += 1
            continue
        else:
            raise UsageError(f"unsupported argument {arg!r}")
        index += 2
    if not rendered:
        raise UsageError("nothing to do: give -a or -f N")
    return 0


def main(argv):
    if "--command" in argv:
        position = argv.index("--command")
        if argv[position + 1:position + 2] != ["curved_glass"]:
            raise UsageError("only --command curved_glass is available here")
        addon = cgr.import_addon()
        from curved_glass_reflections import cli_commands

        # The entry point registers the add-on, as a real Blender's extension is.
        if not hasattr(bpy.types.Scene, "curved_glass"):
            addon.register()
        return cli_commands.main(argv[position + 2:])
    return render_from_arguments(argv)


if __name__ == "__main__":
    try:
        code = main(sys.argv[1:])
    except UsageError as error:
        print(f"bpy_blender: error: {error}\n{USAGE}", file=sys.stderr)
        code = 2
    except RuntimeError as error:  # a failed open or render, as Blender reports it
        print(f"bpy_blender: error: {error}", file=sys.stderr)
        code = 1
    if hasattr(bpy.types.Scene, "curved_glass"):
        sys.modules["curved_glass_reflections"].unregister()
    # The bpy module can deadlock in its static destructors at exit (see cgr.py).
    cgr.end_process(code)

"""Which frames a Blender command line renders: its -f / --render-frame and -a / --render-anim options.

A batch render's reflections are drawn ahead when it starts (scene/handlers.py): `blender -b file.blend
-f 500` renders one frame, and drawing the whole frame range ahead for it took minutes and, past the
memory budget, left frame 500 undrawn.
"""

# Blender reads its own options up to this one; what follows is a Python script's.
SCRIPT_ARGUMENTS = "--"
FRAME_OPTIONS = ("-f", "--render-frame")
ANIMATION_OPTIONS = ("-a", "--render-anim")


def _frame(text, start, end):
    """One frame of -f's list: N, +N (after the start) or -N (before the end)."""
    if text.startswith("+"):
        return start + int(text[1:])
    if text.startswith("-"):
        return end - int(text[1:])
    return int(text)


def frames_of_list(text, start, end):
    """The frames of -f's argument: comma-separated frames and first..last ranges (both ends included)."""
    frames = []
    for part in text.split(","):
        if ".." in part:
            first, last = (_frame(p, start, end) for p in part.split("..", 1))
            frames.extend(range(first, last + 1))
        elif part:
            frames.append(_frame(part, start, end))
    return frames


def requested_frames(argv, start, end):
    """The sorted frames the command line's -f options render, or None where that is not all it renders.

    None: it renders an animation (-a), or asks for no frames (a render from a script, the UI), or its
    frames cannot be read; then the caller draws the scene's whole frame range.
    """
    arguments = list(argv)
    if SCRIPT_ARGUMENTS in arguments:
        arguments = arguments[:arguments.index(SCRIPT_ARGUMENTS)]
    if any(a in ANIMATION_OPTIONS for a in arguments):
        return None
    frames = set()
    for index, argument in enumerate(arguments[:-1]):
        if argument in FRAME_OPTIONS:
            try:
                frames.update(frames_of_list(arguments[index + 1], start, end))
            except ValueError:
                return None
    return sorted(frames) or None

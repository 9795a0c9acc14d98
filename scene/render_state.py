"""Whether Blender is rendering, and whether the add-on is drawing: flags every update path reads.

They live here, below the handlers, the live updates and the renderers that
all read them, so that none of those imports another for a flag.
"""

import bpy


class RenderState:
    render_running = False  # Blender renders (set by the render handlers)
    prerendering = False  # a batch render's frames are being drawn ahead
    updating = False  # the add-on is updating reflections: its own writes are no edits
    rendering_with_reflections = False  # Render Animation / Render Image with Reflections is running
    started_frame = None  # the frame Blender's last render started at
    stale_animation = ""  # what the last animation render in the UI showed instead of each frame's reflections
    render_frame = None  # the frame a batch render renders now (between its render_pre and render_post)
    draw_at_render_pre = False  # a -f frame's render draws its frame at its render_pre (scene/handlers.py)
    persistent_data_off = ""  # the scene whose Persistent Data this render turned off, to turn on at its end


STATE = RenderState()


def render_running():
    """Whether Blender is rendering (other than the engine fallback's own renders)."""
    return STATE.render_running or bpy.app.is_job_running("RENDER")


"""Which renderer draws a glass set's tiles, and the note the user sees about it.

scene/draw.py asks two things here:

- engine_needed(), first: whether the gpu module cannot draw (or
  CGR_FORCE_ENGINE_FALLBACK=1 / RUNTIME.force_engine_fallback asks for the
  engine); then render_without_gpu() renders the planned set camera by
  camera with the scene's render engine (render/engine_fallback.py).
- draw_atlas(), for the GPU: the FAST draw mode (render/atlas_renderer.py),
  or VIEWPORT (render/viewport_renderer.py) when a 3D Viewport is open;
  without one, VIEWPORT falls back to FAST.

Each leaves a one-line note in the set's GlassStats (empty when nothing is
worth saying), which the panel shows and the operators report as a warning.

The engine fallback takes seconds per camera, so live updates use it on
frame changes only, never on the throttled viewport-edit updates (see
scene/live.py), and it is refused while Blender renders (a render started
from inside another render crashes Blender).
"""

import numpy as np

from ..render import atlas_renderer, engine_fallback, scene_batches, viewport_renderer
from ..render.gpu_context import GPUUnavailable, ensure_gpu
from .errors import GlassError
from .glass_objects import facet_camera_names
from .render_state import render_running
from .runtime import RUNTIME


def engine_forced():
    return engine_fallback.forced() or RUNTIME.force_engine_fallback


def engine_needed():
    """Whether reflections must be rendered by the render engine (no GPU drawing here)."""
    if engine_forced():
        return True
    if RUNTIME.gpu_fallback:
        return True
    try:
        ensure_gpu()
    except GPUUnavailable:
        RUNTIME.gpu_fallback = True
        return True
    return False


def engine_name(scene):
    return engine_fallback.engine_label(engine_fallback.engine_for(scene))


def set_note(names, note):
    for name in names:
        RUNTIME.stats_for(name).note = note


def add_note(names, note):
    """note after what the named glass's note already says this update."""
    for name in names:
        stats = RUNTIME.stats_for(name)
        if note not in stats.note:
            stats.note = f"{stats.note}; {note}" if stats.note else note


def notes(names):
    """The distinct notes of the named glass, in order: what the operators report as warnings."""
    found = []
    for name in names:
        stats = RUNTIME.stats.get(name)
        if stats is not None and stats.note and stats.note not in found:
            found.append(stats.note)
    return found


def _hidden_names(scene, members):
    return [m.name for m in members] + sorted(facet_camera_names(scene))


def check_engine_allowed():
    """Raise GlassError where the engine cannot render reflections now (inside a render)."""
    if render_running():
        raise GlassError(
            "No GPU here, and reflections cannot be rendered with the render engine while Blender renders: "
            "render with `--command curved_glass render`, or bake the reflections first")


def render_without_gpu(planned, members, image_name, scene, depsgraph, exact_shown_flat=False):
    """Without GPU drawing: (pixels, timings) of a planned glass set, each camera rendered with the engine.

    exact_shown_flat: the set's curvature is Exact, whose search needs the GPU: the note says it is shown flat.
    """
    draw = [g for g, view in enumerate(planned.views) if view is not None and planned.visible[g]]
    engine = engine_fallback.engine_for(scene)
    try:
        pixels, timings = engine_fallback.render_atlas(
            planned.width, planned.height, [planned.views[g] for g in draw], scene, depsgraph.view_layer.name,
            _hidden_names(scene, members), scene_batches.world_color(scene), engine)
    except engine_fallback.EngineRenderError as error:
        raise GlassError(f"No GPU drawing here, and rendering the reflections failed: {error}") from None
    previous = RUNTIME.previous.get(image_name)
    if previous is not None and previous[0].shape[:2] == (planned.height, planned.width):
        # Groups not rendered (culled) keep what they showed before.
        for group, t in enumerate(planned.tiles):
            if group not in draw:
                pixels[t.y:t.y + t.height, t.x:t.x + t.width] = previous[0][t.y:t.y + t.height, t.x:t.x + t.width]
    # No view keys: once a GPU draws again, it redraws every group.
    RUNTIME.previous[image_name] = (pixels.copy(), {})
    label = engine_fallback.engine_label(engine)
    reason = "Engine fallback forced" if engine_forced() else "No GPU"
    flat = "; Exact needs GPU drawing, panes shown flat" if exact_shown_flat else ""
    set_note([m.name for m in members], f"{reason}: reflections rendered with {label}, {len(draw)} cameras, slow{flat}")
    return np.ascontiguousarray(pixels), timings


def draw_atlas(members, settings, scene, width, height, views, items, lighting, background, pool, with_depth=False,
               regions=None, sky=None):
    """Draw the TileViews with the GPU in the set's draw mode; returns (pixels, timings).

    regions: per view, the part of its tile to draw (None: all of it), in the Fast draw mode; the Viewport
    draw mode draws whole tiles.
    """
    names = [m.name for m in members]
    note = ""
    if settings.draw_mode == "VIEWPORT":
        target = viewport_renderer.find_view3d(scene)
        if target is not None:
            pixels, timings = viewport_renderer.render_atlas(width, height, views, scene, target,
                                                             _hidden_names(scene, members),
                                                             settings.viewport_shading, background, pool)
            said = []
            if settings.projection == "PAPER":
                said.append("Viewport draw mode with the Paper projection: objects behind the glass can show")
            if settings.exact:  # helper 31: a copy of the surroundings per pane, and nothing said
                said.append("Exact in the Viewport draw mode: the viewport's drawing keeps no depth, so the "
                            "surroundings are reflected as if far away (near objects show once per pane); the "
                            "Fast draw mode draws Exact as renders do")
            if timings.extra.get("shading_not_offered"):
                said.append(f"The 3D Viewport offers no {settings.viewport_shading.title()} shading with this "
                            f"render engine: drawn with its {target.space.shading.type.title()} shading")
            set_note(names, "; ".join(said))
            return pixels, timings
        note = "Viewport draw mode needs an open 3D Viewport (there is none here): drawn with Fast"
    pixels, timings = atlas_renderer.render_atlas(width, height, views, items, lighting, background, pool,
                                                  with_depth=with_depth, supersampling=settings.pane_supersampling,
                                                  cycles_filtering=settings.cycles_filtering, regions=regions,
                                                  sky=sky)
    set_note(names, note)
    return pixels, timings

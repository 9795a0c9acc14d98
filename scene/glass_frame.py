"""One update's results for one glass set, between drawing (scene/draw.py) and writing (scene/upload.py)."""

from dataclasses import dataclass

import numpy as np

from ..core.correction import CorrectionStats


@dataclass
class GlassFrame:
    """Everything apply_frame writes into Blender for one glass set."""

    image_name: str
    members: list  # object names
    pixels: np.ndarray  # (H, W, 4) float32 atlas
    loop_uv: dict  # obj name -> (loops, 2) float32
    cameras: list  # (group, VirtualCamera, drawn Tile)
    timings: object  # render.atlas_renderer.RenderTimings
    facet_count: int
    group_count: int
    culled: dict
    correction: object = None  # core.correction.CorrectionStats or None
    member_facets: list = None  # facets of each member, as members
    eye: object = None  # the core.eye.Eye it was drawn for
    interpolation: str = "Linear"  # how the material samples the image (SetViews.interpolation)


def frame_of(planned, members, image_name, pixels, timings, eye):
    """The GlassFrame of a planned set (scene.views.SetViews) and its drawn atlas.

    Its correction is the planning's (Follow Curve's rays), or Exact's casts where timings.extra holds them.
    """
    placed = [(g, v.camera, v.tile) for g, v in enumerate(planned.views) if v is not None]
    extra = timings.extra
    correction = (CorrectionStats(rays=extra["cast"], recast=extra["recast"], missed=extra["cast_missed"],
                                  extra={"ms": extra["cast_ms"]}) if "cast" in extra else planned.correction)
    return GlassFrame(image_name, [m.name for m in members], np.ascontiguousarray(pixels), planned.loop_uv, placed,
                      timings, planned.facet_count, len(planned.views), planned.culled, correction,
                      [len(mv.facets) for mv in planned.members], eye, planned.interpolation)

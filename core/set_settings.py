"""The settings of one glass set for one update, read once and passed down.

Every decision that depends on a setting is made from this object, in one
place: the curvature mode, for example, is `settings.corrected`, not a
comparison with "VERTEX" wherever it matters.
"""

from dataclasses import dataclass

NONE, VERTEX, PIXEL = "NONE", "VERTEX", "PIXEL"
CORRECTION_MODES = (NONE, VERTEX, PIXEL)
MAX_MARGIN = 8.0  # the Margin setting's largest value
# An orthographic view sees the glass along parallel rays: each pane's own frustum is then a
# narrow tube, not a cone that already spreads with the eye's rays, and what the curve reflects
# fans out of it further (measured on the bench's convex panel: it needs about four times the
# widening a perspective view 3 m away does).
PARALLEL_MARGIN_SCALE = 4.0


@dataclass(frozen=True)
class SetSettings:
    projection: str = "WINDOW"  # WINDOW or PAPER
    correction: str = NONE  # the curvature mode
    correction_margin: float = 2.0
    draw_mode: str = "FAST"  # FAST or VIEWPORT
    viewport_shading: str = "SOLID"
    culling: bool = True  # skip panes not seen
    lod: bool = True  # detail follows size on screen
    dirty: bool = True  # redraw only what changed
    exact_casts: bool = True  # Exact casts the rays no pane image answers (not while the viewer's view moves)
    supersampling: int = 1  # samples per pane texel along each axis: the set's Render or Viewport anti-aliasing
    # 8-bit sRGB textures drawn as Cycles filters them (between their encoded values): for a Cycles render.
    cycles_filtering: bool = False
    # For a render: what its view layer and visibility show (scene/visibility.py), not what the viewport shows.
    in_render: bool = False

    @property
    def pane_scale(self):
        """Texels of Exact's pane images, and of the glass's image it searches, per texel of the planned atlas.

        Exact spends its anti-aliasing samples on resolution first (2 x 2 of the samples): its search casts
        one ray per texel of the glass's image, which the renderer's pixels then filter, so a finer image
        carries the rays' detail where more samples per pane texel would not. Fast draw mode only, as the
        anti-aliasing.
        """
        return 2 if self.exact and self.draw_mode == "FAST" and self.supersampling >= 2 else 1

    @property
    def pane_supersampling(self):
        """Samples per pane texel along each axis: the anti-aliasing left after pane_scale."""
        return max(1, self.supersampling // self.pane_scale)

    @property
    def corrected(self):
        """Whether corner rays follow the curve (Follow Curve)."""
        return self.correction == VERTEX

    @property
    def exact(self):
        """Whether each pixel searches the panes' depth for its own reflection (Exact)."""
        return self.correction == PIXEL

    @property
    def reads_corner_normals(self):
        return self.corrected or self.exact

    @property
    def widens(self):
        """Whether reflection frusta grow to hold what the curve reflects."""
        return (self.corrected or self.exact) and self.correction_margin > 0.0

    def frustum_margin(self, parallel):
        """How far a pane's frustum may widen for an eye (core.eye.Eye.parallel: an orthographic view)."""
        if parallel:
            return min(self.correction_margin * PARALLEL_MARGIN_SCALE, MAX_MARGIN)
        return self.correction_margin

    @property
    def tracks_changes(self):
        # What the Viewport draw mode shows (its shading options) is not change-tracked.
        return self.dirty and self.draw_mode != "VIEWPORT"

    def with_overrides(self, **values):
        """A copy with the given fields replaced; None keeps a field."""
        kept = {key: value for key, value in values.items() if value is not None}
        return type(self)(**{**self.__dict__, **kept})

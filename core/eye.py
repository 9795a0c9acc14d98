"""The eye reflections are drawn for: where it is, how it sees, and where that came from.

A mirror shows different things from different places, so every update is
planned for one Eye, worked out once and passed down: the scene camera's
(every render), or the 3D Viewport a person navigates (scene/viewer.py).

An orthographic view has no eye point: its rays are parallel. It is drawn for
a distant perspective eye on the view's axis (distant_eye), far enough that
its rays differ from parallel by less than PARALLEL_TOLERANCE_DEG over the
view; every reflection camera then stays an ordinary perspective camera.
That eye stands at its distance behind the glass it looks at (Eye.reaching),
not behind the view's own origin, so that views on the same axis, wherever
along it, draw the same reflections, as parallel rays do.
"""

from dataclasses import dataclass, replace

import numpy as np

from .mirror import mirror_point
from .projection import rigid_inverse

CAMERA = "CAMERA"
VIEWPORT = "VIEWPORT"
PARALLEL_TOLERANCE_DEG = 0.05
# What the distant eye of an orthographic view may be at most, in view widths:
# far past that, float32 positions on the GPU lose more than they gain.
MAX_DISTANCE_FACTOR = 5000.0
# Reflection cameras see at least this far (scene units), and beyond it as far as the scene reaches
# (reflection_far), in powers of two: a scene that moves a little keeps its cameras and its panes. Rays
# that meet nothing end there too, their end points standing for their directions, so it is far past
# most scenes: twice the Clip End of a new camera and of a 3D Viewport (1,000 m), as they saw before.
# In metres: a scene whose Unit Scale is not 1 (a millimetre file) sees as far in its own units (min_far).
MIN_FAR = 2000.0


def metres_per_unit(unit_scale):
    """Blender's Unit Scale as metres per scene unit; 1 where it is not a positive finite number."""
    scale = float(unit_scale)
    return scale if np.isfinite(scale) and scale > 0.0 else 1.0


def min_far(unit_scale):
    """MIN_FAR in the units of a scene whose one unit is unit_scale metres (Blender's Unit Scale)."""
    return MIN_FAR / metres_per_unit(unit_scale)


def reflection_far(mirrored_eyes, low, high, minimum=MIN_FAR):
    """How far reflection cameras at mirrored_eyes (N, 3) must see to reach every point of the box (low, high).

    The largest distance from one of them to a corner of the box, up to a power of two, and at least
    minimum. The scene camera's Clip End plays no part: a render clips only what the camera sees directly,
    never its reflections.
    """
    eyes = np.asarray(mirrored_eyes, dtype=np.float64).reshape(-1, 3)
    eyes = eyes[np.isfinite(eyes).all(axis=1)]
    if low is None or high is None or not len(eyes):
        return minimum
    corners = np.array(np.meshgrid(*zip(low, high), indexing="ij"), dtype=np.float64).reshape(3, -1).T
    reach = float(np.max(np.linalg.norm(corners[None] - eyes[:, None], axis=2)))
    if not np.isfinite(reach) or reach <= minimum:
        return minimum
    return float(2.0 ** np.ceil(np.log2(reach)))


@dataclass(frozen=True)
class Eye:
    location: np.ndarray  # (3,) world space
    view_projection: np.ndarray  # 4x4 world to clip space, for culling and level of detail
    screen: tuple  # (width, height) in pixels of what the view projection maps to
    far: float  # how far reflection cameras see
    source: str  # CAMERA or VIEWPORT
    label: str  # what the panel says, e.g. "Scene camera 'Camera'"
    parallel: bool = False  # an orthographic view, drawn for a distant eye
    backwards: tuple = None  # a parallel eye's: the unit vector from the view towards its distant eye
    distance: float = 0.0  # and how far behind what it looks at the distant eye stands (distant_eye)

    def reaching(self, low, high, planes):
        """This eye, its reflection cameras seeing the box (low, high) from across each of planes (reflection_far).

        planes: (point, normal) of every pane's plane; one without a normal (glass scaled flat) mirrors nothing.
        A parallel eye is moved along its axis to its distance behind the panes' centre (see the module).
        """
        eye = self
        centre = np.mean([point for point, _normal in planes], axis=0) if planes else None
        if self.parallel and self.backwards is not None and centre is not None and is_finite(centre):
            axis = np.asarray(self.backwards, dtype=np.float64)
            foot = self.location + axis * float((centre - self.location) @ axis)  # the axis's point by the panes
            eye = replace(self, location=foot + axis * self.distance)
        mirrored = [mirror_point(eye.location, point, normal) for point, normal in planes
                    if np.isfinite(normal).all() and np.any(normal)]
        far = reflection_far(mirrored, low, high, minimum=eye.far)  # never less than the eye's far
        return eye if far == eye.far else replace(eye, far=far)

    @property
    def key(self):
        """Bytes that differ whenever the reflections would."""
        return (self.source, np.asarray(self.location, dtype=np.float64).tobytes(),
                np.asarray(self.view_projection, dtype=np.float64).tobytes(), tuple(self.screen), self.far)


def is_finite(location):
    return bool(np.isfinite(np.asarray(location, dtype=np.float64)).all())


def distant_eye(view_to_world, view_width, tolerance_deg=PARALLEL_TOLERANCE_DEG):
    """The perspective eye that stands in for an orthographic view.

    view_to_world: the view's camera-to-world matrix (looking along its -Z).
    view_width: the world width the view shows. Rays from an eye at distance
    D reach the view's edge at an angle of atan(width / 2D) from its axis, so
    D = width / (2 tan(tolerance)).
    """
    matrix = np.asarray(view_to_world, dtype=np.float64)
    width = max(float(view_width), 1e-6)
    distance = min(width / (2.0 * np.tan(np.radians(tolerance_deg))), width * MAX_DISTANCE_FACTOR)
    return matrix[:3, 3] + view_backwards(matrix) * distance, distance


def view_backwards(view_to_world):
    """The unit vector from a view towards its eye (its camera's +Z)."""
    matrix = np.asarray(view_to_world, dtype=np.float64)
    return matrix[:3, 2] / np.linalg.norm(matrix[:3, 2])


def orient_towards(normal, centre, eye):
    """normal, flipped when needed so that it points to the eye's side of the plane.

    Glass is two-sided: which way a pane's faces are wound says nothing about
    which side it is seen from.
    """
    normal = np.asarray(normal, dtype=np.float64)
    return -normal if float((np.asarray(eye, dtype=np.float64) - centre) @ normal) < 0.0 else normal


@dataclass(frozen=True)
class ViewState:
    """What a 3D Viewport's eye is, as plain values read from its region (scene/viewer.py)."""

    view_matrix: tuple  # 4x4 world to view, rows
    window_matrix: tuple  # 4x4 view to clip, rows
    width: int  # the region's size in pixels
    height: int
    perspective: bool  # False: orthographic
    in_camera_view: bool  # looking through the scene camera
    label: str  # which viewport, in words

    @property
    def key(self):
        return (self.view_matrix, self.window_matrix, self.width, self.height, self.in_camera_view)


def view_eye(state, far=MIN_FAR):
    """The Eye of a viewport's ViewState: its reflection cameras see far (min_far), or past a distant eye
    (reaching)."""
    view = np.array(state.view_matrix, dtype=np.float64)
    window = np.array(state.window_matrix, dtype=np.float64)
    to_world = rigid_inverse(view)  # a viewport's view matrix is a rotation and a translation
    backwards, distance = None, 0.0
    if state.perspective:
        location, parallel, label = to_world[:3, 3], False, state.label
    else:
        # An orthographic projection maps the view's width w to 2 clip units: window[0, 0] = 2 / w.
        width = 2.0 / abs(window[0, 0]) if window[0, 0] else 1.0
        location, distance = distant_eye(to_world, width)
        parallel, label = True, f"{state.label}, orthographic (drawn for a distant eye)"
        backwards = tuple(view_backwards(to_world))
        far = max(far, distance * 2.0)
    return Eye(location=np.array(location), view_projection=window @ view,
               screen=(max(1, int(state.width)), max(1, int(state.height))), far=far, source=VIEWPORT,
               label=label, parallel=parallel, backwards=backwards, distance=distance)

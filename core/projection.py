"""Virtual cameras for facets, in the two projections the add-on offers.

Conventions are Blender's: a camera looks along its local -Z with local +Y up,
and image coordinates run from (0, 0) at the bottom left to (1, 1) at the top
right of the tile.

WINDOW (the default)
    The projection plane *is* the facet plane. The camera sits at the mirrored
    eye E', looks straight at the plane, and its off-axis frustum is exactly the
    facet's rectangle. This is the paper's eq.(2) with V_o and R taken from the
    facet itself: V_o is the rectangle's centre and R's third column is the
    facet normal, so V_e is an affine function of the point on the facet. Linear
    interpolation of the texture coordinates across the facet is then exact,
    no texel falls outside the facet, and the near plane lies on the facet
    plane, which clips everything behind the glass for free.

PAPER (as published)
    The camera at E' looks at the gaze point V_o (the facet centre) with its up
    vector kept parallel to world +Z; R is the paper's eq.(7) rebuilt for Z-up.
    Texture coordinates come from eq.(2): V_e = R^T (V_p - V_o), normalised by
    the frustum's half extent. The projection plane is not parallel to the
    facet, so linearly interpolated coordinates are only exact at the vertices.
"""

from dataclasses import dataclass, replace

import numpy as np

from .mirror import mirror_point

WORLD_UP = np.array((0.0, 0.0, 1.0))
# Eq.(7) is singular when the line of sight is parallel to the up axis (a
# horizontal facet such as a roof light seen from above). Then world +Y
# (north) is used as the up axis instead.
FALLBACK_UP = np.array((0.0, 1.0, 0.0))
SINGULAR_SINE = 1e-6


class DegenerateView(ValueError):
    """The facet shows no reflection: the eye lies in its plane, or the facet or the eye is not finite."""


def cross(a, b):
    """The cross product of two 3-vectors (numpy.cross costs 40 us a call, once per pane and update)."""
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def rigid_inverse(matrix):
    """The inverse of a 4x4 rotation (orthonormal axes) and translation: the transposed rotation.

    numpy's general inverse (LAPACK) took 70 us to 2.5 ms for one 4x4 matrix here, several times a pane.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    inverse = np.eye(4)
    inverse[:3, :3] = matrix[:3, :3].T
    inverse[:3, 3] = -(matrix[:3, :3].T @ matrix[:3, 3])
    return inverse


def affine_inverse(matrix):
    """The inverse of a 4x4 affine matrix (rotation, scale, shear and translation), by the 3x3 part's adjugate.

    None where that part is singular (a zero scale).
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    c0, c1, c2 = matrix[:3, 0], matrix[:3, 1], matrix[:3, 2]
    rows = np.array((cross(c1, c2), cross(c2, c0), cross(c0, c1)))
    determinant = float(rows[0] @ c0)
    if not abs(determinant) > 1e-300:
        return None
    inverse = np.eye(4)
    inverse[:3, :3] = rows / determinant
    inverse[:3, 3] = -(inverse[:3, :3] @ matrix[:3, 3])
    return inverse


@dataclass
class VirtualCamera:
    """A perspective camera; the frustum is given as tangents at unit depth."""

    matrix_world: np.ndarray  # 4x4, camera to world
    left: float
    right: float
    bottom: float
    top: float
    near: float
    far: float
    clip_plane: np.ndarray  # (a, b, c, d): keep world points with a x + b y + c z + d >= 0
    projection: str
    gaze_point: np.ndarray = None  # V_o, for the PAPER projection

    @property
    def location(self):
        return self.matrix_world[:3, 3]

    @property
    def rotation(self):
        return self.matrix_world[:3, :3]

    def view_matrix(self):
        return rigid_inverse(self.matrix_world)

    def projection_matrix(self):
        """OpenGL clip-space projection, as Blender's camera matrices use."""
        n, f = self.near, self.far
        l, r, b, t = self.left * n, self.right * n, self.bottom * n, self.top * n
        return np.array(
            (
                (2 * n / (r - l), 0.0, (r + l) / (r - l), 0.0),
                (0.0, 2 * n / (t - b), (t + b) / (t - b), 0.0),
                (0.0, 0.0, -(f + n) / (f - n), -2 * f * n / (f - n)),
                (0.0, 0.0, -1.0, 0.0),
            )
        )

    def project(self, points):
        """World points (N, 3) to image coordinates (N, 2) in [0, 1] inside the frustum."""
        local = (np.asarray(points, dtype=np.float64) - self.location) @ self.rotation
        depth = -local[:, 2]
        out = np.empty((len(local), 2))
        # (Written for small arrays too: a wall of many panels projects a few corners per panel.)
        if depth.all():
            np.divide(local[:, :2], depth[:, None], out=out)
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(local[:, :2], depth[:, None], out=out)
        out[:, 0] -= self.left
        out[:, 0] /= self.right - self.left
        out[:, 1] -= self.bottom
        out[:, 1] /= self.top - self.bottom
        return out


def _facing_side(eye, centre, normal):
    distance = float((np.asarray(eye, dtype=np.float64) - centre) @ normal)
    if abs(distance) < 1e-9:
        raise DegenerateView("the eye lies in the facet's plane")
    return distance


def _clip_plane_towards(eye_side_normal, centre):
    return np.append(eye_side_normal, -float(eye_side_normal @ centre))


def raster_extent(half_x, half_y, raster, inner=False):
    """Half extents of a frustum that holds (half_x, half_y) in a pixel raster.

    raster is (width, height, gutter) in pixels. Pixels stay square: the
    rectangle fills the inner raster (without the gutter) along its tighter
    axis, and the frustum grows to the raster's full size, so the gutter holds
    real content around the rectangle. inner: the extents of the inner raster
    alone (what the frustum shows beside its gutter).
    """
    if raster is None:
        return half_x, half_y
    width, height, gutter = raster
    inner_width, inner_height = max(width - 2 * gutter, 1), max(height - 2 * gutter, 1)
    texel = max(2.0 * half_x / inner_width, 2.0 * half_y / inner_height)
    if inner:
        return 0.5 * inner_width * texel, 0.5 * inner_height * texel
    return 0.5 * width * texel, 0.5 * height * texel


def window_camera(eye, facet, raster=None, far=1000.0):
    """The exact 'window' camera of a facet, seen from a real eye.

    raster (width, height, gutter) fits the frustum to a tile of that many
    pixels, with square pixels and a gutter of real reflection around it.
    """
    c, n = facet.centre, facet.normal
    distance = _facing_side(eye, c, n)
    side = np.sign(distance)
    virtual_eye = mirror_point(eye, c, n)
    z_axis = -side * n  # the camera looks along -Z, i.e. from E' through the facet
    y_axis = facet.axis_v
    x_axis = cross(y_axis, z_axis)
    matrix = np.eye(4)
    matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3] = x_axis, y_axis, z_axis, virtual_eye
    depth = abs(distance)
    centre_x = float((c - virtual_eye) @ x_axis) / depth
    centre_y = float((c - virtual_eye) @ y_axis) / depth
    half_x, half_y = raster_extent(facet.half_size[0] / depth, facet.half_size[1] / depth, raster)
    return VirtualCamera(
        matrix_world=matrix,
        left=centre_x - half_x,
        right=centre_x + half_x,
        bottom=centre_y - half_y,
        top=centre_y + half_y,
        near=depth,
        far=max(far, depth * 2.0),
        clip_plane=_clip_plane_towards(side * n, c),
        projection="WINDOW",
    )


def paper_rotation(k, up=WORLD_UP):
    """Eq.(7) for a Z-up world: R = (i, j, k) with i perpendicular to up.

    k is the unit normal of the projection plane, pointing from the gaze point
    back to the viewpoint (the camera's local +Z). Returns the 3x3 matrix whose
    columns are i, j, k. Falls back to FALLBACK_UP when k is parallel to up.
    """
    k = np.asarray(k, dtype=np.float64)
    k = k / np.linalg.norm(k)
    up = np.asarray(up, dtype=np.float64)
    i = cross(up, k)
    if np.linalg.norm(i) < SINGULAR_SINE:
        i = cross(FALLBACK_UP, k)
    i /= np.linalg.norm(i)
    j = cross(k, i)
    return np.column_stack((i, j, k))


def paper_rotation_y_up(k):
    """Eq.(7) exactly as printed in the paper (Y-up), for comparison."""
    kx, ky, kz = k
    a = 1.0 / np.sqrt(kx * kx + kz * kz)
    return np.array(
        (
            (a * kz, -a * kx * ky, kx),
            (0.0, a * (kx * kx + kz * kz), ky),
            (-a * kx, -a * ky * kz, kz),
        )
    )


def paper_view_coordinates(virtual_eye, gaze, rotation, points):
    """Eq.(1)-(2): V_e = R^T (V_p - V_o) for each point's ray from E'.

    V_p is where the line from the virtual eye through the point meets the
    projection plane through V_o perpendicular to k (R's third column).
    Returns (N, 2): alpha, beta.
    """
    points = np.asarray(points, dtype=np.float64)
    k = rotation[:, 2]
    rays = points - virtual_eye
    t = float((gaze - virtual_eye) @ k) / (rays @ k)
    projected = virtual_eye + rays * t[:, None]  # V_p
    view = (projected - gaze) @ rotation  # V_e = R^T (V_p - V_o)
    return view[:, :2]


def paper_camera(eye, facet, raster=None, far=1000.0, up=WORLD_UP):
    """The paper's camera: at E', looking at the facet centre, up along +Z."""
    c, n = facet.centre, facet.normal
    distance = _facing_side(eye, c, n)
    side = np.sign(distance)
    virtual_eye = mirror_point(eye, c, n)
    to_eye = virtual_eye - c
    gaze_distance = float(np.linalg.norm(to_eye))
    rotation = paper_rotation(to_eye / gaze_distance, up)
    corners = facet.corners()
    alpha_beta = paper_view_coordinates(virtual_eye, c, rotation, corners)
    half_alpha, half_beta = raster_extent(
        float(np.max(np.abs(alpha_beta[:, 0]))), float(np.max(np.abs(alpha_beta[:, 1]))), raster
    )
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = virtual_eye
    # The nearest facet corner bounds the near plane; what lies between E'
    # and the glass is removed by the clip plane instead.
    corner_depth = float(np.min((virtual_eye - corners) @ rotation[:, 2]))
    return VirtualCamera(
        matrix_world=matrix,
        left=-half_alpha / gaze_distance,
        right=half_alpha / gaze_distance,
        bottom=-half_beta / gaze_distance,
        top=half_beta / gaze_distance,
        near=max(corner_depth * 0.5, 1e-4),
        far=max(far, gaze_distance * 2.0),
        clip_plane=_clip_plane_towards(side * n, c),
        projection="PAPER",
        gaze_point=np.array(c, dtype=np.float64),
    )


def paper_uv(camera, points):
    """Texture coordinates by eq.(2), normalised by the frustum half extent."""
    gaze_distance = float(np.linalg.norm(camera.location - camera.gaze_point))
    alpha_beta = paper_view_coordinates(camera.location, camera.gaze_point, camera.rotation, points)
    half_alpha = camera.right * gaze_distance
    half_beta = camera.top * gaze_distance
    return np.stack((alpha_beta[:, 0] / half_alpha, alpha_beta[:, 1] / half_beta), axis=1) * 0.5 + 0.5


def facet_camera(projection, eye, facet, raster=None, far=1000.0):
    if not all(np.isfinite(v).all() for v in (eye, facet.centre, facet.normal, facet.axis_u, facet.axis_v,
                                              facet.half_size)):
        raise DegenerateView("the facet or the eye is not finite")
    if projection == "PAPER":
        camera = paper_camera(eye, facet, raster, far)
    else:
        camera = window_camera(eye, facet, raster, far)
    # Glass scaled flat or moved to infinity fits a facet of NaN: a camera
    # made from it would draw anywhere in the atlas, over other tiles.
    frustum = (camera.left, camera.right, camera.bottom, camera.top, camera.near, camera.far)
    if not (np.isfinite(camera.matrix_world).all() and np.isfinite(frustum).all()
            and np.isfinite(camera.clip_plane).all()):
        raise DegenerateView("the facet or the eye is not finite")
    return camera


def fit_to_tile(camera, tile, gutter):
    """A pane camera whose frustum (the widened pane exactly) is grown by the tile's gutter, pixels left unsquare.

    Square pixels (raster_extent) would shrink the whole tile's
    resolution when a tall pane widens sideways; the Exact search and Follow
    Curve's corners read the image through its projection whatever the pixel
    shape, so the tile keeps every texel along both axes.
    """
    grow_x = (camera.right - camera.left) * gutter / max(tile.width - 2 * gutter, 1)
    grow_y = (camera.top - camera.bottom) * gutter / max(tile.height - 2 * gutter, 1)
    return replace(camera, left=camera.left - grow_x, right=camera.right + grow_x,
                   bottom=camera.bottom - grow_y, top=camera.top + grow_y)


def blender_camera_settings(camera, width, height):
    """Camera data values that make Blender render exactly this frustum.

    width x height is the render resolution (pixel aspect 1). Blender's shift
    is measured in units of the fitted sensor side, which is the wider one.
    """
    span_x = camera.right - camera.left
    span_y = camera.top - camera.bottom
    sensor = 36.0
    if width >= height:
        fit, span = "HORIZONTAL", span_x
    else:
        fit, span = "VERTICAL", span_y
    return {
        "type": "PERSP",
        "sensor_fit": fit,
        "sensor_width": sensor,
        "sensor_height": sensor,
        "lens": sensor / span,
        "shift_x": 0.5 * (camera.left + camera.right) / span,
        "shift_y": 0.5 * (camera.bottom + camera.top) / span,
        "clip_start": camera.near,
        "clip_end": camera.far,
    }

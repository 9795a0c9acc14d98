"""Planning an update: which facets share a camera, which are seen, which changed.

- coplanar_groups: facets (of one object or many) whose planes agree within an
  angle and a distance share one virtual camera and one tile.
- group_facet: the plane and rectangle a group's camera frames.
- visible_on_screen: back-facing, off-screen and sub-pixel facets are culled.
- lod_raster: the texel budget follows the facet's size on screen.
- boxes_in_frustum: which objects a reflection camera can see, for dirty tracking.
"""

import numpy as np

from .facets import Facet


def plane_agrees(a, b, angle_deg, distance):
    """Whether facet b lies in facet a's plane, within the tolerances."""
    cos = float(np.clip(a.normal @ b.normal, -1.0, 1.0))
    if np.degrees(np.arccos(cos)) > angle_deg:
        return False
    return abs(float((b.centre - a.centre) @ a.normal)) <= distance


def coplanar_groups(facet_list, angle_deg=0.5, distance=0.005):
    """Group index per facet; the first facet of a group is its reference.

    Facets are taken in order and each joins the first group whose reference
    plane it agrees with, so the result is deterministic even for panels
    that sit right on a tolerance boundary: it depends only on the order.
    """
    references = []
    groups = []
    for facet in facet_list:
        for index, reference in enumerate(references):
            if plane_agrees(reference, facet, angle_deg, distance):
                groups.append(index)
                break
        else:
            references.append(facet)
            groups.append(len(references) - 1)
    return np.array(groups, dtype=np.int64)


def group_facet(members):
    """One Facet framing every member's rectangle, in the first member's plane."""
    reference = members[0]
    if len(members) == 1:
        return reference
    n, u, v = reference.normal, reference.axis_u, reference.axis_v
    # Each member's corners are centre +-hu +-hv: along u (and v) they reach
    # centre.u +- (|hu.u| + |hv.u|). Done on arrays, for walls of many panels.
    centres = np.array([m.centre for m in members]) - reference.centre
    hu = np.array([m.axis_u for m in members]) * np.array([m.half_size[0] for m in members])[:, None]
    hv = np.array([m.axis_v for m in members]) * np.array([m.half_size[1] for m in members])[:, None]
    reach_u = np.abs(hu @ u) + np.abs(hv @ u)
    reach_v = np.abs(hu @ v) + np.abs(hv @ v)
    cu, cv = centres @ u, centres @ v
    low_u, high_u = (cu - reach_u).min(), (cu + reach_u).max()
    low_v, high_v = (cv - reach_v).min(), (cv + reach_v).max()
    mid_u, mid_v = 0.5 * (high_u + low_u), 0.5 * (high_v + low_v)
    half = np.array((0.5 * (high_u - low_u), 0.5 * (high_v - low_v)))
    faces = np.concatenate([m.faces for m in members])
    return Facet(reference.centre + mid_u * u + mid_v * v, n, u, v, half, faces)


def _clip_coordinates(view_projection, points):
    m = np.asarray(view_projection, dtype=np.float64)
    return points @ m[:, :3].T + m[:, 3]


def visible_on_screen(facet, eye, view_projection, width, height, min_pixels=1.0):
    """(visible, reason, pixels on screen) for a facet seen by the scene camera."""
    if float((np.asarray(eye) - facet.centre) @ facet.normal) <= 0.0:
        return False, "back-facing", 0.0
    clip = _clip_coordinates(view_projection, facet.corners())
    w = clip[:, 3]
    # Entirely outside one of the six clip planes: off screen.
    xyz = clip[:, :3]
    if (xyz > w[:, None]).all(axis=0).any() or (xyz < -w[:, None]).all(axis=0).any():
        return False, "off-screen", 0.0
    if (w <= 0).all():
        return False, "off-screen", 0.0
    if (w <= 0).any():
        return True, "", float(max(width, height))  # crosses the eye plane: large on screen
    px = (clip[:, :2] / w[:, None] + 1.0) * 0.5 * np.array((width, height))
    x, y = px[:, 0], px[:, 1]
    following = np.arange(1, len(x) + 1) % len(x)  # each corner's next, as np.roll(-1)
    area = 0.5 * abs(float(np.dot(x, y[following]) - np.dot(y, x[following])))
    if area < min_pixels:
        return False, "sub-pixel", float(np.sqrt(area))
    extent = float(max(np.ptp(np.clip(x, 0, width)), np.ptp(np.clip(y, 0, height))))
    return True, "", extent


def visible_on_screen_many(facets, eye, view_projection, width, height, min_pixels=1.0, two_sided=False):
    """visible_on_screen for many facets at once: (visible (N,), reasons [N], pixels (N,)).

    The same tests in the same order, on arrays, for walls of many panels.
    two_sided: a pane faces whichever side the eye is on (glass), so only a
    pane seen exactly edge-on counts as back-facing, whatever its winding.
    """
    count = len(facets)
    if count == 0:
        return np.zeros(0, dtype=bool), [], np.zeros(0)
    centres = np.array([f.centre for f in facets], dtype=np.float64)
    normals = np.array([f.normal for f in facets], dtype=np.float64)
    hu = np.array([f.axis_u * f.half_size[0] for f in facets], dtype=np.float64)[:, None, :]
    hv = np.array([f.axis_v * f.half_size[1] for f in facets], dtype=np.float64)[:, None, :]
    signs = np.array(((-1, -1), (1, -1), (1, 1), (-1, 1)), dtype=np.float64)  # Facet.corners' order
    corners = centres[:, None, :] + signs[None, :, :1] * hu + signs[None, :, 1:] * hv  # (N, 4, 3)
    facing = np.einsum("nk,nk->n", np.asarray(eye, dtype=np.float64) - centres, normals)
    back = (np.abs(facing) if two_sided else facing) <= 0.0
    m = np.asarray(view_projection, dtype=np.float64)
    clip = corners @ m[:, :3].T + m[:, 3]  # (N, 4, 4)
    w = clip[..., 3]
    xyz = clip[..., :3]
    off = ((xyz > w[..., None]).all(axis=1).any(axis=1) | (xyz < -w[..., None]).all(axis=1).any(axis=1)
           | (w <= 0).all(axis=1))
    crosses = (w <= 0).any(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        px = (clip[..., :2] / w[..., None] + 1.0) * 0.5 * np.array((width, height))
    x, y = px[..., 0], px[..., 1]
    area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - y * np.roll(x, -1, axis=1), axis=1))
    extent = np.maximum(np.ptp(np.clip(x, 0, width), axis=1), np.ptp(np.clip(y, 0, height), axis=1))
    sub = area < min_pixels
    visible = np.ones(count, dtype=bool)
    pixels = extent.astype(np.float64)
    reasons = [""] * count
    for index in range(count):
        if back[index]:
            visible[index], pixels[index], reasons[index] = False, 0.0, "back-facing"
        elif off[index]:
            visible[index], pixels[index], reasons[index] = False, 0.0, "off-screen"
        elif crosses[index]:
            pixels[index] = float(max(width, height))  # crosses the eye plane: large on screen
        elif sub[index]:
            visible[index], pixels[index], reasons[index] = False, float(np.sqrt(area[index])), "sub-pixel"
    return visible, reasons, pixels


def lod_raster(tile_width, tile_height, screen_pixels, gutter, oversample=2.0, minimum=8):
    """A raster inside the tile sized to the facet's extent on screen.

    Steps are powers of two of the full tile, so small camera moves do not
    change the texel budget (and the UVs) every frame.
    """
    inner = max(tile_width, tile_height) - 2 * gutter
    wanted = max(minimum, screen_pixels * oversample)
    scale = 1.0
    while scale > 1.0 / 64 and inner * scale / 2.0 >= wanted:
        scale /= 2.0
    w = max(2 * gutter + 1, int(round((tile_width - 2 * gutter) * scale)) + 2 * gutter)
    h = max(2 * gutter + 1, int(round((tile_height - 2 * gutter) * scale)) + 2 * gutter)
    return min(w, tile_width), min(h, tile_height)


def frustum_planes(camera):
    """Inward planes (a, b, c, d) of a VirtualCamera's frustum, near plane included."""
    m = camera.projection_matrix() @ camera.view_matrix()
    rows = [m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2], m[3] - m[2]]
    return np.array(rows)


def boxes_in_frustum(planes, boxes):
    """For (N, 8, 3) world boxes, whether each may be seen inside the planes."""
    if len(boxes) == 0:
        return np.zeros(0, dtype=bool)
    homogeneous = np.concatenate((boxes, np.ones(boxes.shape[:2] + (1,))), axis=2)
    distances = np.einsum("nkc,pc->npk", homogeneous, planes)  # (N, planes, 8)
    outside_one = (distances < 0).all(axis=2).any(axis=1)
    return ~outside_one

"""The pure part of planning one glass set's update: corners, groups, cameras, coordinates.

scene/views.py reads the set's glass and settings into plain arrays and
values, and calls these; nothing here touches Blender.

- corner_groups / group_spans: which group's camera each face corner looks through.
- points_per_group: the reflected points each group's camera should hold (Follow Curve).
- group_sights: how each group's members are seen (culling, level of detail), all groups at once.
- plan_group_view: one group's camera for the eye, after culling, level of detail and widening.
- loop_coordinates: every corner's texture coordinate in the atlas.
"""

from dataclasses import dataclass

import numpy as np

from . import atlas, correction, exact, memo, pane_fit, planning, projection
from .eye import orient_towards
from .mirror import mirror_point


def corner_groups(facet_index, loop_face, groups):
    """The group of each corner of one glass; -1 for faces too degenerate for a facet."""
    loop_facet = facet_index[loop_face]
    return np.where(loop_facet >= 0, groups[np.maximum(loop_facet, 0)], -1)


def group_spans(loop_groups):
    """(order, [(group, start, end)]): the corners sorted by group, and each group's run of them."""
    order = np.argsort(loop_groups, kind="stable")
    sorted_groups = loop_groups[order]
    if not len(order):
        return order, []
    starts = np.flatnonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]])
    ends = np.r_[starts[1:], len(order)].astype(int)
    return order, [(int(sorted_groups[a]), int(a), int(e)) for a, e in zip(starts, ends) if sorted_groups[a] >= 0]


def points_per_group(loop_groups, reflected, group_count):
    """The reflected points each group's camera should show, or None where no glass is corrected.

    loop_groups: the group of each member's corners, member by member;
    reflected: (points, valid) per member, or None for members not corrected.
    """
    kept_groups, kept_points = [], []
    for loop_group, found in zip(loop_groups, reflected):
        if found is None:
            continue
        points, valid = found
        valid = valid & (loop_group >= 0)
        kept_groups.append(loop_group[valid])
        kept_points.append(points[valid])
    out = [None] * group_count
    if not kept_groups:
        return out
    groups, points = np.concatenate(kept_groups), np.concatenate(kept_points)
    # One sort, not a pass over every corner per group: a set of many panes plans this every update.
    order = np.argsort(groups, kind="stable")
    groups, points = groups[order], points[order]
    starts = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1]]) if len(groups) else np.zeros(0, dtype=int)
    for start, end in zip(starts, np.r_[starts[1:], len(groups)].astype(int)):
        out[int(groups[start])] = points[start:end]
    return out


@dataclass
class GroupView:
    """One group's plan for this update."""

    view: object  # atlas.TileView, None when the group shows nothing (degenerate, or no glass)
    visible: bool  # drawn this update (False: culled, keeps its last pixels)
    culled_reason: str = ""
    widened: bool = False


@dataclass
class GroupSight:
    """How a group's members are seen: any of them on screen, the largest one's extent, why none is."""

    seen: bool
    extent: float  # pixels along the largest member's longest side on screen
    reason: str = ""  # the first member's reason when none is seen


def group_sights(grouped, eye):
    """The GroupSight of every group (None for groups without members), from one test of all their members.

    grouped: the member facets of each group. One call over every member of
    the set: a call per group cost 0.14 ms, 9 ms an update at 64 facets.
    """
    members = [f for group in grouped for f in group]
    shown, reasons, pixels = planning.visible_on_screen_many(members, eye.location, eye.view_projection,
                                                             *eye.screen, two_sided=True)
    sights, start = [], 0
    for group in grouped:
        end = start + len(group)
        if end == start:
            sights.append(None)
            continue
        seen = bool(shown[start:end].any())
        sights.append(GroupSight(seen, float(pixels[start:end].max()), "" if seen else reasons[start]))
        start = end
    return sights


# Exact's fit, remembered while the eye and the glass stand still (most frames of an animation).
cached_fitted_facet = memo.Memo(pane_fit.fitted_facet, size=4096)


def plan_group_view(facet, members, tile, eye, settings, points=None, sight=None, hits=True):
    """The camera of one group of coplanar facets for the eye.

    facet: the group's core Facet (None: the group has no glass now);
    members: the facets in the group, for culling; tile: its full atlas Tile;
    eye: core.eye.Eye; settings: core.set_settings.SetSettings; points: the
    reflected points it should hold, or None; hits: whether those are where
    the rays meet the scene (else where they leave it: Exact with no rays
    cast); sight: the group's GroupSight where the caller has it
    (group_sights), else it is worked out from members.
    Glass is two-sided: the pane is turned to face the eye first, so a pane
    wound either way, seen from either side, gets the same camera.
    """
    if facet is None:
        return GroupView(None, False)
    facet = oriented(facet, eye.location)
    seen, extent, reason = True, float(max(tile.width, tile.height)), ""
    if settings.culling or settings.lod:
        sight = group_sights([members], eye)[0] if sight is None else sight
        seen, extent, reason = sight.seen, sight.extent, sight.reason
    raster_w, raster_h = tile.width, tile.height
    if settings.lod and seen:
        raster_w, raster_h = planning.lod_raster(tile.width, tile.height, extent, atlas.GUTTER)
    drawn = atlas.Tile(tile.x, tile.y, raster_w, raster_h)
    widened = False
    if points is not None and settings.widens:
        # The frustum grows to hold what the curve reflects, within the margin
        # (Exact: remembered while the eye and the glass stand still).
        virtual_eye = mirror_point(eye.location, facet.centre, facet.normal)
        # What the square-texel camera shows anyway needs no widening: kept square, its texels are
        # those of the glass's image under Exact (core.exact.pane_window).
        shown = np.array(projection.raster_extent(*facet.half_size, drawn.raster(), inner=True))
        margin = settings.frustum_margin(eye.parallel)
        if settings.exact:
            full = np.array(projection.raster_extent(*facet.half_size, drawn.raster()))
            facet, widened = cached_fitted_facet(facet, virtual_eye, points, margin, shown, full, not hits)
        else:
            facet, widened = correction.widened_facet(facet, virtual_eye, points, margin, shown)
    try:
        if widened:
            # A widened pane keeps every texel of its tile along both axes (pixels not square): square
            # ones would grow the frustum along the other axis as well, spreading the tile over what
            # no corner or pixel reads (an orthographic view's panes grew seven times taller).
            cam = projection.fit_to_tile(projection.facet_camera(settings.projection, eye.location, facet, None,
                                                            eye.far), drawn, atlas.GUTTER)
        else:
            cam = projection.facet_camera(settings.projection, eye.location, facet, drawn.raster(), eye.far)
    except projection.DegenerateView:
        return GroupView(None, False, "edge-on")
    visible = seen or not settings.culling
    return GroupView(atlas.TileView(drawn, cam), visible, "" if visible else reason, widened)


# At this many texels per screen pixel or more, the glass's image is sampled at its nearest
# texel: the renderer's pixel samples then average the texels each pixel covers, where EEVEE's
# mipmaps (linear filtering) would blur across the tiles' gutters into the next pane (measured:
# EEVEE 26.5 dB linear, 32.6 dB nearest, Cycles 34.0 either way, on the convex panel at 16 panes).
NEAREST_DENSITY = 1.5


def image_interpolation(facets, tiles, eye):
    """How the material samples the glass's image: "Closest" where every pane is minified on screen, else "Linear".

    facets: each group's Facet, tiles: the Tile each is drawn at (None for
    groups that show nothing); eye: core.eye.Eye. A pane's density is its
    tile's long side over its rectangle's longest side on screen, in pixels.
    A pane partly behind the eye counts as magnified.
    """
    placed = [(f, t) for f, t in zip(facets, tiles) if f is not None and t is not None]
    if not placed:
        return "Linear"
    corners = np.array([f.corners() for f, _t in placed])
    clip = np.concatenate((corners, np.ones(corners.shape[:2] + (1,))), axis=2) @ np.asarray(eye.view_projection).T
    if (clip[..., 3] <= 1e-9).any():
        return "Linear"
    screen = clip[..., :2] / clip[..., 3:4] * (0.5 * np.asarray(eye.screen, dtype=np.float64))
    extent = np.max(np.linalg.norm(screen[:, :, None] - screen[:, None, :], axis=3), axis=(1, 2))
    texels = np.array([max(t.width, t.height) for _f, t in placed], dtype=np.float64)
    return "Closest" if (texels >= NEAREST_DENSITY * extent).all() else "Linear"


def oriented(facet, eye):
    """The facet with its normal on the eye's side (its rectangle axes kept right-handed)."""
    normal = orient_towards(facet.normal, facet.centre, eye)
    if normal is facet.normal or np.array_equal(normal, facet.normal):
        return facet
    return type(facet)(**{**facet.__dict__, "normal": normal, "axis_u": -facet.axis_u})


def rectangle_loop_coordinates(positions, order, spans, facets, views, layout):
    """Exact's atlas coordinate of every corner, (corners, 2) float32: each group's corners onto its rectangle.

    facets: the groups' Facets as the glass gives them (not turned to the eye),
    so the coordinates stay put while the eye moves.
    """
    uv = np.zeros((len(positions), 2), dtype=np.float64)
    for group, start, end in spans:
        if views[group] is None or facets[group] is None:
            continue
        picked = order[start:end]
        tile_uv = exact.rectangle_coordinates(facets[group], views[group].tile, positions[picked], atlas.GUTTER)
        uv[picked] = layout.to_atlas_uv(group, tile_uv)
    return np.nan_to_num(uv, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)


def loop_coordinates(positions, order, spans, views, layout, reflected=None):
    """The atlas texture coordinate of every corner, (corners, 2) float32, and how many stayed flat.

    The corners of all members are projected group by group, all of a
    group's at once, so a wall of many panels sharing one camera costs one
    projection. reflected: (points, valid) for every corner under Follow
    Curve, else None.
    """
    uv = np.zeros((len(positions), 2), dtype=np.float64)
    kept_flat_count = 0
    for group, start, end in spans:
        if views[group] is None:
            continue
        picked = order[start:end]
        camera = views[group].camera
        image_uv = camera.project(positions[picked])
        if reflected is not None:
            points, valid = reflected
            image_uv, kept_flat = correction.corrected_coordinates(camera, points[picked], image_uv, valid[picked])
            kept_flat_count += int((kept_flat & valid[picked]).sum())
        uv[picked] = layout.to_atlas_uv(group, image_uv)
    return np.nan_to_num(uv, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32), kept_flat_count

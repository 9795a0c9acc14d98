"""The Exact curvature's image: what render/exact_pass.py draws, gathered from a planned set.

The pane images are drawn with their depth in alpha. The glass's own
triangles, at their texture coordinates, with their world positions and
smooth normals (the members' corners, as the planning read them), make the
surface image, kept while the glass and its tiles stay as they are (its
normals padded into the gutters beside the glass); one flat quad per tile
then runs the search. Each group's row of pane data (core.exact's layout)
is the search's per-pane input, kept while the pane's camera stands still.
"""

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import atlas, exact, padding
from ..render import exact_pass, exact_surface
from . import exact_casts, exact_changes


def _bounds(corners):
    """(min, max) of the finite points among the (N, 3) arrays, or (None, None)."""
    if not corners:
        return None, None
    every = np.concatenate(corners)
    every = every[np.isfinite(every).all(axis=1)]
    return (every.min(axis=0), every.max(axis=0)) if len(every) else (None, None)


def drawn_bounds(items):
    """World bounds (min, max) of the drawn items (render.scene_batches.DrawItem), or (None, None)."""
    return _bounds([item.bounds for item in items])


def scene_bounds(depsgraph, skip):
    """World bounds (min, max) of everything a pane can reflect (skip: names left out), or (None, None)."""
    corners = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME"}:
            continue
        original = obj.original if obj.original else obj
        if original.name in skip:
            continue
        box = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        corners.append(box @ matrix[:3, :3].T + matrix[:3, 3])
    return _bounds(corners)


def depth_into_alpha(pixels, timings, views):
    """Where the drawing kept no depth (the Viewport draw mode), the drawn views' alpha gets SKY_DEPTH.

    Every ray then reads its vanishing point: a reflection of the surroundings at infinity.
    """
    if timings.extra.pop("depth_in_alpha", False):
        return pixels
    for view in views:
        t = view.tile
        pixels[t.y:t.y + t.height, t.x:t.x + t.width, 3] = exact.SKY_DEPTH
    return pixels


def pane_taus(pixels, views, groups):
    """tau of each of the groups: the mean distance from its pane to what its tile (of views) shows."""
    return {g: exact.mean_distance(pixels[views[g].tile.y:views[g].tile.y + views[g].tile.height,
                                          views[g].tile.x:views[g].tile.x + views[g].tile.width, 3],
                                   views[g].camera.near)
            for g in groups}


# tau, which only spreads the search's samples, is rounded to a step of this factor: a pane then
# keeps its row while what it shows moves a little (the falling apple), and the search keeps the
# texels whose rays read nothing that changed (render/exact_pass.py), the same texels a search
# from scratch finds.
TAU_STEP = 2.0 ** 0.25


def rounded_tau(tau):
    """tau rounded to a power of TAU_STEP (within 9 % of it); not finite or not positive: as it is."""
    if not (np.isfinite(tau) and tau > 0.0):
        return tau
    return float(TAU_STEP ** round(np.log(tau) / np.log(TAU_STEP)))


def pane_rows(panes, taus, known=None):
    """The rows of the groups in taus; returns ((groups, DATA_WIDTH, 4) float32 (zeros elsewhere), kept).

    A row is the group's camera, tile and mean depth (tau). panes: the pane
    images' scene.draw.PaneViews. known: {group: (camera key, row)} of
    earlier updates, brought up to date here: a pane whose camera and tile
    stand still keeps its row, with only its tau new (rounded_tau) if that
    changed (the falling apple moves no camera). kept: the groups whose
    rows are the ones known before.
    """
    known = {} if known is None else known
    rows, kept = [None] * len(panes.views), set()
    for group, mean in taus.items():
        tau = rounded_tau(mean)
        view = panes.views[group]
        cam = view.camera
        key = (cam.matrix_world.tobytes(), cam.left, cam.right, cam.bottom, cam.top, cam.near, view.tile,
               panes.width, panes.height)
        entry = known.get(group)
        if entry is not None and entry[0] == key and entry[1][3, 3] == np.float32(tau):
            kept.add(group)
        else:
            row = (exact.pane_row(cam, view.tile, panes.width, panes.height, tau) if entry is None or entry[0] != key
                   else entry[1].copy())
            row[3, 3] = tau
            entry = known[group] = (key, row)
        rows[group] = entry[1]
    return exact.data_pixels(rows), kept


def glass_triangles(planned):
    """(uv, pos, nor, indices) of every member's triangles whose corners all belong to a drawn pane."""
    parts, offset = [], 0
    groups_of = planned.member_loop_groups or []
    drawn = np.array([v is not None for v in planned.views] + [False], dtype=bool)
    for mv, loop_groups in zip(planned.members, groups_of):
        uv = planned.loop_uv.get(mv.obj_name)
        glass = mv.glass
        if uv is None or glass.loop_normals is None or not len(glass.loop_tris):
            continue
        tris = glass.loop_tris.reshape(-1, 3).astype(np.int64)
        tri_groups = loop_groups[tris]
        keep = (tri_groups >= 0).all(axis=1) & drawn[tri_groups].all(axis=1)
        parts.append((uv, glass.loop_positions, glass.loop_normals, tris[keep] + offset))
        offset += len(uv)
    if not parts:
        return (np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                np.zeros((0, 3), np.int32))
    return tuple(np.concatenate([p[k] for p in parts]).astype(np.float32 if k < 3 else np.int32) for k in range(4))


class TileQuads(NamedTuple):
    """Every drawn group's tile whole, its corners' points on its pane's plane (where no glass lies)."""

    uv: np.ndarray  # (Q, 4, 2) atlas coordinates
    pos: np.ndarray  # (Q, 4, 3)
    nor: np.ndarray  # (Q, 3) the pane's normal
    group: np.ndarray  # (Q,)

    def of(self, groups):
        """(uv, pos, nor, group, indices) of the groups' quads, as render.exact_pass.search_image draws them."""
        pick = np.isin(self.group, np.fromiter(groups, dtype=np.int64, count=len(groups)))
        count = int(pick.sum())
        indices = ((np.arange(count) * 4)[:, None] + np.array((0, 1, 2, 0, 2, 3))).reshape(-1, 3)
        return (self.uv[pick].reshape(-1, 2), self.pos[pick].reshape(-1, 3),
                np.repeat(self.nor[pick], 4, axis=0), np.repeat(self.group[pick], 4).astype(np.float32),
                indices.astype(np.int32))


def padded_surface(planned, panes, pool):
    """The glass's Surface at the panes' scale, its normals padded into each tile beside the glass (core.padding)."""
    surface = exact_surface.surface_image(panes.width, panes.height, glass_triangles(planned), pool)
    pad = padding.padding_map(surface.points[..., 3] > 0.5, [v.tile for v in panes.views if v is not None])
    return exact_surface.with_normals(surface, padding.padded(surface.normals, pad))


def tile_quads(planned):
    """The TileQuads of the set's drawn groups: they depend on its glass and tiles only."""
    uv, pos, nor, group = [], [], [], []
    corners = np.array(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    for g, (view, facet) in enumerate(zip(planned.views, planned.group_facets)):
        if view is None or facet is None:
            continue
        t = view.tile
        pos.append(exact.rectangle_points(facet, t, corners, atlas.GUTTER))
        uv.append(np.column_stack(((t.x + corners[:, 0] * t.width) / planned.width,
                                   (t.y + corners[:, 1] * t.height) / planned.height)))
        nor.append(np.asarray(facet.normal, dtype=np.float64))
        group.append(g)
    return TileQuads(np.array(uv, dtype=np.float32).reshape(-1, 4, 2),
                     np.array(pos, dtype=np.float32).reshape(-1, 4, 3),
                     np.array(nor, dtype=np.float32).reshape(-1, 3), np.array(group, dtype=np.int64))


@dataclass
class ExactState:
    """What an Exact update keeps for the next: its image, what it was drawn for, and its unseen texels."""

    pixels: np.ndarray  # the glass's image at the panes' scale
    key: tuple  # (glass, layout): the surface image is kept while it holds
    surface: object  # render.exact_surface.Surface
    unseen: np.ndarray  # (H, W) bool: the texels whose rays were cast
    cast_key: object  # CastScene.scene_key the casts saw
    casts: object = None  # core.cast_rays.TexelCasts of the unseen texels
    quads: TileQuads = None  # of the glass and tiles of key
    rows: dict = None  # pane_rows' known rows
    searched: np.ndarray = None  # the search's own image (H, W, 4): alpha 0 where unseen, no casts
    eye_key: object = None  # the eye and world colour it was searched for
    boxes: dict = None  # exact_changes.drawn_rects' ray boxes, for that eye


def exact_pixels(planned, panes, atlas_pixels, eye, background, pool, timings, redrawn, earlier=None, cast=None,
                 earlier_atlas=None, sky=None):
    """The set's image under Exact: the search's colour at every texel of the glass; returns (pixels, ExactState).

    panes: the scene.draw.PaneViews atlas_pixels holds (the pane images, at their scale). The glass's image
    is searched at that scale too, texel for pane texel, and is returned at it: the material reads it through
    the same texture coordinates, and a renderer's pixel, filtering the finer image, averages the rays over
    it (averaged down to planned's size first, R = 200 cm and 80 cm lost 2.5 dB at 16 and 64 facets).
    redrawn: the groups whose pane images were drawn this update. earlier:
    the ExactState the last update returned (None: none), and earlier_atlas
    the pane images it searched. The surface image (position and normal per
    texel) is drawn again only when the glass or its tiles changed. A
    texel's search depends only on the glass, the eye, its pane's row and
    the pane image's texels its ray reads: while the glass is unchanged only
    the redrawn groups are searched again, and of them only the texels whose
    rays read what changed (render/exact_pass.py). cast: the CastScene the
    rays the search flags unseen are cast into (None: nothing is cast).
    timings.extra["search_ms"] holds the pass's time, with the casts, which
    counts as drawing. sky: the world's core.sky.Sky, what rays that meet nothing show (None: background).
    """
    start = time.perf_counter()
    glass_key = tuple(mv.glass.key for mv in planned.members)
    key = (glass_key, (atlas_pixels.shape, planned.drawn_tiles))
    same_glass = earlier is not None and None not in glass_key and earlier.key == key
    surface = earlier.surface if same_glass else padded_surface(planned, panes, pool)
    quads = earlier.quads if same_glass else tile_quads(planned)
    known_rows = earlier.rows if same_glass else {}
    # With no search to build on (an update that failed after taking it), every pane is searched.
    groups = (set(redrawn) if same_glass and earlier.searched is not None
              else {g for g, v in enumerate(planned.views) if v is not None})
    eye_key = (np.asarray(eye.location, dtype=np.float64).tobytes(), tuple(float(c) for c in background[:3]),
               sky.key if sky is not None else None)
    rows, kept_rows = pane_rows(panes, pane_taus(atlas_pixels, panes.views, groups), known_rows)
    reusable = (same_glass and earlier.searched is not None and earlier.eye_key == eye_key
                and earlier_atlas is not None and earlier_atlas.shape == atlas_pixels.shape)
    boxes = earlier.boxes if reusable and earlier.boxes is not None else {}
    search = (exact_changes.changed_rects(atlas_pixels, earlier_atlas, panes.views, groups, kept_rows) if reusable
              else {g: exact_pass.EVERYWHERE for g in groups})
    drawn = exact_changes.drawn_rects(search, boxes, rows, surface, quads, panes.views, eye.location)
    search = {g: rect for g, rect in search.items() if g in drawn}
    rewritten = np.zeros(0, dtype=np.int64)  # flat indices of the texels whose search result changed; None: all
    if same_glass:
        pixels, unseen, searched = earlier.pixels, earlier.unseen, earlier.searched
    if search or not same_glass:
        scissors = None if all(rect == exact_pass.EVERYWHERE for rect in search.values()) else drawn
        out = exact_pass.search_image(atlas_pixels, rows, quads.of(search), surface, eye.location, background,
                                      pool, search, scissors, sky=sky)
        if not same_glass or searched is None:
            pixels, unseen, searched = out.copy(), out[..., 3] < 0.5, out
            pixels[..., 3] = 1.0
            rewritten = None
        else:
            # The last search's image is this update's to change: taken from the earlier state first, so
            # that an update that fails after this point leaves nothing to keep a search from.
            earlier.searched = None
            pixels, unseen = pixels.copy(), unseen.copy()
            parts = []
            for x, y, w, h in drawn.values():
                window = (slice(y, y + h), slice(x, x + w))
                found = exact_pass.kept_over(out[window], searched[window])
                changed = exact_changes.texels_differ(found, searched[window])
                searched[window] = found
                pixels[window][changed] = found[changed]
                unseen[window][changed] = found[changed][:, 3] < 0.5
                pixels[window][changed, 3] = 1.0
                lines, columns = np.nonzero(changed)
                parts.append((lines + y) * panes.width + columns + x)
            rewritten = np.sort(np.concatenate(parts)) if parts else rewritten
    anything_rewritten = rewritten is None or len(rewritten) > 0
    cast_key, casts = (earlier.cast_key, earlier.casts) if earlier is not None else (None, None)
    if cast is None and anything_rewritten:
        cast_key, casts = None, None  # searched again and not cast: the next update with casts casts them all
    any_unseen = cast is not None and bool(unseen.any())
    if any_unseen and (cast_key != cast.scene_key or anything_rewritten):
        # A cast ray may meet what no pane's frustum holds: with anything changed, every unseen texel
        # is looked at again (its cast kept where nothing it could meet changed).
        casts, written = exact_casts.cast_unseen(unseen, surface, eye, background, cast, pool, timings, casts,
                                                 (np.asarray(eye.location, dtype=np.float64).tobytes(),
                                                  float(eye.far), key if None not in glass_key else object()),
                                                 searched, rewritten, sky)  # key: glass read afresh keeps no cast
        if len(written.texels):
            pixels = pixels.copy() if earlier is not None and pixels is earlier.pixels else pixels
            written.write(pixels)
    if cast is not None:
        cast_key = cast.scene_key
        if "cast" not in timings.extra:  # nothing looked at this update: the counts of the casts kept
            timings.extra.update(cast=len(casts.texels) if casts is not None and any_unseen else 0, recast=0,
                                 cast_ms=0.0, cast_missed=int((~casts.hits.hit).sum()) if casts is not None else 0)
    elapsed = (time.perf_counter() - start) * 1000.0
    timings.extra["search_ms"] = elapsed
    timings.draw_ms += elapsed
    state = ExactState(pixels, key, surface, unseen, cast_key, casts, quads, known_rows, searched, eye_key, boxes)
    return pixels, state

"""Exact's cast rays: the colour met by the rays of the glass's texels that no pane image shows.

The search (render/exact_pass.py) flags the texels whose reflected rays it
could not follow in their pane's image (core.exact.search's unseen). Their
rays are cast into the scene's triangles (core.ray_scene) and the hits drawn
as the panes draw surfaces (render/hit_colours.py). A cast is kept, with its
colour, while nothing it could meet changed (core.cast_rays.kept_casts), so
an update while the apple falls casts only the rays across the apple.
"""

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..core import cast_rays, cutout
from ..core import sky as core_sky
from ..core.correction import reflect_rays, segment_bounds
from ..core.ray_scene import RayHits
from ..render import hit_colours
from .image_alpha import image_alpha

# The cut-outs one cast ray passes through at most (a row of trees): one cut away past them shows the world.
MAX_CUTOUT_LAYERS = 4


@dataclass
class CastScene:
    """What Exact's cast rays read: the scene's triangles and how the panes draw it."""

    ray_scene: object  # core.ray_scene.RayScene whose targets keep their surfaces (the frusta's rays' too)
    items: list  # render.scene_batches.DrawItem of everything drawn
    lighting: object  # render.scene_batches.Lighting
    scene_key: object  # differs whenever anything drawn, or its lighting, changed
    shade_key: object  # differs whenever a look or the lighting changed
    cycles_filtering: bool = False  # textures filtered as a Cycles render filters them (SetSettings)


def _items_by_target(items):
    """{(object name, occurrence): DrawItem}, as core.ray_scene.RayTarget keys name the instances."""
    out, counts = {}, {}
    for item in items:
        occurrence = counts.get(item.owner, 0)
        counts[item.owner] = occurrence + 1
        out[(item.owner, occurrence)] = item
    return out


def _hit_looks(scene, hits, items, rays):
    """(world normals, texture coordinates, look index (-1: none), looks) of the hits of rays (indices), in order.

    looks: the render.surface_looks.SurfaceLooks the indices name.
    """
    count = len(rays)
    normals, uv, which, looks = np.zeros((count, 3)), np.zeros((count, 2)), np.full(count, -1), []
    targets = hits.target[rays]
    by_key = _items_by_target(items)
    for t in np.unique(targets[targets >= 0]):
        target, mine = scene.targets[t], targets == t
        item = by_key.get(target.key)
        attributes = (cast_rays.hit_attributes(target.surface, target.triangles, target.matrix,
                                               hits.triangle[rays[mine]], hits.points[rays[mine]])
                      if target.surface is not None else None)
        if attributes is None or item is None:
            continue
        normals[mine], uv[mine], slots = attributes
        which[mine] = len(looks) + np.minimum(slots, len(item.looks) - 1)
        looks.extend(item.looks)
    return normals, uv, which, looks


def _past_cutouts(scene, items, directions, hits, far):
    """hits, each ray that met a cut-out where its image cuts it away cast on from there (as the panes do not
    draw it there). directions: (R, 3) of hits' rays."""
    if not any(look.cutout and look.image is not None for item in items for look in item.looks):
        return hits
    rays = np.flatnonzero(hits.hit)  # the rays whose last hit is to be looked at
    for layer in range(MAX_CUTOUT_LAYERS + 1):
        _normals, uv, which, looks = _hit_looks(scene, hits, items, rays)
        through = np.zeros(len(rays), dtype=bool)
        for index, look in enumerate(looks):
            mine = which == index
            if look.cutout and look.image is not None and mine.any():
                through[mine] = cutout.cut_away(image_alpha(look.image), uv[mine], look.uv_transform,
                                                look.uv_rotation)
        rays = rays[through]
        if not len(rays):
            break
        if layer == MAX_CUTOUT_LAYERS:
            hits.hit[rays], hits.target[rays], hits.triangle[rays], hits.distance[rays] = False, -1, -1, far
            break
        onwards = scene.cast(hits.points[rays], directions[rays], far)
        hits.distance[rays] = np.where(onwards.hit, hits.distance[rays] + onwards.distance, far)
        for name in ("points", "hit", "target", "triangle"):
            getattr(hits, name)[rays] = getattr(onwards, name)
        rays = rays[onwards.hit]
    return hits


def _unclipped(looks):
    """The looks with no cut-out clipping: a hit past _past_cutouts is on what a cut-out draws, which the
    shader's own lookup (in single precision) might still clip near the edge, showing the clear colour."""
    return [dataclasses.replace(look, cutout=False) if look.cutout else look for look in looks]


def _carried(values, source):
    """values[source], a copy; source None: all of values, in order."""
    # take, not values[source]: numpy's fancy indexing of rows costs about four times more.
    return values.copy() if source is None else np.take(values, source, axis=0)


def _merged_hits(before, source, fresh_hits, fresh, states):
    """RayHits of every texel: before's at source (None: all of before's, in order), fresh_hits' at fresh.

    Kept hits' targets are renumbered as the targets are now (states: their target_states).
    """
    if before is None:
        return fresh_hits
    renumber = list(states) != list(before.states)
    merged = {}
    for name in ("points", "distance", "hit", "target", "triangle"):
        out = _carried(getattr(before.hits, name), source)
        if name == "target" and renumber:
            out = cast_rays.targets_now(before, states)[out]
        out[fresh] = getattr(fresh_hits, name)
        merged[name] = out
    return RayHits(**merged)


@dataclass
class CastPixels:
    """What cast_unseen writes: the colour at each of some texels (flat indices) of the glass's image."""

    texels: np.ndarray  # (K,) flat indices
    colours: np.ndarray  # (K, 3)

    def write(self, pixels):
        height, width = pixels.shape[:2]
        pixels.reshape(height * width, pixels.shape[2])[self.texels, :3] = self.colours


def cast_unseen(unseen, surface, eye, background, cast, pool, timings, before, ray_key, guesses, rewritten=None,
                sky=None):
    """The colour the reflected rays of the unseen texels (H, W) bool really meet; returns (TexelCasts, CastPixels).

    The rays are cast into the scene, their hits drawn as the panes draw
    surfaces. before: the TexelCasts of the last update (None: none); a
    texel's earlier cast and colour are kept while they hold (kept_casts,
    the shade key), and only the casts that changed are worked on: the
    rest is carried over as arrays. A ray that meets nothing shows the
    world: the sky along it (sky, a core.sky.Sky), else the background colour; one whose hit cannot be shaded (no surface kept for it)
    shows its guess (guesses: the search's image, (H, W, 4)). rewritten: the
    ascending flat indices of the texels whose pixels were set from the
    search this update (None: every texel's); pixels elsewhere still show
    what the last update wrote, so the CastPixels hold those texels and the
    casts that changed (None: every unseen texel). timings.extra gets "cast"
    (texels), "recast" (rays cast this update), "cast_missed" (rays that met
    nothing) and "cast_ms".
    """
    start = time.perf_counter()
    width = unseen.shape[1]
    flat, at = cast_rays.texel_list(unseen, before, ray_key, None if before is None else rewritten)
    count = len(flat)
    listed = at >= 0
    carry = before if listed.any() else None  # the rays and casts before's list had
    same_texels = carry is not None and count == len(before.texels) and bool(listed.all())
    source = None if same_texels else np.maximum(at, 0)  # where each texel's ray and cast are carried from
    if same_texels:
        origins, directions = before.origins, before.directions  # the same eye, glass and texels
    else:
        # The same eye and glass: a texel unseen before keeps its ray; only the others' are worked out.
        if carry is not None:
            origins, directions = _carried(carry.origins, source), _carried(carry.directions, source)
        else:
            origins, directions = np.empty((count, 3)), np.empty((count, 3))
        new = np.flatnonzero(at < 0)
        ys, xs = np.divmod(flat[new], width)
        origins[new] = surface.points[ys, xs, :3]
        directions[new], _valid = reflect_rays(eye.location, origins[new], surface.normals[ys, xs, :3])
    ray_scene = cast.ray_scene
    states = cast_rays.target_states(ray_scene.targets)
    kept = cast_rays.kept_casts(before, flat, ray_key, states, at)
    fresh = np.flatnonzero(kept < 0)
    same_shade = carry is not None and carry.shade_key == cast.shade_key
    if rewritten is None or before is None:
        rewrite = np.arange(count)
    else:
        position, listed = cast_rays.positions_in(flat, rewritten)
        rewrite = position[listed]
    if same_texels and same_shade and list(states) == list(before.states) and not len(fresh) and not len(rewrite):
        # Every cast holds and every pixel still shows it: nothing to cast, shade or write.
        timings.extra.update(cast=count, recast=0, cast_missed=int((~before.hits.hit).sum()),
                             cast_ms=(time.perf_counter() - start) * 1000.0)
        return dataclasses.replace(before, states=states), CastPixels(np.zeros(0, dtype=np.int64),
                                                                      np.zeros((0, 3), dtype=np.float32))
    fresh_hits = _past_cutouts(ray_scene, cast.items, directions[fresh],
                               ray_scene.cast(origins[fresh], directions[fresh], eye.far), eye.far)
    hits = _merged_hits(carry, source, fresh_hits, fresh, states)
    shade = fresh if same_shade else np.arange(count)
    colours = _carried(carry.colours, source) if same_shade else np.empty((count, 3), dtype=np.float32)
    # A miss shows the world.
    colours[shade] = (core_sky.colours(sky, directions[shade]) if sky is not None
                      else np.asarray(background[:3], dtype=np.float32))
    lit = shade[hits.hit[shade]]
    normals, uv, which, looks = _hit_looks(ray_scene, hits, cast.items, lit)
    drawn = which >= 0
    colours[lit[drawn]] = hit_colours.hit_colours(hits.points[lit[drawn]], normals[drawn], uv[drawn], which[drawn],
                                                  _unclipped(looks), cast.lighting, pool, cast.cycles_filtering,
                                                  directions[lit[drawn]], sky)
    colours[lit[~drawn]] = np.nan  # a hit with no surface to shade: the search's guess shows, whatever it is then
    write = np.union1d(rewrite, shade)
    shown = colours[write]
    guessed = np.isnan(shown[:, 0])
    ys, xs = np.divmod(flat[write[guessed]], width)
    shown[guessed] = guesses[ys, xs, :3]
    timings.extra.update(cast=count, recast=len(fresh), cast_missed=int((~hits.hit).sum()),
                         cast_ms=(time.perf_counter() - start) * 1000.0)
    bounds = None
    if carry is not None and carry.bounds is not None:
        # The kept rays' boxes carried over, the new ones' worked out: kept_casts tests them all next time.
        bounds = tuple(_carried(side, source) for side in carry.bounds)
        for side, part in zip(bounds, segment_bounds(origins[fresh], directions[fresh], hits.distance[fresh])):
            side[fresh] = part
    casts = cast_rays.TexelCasts(flat, origins, directions, hits, colours, ray_key, cast.shade_key, states, bounds)
    return casts, CastPixels(flat[write], shown)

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

from ..core import cast_rays
from ..core.correction import reflect_rays, segment_bounds
from ..core.ray_scene import RayHits
from ..render import hit_colours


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


def _hit_looks(scene, hits, items, wanted):
    """(world normals, texture coordinates, look index (-1: none), looks) of the wanted hits, from their triangles.

    looks: the render.scene_batches.SurfaceLooks the indices name.
    """
    count = len(hits.points)
    normals, uv, which, looks = np.zeros((count, 3)), np.zeros((count, 2)), np.full(count, -1), []
    by_key = _items_by_target(items)
    for t in np.unique(hits.target[wanted]):
        target, mine = scene.targets[t], wanted & (hits.target == t)
        item = by_key.get(target.key)
        attributes = (cast_rays.hit_attributes(target.surface, target.triangles, target.matrix, hits.triangle[mine],
                                               hits.points[mine]) if target.surface is not None else None)
        if attributes is None or item is None:
            continue
        normals[mine], uv[mine], slots = attributes
        which[mine] = len(looks) + np.minimum(slots, len(item.looks) - 1)
        looks.extend(item.looks)
    return normals, uv, which, looks


def _merged_hits(before, kept, fresh_hits, fresh, states):
    """RayHits of every texel: before's where kept (index >= 0), fresh_hits' in order where fresh.

    Kept hits' targets are renumbered as the targets are now (states: their target_states).
    """
    fields = ("points", "distance", "hit", "target", "triangle")
    merged = {}
    for name in fields:
        part = getattr(fresh_hits, name)
        out = np.empty((len(kept),) + part.shape[1:], dtype=part.dtype)
        out[fresh] = part
        if before is not None and (~fresh).any():
            old = getattr(before.hits, name)[kept[~fresh]]
            out[~fresh] = cast_rays.targets_now(before, states)[old] if name == "target" else old
        merged[name] = out
    return RayHits(**merged)


def cast_unseen(pixels, texels, surface, eye, background, cast, pool, timings, before, ray_key, guesses,
                rewritten=None):
    """Write, at the texels (H, W) bool, the colour their reflected rays really meet; returns the TexelCasts.

    The rays are cast into the scene, their hits drawn as the panes draw
    surfaces. before: the TexelCasts of the last update (None: none); a
    texel's earlier cast and colour are kept while they hold (kept_casts,
    the shade key). A ray that meets nothing shows the world's colour; one
    whose hit cannot be shaded (no surface kept for it) shows its guess
    (guesses: the search's image, (H, W, 4)). rewritten: the texels (H, W)
    bool whose pixels were set from the search this update; pixels elsewhere
    still show what the last update wrote, so only casts that changed are
    written there (None: every texel is written). timings.extra gets "cast"
    (texels), "recast" (rays cast this update), "cast_missed" (rays that met
    nothing) and "cast_ms".
    """
    start = time.perf_counter()
    ys, xs = np.nonzero(texels)
    flat = ys * texels.shape[1] + xs
    same_rays = before is not None and before.ray_key == ray_key and len(before.texels) > 0
    lookup = cast_rays.texel_lookup(before, flat) if same_rays else None
    # Both ascending: every texel found, and as many, is the same texels.
    same_texels = same_rays and len(flat) == len(before.texels) and bool(lookup[1].all())
    if same_texels:
        origins, directions = before.origins, before.directions  # the same eye, glass and texels
    else:
        # The same eye and glass: a texel unseen before keeps its ray; only the others' are worked out.
        at, found = lookup if same_rays else (None, np.zeros(len(ys), dtype=bool))
        origins, directions = np.empty((len(ys), 3)), np.empty((len(ys), 3))
        if found.any():
            origins[found], directions[found] = before.origins[at[found]], before.directions[at[found]]
        new = ~found
        origins[new] = surface.points[ys[new], xs[new], :3]
        directions[new], _valid = reflect_rays(eye.location, origins[new], surface.normals[ys[new], xs[new], :3])
    ray_scene = cast.ray_scene
    states = cast_rays.target_states(ray_scene.targets)
    kept = cast_rays.kept_casts(before, flat, ray_key, states, lookup)
    fresh = kept < 0
    same_shade = before is not None and before.shade_key == cast.shade_key
    rewrite = np.ones(len(ys), bool) if rewritten is None or before is None else rewritten[ys, xs]
    if same_texels and same_shade and list(states) == list(before.states) and not (fresh | rewrite).any():
        # Every cast holds and every pixel still shows it: nothing to cast, shade or write.
        timings.extra.update(cast=len(ys), recast=0, cast_missed=int((~before.hits.hit).sum()),
                             cast_ms=(time.perf_counter() - start) * 1000.0)
        return dataclasses.replace(before, states=states)
    hits = _merged_hits(before, kept, ray_scene.cast(origins[fresh], directions[fresh], eye.far), fresh, states)
    colours = np.tile(np.asarray(background[:3], dtype=np.float32), (len(ys), 1))
    shade = fresh.copy() if same_shade else np.ones(len(ys), bool)
    if (~shade).any():
        colours[~shade] = before.colours[kept[~shade]]
    normals, uv, which, looks = _hit_looks(ray_scene, hits, cast.items, shade & hits.hit)
    drawn = which >= 0
    colours[drawn] = hit_colours.hit_colours(hits.points[drawn], normals[drawn], uv[drawn], which[drawn], looks,
                                             cast.lighting, pool, cast.cycles_filtering)
    shown = ~shade | drawn | ~hits.hit
    write = rewrite | shade
    pixels[ys[shown & write], xs[shown & write], :3] = colours[shown & write]
    guessed = ~shown & write
    pixels[ys[guessed], xs[guessed], :3] = guesses[ys[guessed], xs[guessed], :3]
    timings.extra.update(cast=len(ys), recast=int(fresh.sum()), cast_missed=int((~hits.hit).sum()),
                         cast_ms=(time.perf_counter() - start) * 1000.0)
    bounds = None
    if before is not None and before.bounds is not None:
        # The kept rays' boxes carried over, the new ones' worked out: kept_casts tests them all next time.
        bounds = tuple(np.empty((len(ys), 3)) for _ in range(2))
        fresh_bounds = segment_bounds(origins[fresh], directions[fresh], hits.distance[fresh])
        for side, part in zip(bounds, fresh_bounds):
            side[fresh] = part
        for side, old in zip(bounds, before.bounds):
            side[~fresh] = old[kept[~fresh]]
    return cast_rays.TexelCasts(flat, origins, directions, hits, colours, ray_key, cast.shade_key, states, bounds)

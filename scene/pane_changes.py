"""Which panes of a glass set to draw again this update, and which part of each.

With change tracking, each drawable pane has a key: what it is drawn for
(the update's lights, world and drawing options; its camera, frustum and
tile size) and the state of every object its frustum holds. A pane whose key
is the last update's is not drawn. One whose objects alone changed (moved,
edited, came into or left its frustum) is drawn again only inside the
rectangle their old and new bounds cover in its tile (core.pane_regions):
the rest of its tile keeps the last update's texels, which drawing it all
would give again texel for texel. A pane whose anything else changed is
drawn whole.
"""

import numpy as np

from ..core import pane_regions, planning

# The key's parts before the objects' states: a change in any of them draws the pane whole.
FIXED_PARTS = 4


def item_state(item):
    """What an object contributes to a reflection, as comparable values; its world bounds' bytes last."""
    looks = tuple(look.key() for look in item.looks)
    # The bounds follow from the matrix and the mesh: they change no comparison, and give where it was.
    return (item.owner, np.asarray(item.matrix, dtype=np.float64).tobytes(), item.fingerprint, looks, item.alpha,
            np.asarray(item.bounds, dtype=np.float64).tobytes())


def state_bounds(state):
    """The (8, 3) world bounds an item_state holds."""
    return np.frombuffer(state[-1], dtype=np.float64).reshape(8, 3)


def view_keys(planned, items, states, global_key, tracking):
    """The change key of every drawable group's view (only with change tracking); states: each item's item_state."""
    if not tracking:
        return {}
    boxes = np.array([item.bounds for item in items]) if items else np.zeros((0, 8, 3))
    keys = {}
    for group, view in enumerate(planned.views):
        if view is None or not planned.visible[group]:
            continue
        seen = planning.boxes_in_frustum(planning.frustum_planes(view.camera), boxes)
        cam = view.camera
        keys[group] = (global_key, cam.matrix_world.tobytes(), (cam.left, cam.right, cam.bottom, cam.top, cam.near),
                       (view.tile.width, view.tile.height), tuple(s for s, inside in zip(states, seen) if inside))
    return keys


def changed_region(view, old_key, new_key):
    """The part of the view's tile to draw again for a pane whose key went from old_key to new_key.

    None: all of it. A rectangle of no area: nothing that changed lands in it.
    """
    if old_key is None or old_key[:FIXED_PARTS] != new_key[:FIXED_PARTS]:
        return None
    changed = set(old_key[FIXED_PARTS]) ^ set(new_key[FIXED_PARTS])
    cam = view.camera
    rect = pane_regions.covered_rect(cam.projection_matrix() @ cam.view_matrix(), view.tile,
                                     np.array([state_bounds(s) for s in changed]))
    return None if pane_regions.is_whole(rect, view.tile) else rect


def redraws(planned, panes, keys, known, tracking):
    """(groups to draw, {group: the part of its tile to draw}) for this update.

    panes: the scene.draw.PaneViews drawn; keys: view_keys of this update;
    known: the last update's keys ({group: key}), None where its pane images
    cannot be kept. Groups absent from the dict are drawn whole.
    """
    draw, regions = [], {}
    for group, view in enumerate(planned.views):
        if view is None or not planned.visible[group]:
            continue
        if not tracking or known is None:
            draw.append(group)
            continue
        old = known.get(group)
        if old == keys[group]:
            continue
        draw.append(group)
        region = changed_region(panes.views[group], old, keys[group])
        if region is not None:
            regions[group] = region
    return draw, regions


def keep_outside(pixels, earlier, views, regions):
    """Each region's tile in pixels (the pane images just drawn) gets earlier's texels outside the region.

    views: the TileViews drawn, by group.
    """
    for group, (x, y, w, h) in regions.items():
        t = views[group].tile
        fresh = pixels[y:y + h, x:x + w].copy()
        pixels[t.y:t.y + t.height, t.x:t.x + t.width] = earlier[t.y:t.y + t.height, t.x:t.x + t.width]
        pixels[y:y + h, x:x + w] = fresh
    return pixels

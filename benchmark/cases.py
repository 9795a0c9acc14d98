"""Scenes and timed reflection updates for the benchmark.

A timed update is one call of scene.update.update_glass for a frame of the
falling apple, measured around the call: it includes refitting the facets,
the virtual cameras and UVs, collecting the draw list (the "other" share) and
the draw, readback and upload the update reports itself. Evaluating the
animation for the frame (frame_set) is not part of it.
"""

import math
import resource
import statistics
import time

import bpy
import numpy as np

from .. import sample_scenes
from ..scene.glass_sets import set_members
from ..scene.update import update_glass
from ..scene.runtime import RUNTIME
from . import imaging

FURNITURE = ("Table", "Chair", "Shelf", "Picture Frame")


def fresh_file():
    """An empty file that renders with Cycles: the bench's scores are Cycles renders, and the add-on draws
    its reflections for the engine the scene names (Cycles filters 8-bit textures its own way)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.engine = "CYCLES"
    RUNTIME.reset()


def build_room(radius_cm, emission_only=False, segments=96, size=(320, 240), smooth=False, full=True, rows=1):
    """The paper's room in a fresh file; returns (scene, built dict).

    full: updates redraw every facet at full resolution (see set_update_options).
    """
    fresh_file()
    radius = float("inf") if radius_cm is None else radius_cm
    built = sample_scenes.build("paper_room", radius_cm=radius, emission_only=emission_only,
                                glass_segments=segments, glass_rows=rows)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    if smooth:
        glass = built["glass"]
        glass.data.polygons.foreach_set("use_smooth", [True] * len(glass.data.polygons))
        glass.data.update()
    set_update_options(scene, full)
    return scene, built


UPDATE_OPTIONS = ("use_dirty", "use_culling", "use_lod")


def set_update_options(scene, full):
    """full: every facet redrawn at full resolution each update (the paper's method).

    Otherwise the add-on's own defaults: redraw only what changed, skip unseen
    panes, detail following screen size. Returns the settings applied.
    """
    settings = scene.curved_glass
    applied = {}
    for name in UPDATE_OPTIONS:
        if hasattr(settings, name):
            if full:
                setattr(settings, name, False)
            else:
                settings.property_unset(name)
            applied[name] = bool(getattr(settings, name))
    return applied


def scene_polygons(scene):
    return sum(len(o.data.polygons) for o in scene.objects if o.type == "MESH")


def select_only(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def facetize(glass, facets, resolution, projection="WINDOW", bare=True):
    """Facetize the glass with the operator; returns the facet count.

    bare: Fresnel off and no transmission, so the glass shows the reflection
    alone, as the perfect mirror it is compared with.
    """
    select_only(glass)
    settings = glass.curved_glass
    if bare:
        settings.use_fresnel = False
        settings.tint = (0.0, 0.0, 0.0)
    result = bpy.ops.curved_glass.facetize(facets=int(facets), resolution=int(resolution), projection=projection)
    if result != {"FINISHED"}:
        raise RuntimeError(f"facetize({facets}, {resolution}) did not finish: {result}")
    return len(settings.facet_data)


def peak_rss_bytes():
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def summary(values):
    """median / min / max / n of a list of milliseconds."""
    values = [float(v) for v in values]
    return {"median": round(statistics.median(values), 3), "min": round(min(values), 3),
            "max": round(max(values), 3), "n": len(values)}


def time_updates(scene, glass, frames, warmup, after=None):
    """Update the reflections for warm-up frames, then time the next `frames` frames.

    Frames follow the falling apple from frame 1; the warm-up frames build the
    GPU batches and are reported apart (first_update_ms), never in the medians.
    after(stats), when given, runs after every update, warm-up included, untimed.
    """
    totals, draws, reads, uploads, others, rendered = [], [], [], [], [], []
    first = None
    for index in range(warmup + frames):
        frame = scene.frame_start + index
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        stats = update_glass(glass, scene, depsgraph)
        total = (time.perf_counter() - start) * 1000.0
        if after is not None:
            after(stats)
        if index == 0:
            first = total
        if index < warmup:
            continue
        totals.append(total)
        draws.append(stats.draw_ms)
        reads.append(stats.readback_ms)
        uploads.append(stats.upload_ms)
        others.append(max(total - stats.draw_ms - stats.readback_ms - stats.upload_ms, 0.0))
        rendered.append(stats.rendered)
    stats = RUNTIME.stats_for(glass.name)
    groups = int(getattr(stats, "groups", 0) or stats.facets)
    width, height = glass.curved_glass.atlas_size
    update = summary(totals)
    return {
        "update_ms": update,
        "draw_ms": summary(draws),
        "readback_ms": summary(reads),
        "upload_ms": summary(uploads),
        "other_ms": summary(others),
        "first_update_ms": round(first, 3),
        "fps": round(1000.0 / update["median"], 3),
        "frames": [scene.frame_start + i for i in range(warmup, warmup + frames)],
        "warmup_frames": warmup,
        "facets_rendered_per_frame": int(statistics.median(rendered)),
        # Of the whole glass set (several objects facetized together).
        "facets": int(sum(len(m.curved_glass.facet_data) for m in set_members(glass, scene))),
        # Coplanar facets may share one camera and tile: a group.
        "groups": groups,
        "update_options": {name: bool(getattr(scene.curved_glass, name)) for name in UPDATE_OPTIONS
                           if hasattr(scene.curved_glass, name)},
        "atlas_px": [int(width), int(height)],
        # The atlas image (RGBA float) and, on the GPU, the offscreen colour
        # (RGBA32F) and depth (32 bit) buffers of the same size.
        "texture_bytes": int(stats.texture_bytes),
        "gpu_buffer_bytes": int(width * height * (16 + 4)),
        "peak_rss_bytes": peak_rss_bytes(),
    }


def _furniture_arrays(scene):
    """World-space vertices and quad faces of the room's furniture."""
    verts, faces, offset = [], [], 0
    for name in FURNITURE:
        obj = scene.objects.get(name)
        if obj is None:
            continue
        mesh = obj.data
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        m = np.array(obj.matrix_world)
        co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        loop_vertex = np.empty(len(mesh.loops), dtype=np.int64)
        mesh.loops.foreach_get("vertex_index", loop_vertex)
        totals = np.empty(len(mesh.polygons), dtype=np.int64)
        mesh.polygons.foreach_get("loop_total", totals)
        if not (totals == 4).all():
            raise RuntimeError(f"{name}: the furniture was expected to be made of quads")
        verts.append(co)
        faces.append(loop_vertex.reshape(-1, 4) + offset)
        offset += len(co)
    return np.concatenate(verts), np.concatenate(faces)


def add_clutter(scene, target_polygons, chunk=20000):
    """Duplicate the furniture, scaled down to toy size, until the scene has about target_polygons.

    Copies stand on a grid over the floor; they are merged into objects of at
    most `chunk` polygons, so the draw list grows by a few items, not thousands.
    Returns the polygon count of the scene.
    """
    have = scene_polygons(scene)
    if target_polygons <= have:
        return have
    verts, faces = _furniture_arrays(scene)
    per_copy = len(faces)
    copies = int(math.ceil((target_polygons - have) / per_copy))
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    centre = np.array(((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]))
    side = int(math.ceil(math.sqrt(copies)))
    scale = min(0.9, 3.4 / (side * max(hi[0] - lo[0], hi[1] - lo[1])))
    material = bpy.data.materials.get("Table Wood")
    collection = bpy.data.collections.new("Bench Clutter")
    scene.collection.children.link(collection)
    per_object = max(1, chunk // per_copy)
    made = 0
    while made < copies:
        count = min(per_object, copies - made)
        co_parts, face_parts = [], []
        for k in range(made, made + count):
            gx, gy = k % side, k // side
            spot = np.array((-1.7 + 3.4 * (gx + 0.5) / side, -1.7 + 3.4 * (gy + 0.5) / side, 0.0))
            co_parts.append((verts - centre) * scale + spot)
            face_parts.append(faces + (k - made) * len(verts))
        mesh = bpy.data.meshes.new(f"Bench Clutter {made}")
        mesh.from_pydata(np.concatenate(co_parts).tolist(), [], np.concatenate(face_parts).tolist())
        if material is not None:
            mesh.materials.append(material)
        mesh.update()
        obj = bpy.data.objects.new(mesh.name, mesh)
        collection.objects.link(obj)
        made += count
    return scene_polygons(scene)


def with_material(glass, material, action):
    """Run action() with every slot of the glass showing `material`, then restore."""
    saved = [slot.material for slot in glass.material_slots]
    try:
        imaging.set_materials(glass, material)
        return action()
    finally:
        for slot, mat in zip(glass.material_slots, saved):
            slot.material = mat

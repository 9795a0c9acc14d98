"""What the scaling features save (issue 6): coplanar sharing, culling, baking, dirty tracking.

- coplanar_wall: the façade sample's flat curtain wall (15 x 21 m in the
  plane y = 0) cut into 1, 10, 100 ... coplanar panels, as separate objects
  and as one object; a full update of each, and its cost against 1 panel.
  Everything else in the street is the same in every case, so only the panel
  count differs.
- street_culling: the façade sample's curved curtain wall facetized into
  about 200 facets, seen from the sample's camera on the far pavement and by
  a pedestrian looking along the street; what culling skips (by reason) and
  the update with culling on and off.
- bake: the paper room baked to PNG and to EXR for a few frames; seconds per
  frame and bytes written.
- dirty_tracking: the paper room over the falling apple with "redraw only
  changes" on and off (culling and level of detail off in both); cameras
  redrawn per frame and whether the atlases agree.

Each measure_* function builds its scene in a fresh file and returns plain
data for results.json (see bench/README.md, "features").
"""

import math
import os
import shutil
import statistics
import tempfile
import time

import bpy
import numpy as np

from .. import sample_scenes
from ..core import planning
from ..scene import bake
from ..scene.eye import camera_eye
from ..scene.views import plan_views
from ..scene.runtime import RUNTIME
from . import cases

# The façade sample's flat curtain wall: 10 panels of 1.5 m by 6 floors of 3.5 m, at x < 0.
WALL_X = (-15.0, 0.0)
WALL_Z = (0.0, 21.0)
PANEL_GAP = 0.02  # metres between neighbouring panels (mullions)


def wall_grid(panels):
    """(columns, rows) with columns x rows = panels and panels closest to square on the wall."""
    width, height = WALL_X[1] - WALL_X[0], WALL_Z[1] - WALL_Z[0]
    pairs = [(c, panels // c) for c in range(1, panels + 1) if panels % c == 0]
    return min(pairs, key=lambda p: (abs(math.log((width / p[0]) / (height / p[1]))), p[0]))


def _panel_quads(panels):
    """World corners (panels, 4, 3) of the wall's panels, facing the street (-Y)."""
    columns, rows = wall_grid(panels)
    width, height = (WALL_X[1] - WALL_X[0]) / columns, (WALL_Z[1] - WALL_Z[0]) / rows
    quads = []
    for row in range(rows):
        for column in range(columns):
            x0 = WALL_X[0] + column * width + PANEL_GAP / 2
            z0 = WALL_Z[0] + row * height + PANEL_GAP / 2
            x1, z1 = x0 + width - PANEL_GAP, z0 + height - PANEL_GAP
            # Counter-clockwise seen from -Y: the normal faces the street.
            quads.append(((x0, 0.0, z0), (x1, 0.0, z0), (x1, 0.0, z1), (x0, 0.0, z1)))
    return np.array(quads, dtype=np.float64)


def _mesh_object(name, corners, collection, material):
    """A mesh of disconnected quads (corners (Q, 4, 3), local), with a UV map as the sample's glass has."""
    mesh = bpy.data.meshes.new(name)
    verts = corners.reshape(-1, 3)
    faces = np.arange(len(verts)).reshape(-1, 4)
    mesh.from_pydata(verts.tolist(), [], faces.tolist())
    mesh.uv_layers.new(name="UVMap")
    if material is not None:
        mesh.materials.append(material)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def build_wall(panels, one_object, size):
    """The façade street with its flat wall as `panels` coplanar panels; returns (scene, wall objects)."""
    cases.fresh_file()
    built = sample_scenes.build("facade")
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    material = bpy.data.materials.get("Curtain Glass Base")
    for obj in built["flat_glass"]:
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
    quads = _panel_quads(panels)
    collection = built["collection"]
    if one_object:
        return scene, [_mesh_object("Wall", quads, collection, material)]
    wall = []
    for index, quad in enumerate(quads):
        centre = quad.mean(axis=0)
        obj = _mesh_object(f"Wall.{index:04d}", quad[None] - centre, collection, material)
        obj.location = centre
        wall.append(obj)
    return scene, wall


def facetize_objects(objects, facets, resolution):
    """Facetize several objects as one set with the operator; returns the seconds it took."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    start = time.perf_counter()
    result = bpy.ops.curved_glass.facetize(facets=int(facets), resolution=int(resolution))
    seconds = time.perf_counter() - start
    if result != {"FINISHED"}:
        raise RuntimeError(f"facetize of {len(objects)} objects did not finish: {result}")
    return seconds


def _planning_ms(scene, glass, repeats=3):
    """Median time of the update's planning alone (scene.views.facet_views: refit, cameras, UVs)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        plan_views(glass, scene, depsgraph)
        times.append((time.perf_counter() - start) * 1000.0)
    return round(statistics.median(times), 3)


def _ratio(value, base):
    return round(value / base, 3) if base else None


def measure_coplanar_wall(mode):
    """Full updates of the wall at each panel count, as separate objects and as one object."""
    out = {"params": {"wall_m": [WALL_X[1] - WALL_X[0], WALL_Z[1] - WALL_Z[0]], "panel_gap_m": PANEL_GAP,
                      "texture_resolution": mode.texture, "render_px": list(mode.size),
                      "timed_frames": mode.feature_frames, "warmup_frames": mode.warmup,
                      "update_options": "full (use_dirty, use_culling, use_lod off)"},
           "objects": [], "one_object": []}
    for layout, one_object, facets in (("objects", False, 1), ("one_object", True, 0)):
        for panels in mode.wall_panels:
            scene, wall = build_wall(panels, one_object, mode.size)
            cases.set_update_options(scene, full=True)
            facetize_s = facetize_objects(wall, facets, mode.texture)
            timing = cases.time_updates(scene, wall[0], mode.feature_frames, mode.warmup)
            out[layout].append({"panels": panels, "objects": len(wall), "grid": list(wall_grid(panels)),
                                "scene_polygons": cases.scene_polygons(scene),
                                "facetize_s": round(facetize_s, 3), "timings": timing,
                                "planning_ms": _planning_ms(scene, wall[0])})
        rows = out[layout]
        first = rows[0]["timings"]["update_ms"] if rows and rows[0]["panels"] == 1 else {}
        for row in rows:
            row["ratio_to_one_panel"] = _ratio(row["timings"]["update_ms"]["median"], first.get("median"))
            # The fastest frames, less disturbed by other work on a shared machine.
            row["ratio_of_minimums"] = _ratio(row["timings"]["update_ms"]["min"], first.get("min"))
    return out


def _curtain_layout(facets):
    """(panels_x, floors) of the façade's curved wall for about `facets` panels (one facet each)."""
    floors = 8
    return max(1, int(round(facets / floors))), floors


def _culled_facets(glass, scene):
    """Facets of the set that culling skips, by reason, and the culled groups (the update's count)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    views = plan_views(glass, scene, depsgraph, culling=True, lod=False)
    eye = camera_eye(scene, depsgraph)
    reasons = {}
    for member in views.members:
        for facet, group in zip(member.facets, member.groups):
            if views.visible[group]:
                continue
            reason = (planning.visible_on_screen_many([facet], eye.location, eye.view_projection, *eye.screen,
                                                      two_sided=True)[1][0]
                      if views.views[group] is not None else "degenerate")
            reasons[reason] = reasons.get(reason, 0) + 1
    return dict(sorted(reasons.items())), dict(sorted(views.culled.items())), int(sum(views.visible))


# Where the street is seen from: the sample's own camera on the far pavement,
# facing the wall, and a pedestrian on the near pavement looking along it, who
# sees the far side of the convex wall from behind.
VIEWPOINTS = (
    ("far pavement", None, None),
    ("along the street", (-10.0, -3.0, 1.7), (10.0, 0.0, 6.0)),
)


def _aim(camera, location, target):
    from mathutils import Vector

    camera.location = location
    camera.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.view_layer.update()


def measure_street_culling(mode):
    """The curved curtain wall seen from the street: culled facets and the update, culling on and off.

    The floors of a column lie in one plane, so with the default sharing a
    column is one camera, culled only when all of it is unseen.
    """
    panels_x, floors = _curtain_layout(mode.street_facets)
    out = {"params": {"panels_x": panels_x, "floors": floors, "objects": panels_x * floors,
                      "texture_resolution": mode.texture, "render_px": list(mode.size),
                      "update_options": "use_dirty and use_lod off; use_culling as named"},
           "viewpoints": []}
    cases.fresh_file()
    built = sample_scenes.build("facade", panels_x=panels_x, floors=floors)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = mode.size
    glass = built["glass"]
    facetize_objects(glass, 1, mode.texture)
    for name, location, target in VIEWPOINTS:
        if location is not None:
            _aim(scene.camera, location, target)
        timings = {}
        for culling in (False, True):
            cases.set_update_options(scene, full=True)
            scene.curved_glass.use_culling = culling
            RUNTIME.previous.clear()
            timings[culling] = cases.time_updates(scene, glass[0], mode.feature_frames, mode.warmup)
        scene.frame_set(scene.frame_start)
        by_reason, groups_by_reason, visible = _culled_facets(glass[0], scene)
        off, on = timings[False]["update_ms"]["median"], timings[True]["update_ms"]["median"]
        cam = scene.camera
        out["viewpoints"].append({
            "viewpoint": name, "camera_location": [round(v, 3) for v in cam.location],
            "facets": timings[False]["facets"], "groups": timings[False]["groups"],
            "culled_facets": sum(by_reason.values()), "culled_facets_by_reason": by_reason,
            "culled_groups": sum(groups_by_reason.values()), "culled_groups_by_reason": groups_by_reason,
            "visible_groups": visible,
            "timings_culling_off": timings[False], "timings_culling_on": timings[True],
            "ratio_on_over_off": _ratio(on, off),
        })
    return out


def measure_bake(mode):
    """Bake the paper room for a few frames to PNG and to EXR in a temporary folder."""
    out = {"params": {"radius_cm": 80.0, "facets_requested": mode.bake_facets,
                      "texture_resolution": mode.texture, "frames": mode.bake_frames}}
    for file_format, key in (("PNG", "png"), ("OPEN_EXR", "exr")):
        scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=mode.size)
        count = cases.facetize(built["glass"], mode.bake_facets, mode.texture, bare=False)
        folder = tempfile.mkdtemp(prefix="cgr-bench-bake-")
        try:
            frames = range(scene.frame_start, scene.frame_start + mode.bake_frames)
            start = time.perf_counter()
            bake.bake_sequence(scene, frames, folder, file_format)
            seconds = time.perf_counter() - start
            sizes = [os.path.getsize(os.path.join(folder, n)) for n in sorted(os.listdir(folder))]
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if len(sizes) != mode.bake_frames:
            raise RuntimeError(f"the {key} bake wrote {len(sizes)} files for {mode.bake_frames} frames")
        width, height = built["glass"].curved_glass.atlas_size
        out["params"]["facets"] = count
        out[key] = {"seconds_per_frame": round(seconds / mode.bake_frames, 4), "seconds": round(seconds, 3),
                    "files": len(sizes), "bytes_per_frame": int(statistics.median(sizes)),
                    "bytes_total": int(sum(sizes)), "atlas_px": [int(width), int(height)]}
    return out


def measure_dirty_tracking(mode):
    """The falling apple with dirty tracking on and off; cameras redrawn per frame; atlases compared."""
    scene, built = cases.build_room(80.0, emission_only=False, segments=96, size=mode.size)
    glass = built["glass"]
    count = cases.facetize(glass, mode.dirty_facets, mode.texture, bare=False)
    runs, atlases, per_frame = {}, {}, {}
    for dirty in (False, True):
        cases.set_update_options(scene, full=True)
        scene.curved_glass.use_dirty = dirty
        RUNTIME.previous.clear()
        frames, rendered = [], []
        timing = cases.time_updates(scene, glass, mode.feature_frames, mode.warmup,
                                    after=lambda stats: (frames.append(atlas_pixels(glass)),
                                                         rendered.append(int(stats.rendered))))
        runs[dirty], atlases[dirty], per_frame[dirty] = timing, frames, rendered
    difference = max(float(np.abs(a - b).max()) for a, b in zip(atlases[True], atlases[False]))
    timed = slice(mode.warmup, None)
    on, off = runs[True]["update_ms"]["median"], runs[False]["update_ms"]["median"]
    return {
        "params": {"radius_cm": 80.0, "facets_requested": mode.dirty_facets, "facets": count,
                   "texture_resolution": mode.texture, "render_px": list(mode.size),
                   "update_options": "use_culling and use_lod off; use_dirty as named"},
        "timings_full": runs[False],
        "timings_dirty": runs[True],
        "rendered_per_frame_full": per_frame[False][timed],
        "rendered_per_frame_dirty": per_frame[True][timed],
        "mean_rendered_dirty": round(float(np.mean(per_frame[True][timed])), 3),
        "ratio_dirty_over_full": _ratio(on, off),
        "max_atlas_difference": difference,
    }


def atlas_pixels(glass):
    """The glass's atlas as the last update left it."""
    image = glass.curved_glass.image
    pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


# Reporting ---------------------------------------------------------------------


def _median(timings):
    return timings["update_ms"]["median"]


def summary_line(name, result):
    """One line for the run's log."""
    if name == "coplanar_wall":
        return "; ".join(f"{layout}: " + ", ".join(f"{r['panels']} panels {_median(r['timings']):.1f} ms "
                                                  f"(x{r['ratio_to_one_panel']})" for r in result[layout])
                         for layout in ("objects", "one_object"))
    if name == "street_culling":
        return "; ".join(f"{v['viewpoint']}: {v['culled_facets']}/{v['facets']} facets culled, "
                         f"{_median(v['timings_culling_off']):.1f} -> {_median(v['timings_culling_on']):.1f} ms"
                         for v in result["viewpoints"])
    if name == "bake":
        return "; ".join(f"{k} {result[k]['seconds_per_frame']:.3f} s/frame, {result[k]['bytes_per_frame']:,} B/frame"
                         for k in ("png", "exr"))
    if name == "dirty_tracking":
        return (f"{_median(result['timings_full']):.1f} ms full vs {_median(result['timings_dirty']):.1f} ms with "
                f"tracking, {result['mean_rendered_dirty']} of {result['timings_full']['groups']} cameras per frame, "
                f"atlases differ by {result['max_atlas_difference']}")
    return ""


def targets(results, target_ratio):
    """The issue's figure: a flat curtain wall of 1,000 panels costs at most 2x one panel."""
    out = []
    wall = (results.get("features") or {}).get("coplanar_wall") or {}
    for layout, label in (("objects", "separate objects"), ("one_object", "one object")):
        rows = wall.get(layout) or []
        if len(rows) < 2 or rows[-1].get("ratio_to_one_panel") is None:
            continue
        last = rows[-1]
        ratio = last["ratio_to_one_panel"]
        decidable = last["panels"] >= 1000
        t = last["timings"]
        note = (f"one full update: {_median(rows[0]['timings']):.1f} ms for 1 panel, {_median(t):.1f} ms for "
                f"{last['panels']:,} panels in {last['objects']:,} object(s), {t['groups']} camera(s); of it "
                f"draw {t['draw_ms']['median']:.1f} ms (1 panel: {rows[0]['timings']['draw_ms']['median']:.1f}), "
                f"planning (facet_views) {last['planning_ms']:.1f} ms; fastest frames: "
                f"{last.get('ratio_of_minimums')}x")
        if not decidable:
            note += f"; the target is stated for 1,000 panels, this mode's largest wall has {last['panels']}"
        out.append({"name": f"a flat curtain wall of {last['panels']:,} panels ({label}) costs <= "
                            f"{target_ratio:g}x one panel",
                    "target": f"<= {target_ratio:g}x", "value": ratio, "unit": "x",
                    "met": (ratio <= target_ratio) if decidable else None, "note": note})
    dirty = (results.get("features") or {}).get("dirty_tracking")
    if dirty:
        difference = dirty["max_atlas_difference"]
        out.append({"name": "redrawing only changes gives the atlas of a full update (falling apple)",
                    "target": "max difference 0", "value": difference, "unit": "(largest |difference| of a texel)",
                    "met": difference == 0.0 if difference is not None else None,
                    "note": f"{len(dirty['rendered_per_frame_dirty'])} timed frames (and the warm-up) compared; "
                            f"cameras redrawn per frame {dirty['rendered_per_frame_dirty']} of "
                            f"{dirty['timings_full']['groups']}"})
    return out


def problems(results, check_timings, min_n):
    """What is wrong with results["features"], as sentences (benchmark/report.validate)."""
    found = []
    f = results.get("features")
    if not isinstance(f, dict):
        return ["features is missing"]
    wall = f.get("coplanar_wall")
    if wall is not None:
        for layout in ("objects", "one_object"):
            rows = wall.get(layout) or []
            if not rows:
                found.append(f"features.coplanar_wall.{layout} is empty")
            for row in rows:
                where = f"features.coplanar_wall.{layout}[{row.get('panels')} panels]"
                check_timings(found, f"{where}.timings", row.get("timings"), min_n)
                if (row.get("timings") or {}).get("groups") != 1:
                    found.append(f"{where}: the coplanar wall used {(row.get('timings') or {}).get('groups')} cameras")
                ratio = row.get("ratio_to_one_panel")
                if not (isinstance(ratio, (int, float)) and ratio > 0):
                    found.append(f"{where}.ratio_to_one_panel = {ratio!r}")
    street = f.get("street_culling")
    if street is not None:
        for view in street.get("viewpoints") or []:
            where = f"features.street_culling[{view.get('viewpoint')}]"
            check_timings(found, f"{where}.timings_culling_off", view.get("timings_culling_off"), min_n)
            check_timings(found, f"{where}.timings_culling_on", view.get("timings_culling_on"), min_n, full=False)
            facets, groups = view.get("facets") or 0, view.get("groups") or 0
            if not 0 <= view.get("culled_facets", -1) <= facets:
                found.append(f"{where}: {view.get('culled_facets')!r} of {facets} facets culled")
            if view.get("visible_groups", 0) + view.get("culled_groups", 0) > groups:
                found.append(f"{where}: more cameras seen and culled than there are ({groups})")
        if not street.get("viewpoints"):
            found.append("features.street_culling.viewpoints is empty")
    baked = f.get("bake")
    if baked is not None:
        for key in ("png", "exr"):
            part = baked.get(key) or {}
            for name in ("seconds_per_frame", "bytes_per_frame", "bytes_total"):
                value = part.get(name)
                if not (isinstance(value, (int, float)) and value > 0):
                    found.append(f"features.bake.{key}.{name} = {value!r}")
            if part.get("files") != baked.get("params", {}).get("frames"):
                found.append(f"features.bake.{key}: {part.get('files')!r} files for "
                             f"{baked.get('params', {}).get('frames')!r} frames")
    dirty = f.get("dirty_tracking")
    if dirty is not None:
        check_timings(found, "features.dirty_tracking.timings_full", dirty.get("timings_full"), min_n)
        check_timings(found, "features.dirty_tracking.timings_dirty", dirty.get("timings_dirty"), min_n, full=False)
        full, tracked = dirty.get("rendered_per_frame_full") or [], dirty.get("rendered_per_frame_dirty") or []
        if len(full) != len(tracked) or any(t > u for t, u in zip(tracked, full)):
            found.append(f"features.dirty_tracking: cameras redrawn {tracked} with tracking vs {full} without")
        if not isinstance(dirty.get("max_atlas_difference"), (int, float)):
            found.append("features.dirty_tracking.max_atlas_difference is missing")
    return found


def markdown(results):
    """The results.md section."""
    f = results.get("features") or {}
    if not f:
        return []
    lines = ["## Scaling to real buildings: sharing, culling, baking, dirty tracking", "",
             "What the scaling features save (issue 6). Every update here redraws in full unless a row says "
             "otherwise; medians over the timed frames, min–max in brackets; ratios from this run.", ""]
    wall = f.get("coplanar_wall")
    if wall:
        w, h = wall["params"]["wall_m"]
        lines += [f"### Coplanar sharing: a flat curtain wall of {w:g} x {h:g} m in the façade street", "",
                  "The same wall cut into more panels (the rest of the street unchanged); all of them share one "
                  "camera. Planning is scene.views.facet_views alone (refit, cameras, UVs), part of 'other'.", "",
                  "| panels | in | cameras | update ms (min–max) | draw ms | other ms | planning ms | "
                  "x 1 panel | x 1 panel, of minimums |", "|---|---|---|---|---|---|---|---|---|"]
        for layout in ("objects", "one_object"):
            for r in wall.get(layout) or []:
                t = r["timings"]
                where = "one object" if layout == "one_object" else f"{r['objects']:,} objects"
                lines.append(f"| {r['panels']:,} | {where} | {t['groups']} | {_median(t):.1f} "
                             f"({t['update_ms']['min']:.1f}–{t['update_ms']['max']:.1f}) | "
                             f"{t['draw_ms']['median']:.1f} | {t['other_ms']['median']:.1f} | "
                             f"{r['planning_ms']:.1f} | {r['ratio_to_one_panel']} | {r['ratio_of_minimums']} |")
        lines.append("")
    street = f.get("street_culling")
    if street:
        p = street["params"]
        lines += [f"### Culling: the curved curtain wall ({p['panels_x']} x {p['floors']} panels) from the street",
                  "", "A column's floors are coplanar and share a camera, culled when all of it is unseen. "
                  "Culled facets are counted by their own reason, cameras by the update's.", "",
                  "| viewpoint | facets | cameras | facets culled | cameras culled | update ms, culling off | "
                  "culling on | on / off |", "|---|---|---|---|---|---|---|---|"]
        for v in street["viewpoints"]:
            reasons = ", ".join(f"{n} {k}" for k, n in v["culled_facets_by_reason"].items()) or "none"
            groups = ", ".join(f"{n} {k}" for k, n in v["culled_groups_by_reason"].items()) or "none"
            off, on = v["timings_culling_off"], v["timings_culling_on"]
            lines.append(f"| {v['viewpoint']} | {v['facets']} | {v['groups']} | {v['culled_facets']} ({reasons}) | "
                         f"{v['culled_groups']} ({groups}) | {_median(off):.1f} | {_median(on):.1f} "
                         f"({on['facets_rendered_per_frame']} drawn) | {v['ratio_on_over_off']} |")
        lines.append("")
    baked = f.get("bake")
    if baked:
        p = baked["params"]
        lines += [f"### Bake: the paper room (R = 80 cm, {p['facets']} facets), {p['frames']} frames", "",
                  "| format | seconds per frame | bytes per frame | bytes in all | atlas px |", "|---|---|---|---|---|"]
        for key, label in (("png", "PNG (sRGB)"), ("exr", "EXR (linear)")):
            b = baked[key]
            lines.append(f"| {label} | {b['seconds_per_frame']:.3f} | {b['bytes_per_frame']:,} | "
                         f"{b['bytes_total']:,} | {b['atlas_px'][0]}x{b['atlas_px'][1]} |")
        lines.append("")
    dirty = f.get("dirty_tracking")
    if dirty:
        p = dirty["params"]
        lines += [f"### Dirty tracking: the falling apple (R = 80 cm, {p['facets']} facets)", "",
                  "| update | ms per frame (min–max) | draw ms | cameras redrawn per frame |", "|---|---|---|---|"]
        for key, label, per_frame in (("timings_full", "full redraw", "rendered_per_frame_full"),
                                      ("timings_dirty", "redraw only changes", "rendered_per_frame_dirty")):
            t = dirty[key]
            lines.append(f"| {label} | {_median(t):.1f} ({t['update_ms']['min']:.1f}–{t['update_ms']['max']:.1f}) | "
                         f"{t['draw_ms']['median']:.1f} | {dirty[per_frame]} of {t['groups']} |")
        lines += ["", f"With tracking: {dirty['ratio_dirty_over_full']} x the full update's time, "
                      f"{dirty['mean_rendered_dirty']} cameras per frame on average; the atlases of the two runs "
                      f"differ by at most {dirty['max_atlas_difference']}.", ""]
    return lines

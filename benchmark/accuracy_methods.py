"""Accuracy on the smooth curved glass: ours, cube maps, Cycles at rising samples, EEVEE.

Every method is compared with the same high-sample Cycles reference of a
perfect mirror on the smooth glass (the bench's run records it).
"""

import time

import bpy
import numpy as np

from .. import compat
from ..scene.draw import render_glass
from ..scene.update import update_glass
from . import cases, cubemap, imaging, viewdraw
from .summaries import ms_summary, radius_json
from .table3 import time_cubemap


def run_section(bench):
    m = bench.mode
    radius, facets = bench.paper_case()
    # These build (or reuse) files of their own, so they come before this section's scene.
    ref, mask, ref_info = bench.smooth_reference(radius)
    ours_acc = bench.smooth_accuracy(radius, facets)
    entry = bench.table2_entry(radius, facets)
    update_ms = entry["timings"]["update_ms"]["median"] if entry else None
    # Cube maps are timed in the lit room, as the updates of Table 2 are.
    lit_scene, lit_built = cases.build_room(radius, emission_only=False, segments=96, size=m.size)
    cube_timings = {face: time_cubemap(bench.mode, lit_scene, lit_built["glass"], face) for face in m.cube_faces}

    # Ours on the smooth glass, and its drawing at both resolutions.
    scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                    smooth=True)
    glass = built["glass"]
    count = cases.facetize(glass, facets, m.texture)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    frame = render_glass(glass, scene, depsgraph)
    draws = {}
    for label, size in (("render_px", m.size), ("hd_px", m.hd_size)):
        scene.render.resolution_x, scene.render.resolution_y = size
        drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *size)
        try:
            texture = viewdraw.texture_from_pixels(frame.pixels)
            draws[label] = ms_summary(drawer.time_draws(texture, 0, repeats=m.draw_repeats))
            if label == "render_px":
                _ms, gpu_image = drawer.draw(texture, 0, read=True)
        finally:
            drawer.free()
    scene.render.resolution_x, scene.render.resolution_y = m.size
    gpu_acc = imaging.compare(gpu_image, ref, mask)
    ours_frame = (update_ms or 0.0) + draws["render_px"]["median"]
    ours_hd = (update_ms or 0.0) + draws["hd_px"]["median"]
    methods = [{
        "method": "ours", "facets": count, "radius_cm": radius_json(radius),
        "time_ms": round(ours_frame, 3), "time_hd_ms": round(ours_hd, 3),
        "time_note": "median update (Table 2, lit room) + GPU drawing of the frame",
        "update_ms": update_ms, "drawing_ms": draws["render_px"], "drawing_hd_ms": draws["hd_px"],
        "psnr_db": ours_acc["psnr_db"], "ssim": ours_acc["ssim"],
        "gpu_drawn": {"psnr_db": gpu_acc["psnr_db"], "ssim": gpu_acc["ssim"],
                      "note": "the same reflection drawn by the GPU view (no anti-aliasing) instead of "
                              "displayed by Cycles"},
    }]
    # Cube maps (regenerated every frame) at several face sizes.
    cube_best = None
    for face in m.cube_faces:
        timing = cube_timings[face]
        scene.frame_set(scene.frame_start)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
        image, missed = cubemap.reflection_image(scene, scene.camera, glass, depsgraph, mask, pixels, face,
                                                 ref, m.cube_subsamples)
        drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *m.size)
        try:
            texture = viewdraw.texture_from_pixels(pixels)
            drawing = ms_summary(drawer.time_draws(texture, 1, face, (3 * face, 2 * face),
                                                    repeats=m.draw_repeats))
        finally:
            drawer.free()
        acc = imaging.compare(image, ref, mask)
        item = {"method": "cubemap", "face_px": face, "generation_ms": timing["generation_ms"],
                "drawing_ms": drawing,
                "time_ms": round(timing["generation_ms"]["median"] + drawing["median"], 3),
                "time_note": "regenerated every frame (lit room): six faces drawn, read back, uploaded; "
                             "then the frame drawn",
                "psnr_db": acc["psnr_db"], "ssim": acc["ssim"], "missed_ray_fraction": round(missed, 5)}
        methods.append(item)
        bench.images[("cubemap", face)] = image
        cube_best = face
        bench.log(f"  cube map {face} px: {item['time_ms']:.1f} ms, {acc['psnr_db']:.2f} dB")
    bench.images["cubemap_face"] = cube_best
    # Ours at other facet counts, for the Pareto front (filled by the facet scaling).
    sweeps = {}
    for kind in ("smooth", "faceted"):
        sweeps[kind] = _cycles_sweep(bench, kind, radius, facets, count, update_ms, draws, methods)
    sweeps["smooth_exact"] = _exact_sweep(bench, radius, facets, sweeps["smooth"], draws)
    methods += _curved_points(bench, radius, draws)
    eevee = _eevee(bench, radius, ref, mask) if m.eevee else {
        "skipped": True, "reason": f"left out of the {m.name} mode: its first frame compiles EEVEE's shaders, "
                                   "about 45 s with llvmpipe and a cold shader cache; CGR_BENCH_EEVEE=1 "
                                   "runs it"}
    if not eevee.get("skipped"):
        methods.append({"method": "eevee", "time_ms": eevee["seconds"] * 1000.0, "psnr_db": eevee["psnr_db"],
                        "ssim": eevee["ssim"], "samples": eevee["samples"],
                        "time_note": "first frame, shader compilation included"})
    bench.results["accuracy"] = {
        "case": {"radius_cm": radius_json(radius), "facets": count, "px": list(m.size)},
        "reference": ref_info,
        "methods": methods,
        "cycles_sweep": sweeps,
        "eevee": eevee,
    }

def _cycles_sweep(bench, kind, radius, facets, count, update_ms, draws, methods):
    """Cycles at 1, 2, 4 ... samples against the high-sample reference; the count that matches ours."""
    m = bench.mode
    if kind == "smooth":
        ref, mask, info = bench.smooth_reference(radius)
        scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                        smooth=True)
        ours = bench.smooth_accuracy(radius, facets)
        ours_psnr, ours_ssim = ours["psnr_db"], ours["ssim"]
    else:
        ref, mask, info = bench.faceted_reference(radius, count, samples=m.reference_samples, seed=7)
        scene, built = cases.build_room(radius, emission_only=True, segments=count, size=m.size)
        cases.facetize(built["glass"], count, m.texture)
        ours_image, _s = imaging.render_linear(scene, m.aa_samples, seed=1)
        acc = imaging.compare(ours_image, ref, mask)
        ours_psnr, ours_ssim = acc["psnr_db"], acc["ssim"]
    glass = built["glass"]
    mirror = imaging.mirror_material()
    rows = []
    for samples in m.sweep:
        image, seconds = cases.with_material(glass, mirror,
                                             lambda s=samples: imaging.render_linear(scene, s, seed=1))
        acc = imaging.compare(image, ref, mask)
        rows.append({"samples": samples, "seconds": round(seconds, 3), "psnr_db": acc["psnr_db"],
                     "ssim": acc["ssim"]})
        if kind == "smooth":
            bench.images[("cycles", samples)] = image
            methods.append({"method": "cycles", "samples": samples, "time_ms": round(seconds * 1000.0, 3),
                            "psnr_db": acc["psnr_db"], "ssim": acc["ssim"],
                            "time_note": "one render call at the accuracy resolution"})
    needed = next((r["samples"] for r in rows if r["psnr_db"] >= ours_psnr), None)
    used = needed if needed is not None else rows[-1]["samples"]
    scene.render.resolution_x, scene.render.resolution_y = m.hd_size
    _image, hd_seconds = cases.with_material(glass, mirror,
                                             lambda: imaging.render_linear(scene, used, seed=1))
    scene.render.resolution_x, scene.render.resolution_y = m.size
    if kind == "smooth":
        bench.images["cycles_matched"] = used
    return _sweep_result(m, info, ours_psnr, ours_ssim, rows, needed, used, hd_seconds, update_ms or 0.0, draws)


def _sweep_result(m, info, ours_psnr, ours_ssim, rows, needed, used, hd_seconds, update_ms, draws, **extra):
    """One sweep's entry: Cycles' rows, the count that matched ours and both resolutions' times and speedups."""
    bench_seconds = next(r["seconds"] for r in rows if r["samples"] == used)
    ours_ms = update_ms + draws["render_px"]["median"]
    ours_hd_ms = update_ms + draws["hd_px"]["median"]
    return {
        "reference": info, **extra,
        "ours_psnr_db": ours_psnr, "ours_ssim": ours_ssim,
        "rows": rows,
        "samples_to_match_ours": needed,
        "note": (None if needed is not None else
                 f"no tested count reached ours; the times are for {used} samples, a lower bound"),
        "cycles_ms": round(bench_seconds * 1000.0, 3),
        "cycles_hd_ms": round(hd_seconds * 1000.0, 3),
        "cycles_hd_samples": used,
        "ours_ms": round(ours_ms, 3), "ours_hd_ms": round(ours_hd_ms, 3),
        "speedup": round(bench_seconds * 1000.0 / ours_ms, 3),
        "speedup_hd": round(hd_seconds * 1000.0 / ours_hd_ms, 3),
        "px": list(m.size), "hd_px": list(m.hd_size),
    }


def _curved_update_ms(bench, radius, facets, correction="PIXEL", texture=None):
    """The median update under correction in the lit room (as Table 2 times Flat Panes), the apple falling.

    texture: pixels along a facet's long side (the mode's when None).
    """
    m = bench.mode
    scene, built = cases.build_room(radius, emission_only=False, segments=96, size=m.size, smooth=True)
    glass = built["glass"]
    cases.facetize(glass, facets, texture or m.texture, bare=False)
    glass.curved_glass.correction = correction
    times = []
    for frame in range(1, 2 + m.feature_frames):
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        update_glass(glass, scene, depsgraph)
        if frame > 1:  # the first builds the shaders and caches
            times.append((time.perf_counter() - start) * 1000.0)
    return float(np.median(times))


def _curved_render(bench, radius, facets, correction="PIXEL", texture=None):
    """The smooth glass facetized into `facets` under correction (Exact by default), rendered and scored.

    texture: pixels along a facet's long side (the mode's when None).
    Returns (scene, glass, facet count, linear pixels, accuracy) against the mirror.
    """
    m = bench.mode
    ref, mask, _info = bench.smooth_reference(radius)
    scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                    smooth=True)
    glass = built["glass"]
    count = cases.facetize(glass, facets, texture or m.texture)
    glass.curved_glass.correction = correction
    update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())
    ours, _seconds = imaging.render_linear(scene, m.aa_samples, seed=1)
    return scene, glass, count, ours, imaging.compare(ours, ref, mask)


def _exact_sweep(bench, radius, facets, smooth, draws):
    """The smooth glass with Exact curvature against the smooth sweep's Cycles renders (the same rows).

    Only the 1920 x 1080 Cycles render at the sample count that matches Exact is new.
    """
    m = bench.mode
    _ref, _mask, info = bench.smooth_reference(radius)
    scene, glass, _count, ours, acc = _curved_render(bench, radius, facets)
    bench.images["smooth_exact"] = ours
    rows = smooth["rows"]
    needed = next((r["samples"] for r in rows if r["psnr_db"] >= acc["psnr_db"]), None)
    used = needed if needed is not None else rows[-1]["samples"]
    if used == smooth["cycles_hd_samples"]:
        hd_seconds = smooth["cycles_hd_ms"] / 1000.0
    else:
        scene.render.resolution_x, scene.render.resolution_y = m.hd_size
        _image, hd_seconds = cases.with_material(glass, imaging.mirror_material(),
                                                 lambda: imaging.render_linear(scene, used, seed=1))
        scene.render.resolution_x, scene.render.resolution_y = m.size
    update_ms = _curved_update_ms(bench, radius, facets)
    bench.log(f"  smooth glass with Exact: {acc['psnr_db']:.2f} dB, update {update_ms:.1f} ms, Cycles needs "
              f"{needed} samples")
    # The material is the UV lookup: drawing the frame costs what Flat Panes' does.
    return _sweep_result(m, info, acc["psnr_db"], acc["ssim"], rows, needed, used, hd_seconds, update_ms, draws,
                         curvature="PIXEL", ours_update_ms=round(update_ms, 3))


# The Pareto front's points of each curvature setting, by method name.
CURVED_METHODS = (("VERTEX", "ours_follow"), ("PIXEL", "ours_exact"))


def _curved_points(bench, radius, draws):
    """Follow Curve and Exact at a few facet counts on the smooth glass, and Exact at coarser resolutions too: time
    (the lit room's update + the frame's drawing) and PSNR.

    The cube-map comparison asks for the add-on's best at each time budget, and each curvature setting is one,
    as each resolution is: the cube map is swept over its face size.
    """
    m = bench.mode
    settings = [(correction, method, facets, m.texture) for correction, method in CURVED_METHODS
                for facets in m.curved_pareto_facets]
    settings += [("PIXEL", "ours_exact", facets, texture) for texture in m.curved_pareto_textures
                 for facets in m.curved_pareto_texture_facets]
    points = []
    for correction, method, facets, texture in settings:
        _scene, _glass, count, _ours, acc = _curved_render(bench, radius, facets, correction, texture)
        update_ms = _curved_update_ms(bench, radius, facets, correction, texture)
        points.append({"method": method, "facets": count, "radius_cm": radius_json(radius), "texture_px": texture,
                       "time_ms": round(update_ms + draws["render_px"]["median"], 3),
                       "update_ms": round(update_ms, 3),
                       "time_note": "median update (lit room) + GPU drawing of the frame",
                       "psnr_db": acc["psnr_db"], "ssim": acc["ssim"]})
        bench.log(f"  {method}, {count} facets at {texture} px: {points[-1]['time_ms']:.1f} ms, "
                  f"{acc['psnr_db']:.2f} dB")
    return points


def _eevee(bench, radius, ref, mask):
    m = bench.mode
    scene, built = cases.build_room(radius, emission_only=True, segments=m.smooth_segments, size=m.size,
                                    smooth=True)
    glass = built["glass"]
    probe_data = bpy.data.lightprobes.new("Bench Sphere Probe", "SPHERE")
    probe = bpy.data.objects.new("Bench Sphere Probe", probe_data)
    scene.collection.objects.link(probe)
    centre = cubemap.glass_centre(glass)
    probe.location = (centre[0], centre[1] - 0.1, centre[2])
    if hasattr(probe_data, "influence_distance"):
        probe_data.influence_distance = 5.0
    eevee = scene.eevee
    if hasattr(eevee, "use_raytracing"):
        eevee.use_raytracing = True
    engine = compat.eevee_engine_id()
    image, seconds = cases.with_material(glass, imaging.mirror_material(),
                                         lambda: imaging.render_linear(scene, m.eevee_samples, engine=engine))
    acc = imaging.compare(image, ref, mask)
    bench.images["eevee"] = image
    return {"skipped": False, "engine": engine, "samples": m.eevee_samples, "seconds": round(seconds, 3),
            "psnr_db": acc["psnr_db"], "ssim": acc["ssim"],
            "setup": "sphere light probe at the glass centre, screen-space ray tracing on; first frame"}

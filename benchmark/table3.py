"""Table 3 of the paper: our reflection against a cube map, regenerated per frame, on flat glass.

Also the cube map's per-frame cost (time_cubemap), which the accuracy section
times at several face sizes.
"""

import math
import time

import bpy

from ..scene.draw import render_glass
from ..scene.upload import apply_frame
from . import cases, config, cubemap, imaging, viewdraw
from .summaries import ms_summary


def upload_ms(pixels):
    """The add-on's upload path (Image.pixels.foreach_set + update) for an array of this size."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.get("CGR Bench Upload")
    if image is None or tuple(image.size) != (width, height):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new("CGR Bench Upload", width, height, alpha=True, float_buffer=True)
    start = time.perf_counter()
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    return (time.perf_counter() - start) * 1000.0

def time_cubemap(mode, scene, glass, face):
    """Per-frame regeneration of the cube map over the falling apple, warm-up excluded."""
    m = mode
    totals, draws, reads, uploads = [], [], [], []
    centre = cubemap.glass_centre(glass)
    for index in range(m.warmup + m.frames):
        scene.frame_set(scene.frame_start + index)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        pixels, timing, _ = cubemap.render_cubemap(scene, depsgraph, glass, face, centre)
        upload = upload_ms(pixels)
        total = (time.perf_counter() - start) * 1000.0
        if index < m.warmup:
            continue
        totals.append(total)
        draws.append(timing.draw_ms)
        reads.append(timing.readback_ms)
        uploads.append(upload)
    return {"generation_ms": ms_summary(totals), "draw_ms": ms_summary(draws),
            "readback_ms": ms_summary(reads), "upload_ms": ms_summary(uploads),
            "texture_bytes": int(6 * face * face * 16)}


def run_section(bench):
    m = bench.mode
    scene, built = cases.build_room(None, emission_only=False, segments=96, size=m.size)
    glass = built["glass"]
    cases.facetize(glass, 1, m.texture, bare=False)
    timing = cases.time_updates(scene, glass, m.frames, m.warmup)
    tile = list(glass.curved_glass.facet_data[0].tile)
    face = max(4, int(round(math.sqrt(tile[2] * tile[3]))))
    cube = time_cubemap(bench.mode, scene, glass, face)
    scene.frame_set(scene.frame_start)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    frame = render_glass(glass, scene, depsgraph)
    apply_frame(glass, scene, frame)
    cube_pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
    drawing = {}
    for label, size in (("render_px", m.size), ("hd_px", m.hd_size)):
        scene.render.resolution_x, scene.render.resolution_y = size
        drawer = viewdraw.ViewDrawer(scene, glass, depsgraph, *size)
        try:
            ours_tex = viewdraw.texture_from_pixels(frame.pixels)
            cube_tex = viewdraw.texture_from_pixels(cube_pixels)
            drawing[label] = {
                "px": list(size),
                "ours_ms": ms_summary(drawer.time_draws(ours_tex, 0, repeats=m.draw_repeats)),
                "cubemap_ms": ms_summary(drawer.time_draws(cube_tex, 1, face, (3 * face, 2 * face),
                                                            repeats=m.draw_repeats)),
            }
        finally:
            drawer.free()
    scene.render.resolution_x, scene.render.resolution_y = m.size
    ours_gen = timing["update_ms"]["median"]
    cube_gen = cube["generation_ms"]["median"]
    ours_draw = drawing["render_px"]["ours_ms"]["median"]
    cube_draw = drawing["render_px"]["cubemap_ms"]["median"]
    accuracy = _table3_accuracy(bench, face)
    p = config.PAPER_TABLE3
    bench.results["table3"] = {
        "params": {"radius_cm": None, "facets": 1, "tile_px": tile[2:], "cube_face_px": face,
                   "texture_resolution": m.texture, "drawing_px": list(m.size), "lit": True},
        "ours": {"generation_ms": timing["update_ms"], "generation_split": {
                     k: timing[k] for k in ("draw_ms", "readback_ms", "upload_ms", "other_ms")},
                 "drawing_ms": drawing["render_px"]["ours_ms"],
                 "drawing_hd_ms": drawing["hd_px"]["ours_ms"],
                 "texture_bytes": timing["texture_bytes"], "accuracy": accuracy.get("ours")},
        "cubemap": {"generation_ms": cube["generation_ms"], "generation_split": {
                        k: cube[k] for k in ("draw_ms", "readback_ms", "upload_ms")},
                    "drawing_ms": drawing["render_px"]["cubemap_ms"],
                    "drawing_hd_ms": drawing["hd_px"]["cubemap_ms"],
                    "texture_bytes": cube["texture_bytes"], "accuracy": accuracy.get("cubemap")},
        "paper": p,
        "ratios_paper_over_ours": {
            "ours_generation": round(p["ours"]["generation_ms"] / ours_gen, 2),
            "ours_drawing": round(p["ours"]["drawing_ms"] / ours_draw, 2),
            "envmap_generation": round(p["envmap"]["generation_ms"] / cube_gen, 2),
            "envmap_drawing": round(p["envmap"]["drawing_ms"] / cube_draw, 2),
        },
        "per_frame_ms": {
            "ours_regenerated": round(ours_gen + ours_draw, 3),
            "cubemap_regenerated": round(cube_gen + cube_draw, 3),
            "cubemap_generated_once": round(cube_draw, 3),
            "cubemap_generated_once_first_frame": round(cube_gen + cube_draw, 3),
        },
        "fit": {
            "note": "Cost of f frames and x facets from this run: ours y = (a x + d) f, "
                    "cube map regenerated y = (g + e) f, generated once y = g + e f.",
            "ours_ms_per_facet_frame_a": round(ours_gen, 3), "ours_draw_ms_d": round(ours_draw, 3),
            "cube_generation_ms_g": round(cube_gen, 3), "cube_draw_ms_e": round(cube_draw, 3),
            "paper": config.PAPER_FIT,
        },
    }

def _table3_accuracy(bench, face):
    """Flat glass, emission-only room: ours and the cube map against the mirror on the same glass."""
    m = bench.mode
    ours = bench.faceted_accuracy(None, 1)
    ref, mask, info = bench.faceted_reference(None, 1)
    scene, built = cases.build_room(None, emission_only=True, segments=1, size=m.size)
    glass = built["glass"]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    pixels, _t, _c = cubemap.render_cubemap(scene, depsgraph, glass, face)
    image, missed = cubemap.reflection_image(scene, scene.camera, glass, depsgraph, mask, pixels, face, ref,
                                             m.cube_subsamples)
    result = imaging.compare(image, ref, mask)
    result.update({"reference": info, "missed_ray_fraction": round(missed, 5)})
    return {"ours": ours, "cubemap": result}

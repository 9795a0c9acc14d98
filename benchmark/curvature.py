"""The curvature correction's bench section: PSNR against facets with and without it, and its cost.

Every case is smooth curved glass against Cycles' perfect mirror on the same
smooth glass (emission-only scenes, as in the accuracy section):

* the paper's room, R = 200 / 100 / 80 cm: concave glass, seen from inside;
* the convex test panel: a 90-degree arc of radius 1.2 m seen from 3 m in the
  same textured room (the glass swapped for the panel);
* the same panel seen by an orthographic camera along the same axis (an
  elevation: parallel rays);
* the street façade: a curved curtain wall seen from the street.

Per facet count: PSNR / SSIM flat, corrected (Follow Curve) and exact (the
per-pixel search, correction 'PIXEL'), one update's time in each while the
apple falls (median over feature_frames), each Cycles render's time,
the correction's own time on the first update (every ray cast) and per frame
(only rays something moved across), and what the correction reported. A
sweep over glass rows (vertices per column) gives the density trade-off.
Every scene is also meshed as a single row of quads, as many curtain-wall
models are, and scored at 16 facets under Follow Curve and Exact against
the same reference: each cylinder is straight along its height, so one row
of quads is the same surface, with the same smooth normals, as many rows.
Where EEVEE is run (full mode), one case renders with EEVEE under Flat
Panes and Exact: what EEVEE costs the Exact glass.

Scores are of renders, so each scored update is drawn as a render's is, with
the set's Render anti-aliasing (4 x 4 samples per pane texel by default);
Exact is also scored as the viewport draws it (Viewport anti-aliasing, Off),
and the update times are the viewport's (while the apple falls). Ours is
rendered at the mode's curvature_samples, above which Cycles' own noise no
longer decides the scores (each scene's noise floor records it); the render
cost's interleaved renders keep the accuracy section's samples.
"""

import time

import bpy
import numpy as np

from .. import compat
from ..scene.update import update_glass
from ..scene.runtime import RUNTIME
from . import cases, imaging
from .curvature_scenes import (ORTHOGRAPHIC_WIDTH, build_convex_panel, build_orthographic_panel, build_street_facade,
                               room_case)


def _correction_numbers(glass):
    stats = RUNTIME.stats_for(glass.name)
    numbers = {"summary": stats.correction, "correction_ms": round(stats.correction_ms, 3)}
    fix = stats.correction_stats
    if fix is not None:
        numbers.update(rays=fix.rays, recast=fix.recast, missed=fix.missed, kept_flat=fix.outside,
                       corners=fix.corners)
    return numbers


def _timed_frames(scene, glass, frames, parts=None):
    """Median update ms and median correction ms over an animation stretch.

    parts: a dict that gets the medians of the update's parts: the objects drawn into the panes, the pane
    images' drawing and read-back (panes_ms), Exact's search with its casts and bookkeeping (search_ms),
    and the rest (planning, frusta, the upload).
    """
    totals, fixes, pieces = [], [], []
    for frame in range(2, 2 + frames):
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        update_glass(glass, scene, depsgraph)
        totals.append((time.perf_counter() - start) * 1000.0)
        stats = RUNTIME.stats_for(glass.name)
        fixes.append(stats.correction_ms)
        panes = stats.draw_ms - stats.search_ms + stats.readback_ms
        pieces.append((stats.draw_calls, panes, stats.search_ms, totals[-1] - panes - stats.search_ms))
    scene.frame_set(1)
    if parts is not None:
        for name, values in zip(("draw_calls", "panes_ms", "search_ms", "other_ms"), np.array(pieces).T):
            parts[name] = round(float(np.median(values)), 3)
    return float(np.median(totals)), float(np.median(fixes))


def _first_update_scored(bench, scene, glass, correction, reference, mask, for_render=True):
    """The glass's first update under correction (ray caches emptied), rendered and scored against the reference.

    for_render: drawn as for a render (the Render anti-aliasing), else as the viewport draws it.
    Returns (accuracy, first update ms, render seconds).
    """
    glass.curved_glass.correction = correction
    RUNTIME.rays.clear()
    RUNTIME.bvh.clear()
    scene.frame_set(1)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    start = time.perf_counter()
    update_glass(glass, scene, depsgraph, for_render=for_render)
    first_ms = (time.perf_counter() - start) * 1000.0
    ours, render_seconds = imaging.render_linear(scene, bench.mode.curvature_render_samples, seed=1)
    return imaging.compare(ours, reference, mask), first_ms, render_seconds


def _measure(bench, build, facets, reference, mask):
    """Flat and corrected accuracy and cost of one glass at one facet count."""
    m = bench.mode
    scene, glass = build()
    count = cases.facetize(glass, facets, m.texture)
    entry = {"facets": count}
    keys = {"NONE": "flat", "VERTEX": "corrected", "PIXEL": "exact"}
    for correction in ("NONE", "VERTEX", "PIXEL"):
        accuracy, first_ms, render_seconds = _first_update_scored(bench, scene, glass, correction, reference, mask)
        numbers = _correction_numbers(glass) if correction == "VERTEX" else {}
        parts = {}
        update_ms, fix_ms = _timed_frames(scene, glass, m.feature_frames, parts)
        key = keys[correction]
        entry[key] = {"accuracy": accuracy, "first_update_ms": round(first_ms, 3),
                      "update_ms_median": round(update_ms, 3), "update_parts": parts,
                      "render_seconds": round(render_seconds, 3)}
        if correction != "VERTEX":
            # The same frames with the add-on's defaults (only what changed is redrawn and searched again).
            cases.set_update_options(scene, False)
            entry[key]["update_ms_defaults"] = round(_timed_frames(scene, glass, m.feature_frames)[0], 3)
            cases.set_update_options(scene, True)
        if numbers:
            entry[key].update(correction=numbers, correction_first_ms=numbers.get("correction_ms"),
                              correction_frame_ms_median=round(fix_ms, 3))
        if correction == "PIXEL":
            viewport, viewport_ms, _s = _first_update_scored(bench, scene, glass, correction, reference, mask,
                                                             for_render=False)
            entry[key].update(viewport_accuracy=viewport, viewport_first_update_ms=round(viewport_ms, 3))
    _second_round(scene, glass, m.feature_frames, entry)
    entry["gain_db"] = round(entry["corrected"]["accuracy"]["psnr_db"] - entry["flat"]["accuracy"]["psnr_db"], 3)
    entry["added_ms_per_update"] = round(entry["corrected"]["update_ms_median"] - entry["flat"]["update_ms_median"], 3)
    exact, flat = entry["exact"], entry["flat"]
    entry["exact_over_follow_db"] = round(exact["accuracy"]["psnr_db"] - entry["corrected"]["accuracy"]["psnr_db"], 3)
    entry["exact_update_ratio"] = round(exact["update_ms_median"] / max(flat["update_ms_median"], 1e-9), 3)
    entry["exact_update_ratio_defaults"] = round(exact["update_ms_defaults"] / max(flat["update_ms_defaults"], 1e-9),
                                                 3)
    entry["exact_render_ratio"] = round(exact["render_seconds"] / max(flat["render_seconds"], 1e-9), 3)
    return entry


def _second_round(scene, glass, frames, entry):
    """Exact's and Flat Panes' update times again, in the other order; each keeps its lower median.

    The machine's other loads come and go over seconds: with one stretch of each mode, Flat Panes first,
    the same Flat Panes case took 15.2 ms in one quick bench and 33.3 ms in the next (the convex panel at 8
    facets; only Exact's code differed). The rounds of each are in entry[key]["update_ms_rounds"] and
    ["update_ms_defaults_rounds"].
    """
    for correction, key in (("PIXEL", "exact"), ("NONE", "flat")):
        numbers = entry[key]
        glass.curved_glass.correction = correction
        for full, name in ((True, "update_ms_median"), (False, "update_ms_defaults")):
            cases.set_update_options(scene, full)
            scene.frame_set(1)
            update_glass(glass, scene, bpy.context.evaluated_depsgraph_get())  # as the first round's start
            parts = {}
            again = round(_timed_frames(scene, glass, frames, parts if full else None)[0], 3)
            numbers[name.replace("_median", "") + "_rounds"] = [numbers[name], again]
            if again < numbers[name]:
                numbers[name] = again
                if full:
                    numbers["update_parts"] = parts
        cases.set_update_options(scene, True)


def _one_row(bench, build, facets, reference, mask):
    """Follow Curve and Exact on the glass meshed as one row of quads: PSNR / SSIM against the scene's reference."""
    scene, glass = build()
    count = cases.facetize(glass, facets, bench.mode.texture)
    entry = {"facets": count, "rows": 1}
    for correction, key in (("VERTEX", "corrected"), ("PIXEL", "exact")):
        entry[key] = {"accuracy": _first_update_scored(bench, scene, glass, correction, reference, mask)[0]}
    entry["exact"]["viewport_accuracy"] = _first_update_scored(bench, scene, glass, "PIXEL", reference, mask,
                                                               for_render=False)[0]
    return entry


def _eevee_cost(bench, build, facets):
    """EEVEE final renders of the glass under Flat Panes and Exact: seconds of the second render of each.

    The first render of each compiles EEVEE's shaders; the second is timed.
    """
    m = bench.mode
    scene, glass = build()
    count = cases.facetize(glass, facets, m.texture)
    engine = compat.eevee_engine_id()
    out = {"facets": count, "samples": m.eevee_samples, "engine": engine}
    scene.render.engine = engine  # drawn for the engine that renders
    for correction, key in (("NONE", "flat_seconds"), ("PIXEL", "exact_seconds")):
        glass.curved_glass.correction = correction
        scene.frame_set(1)
        update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        imaging.render_linear(scene, m.eevee_samples, engine=engine)
        out[key] = round(imaging.render_linear(scene, m.eevee_samples, engine=engine)[1], 3)
    out["ratio"] = round(out["exact_seconds"] / max(out["flat_seconds"], 1e-9), 3)
    return out


def _render_cost(bench, build, facets):
    """Cycles renders of the glass under Flat Panes and Exact, each drawn as for a render: the median seconds.

    The Mode's render_pairs pairs alternate which goes first, so a machine that slows or speeds up weighs on
    both alike: one render of each swings by a third on these machines.
    """
    m = bench.mode
    scene, glass = build()
    count = cases.facetize(glass, facets, m.texture)
    seconds = {"NONE": [], "PIXEL": []}
    for pair in range(m.render_pairs):
        for correction in (("NONE", "PIXEL") if pair % 2 == 0 else ("PIXEL", "NONE")):
            glass.curved_glass.correction = correction
            scene.frame_set(1)
            update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
            seconds[correction].append(round(imaging.render_linear(scene, m.aa_samples, seed=1)[1], 3))
    flat, exact = float(np.median(seconds["NONE"])), float(np.median(seconds["PIXEL"]))
    return {"facets": count, "flat_seconds": seconds["NONE"], "exact_seconds": seconds["PIXEL"],
            "image_px": list(glass.curved_glass.image.size), "ratio": round(exact / max(flat, 1e-9), 3)}


def _reference(build, samples, floor_samples=None):
    """The mirror's reference of a scene, its glass mask, the reference's seconds and, with floor_samples, its
    noise floor: Cycles' own mirror at those samples (ours' samples) against the reference, what no reflection
    rendered at them scores above, for the noise of the render alone (None without)."""
    scene, glass = build()
    reference, seconds = cases.with_material(glass, imaging.mirror_material(),
                                             lambda: imaging.render_linear(scene, samples, seed=7))
    mask = imaging.glass_mask(scene, glass)
    floor = None
    if floor_samples is not None:
        mirror, _seconds = cases.with_material(glass, imaging.mirror_material(),
                                               lambda: imaging.render_linear(scene, floor_samples, seed=1))
        floor = imaging.psnr(mirror, reference, mask)
    return reference, mask, round(seconds, 3), floor


def run_section(bench):
    m = bench.mode
    columns, rows = m.curvature_columns, m.curvature_rows
    out = {"columns": columns, "rows": rows, "cases": [], "density": [],
           "reference": {"engine": "CYCLES", "samples": m.reference_samples, "px": list(m.size)},
           "ours_samples": m.curvature_render_samples}
    # Each scene's builder takes the glass's rows: the bench's, or one row of quads.
    scenes = [(f"paper room R = {r:g} cm (concave, seen from inside)", r,
               (lambda rows, r=r: room_case(r, columns, rows, m.size))) for r in m.curvature_radii]
    scenes.append(("convex panel: 90 degrees of R = 1.2 m seen from 3 m", None,
                   lambda rows: build_convex_panel(columns, rows, m.size)))
    if m.curvature_orthographic:
        scenes.append((f"convex panel seen by an orthographic camera ({ORTHOGRAPHIC_WIDTH:g} m wide)", None,
                       lambda rows: build_orthographic_panel(columns, rows, m.size)))
    if m.curvature_facade:
        scenes.append(("convex façade from the street: 60 degrees of R = 12 m, 2 floors", None,
                       lambda rows: build_street_facade(columns, rows, m.size)))
    one_row_facets = 16 if 16 in m.curvature_facets else max(m.curvature_facets)
    for label, radius, build_rows in scenes:
        build = (lambda build_rows=build_rows: build_rows(rows))
        reference, mask, seconds, floor = _reference(build, m.reference_samples, m.curvature_render_samples)
        case = {"scene": label, "radius_cm": radius, "reference_seconds": seconds, "mask_pixels": int(mask.sum()),
                "noise_floor_db": round(floor, 3), "facets": []}
        for facets in m.curvature_facets:
            entry = _measure(bench, build, facets, reference, mask)
            case["facets"].append(entry)
            bench.log(f"  {label}, {entry['facets']} facets: flat {entry['flat']['accuracy']['psnr_db']:.2f} dB, "
                      f"corrected {entry['corrected']['accuracy']['psnr_db']:.2f} dB, "
                      f"exact {entry['exact']['accuracy']['psnr_db']:.2f} dB "
                      f"({entry['exact']['viewport_accuracy']['psnr_db']:.2f} as the viewport draws it), "
                      f"+{entry['added_ms_per_update']:.1f} ms per update")
        # The same surface as one row of quads: the same reference.
        case["one_row"] = _one_row(bench, lambda build_rows=build_rows: build_rows(1), one_row_facets, reference,
                                   mask)
        bench.log(f"  {label}, one row of quads, {case['one_row']['facets']} facets: corrected "
                  f"{case['one_row']['corrected']['accuracy']['psnr_db']:.2f} dB, exact "
                  f"{case['one_row']['exact']['accuracy']['psnr_db']:.2f} dB "
                  f"({case['one_row']['exact']['viewport_accuracy']['psnr_db']:.2f} as the viewport draws it)")
        case["render_cost"] = _render_cost(bench, build, one_row_facets)
        bench.log(f"  {label}, Cycles render, {case['render_cost']['facets']} facets: Exact "
                  f"{case['render_cost']['ratio']:.2f}x Flat Panes (medians of {bench.mode.render_pairs})")
        out["cases"].append(case)
    if m.eevee:
        first = scenes[0][2]
        out["eevee"] = _eevee_cost(bench, lambda: first(rows), one_row_facets)
        bench.log(f"  EEVEE render, {out['eevee']['facets']} facets: flat {out['eevee']['flat_seconds']:.2f} s, "
                  f"exact {out['eevee']['exact_seconds']:.2f} s ({out['eevee']['ratio']:.2f}x)")
    # Density: the same glass with more rows costs more rays and gains accuracy.
    radius = m.curvature_radii[-1]
    reference, mask, _seconds, _floor = _reference(lambda: room_case(radius, columns, 1, m.size), m.reference_samples)
    for density_rows in m.curvature_density_rows:
        entry = _measure(bench, lambda r=density_rows: room_case(radius, columns, r, m.size),
                         m.curvature_density_facets, reference, mask)
        entry["rows"] = density_rows
        out["density"].append(entry)
        bench.log(f"  R = {radius:g}, {density_rows} rows: corrected "
                  f"{entry['corrected']['accuracy']['psnr_db']:.2f} dB, "
                  f"{entry['corrected']['correction'].get('rays', 0)} rays, "
                  f"first {entry['corrected']['correction_first_ms']:.1f} ms")
    bench.results["curvature"] = out

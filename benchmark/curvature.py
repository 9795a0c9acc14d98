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
and the update times are the viewport's (while the apple falls).
"""

import os
import time

import bpy
import numpy as np

from .. import compat
from ..scene.update import update_glass
from ..scene.runtime import RUNTIME
from . import cases, imaging, plots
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


def _timed_frames(scene, glass, frames):
    """Median update ms and median correction ms over an animation stretch."""
    totals, fixes = [], []
    for frame in range(2, 2 + frames):
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        update_glass(glass, scene, depsgraph)
        totals.append((time.perf_counter() - start) * 1000.0)
        fixes.append(RUNTIME.stats_for(glass.name).correction_ms)
    scene.frame_set(1)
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
    ours, render_seconds = imaging.render_linear(scene, bench.mode.aa_samples, seed=1)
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
        update_ms, fix_ms = _timed_frames(scene, glass, m.feature_frames)
        key = keys[correction]
        entry[key] = {"accuracy": accuracy, "first_update_ms": round(first_ms, 3),
                      "update_ms_median": round(update_ms, 3), "render_seconds": round(render_seconds, 3)}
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
    entry["gain_db"] = round(entry["corrected"]["accuracy"]["psnr_db"] - entry["flat"]["accuracy"]["psnr_db"], 3)
    entry["added_ms_per_update"] = round(entry["corrected"]["update_ms_median"] - entry["flat"]["update_ms_median"], 3)
    exact, flat = entry["exact"], entry["flat"]
    entry["exact_over_follow_db"] = round(exact["accuracy"]["psnr_db"] - entry["corrected"]["accuracy"]["psnr_db"], 3)
    entry["exact_update_ratio"] = round(exact["update_ms_median"] / max(flat["update_ms_median"], 1e-9), 3)
    entry["exact_update_ratio_defaults"] = round(exact["update_ms_defaults"] / max(flat["update_ms_defaults"], 1e-9),
                                                 3)
    entry["exact_render_ratio"] = round(exact["render_seconds"] / max(flat["render_seconds"], 1e-9), 3)
    return entry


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
    for correction, key in (("NONE", "flat_seconds"), ("PIXEL", "exact_seconds")):
        glass.curved_glass.correction = correction
        scene.frame_set(1)
        update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
        imaging.render_linear(scene, m.eevee_samples, engine=engine)
        out[key] = round(imaging.render_linear(scene, m.eevee_samples, engine=engine)[1], 3)
    out["ratio"] = round(out["exact_seconds"] / max(out["flat_seconds"], 1e-9), 3)
    return out


# Interleaved pairs of Cycles renders (Flat Panes, Exact) that time what the Exact material costs a render:
# one render of each swings by a third on these machines.
RENDER_PAIRS = 3


def _render_cost(bench, build, facets):
    """Cycles renders of the glass under Flat Panes and Exact, each drawn as for a render: the median seconds.

    The pairs alternate which goes first, so a machine that slows or speeds up weighs on both alike.
    """
    m = bench.mode
    scene, glass = build()
    count = cases.facetize(glass, facets, m.texture)
    seconds = {"NONE": [], "PIXEL": []}
    for pair in range(RENDER_PAIRS):
        for correction in (("NONE", "PIXEL") if pair % 2 == 0 else ("PIXEL", "NONE")):
            glass.curved_glass.correction = correction
            scene.frame_set(1)
            update_glass(glass, scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
            seconds[correction].append(round(imaging.render_linear(scene, m.aa_samples, seed=1)[1], 3))
    flat, exact = float(np.median(seconds["NONE"])), float(np.median(seconds["PIXEL"]))
    return {"facets": count, "flat_seconds": seconds["NONE"], "exact_seconds": seconds["PIXEL"],
            "image_px": list(glass.curved_glass.image.size), "ratio": round(exact / max(flat, 1e-9), 3)}


def _reference(build, samples):
    scene, glass = build()
    reference, seconds = cases.with_material(glass, imaging.mirror_material(),
                                             lambda: imaging.render_linear(scene, samples, seed=7))
    return reference, imaging.glass_mask(scene, glass), round(seconds, 3)


def run_section(bench):
    m = bench.mode
    columns, rows = m.curvature_columns, m.curvature_rows
    out = {"columns": columns, "rows": rows, "cases": [], "density": [],
           "reference": {"engine": "CYCLES", "samples": m.reference_samples, "px": list(m.size)}}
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
        reference, mask, seconds = _reference(build, m.reference_samples)
        case = {"scene": label, "radius_cm": radius, "reference_seconds": seconds, "mask_pixels": int(mask.sum()),
                "facets": []}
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
                  f"{case['render_cost']['ratio']:.2f}x Flat Panes (medians of {RENDER_PAIRS})")
        out["cases"].append(case)
    if m.eevee:
        first = scenes[0][2]
        out["eevee"] = _eevee_cost(bench, lambda: first(rows), one_row_facets)
        bench.log(f"  EEVEE render, {out['eevee']['facets']} facets: flat {out['eevee']['flat_seconds']:.2f} s, "
                  f"exact {out['eevee']['exact_seconds']:.2f} s ({out['eevee']['ratio']:.2f}x)")
    # Density: the same glass with more rows costs more rays and gains accuracy.
    radius = m.curvature_radii[-1]
    reference, mask, _seconds = _reference(lambda: room_case(radius, columns, 1, m.size), m.reference_samples)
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


def targets(results):
    out = []
    section = results.get("curvature")
    if not section:
        return out
    for case in section["cases"]:
        sixteen = next((e for e in case["facets"] if e["facets"] == 16), None)
        if sixteen is not None:
            value = sixteen["corrected"]["accuracy"]["psnr_db"]
            out.append({"name": f"16 facets with curvature correction >= 25 dB ({case['scene']})",
                        "target": ">= 25 dB", "value": value, "unit": "dB", "met": value >= 25.0,
                        "note": f"flat: {sixteen['flat']['accuracy']['psnr_db']:.2f} dB"})
    for case in section["cases"]:
        for facets, goal in ((16, 35.0), (64, 40.0)):
            entry = next((e for e in case["facets"] if e["facets"] == facets and "exact" in e), None)
            if entry is not None:
                value = entry["exact"]["accuracy"]["psnr_db"]
                viewport = entry["exact"].get("viewport_accuracy", {}).get("psnr_db")
                as_viewport = f"; as the viewport draws it (anti-aliasing off) {viewport:.2f} dB" if viewport else ""
                note = f"Follow Curve: {entry['corrected']['accuracy']['psnr_db']:.2f} dB{as_viewport}"
                one_row = case.get("one_row")
                if facets == 16 and one_row is not None and one_row["facets"] == 16:
                    # The issue asks the same of the glass meshed as one row of quads: the lower counts.
                    row_value = one_row["exact"]["accuracy"]["psnr_db"]
                    note = (f"{section['rows']} rows {value:.2f} dB, one row {row_value:.2f} dB; Follow Curve "
                            f"{entry['corrected']['accuracy']['psnr_db']:.2f} / "
                            f"{one_row['corrected']['accuracy']['psnr_db']:.2f} dB{as_viewport}")
                    value = min(value, row_value)
                out.append({"name": f"{facets} facets with Exact curvature >= {goal:g} dB ({case['scene']})",
                            "target": f">= {goal:g} dB", "value": value, "unit": "dB", "met": value >= goal,
                            "note": note})
    entries = [e for case in section["cases"] for e in case["facets"]] + list(section["density"])
    exact_entries = [e for e in entries if "exact" in e]
    if exact_entries:
        below = [e for e in exact_entries if e["exact_over_follow_db"] < 0]
        out.append({"name": "Exact never below Follow Curve (every curvature case)",
                    "target": "exact PSNR >= corrected PSNR", "value": len(exact_entries) - len(below),
                    "unit": f"of {len(exact_entries)} cases", "met": not below,
                    "note": "; ".join(f"{e['facets']} facets: {e['exact_over_follow_db']:+.2f} dB" for e in below)
                    or "none below"})
        ratios = sorted(e["exact_update_ratio"] for e in exact_entries)
        out.append({"name": "Exact update <= 1.3x Flat Panes (worst case)", "target": "<= 1.3x", "value": ratios[-1],
                    "unit": "x", "met": ratios[-1] <= 1.3,
                    "note": f"median update while the apple falls, every pane redrawn; median case "
                            f"{ratios[len(ratios) // 2]:.2f}x"})
        defaults = sorted(e["exact_update_ratio_defaults"] for e in exact_entries if "exact_update_ratio_defaults" in e)
        if defaults:
            out.append({"name": "Exact update <= 1.3x Flat Panes with the add-on's defaults (worst case)",
                        "target": "<= 1.3x", "value": defaults[-1], "unit": "x", "met": defaults[-1] <= 1.3,
                        "note": f"the same frames, only what changed redrawn (and searched again); median case "
                                f"{defaults[len(defaults) // 2]:.2f}x"})
        costs = [case["render_cost"] for case in section["cases"] if "render_cost" in case]
        if costs:
            render = max(c["ratio"] for c in costs)
            single = max(e["exact_render_ratio"] for e in exact_entries)
            note = (f"median of {len(costs[0]['flat_seconds'])} interleaved renders of each per scene, at "
                    f"{costs[0]['facets']} facets (Exact's image {costs[0]['image_px'][0]} x "
                    f"{costs[0]['image_px'][1]} in the first); one render of each per case: worst {single:.2f}x; "
                    "emission-only scenes: almost all of a sample's work is shading")
        else:
            render = max(e["exact_render_ratio"] for e in exact_entries)
            note = "one render of each per case; emission-only scenes: almost all of a sample's work is shading"
        out.append({"name": "Cycles render with Exact <= 1.25x the UV material (worst case)", "target": "<= 1.25x",
                    "value": render, "unit": "x", "met": render <= 1.25, "note": note})
    worse = [e for e in entries if e["gain_db"] < 0]
    out.append({"name": "the correction never makes things worse (every curvature case)",
                "target": "corrected PSNR >= flat PSNR", "value": len(entries) - len(worse),
                "unit": f"of {len(entries)} cases", "met": not worse,
                "note": "; ".join(f"{e['facets']} facets: {e['gain_db']:+.2f} dB" for e in worse) or "none worse"})
    return out


def markdown(results):
    section = results.get("curvature")
    if not section:
        return []
    lines = ["## Curvature correction: smooth glass against Cycles' mirror on it", "",
             f"Glass of {section['columns']} smooth columns x {section['rows']} rows; reference Cycles "
             f"{section['reference']['samples']} samples at {'x'.join(map(str, section['reference']['px']))}. "
             "Update times are medians over the falling apple, with every facet redrawn (defaults: the same "
             "frames with the add-on's defaults, only what changed redrawn); the correction's own "
             "time is all rays on the first update, and only rays the apple crossed after. Scored images are "
             "drawn as for a render (Render anti-aliasing); exact viewport: drawn as the viewport draws it "
             "(Viewport anti-aliasing).", "",
             "| scene | facets | flat PSNR / SSIM | corrected PSNR / SSIM | exact PSNR / SSIM | exact viewport PSNR "
             "| gain dB | update ms flat / corrected / exact | defaults ms flat / exact | render s flat / exact "
             "| correction ms first / per frame | rays (kept flat of corners) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for case in section["cases"]:
        for e in case["facets"]:
            f, c = e["flat"], e["corrected"]
            n = c.get("correction", {})
            x = e.get("exact")
            exact_text = (f"{x['accuracy']['psnr_db']:.2f} / {x['accuracy']['ssim']:.3f}" if x else "–")
            viewport_text = f"{x['viewport_accuracy']['psnr_db']:.2f}" if x and "viewport_accuracy" in x else "–"
            exact_ms = f" / {x['update_ms_median']:.1f}" if x else ""
            render_text = (f"{f.get('render_seconds', 0):.2f} / {x.get('render_seconds', 0):.2f}" if x else "–")
            defaults_text = (f"{f['update_ms_defaults']:.1f} / {x['update_ms_defaults']:.1f}"
                             if x and "update_ms_defaults" in x else "–")
            lines.append(f"| {case['scene']} | {e['facets']} | {f['accuracy']['psnr_db']:.2f} / "
                         f"{f['accuracy']['ssim']:.3f} | {c['accuracy']['psnr_db']:.2f} / {c['accuracy']['ssim']:.3f} "
                         f"| {exact_text} | {viewport_text} | {e['gain_db']:+.2f} | {f['update_ms_median']:.1f} / "
                         f"{c['update_ms_median']:.1f}{exact_ms} | {defaults_text} | {render_text} | "
                         f"{c.get('correction_first_ms', 0):.1f} / {c.get('correction_frame_ms_median', 0):.1f} | "
                         f"{n.get('rays', '–')} ({n.get('kept_flat', '–')} of {n.get('corners', '–')}) |")
    lines.append("")
    if section["density"]:
        lines += ["### Density: rows of the glass mesh (the last room, "
                  f"{section['density'][0]['facets']} facets)", "",
                  "| rows | rays | corrected PSNR | exact PSNR | correction ms, first update | update ms corrected |",
                  "|---|---|---|---|---|---|"]
        for e in section["density"]:
            c = e["corrected"]
            x = e.get("exact")
            lines.append(f"| {e['rows']} | {c.get('correction', {}).get('rays', '–')} | "
                         f"{c['accuracy']['psnr_db']:.2f} | {x['accuracy']['psnr_db'] if x else float('nan'):.2f} | "
                         f"{c.get('correction_first_ms', 0):.1f} | {c['update_ms_median']:.1f} |")
        lines.append("")
    one_rows = [(case["scene"], case["one_row"]) for case in section["cases"] if case.get("one_row")]
    if one_rows:
        lines += ["### One row of quads: each scene's glass meshed as a single row (the same surface and reference)",
                  "", "| scene | facets | corrected PSNR / SSIM | exact PSNR / SSIM | exact viewport PSNR |",
                  "|---|---|---|---|---|"]
        for scene, e in one_rows:
            c, x = e["corrected"]["accuracy"], e["exact"]["accuracy"]
            viewport = e["exact"].get("viewport_accuracy")
            viewport_text = f"{viewport['psnr_db']:.2f}" if viewport else "–"
            lines.append(f"| {scene} | {e['facets']} | {c['psnr_db']:.2f} / {c['ssim']:.3f} | "
                         f"{x['psnr_db']:.2f} / {x['ssim']:.3f} | {viewport_text} |")
        lines.append("")
    costs = [(case["scene"], case["render_cost"]) for case in section["cases"] if case.get("render_cost")]
    if costs:
        lines += ["### Cycles render cost: Flat Panes and Exact, interleaved renders of each, drawn as for a render",
                  "", "| scene | facets | Exact's image px | flat s | exact s | ratio of medians |",
                  "|---|---|---|---|---|---|"]
        for scene, c in costs:
            lines.append(f"| {scene} | {c['facets']} | {c['image_px'][0]} x {c['image_px'][1]} | "
                         f"{', '.join(f'{v:.2f}' for v in c['flat_seconds'])} | "
                         f"{', '.join(f'{v:.2f}' for v in c['exact_seconds'])} | {c['ratio']:.2f}x |")
        lines.append("")
    eevee = section.get("eevee")
    if eevee:
        lines += [f"EEVEE ({eevee['engine']}, {eevee['samples']} samples) renders the first scene at "
                  f"{eevee['facets']} facets in {eevee['flat_seconds']:.2f} s with Flat Panes and "
                  f"{eevee['exact_seconds']:.2f} s with Exact ({eevee['ratio']:.2f}x): the same node tree (Exact's "
                  "image has four times the texels, drawn as for a render), the second render of each (the first "
                  "compiles shaders).", ""]
    lines += [plot_legend(results), ""]
    return lines


SCENE_COLORS = ("ours", "ours_smooth", "cubemap", "cycles", "eevee", "paper")
COLOR_NAMES = {"ours": "blue", "ours_smooth": "green", "cubemap": "orange", "cycles": "purple", "eevee": "teal",
               "paper": "red"}


def write_plot(results, out):
    """curvature_psnr.png: PSNR against facets per scene, flat panes dashed, corrected solid."""
    section = results.get("curvature")
    if not section or not any(case["facets"] for case in section["cases"]):
        return []
    canvas = plots.Canvas(x_log=True)
    xs = [e["facets"] for case in section["cases"] for e in case["facets"]]
    ys = [e[k]["accuracy"]["psnr_db"] for case in section["cases"] for e in case["facets"]
          for k in ("flat", "corrected", "exact") if k in e]
    canvas.set_ranges(xs, ys + [25.0])
    canvas.axes("FACETS", "PSNR DB")
    canvas.hline(25.0, plots.COLORS["target"], 1, 6)
    for index, case in enumerate(section["cases"]):
        color = plots.COLORS[SCENE_COLORS[index % len(SCENE_COLORS)]]
        fx = [e["facets"] for e in case["facets"]]
        canvas.line(fx, [e["flat"]["accuracy"]["psnr_db"] for e in case["facets"]], color, 2, dash=8)
        corrected = [e["corrected"]["accuracy"]["psnr_db"] for e in case["facets"]]
        canvas.line(fx, corrected, color, 3)
        canvas.markers(fx, corrected, color, "square", 4)
        exact = [e["exact"]["accuracy"]["psnr_db"] if "exact" in e else None for e in case["facets"]]
        canvas.line(fx, exact, color, 1, dash=3)
    path = os.path.join(out, "curvature_psnr.png")
    imaging.save_png(canvas.rgba(), path)
    return [path]


def plot_legend(results):
    section = results.get("curvature") or {}
    names = "; ".join(f"{COLOR_NAMES[SCENE_COLORS[i % len(SCENE_COLORS)]]}: {case['scene']}"
                      for i, case in enumerate(section.get("cases", [])))
    return (f"- `curvature_psnr.png`: PSNR against facets (log) on smooth glass; dashed: flat panes, solid: with "
            f"the curvature correction (Follow Curve), thin dotted: Exact; grey dashed: 25 dB. {names}.")

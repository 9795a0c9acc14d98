"""The curvature section's report: its targets, its Markdown and its plot (benchmark/curvature.py measures)."""

import os

from . import imaging, plots


def _scene_of(section, entry):
    cases = (case["scene"] for case in section["cases"] if any(e is entry for e in case["facets"]))
    return next(cases, "density sweep")


def update_parts_note(entry, scene):
    """Where an entry's Exact update goes against Flat Panes', in words ("" where the bench did not record it)."""
    exact, flat = entry["exact"].get("update_parts"), entry["flat"].get("update_parts")
    if not exact or not flat:
        return ""
    return (f"; worst, {scene} at {entry['facets']} facets (medians, ms): Exact "
            f"{entry['exact']['update_ms_median']:.1f}, of it the panes {exact['panes_ms']:.1f} "
            f"({exact['draw_calls']:.0f} objects drawn), the search {exact['search_ms']:.1f}, the rest "
            f"{exact['other_ms']:.1f}; Flat Panes {entry['flat']['update_ms_median']:.1f}, of it the panes "
            f"{flat['panes_ms']:.1f} ({flat['draw_calls']:.0f} objects drawn), the rest {flat['other_ms']:.1f}")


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
                floor = case.get("noise_floor_db")
                as_viewport += f"; Cycles' mirror itself at the same samples {floor:.2f} dB" if floor else ""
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
        worst = max(exact_entries, key=lambda e: e["exact_update_ratio"])
        out.append({"name": "Exact update <= 1.3x Flat Panes (worst case)", "target": "<= 1.3x", "value": ratios[-1],
                    "unit": "x", "met": ratios[-1] <= 1.3,
                    "note": f"median update while the apple falls, every pane redrawn; median case "
                            f"{ratios[len(ratios) // 2]:.2f}x{update_parts_note(worst, _scene_of(section, worst))}"})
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
             f"{section['reference']['samples']} samples at {'x'.join(map(str, section['reference']['px']))}, "
             f"ours {section.get('ours_samples', '?')} samples. "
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
    floors = [(case["scene"], case["noise_floor_db"]) for case in section["cases"] if "noise_floor_db" in case]
    if floors:
        lines += ["Cycles' own mirror at the samples ours is rendered with, against the reference (the render's "
                  "noise alone: no reflection rendered at those samples scores much above it): "
                  + "; ".join(f"{scene} {floor:.2f} dB" for scene, floor in floors) + ".", ""]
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

"""The targets a run is judged by, the plots and the image strip."""

import math
import os

import numpy as np

from . import config, curvature_report, features_report, imaging, orbit, plots

# The accuracy section's points of the add-on itself: Flat Panes at the paper's case and the scaling's
# facet counts, and Exact at a few.
OURS_METHODS = ("ours", "ours_scaling", "ours_follow", "ours_exact")
CURVATURE_LABELS = {"ours_follow": ", Follow Curve", "ours_exact": ", Exact"}


def _at_texture(point, results):
    """' at N px' where a point of ours was drawn at another resolution than the run's own."""
    texture = point.get("texture_px")
    own = (results.get("settings") or {}).get("texture_resolution")
    return f" at {texture} px" if texture is not None and texture != own else ""


def _entry(results, radius, facets):
    for e in results.get("table2", []):
        p = e["params"]
        if p["radius_cm"] == radius and p["facets_requested"] == facets:
            return e
    return None


def targets(results):
    out = []
    renderer = ((results.get("header") or {}).get("gpu") or {}).get("renderer", "")
    e = _entry(results, 80.0, 40) or next(
        (x for x in results.get("table2", []) if x["params"]["radius_cm"] == 80.0 and x["params"]["facets_requested"]),
        None)
    if e is not None:
        n = e["params"]["facets"]
        ms = e["timings"]["update_ms"]["median"]
        note = f"median of {e['timings']['update_ms']['n']} frames on {renderer}"
        if "llvmpipe" not in renderer.lower():
            note += " (the target is stated for llvmpipe; this GPU is another)"
        out.append({"name": f"R = 80 cm, {n} facets: one reflection update <= 100 ms", "target": "<= 100 ms",
                    "value": round(ms, 1), "unit": "ms", "met": ms <= config.TARGETS["update_ms_r80_40"],
                    "note": note})
        psnr = e["accuracy"]["faceted"]["psnr_db"]
        fixed = [x["accuracy"]["faceted"]["psnr_db"] for x in results["table2"] if x["params"]["facets_requested"]]
        out.append({"name": f">= 35 dB PSNR against the faceted reference (R = 80 cm, {n} facets)",
                    "target": ">= 35 dB",
                    "value": psnr, "unit": "dB", "met": psnr >= config.TARGETS["psnr_faceted_db"],
                    "note": f"lowest over the fixed-count Table 2 cases: {min(fixed):.2f} dB"})
    sweeps = (results.get("accuracy") or {}).get("cycles_sweep") or {}
    for kind, label in (("faceted", "the faceted glass"), ("smooth", "the smooth curved glass"),
                        ("smooth_exact", "the smooth curved glass with Exact curvature")):
        s = sweeps.get(kind)
        if not s:
            continue
        needed = s["samples_to_match_ours"]
        px, hd = "x".join(map(str, s["px"])), "x".join(map(str, s["hd_px"]))
        matched = (f"Cycles needs {needed} samples to match ours ({s['ours_psnr_db']:.2f} dB) at {px}"
                   if needed else f"no tested sample count matched ours ({s['ours_psnr_db']:.2f} dB) at {px}; "
                   f"{s['cycles_hd_samples']} samples used, a lower bound on Cycles' time")
        out.append({
            "name": f"equal accuracy at >= 50x less time than Cycles at {hd}, on {label}",
            "target": ">= 50x", "value": s["speedup_hd"], "unit": "x",
            "met": s["speedup_hd"] >= config.TARGETS["cycles_speedup"] if needed else None,
            "note": f"{matched}; Cycles {s['cycles_hd_ms']:.0f} ms at {hd} vs ours {s['ours_hd_ms']:.0f} ms "
                    f"(update + GPU drawing at {hd}); at {px}: {s['speedup']:.2f}x "
                    f"({s['cycles_ms']:.0f} vs {s['ours_ms']:.0f} ms)",
        })
    methods = (results.get("accuracy") or {}).get("methods") or []
    ours = [m for m in methods if m["method"] in OURS_METHODS]
    cubes = [m for m in methods if m["method"] == "cubemap"]
    if cubes and ours:
        details, verdicts = [], []
        fastest = min(ours, key=lambda o: o["time_ms"])
        for c in cubes:
            within = [o for o in ours if o["time_ms"] <= c["time_ms"]]
            if not within:
                details.append(f"cube {c['face_px']} px ({c['time_ms']:.1f} ms, {c['psnr_db']:.2f} dB): no ours "
                               f"point as fast (the fastest, {fastest['facets']} facets, {fastest['time_ms']:.1f} ms, "
                               f"scores {fastest['psnr_db']:.2f} dB)")
                continue
            best = max(within, key=lambda o: o["psnr_db"])
            verdicts.append(best["psnr_db"] > c["psnr_db"])
            details.append(f"cube {c['face_px']} px {c['time_ms']:.1f} ms {c['psnr_db']:.2f} dB vs ours "
                           f"{best['facets']} facets{CURVATURE_LABELS.get(best['method'], '')}"
                           f"{_at_texture(best, results)} {best['time_ms']:.1f} ms {best['psnr_db']:.2f} dB")
        out.append({"name": "a per-frame cube map beaten on accuracy at equal time (near-field room)",
                    "target": "ours PSNR > cube map PSNR at <= its time",
                    "value": sum(verdicts),
                    "unit": f"of {len(verdicts)} comparable cube sizes ({len(cubes) - len(verdicts)} faster than "
                            "any ours point)",
                    "met": (all(verdicts) if verdicts else None), "note": "; ".join(details)})
    out += curvature_report.targets(results)
    out += features_report.targets(results, config.TARGETS["coplanar_wall_ratio"])
    out += orbit.targets(results.get("orbit"))
    return out


# Markdown ------------------------------------------------------------------------


# Plots ---------------------------------------------------------------------------


def _save(canvas, out, name):
    path = os.path.join(out, name)
    imaging.save_png(canvas.rgba(), path)
    return path


def write_plots(results, out):
    files = []
    C = plots.COLORS
    sc = results.get("scaling") or {}
    t2 = results.get("table2") or []
    fac = sc.get("facets") or []
    if fac:
        xs = [e["params"]["facets"] for e in fac]
        ys = [e["timings"]["update_ms"]["median"] for e in fac]
        paper_pts = [(f, ms) for _r, f, ms, _fps in config.PAPER_TABLE2]
        ours_t2 = [(e["params"]["facets"], e["timings"]["update_ms"]["median"]) for e in t2]
        cv = plots.Canvas(x_log=True, y_log=True)
        all_y = ys + [113.0 * x for x in xs] + [p[1] for p in paper_pts] + [p[1] for p in ours_t2]
        cv.set_ranges(xs + [1], all_y)
        cv.axes("FACETS", "MS PER UPDATE")
        cv.function(lambda x: 113.0 * x, C["paper"], 2, dash=8)
        cv.markers([p[0] for p in paper_pts], [p[1] for p in paper_pts], C["paper"], "diamond", 6)
        cv.line(xs, ys, C["ours"], 3)
        cv.markers(xs, ys, C["ours"], "square", 4)
        cv.markers([p[0] for p in ours_t2], [p[1] for p in ours_t2], C["ours_smooth"], "ring", 6)
        files.append(_save(cv, out, "time_vs_facets.png"))

        faceted = [e["accuracy"]["faceted"]["psnr_db"] for e in fac]
        smooth = [e["accuracy"]["smooth"]["psnr_db"] for e in fac]
        cubes = [m["psnr_db"] for m in (results.get("accuracy") or {}).get("methods", []) if m["method"] == "cubemap"]
        cv = plots.Canvas(x_log=True)
        cv.set_ranges(xs, faceted + smooth + [35.0] + cubes)
        cv.axes("FACETS", "PSNR DB")
        cv.hline(35.0, C["target"], 1, 6)
        if cubes:
            cv.hline(max(cubes), C["cubemap"], 2, 10)
        cv.line(xs, faceted, C["ours"], 3)
        cv.markers(xs, faceted, C["ours"], "square", 4)
        cv.line(xs, smooth, C["ours_smooth"], 3)
        cv.markers(xs, smooth, C["ours_smooth"], "square", 4)
        files.append(_save(cv, out, "psnr_vs_facets.png"))

    methods = (results.get("accuracy") or {}).get("methods") or []
    if methods:
        groups = {}
        for m in methods:
            kind = "ours" if m["method"] in ("ours", "ours_scaling") else m["method"]
            groups.setdefault(kind, []).append(m)
        cv = plots.Canvas(x_log=True)
        cv.set_ranges([m["time_ms"] for m in methods], [m["psnr_db"] for m in methods])
        cv.axes("MS PER FRAME", "PSNR DB")
        style = {"ours": ("ours", "square"), "ours_exact": ("ours_smooth", "square"),
                 "ours_follow": ("ours_follow", "square"), "cubemap": ("cubemap", "ring"),
                 "cycles": ("cycles", "cross"), "eevee": ("eevee", "diamond")}
        for kind, members in groups.items():
            color, shape = style.get(kind, ("target", "square"))
            members = sorted(members, key=lambda m: m["time_ms"])
            if kind == "ours":
                scaling = [m for m in members if m["method"] == "ours_scaling"]
                if scaling:
                    sc_sorted = sorted(scaling, key=lambda m: m["facets"])
                    cv.line([m["time_ms"] for m in sc_sorted], [m["psnr_db"] for m in sc_sorted], C[color], 2)
            elif len(members) > 1:
                cv.line([m["time_ms"] for m in members], [m["psnr_db"] for m in members], C[color], 2)
            cv.markers([m["time_ms"] for m in members], [m["psnr_db"] for m in members], C[color], shape, 5)
        files.append(_save(cv, out, "pareto.png"))

    for key, name, title, getter in (
            ("polygons", "scaling_polygons.png", "SCENE POLYGONS", lambda e: e["params"]["scene_polygons"]),
            ("resolution", "scaling_resolution.png", "TEXELS PER FACET SIDE",
             lambda e: e["params"]["texture_resolution"])):
        series = sc.get(key) or []
        if not series:
            continue
        xs = [getter(e) for e in series]
        ys = [e["timings"]["update_ms"]["median"] for e in series]
        draws = [e["timings"]["draw_ms"]["median"] for e in series]
        cv = plots.Canvas(x_log=True, y_log=True)
        cv.set_ranges(xs, ys + draws)
        cv.axes(title, "MS PER UPDATE")
        cv.line(xs, ys, C["ours"], 3)
        cv.markers(xs, ys, C["ours"], "square", 4)
        cv.line(xs, draws, C["ours_smooth"], 2, dash=6)
        files.append(_save(cv, out, name))
    return files


def write_strip(bench, out):
    """The same frame by every method, and its difference to the reference."""
    radius, facets = bench.paper_case()
    key = ("inf" if radius is None or math.isinf(radius) else f"{radius:g}")
    refs = bench._smooth_refs.get(key)
    if refs is None:
        return None
    ref, mask, _info = refs
    panels = [("REFERENCE", ref)]
    ours = bench.images.get(("smooth", (key, facets)))
    if ours is not None:
        panels.append((f"OURS {facets} FACETS", ours))
    face = bench.images.get("cubemap_face")
    if face is not None and ("cubemap", face) in bench.images:
        panels.append((f"CUBE MAP {face}", bench.images[("cubemap", face)]))
    matched = bench.images.get("cycles_matched")
    if matched is not None and ("cycles", matched) in bench.images:
        panels.append((f"CYCLES {matched} SPP", bench.images[("cycles", matched)]))
    if bench.images.get("eevee") is not None:
        panels.append(("EEVEE", bench.images["eevee"]))
    rows_any = np.flatnonzero(mask.any(axis=1))
    cols_any = np.flatnonzero(mask.any(axis=0))
    if len(rows_any) == 0:
        return None
    pad = 6
    y0, y1 = max(rows_any[0] - pad, 0), min(rows_any[-1] + pad + 1, mask.shape[0])
    x0, x1 = max(cols_any[0] - pad, 0), min(cols_any[-1] + pad + 1, mask.shape[1])
    scale = max(1, int(round(240 / max(y1 - y0, 1))))
    gap, label_h = 4, 16
    tiles_top, tiles_bottom = [], []
    for _name, image in panels:
        crop = (slice(y0, y1), slice(x0, x1))
        top = imaging.display_rgba(image[crop])
        bottom = imaging.difference_rgba(image[crop], ref[crop], mask[crop])
        tiles_top.append(np.kron(top, np.ones((scale, scale, 1), dtype=np.float32)))
        tiles_bottom.append(np.kron(bottom, np.ones((scale, scale, 1), dtype=np.float32)))
    th, tw = tiles_top[0].shape[:2]
    width = len(panels) * (tw + gap) + gap
    height = 2 * (th + label_h) + 3 * gap
    canvas = plots.Canvas(width, height, margin=(0, 0, 0, 0))
    for i, (name, _image) in enumerate(panels):
        x = gap + i * (tw + gap)
        canvas.text(x, gap, name[: max(1, tw // 8)])
        canvas.pixels[gap + label_h: gap + label_h + th, x: x + tw] = tiles_top[i]
        yb = 2 * gap + label_h + th
        canvas.text(x, yb, "DIFFERENCE X4" if i else "")
        canvas.pixels[yb + label_h: yb + label_h + th, x: x + tw] = tiles_bottom[i]
    path = os.path.join(out, "strip.png")
    imaging.save_png(canvas.pixels, path)
    return path

"""results.json checks, the targets, results.md, the plots and the image strip."""

import math
import os

import numpy as np

from . import config, imaging, plots

MODES = ("full", "quick", "smoke")


# JSON ------------------------------------------------------------------------


def sanitise(value):
    """Plain JSON values: numpy scalars to Python, tuples to lists, inf/NaN to None."""
    if isinstance(value, dict):
        return {str(k): sanitise(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [sanitise(v) for v in value]
    if isinstance(value, np.ndarray):
        return sanitise(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def _positive(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _non_negative(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0


def _check_summary(problems, where, s, positive=True, min_n=1):
    if not isinstance(s, dict):
        problems.append(f"{where}: missing")
        return
    ok = _positive if positive else _non_negative
    for key in ("median", "min", "max"):
        if not ok(s.get(key)):
            problems.append(f"{where}.{key} = {s.get(key)!r} is not a {'positive' if positive else 'non-negative'} "
                            "number")
    if all(_non_negative(s.get(k)) for k in ("median", "min", "max")):
        if not s["min"] <= s["median"] <= s["max"]:
            problems.append(f"{where}: min <= median <= max does not hold ({s})")
    if not isinstance(s.get("n"), int) or s["n"] < min_n:
        problems.append(f"{where}.n = {s.get('n')!r}, fewer than {min_n} frames")


def _check_accuracy(problems, where, a, low=10.0, high=80.0):
    if not isinstance(a, dict):
        problems.append(f"{where}: missing")
        return
    p = a.get("psnr_db")
    if not isinstance(p, (int, float)) or not low <= p <= high:
        problems.append(f"{where}.psnr_db = {p!r} is outside the plausible {low}-{high} dB")
    s = a.get("ssim")
    if not isinstance(s, (int, float)) or not -1.0 <= s <= 1.0:
        problems.append(f"{where}.ssim = {s!r} is outside [-1, 1]")
    if not _positive(a.get("pixels", 1)):
        problems.append(f"{where}.pixels = {a.get('pixels')!r}: no glass pixels were compared")


def _check_timings(problems, where, t, min_n, full=True):
    if not isinstance(t, dict):
        problems.append(f"{where}: missing")
        return
    _check_summary(problems, f"{where}.update_ms", t.get("update_ms"), True, min_n)
    _check_summary(problems, f"{where}.draw_ms", t.get("draw_ms"), True, min_n)
    for key in ("readback_ms", "upload_ms", "other_ms"):
        _check_summary(problems, f"{where}.{key}", t.get(key), False, min_n)
    if all(isinstance(t.get(k), dict) and _positive(t[k].get("median")) for k in ("update_ms", "draw_ms")):
        if t["draw_ms"]["median"] > t["update_ms"]["median"] * 1.001:
            problems.append(f"{where}: the draw share exceeds the whole update")
    for key in ("fps", "texture_bytes", "peak_rss_bytes", "first_update_ms"):
        if not _positive(t.get(key)):
            problems.append(f"{where}.{key} = {t.get(key)!r} is not positive")
    facets, groups = t.get("facets"), t.get("groups")
    rendered = t.get("facets_rendered_per_frame")
    if not isinstance(facets, int) or facets < 1:
        problems.append(f"{where}.facets = {facets!r}")
    elif not isinstance(groups, int) or not 1 <= groups <= facets:
        problems.append(f"{where}.groups = {groups!r} for {facets} facets")
    elif not isinstance(rendered, int) or not 0 <= rendered <= groups:
        problems.append(f"{where}: {rendered!r} of {groups} cameras re-rendered per frame")
    elif full and rendered != groups:
        problems.append(f"{where}: a full update re-rendered {rendered} of {groups} cameras")


def validate(results):
    """Problems with a results.json object, as sentences; empty when it is well formed and sane."""
    problems = []
    if results.get("schema") != "cgr-bench/1":
        problems.append(f"schema is {results.get('schema')!r}")
    mode = results.get("mode")
    if mode not in MODES:
        problems.append(f"mode is {mode!r}")
    min_n = 2 if mode == "smoke" else 5
    header = results.get("header") or {}
    gpu = header.get("gpu") or {}
    if not gpu.get("renderer"):
        problems.append("header.gpu.renderer is empty")
    for key in ("cpu_model", "blender_version", "date"):
        if not header.get(key):
            problems.append(f"header.{key} is empty")
    if not _positive(header.get("cpu_cores")):
        problems.append("header.cpu_cores is not positive")
    table2 = results.get("table2")
    if not table2:
        problems.append("table2 is empty")
    for entry in table2 or []:
        where = f"table2[{entry.get('id')}]"
        _check_timings(problems, f"{where}.timings", entry.get("timings"), min_n)
        if entry.get("timings_default") is not None:
            _check_timings(problems, f"{where}.timings_default", entry["timings_default"], min_n, full=False)
        acc = entry.get("accuracy") or {}
        _check_accuracy(problems, f"{where}.accuracy.faceted", acc.get("faceted"))
        _check_accuracy(problems, f"{where}.accuracy.smooth", acc.get("smooth"))
        if entry.get("paper") and not _positive(entry.get("ratio_paper_over_ours")):
            problems.append(f"{where}.ratio_paper_over_ours is not positive")
    t3 = results.get("table3") or {}
    for side in ("ours", "cubemap"):
        part = t3.get(side)
        if not isinstance(part, dict):
            problems.append(f"table3.{side} is missing")
            continue
        _check_summary(problems, f"table3.{side}.generation_ms", part.get("generation_ms"), True, min_n)
        _check_summary(problems, f"table3.{side}.drawing_ms", part.get("drawing_ms"), True, 1)
        _check_accuracy(problems, f"table3.{side}.accuracy", part.get("accuracy"), low=5.0)
    acc = results.get("accuracy") or {}
    methods = acc.get("methods") or []
    kinds = {m.get("method") for m in methods}
    for needed in ("ours", "cubemap", "cycles"):
        if needed not in kinds:
            problems.append(f"accuracy.methods has no {needed!r} entry")
    for i, m in enumerate(methods):
        if not _positive(m.get("time_ms")):
            problems.append(f"accuracy.methods[{i}] ({m.get('method')}).time_ms = {m.get('time_ms')!r}")
        _check_accuracy(problems, f"accuracy.methods[{i}] ({m.get('method')})", m, low=5.0, high=100.0)
    for kind in ("smooth", "faceted"):
        sweep = (acc.get("cycles_sweep") or {}).get(kind)
        if not isinstance(sweep, dict):
            problems.append(f"accuracy.cycles_sweep.{kind} is missing")
            continue
        for key in ("cycles_ms", "cycles_hd_ms", "ours_ms", "ours_hd_ms", "speedup", "speedup_hd"):
            if not _positive(sweep.get(key)):
                problems.append(f"accuracy.cycles_sweep.{kind}.{key} = {sweep.get(key)!r}")
        rows = sweep.get("rows") or []
        if not rows:
            problems.append(f"accuracy.cycles_sweep.{kind}.rows is empty")
        psnrs = [r.get("psnr_db") for r in rows]
        if any(not isinstance(p, (int, float)) for p in psnrs):
            problems.append(f"accuracy.cycles_sweep.{kind}: a PSNR is missing")
    scaling = results.get("scaling") or {}
    for key in ("facets", "polygons", "resolution"):
        series = scaling.get(key)
        if not series:
            problems.append(f"scaling.{key} is empty")
            continue
        for j, entry in enumerate(series):
            _check_timings(problems, f"scaling.{key}[{j}].timings", entry.get("timings"), min_n)
    for j, entry in enumerate(scaling.get("facets") or []):
        for kind in ("faceted", "smooth"):
            _check_accuracy(problems, f"scaling.facets[{j}].accuracy.{kind}", (entry.get("accuracy") or {}).get(kind))
    from . import features

    problems += features.problems(results, _check_timings, min_n)
    targets = results.get("targets")
    if not targets:
        problems.append("targets is empty")
    for t in targets or []:
        if t.get("met") not in (True, False, None):
            problems.append(f"target {t.get('name')!r}: met is {t.get('met')!r}")
    if not _positive(results.get("wall_seconds")):
        problems.append("wall_seconds is not positive")
    return problems


# Targets -----------------------------------------------------------------------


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
    for kind, label in (("faceted", "the faceted glass"), ("smooth", "the smooth curved glass")):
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
    ours = [m for m in methods if m["method"] in ("ours", "ours_scaling")]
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
                           f"{best['facets']} facets {best['time_ms']:.1f} ms {best['psnr_db']:.2f} dB")
        out.append({"name": "a per-frame cube map beaten on accuracy at equal time (near-field room)",
                    "target": "ours PSNR > cube map PSNR at <= its time",
                    "value": sum(verdicts),
                    "unit": f"of {len(verdicts)} comparable cube sizes ({len(cubes) - len(verdicts)} faster than "
                            "any ours point)",
                    "met": (all(verdicts) if verdicts else None), "note": "; ".join(details)})
    from . import curvature, features, orbit

    out += curvature.targets(results)
    out += features.targets(results, config.TARGETS["coplanar_wall_ratio"])
    out += orbit.targets(results.get("orbit"))
    return out


# Markdown ------------------------------------------------------------------------


def _f(x, digits=1):
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:,.{digits}f}"
    return f"{x:,}" if isinstance(x, int) else str(x)


def _r(radius):
    return "∞" if radius is None else f"{radius:g}"


def _acc(a):
    if not a:
        return "–"
    return f"{a['psnr_db']:.2f} / {a['ssim']:.3f}"


def _mb(b):
    return f"{b / 2**20:.1f}"


def _polygons(results):
    counts = sorted({e["params"]["scene_polygons"] for e in results.get("table2") or []})
    if not counts:
        return "?"
    return f"{counts[0]:,}" if len(counts) == 1 else f"{counts[0]:,}–{counts[-1]:,}"


def markdown(results):
    h = results.get("header") or {}
    gpu = (h.get("gpu") or {}).get("renderer", "?")
    s = results.get("settings") or {}
    lines = [f"# Curved Glass Reflections: benchmark results ({results.get('mode')} mode)", "",
             f"{h.get('date', '?')} · Blender {h.get('blender_version', '?')} · GPU: {gpu} · CPU: "
             f"{h.get('cpu_model', '?')} ({h.get('cpu_cores_usable', h.get('cpu_cores', '?'))} cores) · "
             f"run took {_f(results.get('wall_seconds'))} s", "",
             f"Images {'x'.join(map(str, s.get('render_px', [])))} px, {s.get('texture_resolution')} texels per "
             f"facet along its long side, WINDOW projection; each update is timed over "
             f"{s.get('timed_frames')} frames of the falling apple after {s.get('warmup_frames')} warm-up "
             "frame(s). PSNR in dB and SSIM over the glass pixels only. Paper figures are Hirano et al.'s "
             "(Xeon 3.0 GHz, OpenGL, c. 2009); ratio = paper / ours, so above 1 means faster here. "
             "Other processes running at the same time on this machine lengthen the times; the min–max "
             "ranges show how much.", ""]

    lines += ["## Targets", "", "| target | value | met | detail |", "|---|---|---|---|"]
    for t in results.get("targets") or []:
        met = {True: "yes", False: "**no**", None: "n/a"}[t.get("met")]
        lines.append(f"| {t['name']} | {_f(t['value'], 2)} {t.get('unit', '')} | {met} | {t.get('note', '')} |")
    lines.append("")

    lines += ["## Table 2: one full reflection update", "",
              f"The paper's room ({_polygons(results)} polygons, lit), R in cm. "
              "Time: median (min–max) of one update: "
              "refit, cameras, UVs, draw list, draw, readback, upload, with every facet redrawn at full "
              "resolution, as in the paper. The last column is the same frames with the add-on's defaults "
              "(redraw only what changed, skip unseen panes, detail following screen size).", "",
              "| R | facets | paper ms | ours ms | ratio | paper fps | ours fps | draw / readback / upload / other ms "
              "| re-rendered | atlas px (MB) | peak RSS MB | PSNR / SSIM faceted | PSNR / SSIM smooth "
              "| add-on defaults ms (re-rendered) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in results.get("table2") or []:
        p, t, paper = e["params"], e["timings"], e.get("paper") or {}
        u = t["update_ms"]
        facets = f"{p['facets']}" + (" (auto)" if not p["facets_requested"] else "")
        if t.get("groups", t["facets"]) != t["facets"]:
            facets += f" in {t['groups']} groups"
        split = " / ".join(_f(t[k]["median"]) for k in ("draw_ms", "readback_ms", "upload_ms", "other_ms"))
        acc = e.get("accuracy") or {}
        lines.append(
            f"| {_r(p['radius_cm'])} | {facets} | {_f(paper.get('ms_per_frame'), 0)} | {_f(u['median'])} "
            f"({_f(u['min'])}–{_f(u['max'])}) | {_f(e.get('ratio_paper_over_ours'), 1)} | "
            f"{_f(paper.get('fps'), 2)} | {_f(t['fps'], 2)} | {split} | {t['facets_rendered_per_frame']}/"
            f"{t['groups']} | {t['atlas_px'][0]}x{t['atlas_px'][1]} ({_mb(t['texture_bytes'])}) | "
            f"{_mb(t['peak_rss_bytes'])} | {_acc(acc.get('faceted'))} | {_acc(acc.get('smooth'))}"
            + (f" ({acc['smooth']['facets']} facets)" if acc.get("smooth") and acc["smooth"].get("facets")
               not in (None, p["facets"]) else "") + " | "
            + (f"{_f(d['update_ms']['median'])} ({d['facets_rendered_per_frame']}/{d['groups']})"
               if (d := e.get("timings_default")) else "–") + " |")
    lines += ["", "Faceted: the glass has exactly that many planar columns and the reference is Cycles' perfect "
              "mirror on it (same seed as ours, so the difference is the method's). Smooth: "
              f"{s.get('smooth_glass_segments')} smooth-shaded columns cut into the facets, against the mirror "
              f"at {s.get('reference_samples')} samples. First updates (batches built) are in results.json "
              "as first_update_ms.", ""]

    t3 = results.get("table3") or {}
    if t3:
        o, c, p, r = t3["ours"], t3["cubemap"], t3["paper"], t3["ratios_paper_over_ours"]
        pf = t3["per_frame_ms"]
        lines += ["## Table 3: one facet, image generation and drawing", "",
                  f"Flat glass, one facet (tile {t3['params']['tile_px'][0]}x{t3['params']['tile_px'][1]} px); "
                  f"cube map of six {t3['params']['cube_face_px']} px faces (the same texels per face as the tile) "
                  f"from the glass centre, same renderer. Drawing: the frame at "
                  f"{'x'.join(map(str, t3['params']['drawing_px']))} px on the GPU.", "",
                  "| ms | paper: this method | ours | ratio | paper: environment map | cube map | ratio |",
                  "|---|---|---|---|---|---|---|",
                  f"| image generation | {_f(p['ours']['generation_ms'], 0)} | {_f(o['generation_ms']['median'])} | "
                  f"{_f(r['ours_generation'])} | {_f(p['envmap']['generation_ms'], 0)} | "
                  f"{_f(c['generation_ms']['median'])} | {_f(r['envmap_generation'])} |",
                  f"| drawing | {_f(p['ours']['drawing_ms'], 0)} | {_f(o['drawing_ms']['median'])} | "
                  f"{_f(r['ours_drawing'])} | {_f(p['envmap']['drawing_ms'], 0)} | {_f(c['drawing_ms']['median'])} | "
                  f"{_f(r['envmap_drawing'])} |",
                  "| per frame, regenerated every frame | "
                  f"{_f(p['ours']['generation_ms'] + p['ours']['drawing_ms'], 0)}"
                  f" | {_f(pf['ours_regenerated'])} | – | "
                  f"{_f(p['envmap']['generation_ms'] + p['envmap']['drawing_ms'], 0)} | "
                  f"{_f(pf['cubemap_regenerated'])} | – |",
                  "| per frame, generated once (static scene) | – | – | – | "
                  f"{_f(p['envmap']['drawing_ms'], 0)} | "
                  f"{_f(pf['cubemap_generated_once'])} | – |",
                  f"| drawing at {'x'.join(map(str, results['settings']['hd_px']))} | – | "
                  f"{_f(o['drawing_hd_ms']['median'])} | – | – | {_f(c['drawing_hd_ms']['median'])} | – |",
                  f"| PSNR / SSIM vs the mirror on this glass | – | {_acc(o.get('accuracy'))} | – | – | "
                  f"{_acc(c.get('accuracy'))} | – |", ""]
        fit = t3["fit"]
        lines += [f"Cost of f frames, x facets, from this run: ours y = ({fit['ours_ms_per_facet_frame_a']:.1f} x + "
                  f"{fit['ours_draw_ms_d']:.1f}) f ms; cube map regenerated y = "
                  f"{fit['cube_generation_ms_g'] + fit['cube_draw_ms_e']:.1f} f ms, generated once y = "
                  f"{fit['cube_generation_ms_g']:.1f} + {fit['cube_draw_ms_e']:.1f} f ms. "
                  "Paper: y = 113 x f and y = (24 x + 2236) f.", ""]

    acc = results.get("accuracy") or {}
    if acc.get("methods"):
        case = acc["case"]
        lines += [f"## Accuracy against ray tracing (R = {_r(case['radius_cm'])} cm, smooth curved glass)", "",
                  f"Reference: Cycles perfect mirror, {acc['reference']['samples']} samples, "
                  f"{acc['reference']['seconds']:.1f} s at {'x'.join(map(str, case['px']))}. Emission-only "
                  "materials, so no lighting differs. Time: what one frame costs with each method.", "",
                  "| method | setting | time per frame ms | PSNR dB | SSIM |", "|---|---|---|---|---|"]
        for m in acc["methods"]:
            setting = {"ours": f"{m.get('facets')} facets", "ours_scaling": f"{m.get('facets')} facets (scaling)",
                       "cubemap": f"{m.get('face_px')} px faces, per frame",
                       "cycles": f"{m.get('samples')} samples", "eevee": f"{m.get('samples')} samples, first frame"}
            lines.append(f"| {m['method']} | {setting.get(m['method'], '')} | {_f(m['time_ms'])} | "
                         f"{m['psnr_db']:.2f} | {m['ssim']:.3f} |")
        ours = next((m for m in acc["methods"] if m["method"] == "ours"), None)
        if ours and ours.get("gpu_drawn"):
            lines += ["", f"Ours drawn by the GPU view instead of displayed by Cycles (no anti-aliasing): "
                          f"{ours['gpu_drawn']['psnr_db']:.2f} dB / {ours['gpu_drawn']['ssim']:.3f}."]
        ev = acc.get("eevee") or {}
        if ev.get("skipped"):
            lines += ["", f"EEVEE: skipped ({ev.get('reason')})."]
        lines.append("")
        for kind, sweep in (acc.get("cycles_sweep") or {}).items():
            ref = sweep["reference"]
            lines += [f"### Cycles samples to reach our accuracy: {kind} glass", "",
                      f"Against Cycles at {ref['samples']} samples (seed {ref['seed']}, {ref['seconds']:.1f} s); ours "
                      f"{sweep['ours_psnr_db']:.2f} dB / {sweep['ours_ssim']:.3f}.", "",
                      "| samples | seconds | PSNR dB | SSIM |", "|---|---|---|---|"]
            for row in sweep["rows"]:
                lines.append(f"| {row['samples']} | {row['seconds']:.2f} | {row['psnr_db']:.2f} | {row['ssim']:.3f} |")
            px, hd = "x".join(map(str, sweep["px"])), "x".join(map(str, sweep["hd_px"]))
            need = sweep["samples_to_match_ours"]
            lines += ["", f"Samples to match ours: {need if need else 'none of those tried'}. At {px}: Cycles "
                          f"{sweep['cycles_ms']:.0f} ms vs ours {sweep['ours_ms']:.1f} ms ({sweep['speedup']:.2f}x). "
                          f"At {hd} ({sweep['cycles_hd_samples']} samples): Cycles {sweep['cycles_hd_ms']:.0f} ms vs "
                          f"ours {sweep['ours_hd_ms']:.1f} ms ({sweep['speedup_hd']:.2f}x).", ""]

    sc = results.get("scaling") or {}
    if sc.get("facets"):
        lines += ["## Scaling with the number of facets (R = 80 cm)", "",
                  "| facets | paper 113 x ms | ours ms (min–max) | draw ms | atlas px | PSNR / SSIM faceted | "
                  "PSNR / SSIM smooth |", "|---|---|---|---|---|---|---|"]
        for e in sc["facets"]:
            t = e["timings"]
            lines.append(f"| {e['params']['facets']} | {_f(e['paper_ms'], 0)} | {_f(t['update_ms']['median'])} "
                         f"({_f(t['update_ms']['min'])}–{_f(t['update_ms']['max'])}) | "
                         f"{_f(t['draw_ms']['median'])} | "
                         f"{t['atlas_px'][0]}x{t['atlas_px'][1]} | {_acc(e['accuracy']['faceted'])} | "
                         f"{_acc(e['accuracy']['smooth'])} |")
        lines.append("")
    if sc.get("polygons"):
        lines += ["## Scaling with scene polygons (R = 80 cm, furniture duplicated)", "",
                  "| polygons | facets | ours ms (min–max) | draw ms | other ms | first update ms | peak RSS MB |",
                  "|---|---|---|---|---|---|---|"]
        for e in sc["polygons"]:
            t = e["timings"]
            lines.append(f"| {e['params']['scene_polygons']:,} | {e['params']['facets']} | "
                         f"{_f(t['update_ms']['median'])} "
                         f"({_f(t['update_ms']['min'])}–{_f(t['update_ms']['max'])}) | "
                         f"{_f(t['draw_ms']['median'])} | {_f(t['other_ms']['median'])} | "
                         f"{_f(t['first_update_ms'])} | {_mb(t['peak_rss_bytes'])} |")
        lines.append("")
    if sc.get("resolution"):
        lines += ["## Scaling with texture resolution (R = 80 cm)", "",
                  "| texels per facet side | atlas px | texture MB | ours ms (min–max) | draw / readback / upload ms "
                  "| PSNR / SSIM faceted |",
                  "|---|---|---|---|---|---|"]
        for e in sc["resolution"]:
            t = e["timings"]
            lines.append(f"| {e['params']['texture_resolution']} | {t['atlas_px'][0]}x{t['atlas_px'][1]} | "
                         f"{_mb(t['texture_bytes'])} | {_f(t['update_ms']['median'])} ({_f(t['update_ms']['min'])}–"
                         f"{_f(t['update_ms']['max'])}) | "
                         + " / ".join(_f(t[k]["median"]) for k in ("draw_ms", "readback_ms", "upload_ms"))
                         + f" | {_acc((e.get('accuracy') or {}).get('faceted'))} |")
        lines.append("")

    from . import curvature, features, orbit

    lines += curvature.markdown(results)
    lines += features.markdown(results)
    lines += orbit.markdown(results.get("orbit"))
    st = results.get("setup") or {}
    lines += ["## Setup, measured apart", "",
              f"GPU start {_f(st.get('gpu_init_ms'))} ms; surface shader compilation "
              f"{_f(st.get('surface_shader_compile_ms'))} ms; the benchmark's glass shader "
              f"{_f(st.get('bench_glass_shader_compile_ms'))} ms "
              "(– where it had happened before in this process).", ""]
    lines += ["## Plots", "",
              "- `time_vs_facets.png`: ms per update against facets, both axes logarithmic. Red dashed: the paper's "
              "y = 113 x; red diamonds: its Table 2; blue: ours (R = 80 cm scaling); green rings: our Table 2 "
              "cases (96-column glass).",
              "- `psnr_vs_facets.png`: PSNR against facets (log). Blue: against the faceted reference; green: against "
              "the smooth curved glass; grey dashed: 35 dB; orange dashed: the best per-frame cube map.",
              "- `pareto.png`: PSNR against time per frame (log), smooth curved glass. Blue: ours by facet count; "
              "orange: cube maps by face size; purple: Cycles by samples; teal diamond: EEVEE (full mode).",
              "- `scaling_polygons.png`, `scaling_resolution.png`: ms per update against scene polygons and texels "
              "per facet side (log axes).",
              "- `strip.png`: the same frame (top) by the reference, ours, the cube map, Cycles at the matching "
              "sample count and EEVEE where run; below, |difference| to the reference x4 (black is exact), grey "
              "outside the glass mask.", ""]
    if results.get("errors"):
        lines += ["## Errors", ""]
        for e in results["errors"]:
            lines.append(f"- {e['section']}: {e['error']}")
        lines.append("")
    if results.get("validation_problems"):
        lines += ["## Validation problems", ""] + [f"- {p}" for p in results["validation_problems"]] + [""]
    return "\n".join(lines)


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
        style = {"ours": ("ours", "square"), "cubemap": ("cubemap", "ring"), "cycles": ("cycles", "cross"),
                 "eevee": ("eevee", "diamond")}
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
    radius, facets = bench._paper_case()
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

"""results.md: the run's figures as tables, section by section."""

from . import curvature_report, features_report, orbit
from .summaries import radius_label


def _f(x, digits=1):
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:,.{digits}f}"
    return f"{x:,}" if isinstance(x, int) else str(x)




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
            f"| {radius_label(p['radius_cm'])} | {facets} | {_f(paper.get('ms_per_frame'), 0)} | {_f(u['median'])} "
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
        lines += [f"## Accuracy against ray tracing (R = {radius_label(case['radius_cm'])} cm, smooth curved glass)", "",
                  f"Reference: Cycles perfect mirror, {acc['reference']['samples']} samples, "
                  f"{acc['reference']['seconds']:.1f} s at {'x'.join(map(str, case['px']))}. Emission-only "
                  "materials, so no lighting differs. Time: what one frame costs with each method.", "",
                  "| method | setting | time per frame ms | PSNR dB | SSIM |", "|---|---|---|---|---|"]
        texture = (results.get("settings") or {}).get("texture_resolution")
        for m in acc["methods"]:
            setting = {"ours": f"{m.get('facets')} facets", "ours_scaling": f"{m.get('facets')} facets (scaling)",
                       "ours_follow": f"{m.get('facets')} facets, Follow Curve curvature",
                       "ours_exact": f"{m.get('facets')} facets, Exact curvature"
                                     + (f", {m['texture_px']} px" if m.get("texture_px") not in (None, texture) else ""),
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
            glass = "smooth glass, Exact curvature" if kind == "smooth_exact" else f"{kind} glass"
            lines += [f"### Cycles samples to reach our accuracy: {glass}", "",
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

    lines += curvature_report.markdown(results)
    lines += features_report.markdown(results)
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
              "green: ours with Exact curvature by facet count; yellow-green: ours with Follow Curve by facet count; "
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

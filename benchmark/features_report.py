"""The scaling features' figures in words: the log line, the targets, the checks and results.md."""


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

"""Writing a GlassFrame into Blender: atlas pixels, texture coordinates and group cameras (CPU only)."""

import time

import bpy

from . import cameras, legacy_exact, material, mesh_io, renderers
from .glass_objects import EYE_KEY
from .glass_sets import ensure_image
from .runtime import RUNTIME


def _group_cameras(members, frame, scene):
    """The camera object of every group the frame placed, made where one is missing."""
    objects = bpy.data.objects
    found = {}
    missing = {group for group, _camera, _tile in frame.cameras}
    for member in members:
        # A wall of panels sharing one camera finds it in its first member.
        if not missing:
            break
        for item in member.curved_glass.facet_data:
            group = item.group
            if group in missing and item.camera is not None and item.camera.name in objects:
                found[group] = item.camera
                missing.discard(group)
    if missing and cameras.is_local(members[0]) and members[0].data.library is None:
        # Linked glass keeps the cameras its file has: a camera made here could not be stored in it.
        home = cameras.home_collection(members[0], scene)
        for group in sorted(missing):
            cam = found[group] = cameras.facet_camera_object(members[0], group, home, scene)
            for member in members:
                for item in member.curved_glass.facet_data:
                    if item.group == group:
                        item.camera = cam
    return found


def _frame_members(frame, members):
    """(name, object) of each member of the frame that still exists, and whether they are members.

    members: set_members() of this update, where the caller has them.
    """
    if members is not None:
        names = [m.name for m in members]
        if names == frame.members:
            return list(zip(names, members)), True
    objects = bpy.data.objects
    # Looking a name up in bpy.data walks the list: a set of many glass builds a table once.
    find = objects.get if len(frame.members) < 16 else {o.name: o for o in objects}.get
    found = [(name, member) for name, member in zip(frame.members, map(find, frame.members)) if member is not None]
    return found, False


def apply_frame(obj, scene, frame, members=None):
    """Write the frame of obj's set; returns obj's GlassStats.

    members: the set's objects as the caller found them (used where they are the frame's).
    """
    found, members_of_set = _frame_members(frame, members)
    members = [member for _name, member in found]
    height, width = frame.pixels.shape[:2]
    image = ensure_image(members, width, height, members_of_set)
    mat = members[0].curved_glass.material
    if mat is not None:
        material.set_image(mat, image, frame.interpolation)
        material.apply_settings(mat, members[0].curved_glass)
    if members[0].curved_glass.collection is not None:
        cameras.adopt_legacy()  # a file saved by an earlier version
    placed = _group_cameras(members, frame, scene)
    for group, virtual_camera, tile in frame.cameras:
        if group in placed:
            cameras.place_camera(placed[group], virtual_camera, tile.width, tile.height)
    for name, member in found:
        uv = frame.loop_uv.get(name)
        if uv is None:
            continue
        uv_bytes = uv.tobytes()
        if RUNTIME.last_uv.get(name) != uv_bytes:
            mesh_io.write_uvs(member.data, uv)
            RUNTIME.last_uv[name] = uv_bytes
    if legacy_exact.remove_search(mat):  # a file saved when Exact searched in the material
        for member in members:
            legacy_exact.forget_offset(member)
        if tuple(image.size) != (width, height):
            image.scale(width, height)
    start = time.perf_counter()
    image.pixels.foreach_set(frame.pixels.ravel())
    image.update()
    if frame.eye is not None and image.get(EYE_KEY) != frame.eye.source:
        # Saved with the file: a batch render of it knows the atlas shows a viewport's eye.
        image[EYE_KEY] = frame.eye.source
    RUNTIME.drawn_images.add(image.name)
    timings = frame.timings
    timings.upload_ms = (time.perf_counter() - start) * 1000.0
    _write_stats(found, frame, width, height)
    baked = material.shown_bake(mat)
    if baked is not None:
        # Drawn, but not shown: the material reads the bake until the glass is facetized again.
        renderers.set_note([name for name, _member in found],
                           f"'{members[0].name}' shows its baked frames ('{baked.name}'): updates draw reflections "
                           f"it does not show; facetize it again to show them")
    return RUNTIME.stats_for(obj.name)


def _write_stats(found, frame, width, height):
    timings = frame.timings
    culled = ", ".join(f"{n} {reason}" for reason, n in sorted(frame.culled.items()))
    in_part = timings.extra.get("drawn_in_part", 0)
    status = (f"{timings.rendered}/{frame.group_count} cameras redrawn"
              + (f" ({in_part} where changed)" if in_part else "") + f" in {timings.total_ms:.1f} ms"
              + (f" of a {timings.extra['update_ms'] + timings.upload_ms:.1f} ms update"
                 if "update_ms" in timings.extra else "")
              + (f" (culled: {culled})" if culled else ""))
    member_facets = dict(zip(frame.members, frame.member_facets)) if frame.member_facets else {}
    # The same for every member, worked out once: a wall has a thousand.
    shared = {"groups": frame.group_count, "rendered": timings.rendered, "draw_ms": timings.draw_ms,
              "readback_ms": timings.readback_ms, "upload_ms": timings.upload_ms,
              "texture_bytes": width * height * 16, "status": status, "error": "",
              "correction_stats": frame.correction, "eye": frame.eye.label if frame.eye is not None else "",
              "supersampling": timings.extra.get("supersampling", 1),
              "supersampling_wanted": timings.extra.get("supersampling_wanted", 1),
              "pane_scale": timings.extra.get("pane_scale", 1), "draw_calls": timings.draw_calls,
              "search_ms": timings.extra.get("search_ms", 0.0), "drawn_in_part": in_part}
    for name, member in found:
        stats = RUNTIME.stats_for(name)
        facet_count = member_facets.get(name)
        stats.facets = len(member.curved_glass.facet_data) if facet_count is None else facet_count
        stats.__dict__.update(shared)

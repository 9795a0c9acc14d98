"""Facetize and clear, the inverse pair: what the add-on writes onto glass, and taking all of it back.

facetize: cut each glass into facets (core.facets), group coplanar facets
(core.planning), lay out one tile per group (core.atlas), and create what the
add-on owns: the facet_index attribute, the ReflectionUV map, the atlas
image, the glass material and one camera per group. Everything is planned
before anything is written, and a failed write is undone.

clear: remove all of it and restore each object exactly.
"""

import uuid
from dataclasses import dataclass

import bpy
import gpu
import numpy as np

from ..core import atlas, facets, planning
from ..core.listing import quoted_names
from . import cameras, glass_checks, legacy_exact, material, mesh_io, solid_view
from .glass_copies import separate_copies
from .errors import GlassError
from .eye import current_eye
from .glass_objects import FACET_CAMERA_KEY, forget_glass_scan, in_edit_mode, is_glass
from .glass_sets import ensure_image, same_set, set_members
from .runtime import EXACT_FRUSTA, RUNTIME


@dataclass
class FacetPlan:
    """One object's share of a set plan."""

    obj_name: str
    facet_index: np.ndarray
    facets: list
    groups: np.ndarray = None  # set-wide group per facet


@dataclass
class SetPlan:
    plans: list  # FacetPlan per object, in set order
    group_facets: list  # core Facet per group
    layout: atlas.AtlasLayout  # one tile per group

    @property
    def facet_count(self):
        return sum(len(p.facets) for p in self.plans)


def check_editable(obj):
    if obj is None:
        raise GlassError("Select a glass object first")
    if obj.type != "MESH":
        raise GlassError(f"'{obj.name}' is a {obj.type.lower()}, not a mesh: only mesh glass can be facetized")
    if obj.library is not None or obj.data.library is not None:
        raise GlassError(f"'{obj.name}' is linked from another file and cannot be edited: make it local first")
    if obj.override_library is not None:
        raise GlassError(f"'{obj.name}' is a library override: make it local first (Object > Relations > Make Local)")


def check_clearable(obj, clearing=()):
    """Raise GlassError where Clear could not take away all it made for obj: glass, or cameras, another file
    owns, or a mesh it shares with glass not among clearing (the names cleared with it): the UV map, facets and
    material Clear takes off the mesh are that glass's too, which would be left showing no reflection."""
    check_editable(obj)
    others = [bpy.data.objects[name] for name in glass_checks.sharers(obj) if name not in clearing]
    others = [other for other in others if is_glass(other)]
    if others:
        # Glass only in other scenes cannot be selected with it here.
        elsewhere = sorted({scene.name for other in others for scene in other.users_scene} - {
            scene.name for scene in obj.users_scene})
        together = (f"it is in the scene {quoted_names(elsewhere, 3)}, so" if elsewhere
                    else "select both to clear them together, or")
        raise GlassError(f"'{obj.name}' shares its mesh with {quoted_names([o.name for o in others], 3)} (a linked "
                         f"duplicate), whose reflection Clear would take too: {together} give '{obj.name}' a mesh "
                         f"of its own first (Object > Relations > Make Single User > Object & Data)")
    for item in obj.curved_glass.facet_data:
        cam = item.camera
        if cam is None:
            continue
        linked = [c.name for c in cam.users_collection if not cameras.is_local(c)]
        if not cameras.is_local(cam) or linked:
            where = f"the collection '{linked[0]}', which" if linked else "it"
            raise GlassError(f"The reflection camera '{cam.name}' of '{obj.name}' is linked from another file "
                             f"({where} cannot be edited here): clear the glass in that file, or make the "
                             f"collection local")


def max_texture_size():
    try:
        return int(gpu.capabilities.max_texture_size_get())
    except Exception:
        return atlas.MAX_ATLAS_SIZE


def plan_facets(obj, depsgraph, count, method, tolerance):
    """One object's facets, computed before anything is written."""
    check_editable(obj)
    attr = obj.data.attributes.get(mesh_io.FACET_ATTRIBUTE)
    if attr is not None and not is_glass(obj):
        raise GlassError(f"'{obj.name}' already has an attribute named '{mesh_io.FACET_ATTRIBUTE}' of its own")
    if obj.data.uv_layers.get(mesh_io.UV_MAP) is not None and not is_glass(obj):
        raise GlassError(f"'{obj.name}' already has a UV map named '{mesh_io.UV_MAP}' of its own: rename it first")
    if len(obj.data.polygons) == 0:
        raise GlassError(glass_checks.no_faces_message(obj, depsgraph))
    glass_checks.check_glass_of_its_own(obj)
    glass_checks.check_one_material(obj)
    glass = mesh_io.GlassMesh(obj, depsgraph)
    if not glass.is_finite:
        raise GlassError(f"'{obj.name}' has vertices with invalid (NaN or infinite) coordinates")
    try:
        facet_index = facets.divide(glass.surface, count, method, tolerance)
        fitted = facets.fit_facets(glass.surface, facet_index)
    except facets.FacetError as error:
        raise GlassError(f"'{obj.name}': {error}") from error
    if not all(np.isfinite(f.half_size).all() and np.isfinite(f.centre).all() for f in fitted):
        raise GlassError(f"'{obj.name}' is too large or degenerate to fit flat panes to")
    return FacetPlan(obj.name, facet_index, fitted)


def plan_set(plans, resolution, share_angle, share_distance):
    """Group coplanar facets across a set's objects and lay out their tiles."""
    flat = [f for plan in plans for f in plan.facets]
    groups = planning.coplanar_groups(flat, share_angle, share_distance)
    start = 0
    for plan in plans:
        plan.groups = groups[start:start + len(plan.facets)]
        start += len(plan.facets)
    group_facets = [planning.group_facet([f for f, g in zip(flat, groups) if g == index])
                    for index in range(int(groups.max()) + 1)]
    try:
        sizes = [atlas.tile_size(f.half_size, resolution) for f in group_facets]
        layout = atlas.pack(sizes, max_size=min(max_texture_size(), atlas.MAX_ATLAS_SIZE))
    except atlas.AtlasError as error:
        raise GlassError(str(error)) from error
    return SetPlan(plans, group_facets, layout)


def _assign_material(obj, mat):
    settings = obj.curved_glass
    if len(settings.material_backup) == 0 and settings.material is None:
        for slot in obj.material_slots:
            backup = settings.material_backup.add()
            backup.material = slot.material
            backup.link = slot.link
        if len(obj.material_slots) == 0:
            obj.data.materials.append(mat)
    for slot in obj.material_slots:
        slot.material = mat
    settings.material = mat


def _restore_materials(obj):
    settings = obj.curved_glass
    backups = list(settings.material_backup)
    if backups:
        for slot, backup in zip(obj.material_slots, backups):
            # A mesh that glass shared (files from before glass_checks refused it) can have backed up the
            # reflective material another object put on it: that is never the material to give back.
            if backup.material != settings.material:
                slot.material = backup.material
    elif settings.material is not None and len(obj.data.materials) == 1 and obj.data.materials[0] == settings.material:
        obj.data.materials.clear()
    settings.material_backup.clear()


def apply_set(objects, scene, set_plan, values):
    """Write a SetPlan onto its objects; on any failure, undo all of it."""
    was_facetized = [is_glass(o) for o in objects]
    old_cameras = []
    if any(o.curved_glass.collection is not None for o in objects):
        cameras.adopt_legacy()
    # Sets merged into this one leave their atlas and material.
    leftovers = {tuple(d.name if d is not None else None for d in (o.curved_glass.image, o.curved_glass.material))
                 for o in objects if is_glass(o)}
    try:
        for obj in objects:
            old_cameras += [item.camera for item in obj.curved_glass.facet_data if item.camera is not None]
            for key, value in values.items():
                setattr(obj.curved_glass, key, value)
        layout = set_plan.layout
        image = ensure_image(objects, layout.width, layout.height)
        first = objects[0].curved_glass
        mat = next((o.curved_glass.material for o in objects if o.curved_glass.material is not None), None)
        if mat is None:
            mat = material.build_material(f"{objects[0].name} Reflective Glass", image, first)
        material.apply_settings(mat, first)
        replaced_bake = material.shown_bake(mat)
        material.set_image(mat, image, replace_bake=True)
        home = cameras.home_collection(objects[0], scene)
        reusable = list(dict.fromkeys(old_cameras))
        group_cameras = []
        for index in range(len(set_plan.group_facets)):
            if index < len(reusable):
                cam = reusable[index]
                # A merged set's cameras move to its first member.
                cameras.adopt(cam, objects[0], home, scene)
            else:
                cam = cameras.facet_camera_object(objects[0], index, home, scene)
            cam[FACET_CAMERA_KEY] = index
            group_cameras.append(cam)
        for extra in reusable[len(set_plan.group_facets):]:
            cameras.remove_camera(extra)
        plan_id = uuid.uuid4().hex
        for obj, plan in zip(objects, set_plan.plans):
            settings = obj.curved_glass
            mesh = obj.data
            mesh_io.write_facet_index(mesh, plan.facet_index)
            if mesh.uv_layers.get(mesh_io.UV_MAP) is None:
                settings.previous_active_uv = mesh.uv_layers.active_index
                settings.previous_render_uv = next((i for i, l in enumerate(mesh.uv_layers) if l.active_render), -1)
                mesh_io.ensure_uv_map(mesh)
                settings.owns_uv_map = True
                _restore_active_uv(mesh, -1, settings.previous_render_uv)
            # Workbench's texture colour mode reads the active UV map, so the
            # reflection's map is made active; the render UV map is untouched
            # and clear() gives the previous active map back.
            mesh.uv_layers.active = mesh.uv_layers[mesh_io.UV_MAP]
            settings.atlas_size = (layout.width, layout.height)
            _assign_material(obj, mat)
            settings.facet_data.clear()
            for facet, group in zip(plan.facets, plan.groups):
                tile = layout.tiles[group]
                item = settings.facet_data.add()
                item.group = int(group)
                item.camera = group_cameras[group]
                item.tile = (tile.x, tile.y, tile.width, tile.height)
                item.centre = facet.centre
                item.normal = facet.normal
            settings.plan_id = plan_id
            settings.glass_id = uuid.uuid4().hex
            RUNTIME.last_uv.pop(obj.name, None)
            RUNTIME.reads.pop(obj.name, None)
            RUNTIME.stats_for(obj.name).facets = len(plan.facets)
        RUNTIME.previous.pop(image.name, None)
        # By name, once each: several merged objects can name the same leftovers.
        for image_name, material_name in leftovers:
            old_image = bpy.data.images.get(image_name) if image_name else None
            old_material = bpy.data.materials.get(material_name) if material_name else None
            if old_material is not None and old_material != mat and old_material.users == 0:
                bpy.data.materials.remove(old_material)
            if old_image is not None and old_image != image and old_image.users == 0:
                bpy.data.images.remove(old_image)
        if replaced_bake is not None and replaced_bake.users == 0:  # as Clear does; its files stay on disk
            bpy.data.images.remove(replaced_bake)
    except Exception:
        for obj, was in zip(objects, was_facetized):
            if not was:
                clear_glass(obj, scene)
        raise
    finally:
        forget_glass_scan()  # these objects are glass now (or again not, after a failure)


def _restore_active_uv(mesh, active, render):
    if 0 <= active < len(mesh.uv_layers):
        mesh.uv_layers.active_index = active
    if 0 <= render < len(mesh.uv_layers):
        mesh.uv_layers[render].active_render = True


def clear_glass(obj, scene=None):
    """Remove everything the add-on made for this glass; the object is as before.

    Data the object shares with other glass of its set (atlas, material,
    cameras of groups they still use) stays for them.
    """
    settings = obj.curved_glass
    if settings.collection is not None:
        cameras.adopt_legacy()  # an earlier version's camera collection: its cameras come under their glass
    legacy_exact.forget_offset(obj)
    legacy_exact.remove_search(settings.material)  # a file saved when Exact searched in the material
    others = [o for o in (scene.objects if scene is not None else bpy.data.objects)
              if o != obj and is_glass(o) and same_set(o, obj)]
    still_used = {item.camera for o in others for item in o.curved_glass.facet_data if item.camera is not None}
    for item in settings.facet_data:
        cam = item.camera
        item.camera = None
        if cam is not None and cam not in still_used and cam.name in bpy.data.objects:
            cameras.remove_camera(cam)
    if scene is not None:
        for cam in still_used:
            if cam.parent == obj:
                # The set's other glass goes on using it: it follows them.
                cameras.adopt(cam, others[0], cameras.home_collection(others[0], scene), scene)
    _restore_materials(obj)
    mat = settings.material
    settings.material = None
    baked = material.shown_bake(mat)
    if mat is not None and mat.users == 0:
        bpy.data.materials.remove(mat)
        if baked is not None and baked.users == 0:  # the frames' files stay where the bake wrote them
            bpy.data.images.remove(baked)
    image = settings.image
    settings.image = None
    if image is not None and image.users == 0:
        RUNTIME.previous.pop(image.name, None)
        bpy.data.images.remove(image)
    mesh = obj.data
    attr = mesh.attributes.get(mesh_io.FACET_ATTRIBUTE)
    if attr is not None:
        mesh.attributes.remove(attr)
    if settings.owns_uv_map:
        layer = mesh.uv_layers.get(mesh_io.UV_MAP)
        if layer is not None:
            mesh.uv_layers.remove(layer)
        _restore_active_uv(mesh, settings.previous_active_uv, settings.previous_render_uv)
    settings.facet_data.clear()
    forget_glass_scan()
    for cache in (RUNTIME.stats, RUNTIME.last_uv, RUNTIME.rays, RUNTIME.meshes, RUNTIME.fits, RUNTIME.set_geometry,
                  RUNTIME.reads):
        cache.pop(obj.name, None)
    RUNTIME.rays.pop(obj.name + EXACT_FRUSTA, None)
    obj.property_unset("curved_glass")
    if scene is not None and not others and not any(is_glass(o) for o in scene.objects):
        solid_view.restore_solid(scene)  # the scene's last glass: Solid viewports get their colour back


@dataclass
class FacetizeResult:
    objects: list  # the set's glass, in set order
    set_plan: SetPlan
    notes: list  # what the user should know of the panes made (fewer_panes_note)


def fewer_panes_note(obj, plan, asked, method):
    """Why obj got fewer panes than asked, or "": a pane is made of whole faces (a curved panel modelled
    as one n-gon gets one pane, whatever was asked). Clusters make at most the count asked, by design."""
    made, faces = len(plan.facets), len(obj.data.polygons)
    if not asked or made >= asked or (method != "STRIPS" and faces >= asked):
        return ""
    why = f"it has only {faces} face{'s' if faces != 1 else ''}" if faces < asked else "its faces are too wide"
    return (f"'{obj.name}' has {made} of the {asked} panes asked: a pane is made of whole faces, and {why}. "
            "Subdivide it or triangulate it (Face > Triangulate Faces) for more panes; Exact follows the "
            "curve within each pane")


def facetize(targets, scene, depsgraph, values, share_angle, share_distance):
    """Facetize targets, with the glass already in a set with them, as one set; the one service behind
    the Facetize operator and the CLI. values: the CGR_GlassSettings values (facets, method, tolerance,
    projection, resolution). Raises GlassError before anything is written; a failed write is undone.
    """
    separate_copies(scene)  # a copy is facetized alone, not with the glass it was copied from
    targets = list(targets)
    names = {obj.name for obj in targets}
    for obj in list(targets):
        if is_glass(obj):
            for member in set_members(obj, scene):
                if member.name not in names:
                    targets.append(member)
                    names.add(member.name)
    targets.sort(key=lambda obj: obj.name)
    editing = in_edit_mode(targets)
    if editing:
        # Data written to a mesh in Edit Mode is lost when Edit Mode ends.
        raise GlassError(f"'{editing}' is in Edit Mode: switch to Object Mode to facetize it")
    current_eye(scene, depsgraph)  # no eye, no reflection: refused before anything is written
    plans = [plan_facets(obj, depsgraph, values["facets"], values["method"], values["tolerance"])
             for obj in targets]
    set_plan = plan_set(plans, values["resolution"], share_angle, share_distance)
    try:
        apply_set(targets, scene, set_plan, values)
    except GlassError:
        raise
    except Exception as error:
        raise GlassError(f"Facetize failed, nothing was changed: {error}") from error
    notes = [note for obj, plan in zip(targets, plans)
             if (note := fewer_panes_note(obj, plan, values["facets"], values["method"]))]
    return FacetizeResult(targets, set_plan, notes)

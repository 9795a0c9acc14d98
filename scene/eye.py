"""Which eye an update draws for: the scene camera's, or the viewport's a person navigates.

Scene.curved_glass.eye decides, once per update (current_eye):

- CAMERA: always the scene camera.
- VIEWPORT: the 3D Viewport navigated last (scene/viewer.py), even in camera view.
- AUTO (default): that viewport while it does not look through the camera;
  the scene camera otherwise, and before any viewport was navigated.

Renders always use the scene camera (for_render), whatever the viewport did.
"""

import mathutils
import numpy as np

from ..core import eye as core_eye
from .errors import GlassError
from .runtime import RUNTIME

AUTO, CAMERA, VIEWPORT = "AUTO", core_eye.CAMERA, core_eye.VIEWPORT


def _render_size(scene):
    r = scene.render
    width = max(1, int(r.resolution_x * r.resolution_percentage / 100))
    height = max(1, int(r.resolution_y * r.resolution_percentage / 100))
    return width, height


def frame_camera(scene):
    """The camera this frame renders from: a camera marker's, as Blender switches them, else the scene's.

    Blender switches scene.camera to a marker's only after the frame change
    handlers ran (frame_set), so Live drawing at a marker would draw for the
    camera before it. As Blender picks: the camera of the last marker at or
    before the frame, else that of the first marker; markers whose camera is
    hidden in renders do not count.
    """
    markers = [m for m in scene.timeline_markers if m.camera is not None and not m.camera.hide_render]
    if not markers:
        return scene.camera
    frame = scene.frame_current
    before = [m for m in markers if m.frame <= frame]
    return (max(before, key=lambda m: m.frame) if before else min(markers, key=lambda m: m.frame)).camera


def scene_min_far(scene):
    """How far the scene's reflection cameras see at least, in its own units (core.eye.min_far)."""
    return core_eye.min_far(scene.unit_settings.scale_length)


def camera_eye(scene, depsgraph):
    """The scene camera's Eye (frame_camera); GlassError when there is none to draw for."""
    cam = frame_camera(scene)
    if cam is None:
        raise GlassError("The scene has no camera: add one and make it the active camera")
    evaluated = cam.evaluated_get(depsgraph) if depsgraph is not None else cam
    kind = cam.data.type if cam.type == "CAMERA" else "PERSP"
    if kind == "PANO":
        raise GlassError(f"The scene camera '{cam.name}' is panoramic: reflections need a perspective "
                         "or orthographic camera")
    # Blender renders from the camera's matrix without its scale (a model imported under a root scaled
    # 0.01 scales its camera too): scaled, the view would put the whole scene past its clipping.
    to_world = np.array(evaluated.matrix_world, dtype=np.float64)
    axes = np.linalg.norm(to_world[:3, :3], axis=0)
    if not (np.isfinite(to_world).all() and (axes > 1e-12).all()):
        raise GlassError(f"The scene camera '{cam.name}' has an invalid position or a zero scale")
    to_world[:3, :3] /= axes
    width, height = _render_size(scene)
    r = scene.render
    projection = np.array(evaluated.calc_matrix_camera(depsgraph, x=width, y=height,
                                                       scale_x=r.pixel_aspect_x, scale_y=r.pixel_aspect_y))
    far = scene_min_far(scene)  # render_glass lets it reach the scene (Eye.reaching)
    label = f"Scene camera '{cam.name}'"
    location, parallel, backwards, distance = to_world[:3, 3], False, None, 0.0
    if kind == "ORTHO":
        location, distance = core_eye.distant_eye(to_world, cam.data.ortho_scale)
        far, parallel, backwards = max(far, distance * 2.0), True, tuple(core_eye.view_backwards(to_world))
        label += ", orthographic (drawn for a distant eye)"
    # mathutils' inverse: LAPACK's costs up to milliseconds for one 4x4 matrix on a busy machine.
    view = np.array(mathutils.Matrix(to_world.tolist()).inverted_safe(), dtype=np.float64)
    return core_eye.Eye(location=np.array(location), view_projection=projection @ view,
                        screen=(width, height), far=far, source=CAMERA, label=label, parallel=parallel,
                        backwards=backwards, distance=distance)


def viewer_of(scene):
    """The ViewState of the 3D Viewport navigated last that shows scene, or None.

    Kept by the scene itself (its session_uid), not by its name: two scenes whose names were swapped kept
    each other's viewers.
    """
    return RUNTIME.viewers.get(scene.session_uid)


def set_viewer(scene, state):
    """Make state (a core.eye.ViewState) the viewer of scene."""
    RUNTIME.viewers[scene.session_uid] = state


def viewer_in_use(scene):
    """The ViewState an update draws for, or None for the scene camera (see the module's doc)."""
    mode = scene.curved_glass.eye
    viewer = viewer_of(scene)  # a viewport showing another scene is not this scene's eye
    if mode == CAMERA or viewer is None:
        return None
    if mode == AUTO and viewer.in_camera_view:
        return None
    return viewer


def current_eye(scene, depsgraph, for_render=False):
    """The Eye of this update: the scene camera's for renders, else as Scene.curved_glass.eye says."""
    viewer = None if for_render else viewer_in_use(scene)
    if viewer is None:
        return camera_eye(scene, depsgraph)
    eye = core_eye.view_eye(viewer, scene_min_far(scene))
    if not core_eye.is_finite(eye.location):
        raise GlassError(f"The view of {viewer.label} is not valid")
    return eye


def stereo_note(scene):
    """What a stereo (multiview) render should know: both its eyes show the camera's one reflection."""
    if not scene.render.use_multiview:
        return ""
    return ("Stereo renders show the reflections drawn for the camera itself in every view: each eye's own "
            "parallax is not drawn")

"""Differences between the supported Blender versions, in one place."""

import os
import shutil
import sys

import bpy

VERSION = bpy.app.version


def eevee_engine_id():
    """'BLENDER_EEVEE_NEXT' in 4.2-4.5, 'BLENDER_EEVEE' from 5.0."""
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def linear_colorspace():
    """The name of the scene-linear Rec.709 colour space of the running config."""
    names = bpy.types.ColorManagedInputColorspaceSettings.bl_rna.properties["name"].enum_items.keys()
    for name in ("Linear Rec.709", "Linear", "scene_linear"):
        if name in names:
            return name
    return names[0]


def buffer_to_array(buffer, count):
    """A gpu.types.Buffer as a flat float32 array.

    Before 5.0 the buffer protocol of a multi-dimensional Buffer exports
    wrong strides, so the buffer is flattened before numpy sees it.
    """
    import numpy as np

    buffer.dimensions = count
    return np.asarray(buffer, dtype=np.float32)


def corner_normals(mesh):
    """Per-corner normals as a flat float32 array (Mesh.corner_normals, 4.1+)."""
    import numpy as np

    out = np.empty(len(mesh.loops) * 3, dtype=np.float32)
    mesh.corner_normals.foreach_get("vector", out)
    return out


def set_blended_transparency(material):
    """Let EEVEE show what lies behind a transparent material."""
    if hasattr(material, "surface_render_method"):
        material.surface_render_method = "BLENDED"
    if hasattr(material, "blend_method"):
        try:
            material.blend_method = "BLEND"
        except (TypeError, AttributeError):
            pass
    if hasattr(material, "use_transparency_overlap"):
        material.use_transparency_overlap = True


def uses_nodes(idblock):
    """Whether a material or world is node based (always, from 5.0)."""
    if idblock.node_tree is None:
        return False
    return VERSION >= (5, 0, 0) or idblock.use_nodes


def enable_nodes(idblock):
    """Make a new material or world node based (the default from 5.0)."""
    if VERSION < (5, 0, 0):
        idblock.use_nodes = True


def cycles_can_denoise(scene):
    """Whether Cycles' denoiser of the scene works in this build, without a GPU.

    Distribution builds can lack OpenImageDenoise (Debian's 4.3 does), and
    OptiX needs an NVIDIA GPU.
    """
    cycles = getattr(scene, "cycles", None)
    if cycles is None or not getattr(cycles, "use_denoising", False):
        return True
    if getattr(cycles, "denoiser", "OPENIMAGEDENOISE") != "OPENIMAGEDENOISE":
        return False
    try:
        import _cycles
    except ImportError:
        return True
    return bool(getattr(_cycles, "with_openimagedenoise", True))


def blend_relative_path_options():
    """Options for a path property that may start with '//'.

    4.5 and later warn about such a value unless the property says it
    supports it; 4.2 has no such option (and no warning).
    """
    supported = "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties
    return {"PATH_SUPPORTS_BLEND_RELATIVE"} if supported else set()


def end_process(code):
    """End this Blender process with exit status code, without the interpreter's shutdown.

    bpy 4.2 and 4.5 can hang or crash in that shutdown once any class was
    registered (Blender's bug). What Blender's own exit does that shows
    outside is done first: the output flushed, and the session's temporary
    folder (bpy.app.tempdir, a blender_* folder Blender made for this
    process) removed; without that every run left one behind.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    session = os.path.normpath(bpy.app.tempdir) if bpy.app.tempdir else ""
    if os.path.basename(session).startswith("blender_"):  # never a temporary folder the user chose
        shutil.rmtree(session, ignore_errors=True)
    os._exit(code)

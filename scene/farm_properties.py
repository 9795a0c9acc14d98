"""Scene settings of the Farm box: which engine, which frames, where the job goes.

Kept apart from scene/properties.py: the farm settings belong to the scene,
not to any glass, and change nothing the reflections depend on.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, PointerProperty, StringProperty

from .. import compat


class CurvedGlassFarmSettings(bpy.types.PropertyGroup):
    engine: EnumProperty(
        name="Engine",
        items=(
            ("OPENJD", "Open Job Description", "A job bundle (template, parameter values, asset references) "
                                               "for openjd run or any farm that takes Open Job Description"),
            ("FLAMENCO", "Flamenco", "A Flamenco job type script and a job that uses it"),
        ),
        default="OPENJD",
    )
    use_scene_range: BoolProperty(name="Scene Range", default=True,
                                  description="Bake and render the scene's frame range")
    frame_start: IntProperty(name="Start", default=1, description="First frame to bake and render")
    frame_end: IntProperty(name="End", default=250, description="Last frame to bake and render")
    chunk_size: IntProperty(name="Chunk", default=1, min=1, soft_max=100,
                            description="Frames per render task")
    directory: StringProperty(name="Folder", subtype="DIR_PATH", default="//farm/",
                              options=compat.blend_relative_path_options(),
                              description="A new or empty folder for the job; put it on the farm's shared storage")
    # What the last Write did and what to do next, for the panel to show
    # (saved with the file: the job is still there when the file is reopened).
    last_folder: StringProperty()
    last_next_steps: StringProperty()


def register():
    bpy.utils.register_class(CurvedGlassFarmSettings)
    bpy.types.Scene.curved_glass_farm = PointerProperty(type=CurvedGlassFarmSettings)


def unregister():
    del bpy.types.Scene.curved_glass_farm
    bpy.utils.unregister_class(CurvedGlassFarmSettings)

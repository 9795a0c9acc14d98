"""One operator per file; each reads context and properties, calls scene/, reports."""

import bpy

from . import facetize, clear, update, render_image, render_animation, add_sample, bake, write_farm_job

_modules = (facetize, clear, update, render_image, render_animation, add_sample, bake, write_farm_job)
classes = tuple(cls for module in _modules for cls in module.classes)


def menu_object(self, context):
    layout = self.layout
    layout.separator()
    layout.operator(facetize.CURVED_GLASS_OT_facetize.bl_idname, icon="MOD_WIREFRAME")
    layout.operator(update.CURVED_GLASS_OT_update.bl_idname, icon="FILE_REFRESH")
    layout.operator(clear.CURVED_GLASS_OT_clear.bl_idname, icon="X")


def menu_add(self, context):
    self.layout.menu(add_sample.VIEW3D_MT_curved_glass_samples.bl_idname, icon="MATSHADERBALL")


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.VIEW3D_MT_object.append(menu_object)
    bpy.types.VIEW3D_MT_add.append(menu_add)


def unregister():
    bpy.types.VIEW3D_MT_add.remove(menu_add)
    bpy.types.VIEW3D_MT_object.remove(menu_object)
    _unregister_classes()

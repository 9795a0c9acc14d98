"""The 'Glass' tab of the 3D Viewport sidebar."""

from . import glass_panel

classes = glass_panel.classes


def register():
    glass_panel.register()


def unregister():
    glass_panel.unregister()

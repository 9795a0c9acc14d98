"""The 'Glass' tab of the 3D Viewport sidebar."""

from . import farm_panel, glass_panel

classes = glass_panel.classes + farm_panel.classes


def register():
    glass_panel.register()
    farm_panel.register()  # a sub-panel of glass_panel's main panel: registered after it


def unregister():
    farm_panel.unregister()
    glass_panel.unregister()

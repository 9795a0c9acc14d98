"""Showing reflections in Solid viewports: their colour is switched to Texture, and given back on Clear.

Solid shading colours objects by their material's viewport colour unless its
colour type is Texture, which shows the glass's active UV map and image: the
reflection. Live switches the Solid 3D Viewports of the windows showing its
scene to Texture, remembers each one's colour before (Scene.curved_glass.solid_color_backup,
saved with the file), and Clear of the scene's last glass gives them back.
Another scene's windows are left as they are: with two scenes open, each
scene's Live and Clear change only its own viewports.
"""

import bpy

SEPARATOR = ";"


def _solid_spaces(scene):
    """(key, shading) of every 3D Viewport in the open windows showing scene."""
    found = []
    wm = bpy.context.window_manager
    for window in wm.windows if wm is not None else ():
        if window.scene != scene:
            continue
        screen = window.screen
        for index, area in enumerate(screen.areas):
            if area.type != "VIEW_3D":
                continue
            space = area.spaces.active
            found.append((f"{screen.name}:{index}", space.shading))
    return found


def _backup(scene):
    entries = [e for e in scene.curved_glass.solid_color_backup.split(SEPARATOR) if e]
    return dict(entry.rsplit("=", 1) for entry in entries)


def show_in_solid(scene):
    """Switch Solid viewports to Texture colour; returns how many were switched."""
    backup = _backup(scene)
    switched = 0
    for key, shading in _solid_spaces(scene):
        if shading.type == "SOLID" and shading.color_type != "TEXTURE":
            backup.setdefault(key, shading.color_type)
            shading.color_type = "TEXTURE"
            switched += 1
    if switched:
        scene.curved_glass.solid_color_backup = SEPARATOR.join(f"{k}={v}" for k, v in backup.items())
    return switched


def restore_solid(scene):
    """Give the switched viewports their colour back (those still showing Texture); returns how many."""
    backup = _backup(scene)
    restored = 0
    for key, shading in _solid_spaces(scene):
        if key in backup and shading.color_type == "TEXTURE":
            shading.color_type = backup[key]
            restored += 1
    scene.curved_glass.solid_color_backup = ""
    return restored

"""Cycles' Persistent Data, off while the add-on's reflections change between the frames of a render.

With Persistent Data, Cycles keeps the images it read between frames and
renders, and reads one again only where how it is read changes: a reflection
image drawn anew for each frame showed the first frame's in every later one
(a newcomer's run: 22 against 31 dB from the second frame on). A bake's
image sequence is read per frame, so glass showing one is not affected.
Renders the add-on drives turn the setting off while they run, and back on
after; an F12 or Ctrl+F12 in the UI, which the add-on cannot drive, is warned
about in the panel.
"""

from contextlib import contextmanager

from . import material
from .glass_objects import glass_objects

NOTE = ("Cycles' Persistent Data is off for this render, and back on after: it keeps the first frame's "
        "reflections in every frame")
PANEL_NOTE = ("Cycles' Persistent Data keeps the first render's reflections in F12 and Ctrl+F12 renders: use "
              "Render Image or Render Animation with Reflections, which turn it off while they run")


def keeps_stale_reflections(scene):
    """Whether a Cycles render of scene would keep its drawn reflections from one frame or render to the next."""
    return (scene.render.engine == "CYCLES" and scene.render.use_persistent_data
            and any(material.shown_bake(obj.curved_glass.material) is None for obj in glass_objects(scene)))


def turn_off(scene):
    """Turn Persistent Data off where it would keep stale reflections; returns whether it did."""
    if not keeps_stale_reflections(scene):
        return False
    scene.render.use_persistent_data = False
    return True


@contextmanager
def off_while_rendering(scene, say):
    """Persistent Data off for the renders inside (said once through say), then as it was."""
    turned = turn_off(scene)
    if turned:
        say(NOTE)
    try:
        yield
    finally:
        if turned:
            scene.render.use_persistent_data = True

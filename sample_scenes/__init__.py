"""Deterministic sample scenes for Curved Glass Reflections.

Each builder creates its objects in a new collection linked to ``scene``
(default: the context scene) and returns a dict describing what it made.
The render engine is left untouched.
"""

from . import facade, paper_room

SCENES = {
    "paper_room": paper_room.build,
    "facade": facade.build,
}

SCENE_DESCRIPTIONS = {
    "paper_room": "Hirano et al. room: a falling apple reflected in a curved (or flat) window.",
    "facade": "Street with cars reflected in a curved glass curtain wall beside a flat one.",
}


def build(name, scene=None, **options):
    """Build the sample scene ``name`` and return the builder's result dict."""
    try:
        builder = SCENES[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(SCENES))
        raise ValueError(f"unknown sample scene {name!r}; expected one of: {known}") from None
    return builder(scene=scene, **options)


__all__ = ["SCENES", "SCENE_DESCRIPTIONS", "build", "facade", "paper_room"]

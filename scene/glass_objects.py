"""Finding the glass the add-on manages."""

FACET_CAMERA_KEY = "curved_glass_facet"
GLASS_OWNER_KEY = "curved_glass_owner"
ATLAS_KEY = "curved_glass_atlas"  # on the atlas images
BAKE_KEY = "curved_glass_bake"  # on baked image sequences
EYE_KEY = "curved_glass_eye"  # on the atlas images: whose eye they were drawn for (core.eye.CAMERA / VIEWPORT)


def is_glass(obj):
    """Whether obj is facetized glass, without touching objects that are not.

    Reading obj.curved_glass creates its storage on the object, so objects
    the add-on never facetized are checked with is_property_set first.
    """
    return (
        obj is not None
        and obj.type == "MESH"
        and obj.is_property_set("curved_glass")
        and obj.curved_glass.is_facetized
    )


def glass_objects(scene):
    """Objects of the scene that have been facetized, in a stable order."""
    return sorted((obj for obj in scene.objects if is_glass(obj)), key=lambda obj: obj.name)


def facet_camera_names(scene):
    """Names of the scene's reflection cameras, which no reflection shows."""
    # The type first: it is cheaper to read than the custom properties, on façades of thousands of objects.
    return {o.name for o in scene.objects if o.type == "CAMERA" and FACET_CAMERA_KEY in o.keys()}


def in_edit_mode(objects):
    """The name of the first object in Edit Mode, or None.

    Data written to a mesh in Edit Mode is lost when Edit Mode ends, so every
    operation that writes to glass asks this first.
    """
    return next((obj.name for obj in objects if obj.mode == "EDIT"), None)

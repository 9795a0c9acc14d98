"""Finding the glass the add-on manages."""

FACET_CAMERA_KEY = "curved_glass_facet"
GLASS_OWNER_KEY = "curved_glass_owner"


def glass_objects(scene):
    """Objects of the scene that have been facetized, in a stable order."""
    return sorted(
        (obj for obj in scene.objects if obj.type == "MESH" and obj.curved_glass.is_facetized),
        key=lambda obj: obj.name,
    )


def is_facet_camera(obj):
    return obj is not None and FACET_CAMERA_KEY in obj.keys()

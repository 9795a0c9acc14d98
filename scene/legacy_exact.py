"""What earlier versions' Exact curvature left in saved files, taken away.

Those versions ran the search in the glass material: a node group
"CGR Exact <material>" (holding "... Linear", "... Secant" and "... Eval"),
a float data image "<atlas> Exact Data", and a "cgr_facet_offset" property on
glass of a set of several objects. Exact now draws the glass's own image at
update time (scene/exact_image.py) and the material is the UV lookup for
every curvature, so at the next update, and when such glass is cleared,
these go and the material reads its image again.
"""

import bpy

from .material import IMAGE_NODE

GROUP_NODE = "CGR Exact"
OFFSET_PROPERTY = "cgr_facet_offset"
GROUP_SUFFIXES = ("", " Secant", " Linear", " Eval")  # the search group first: it holds the others


def remove_search(material):
    """Take an earlier version's search out of a glass material; returns whether there was one."""
    if material is None or material.node_tree is None:
        return False
    nodes, links = material.node_tree.nodes, material.node_tree.links
    group_node = nodes.get(GROUP_NODE)
    if group_node is None:
        return False
    images = _group_images(group_node.node_tree)
    nodes.remove(group_node)
    uv_node = nodes.get(IMAGE_NODE)
    emission = next((n for n in nodes if n.bl_idname == "ShaderNodeEmission"), None)
    if uv_node is not None and emission is not None:
        links.new(uv_node.outputs["Color"], emission.inputs["Color"])
    for suffix in GROUP_SUFFIXES:
        group = bpy.data.node_groups.get(f"{GROUP_NODE} {material.name}{suffix}")
        if group is not None and group.users == 0:
            bpy.data.node_groups.remove(group)
    for image in images:
        # The data image (the atlas stays: the material's own image node holds it).
        if image.name in bpy.data.images and image.users == 0 and image.name.endswith(" Exact Data"):
            bpy.data.images.remove(image)
    return True


def _group_images(tree):
    found = []
    for group in (tree, bpy.data.node_groups.get(f"{tree.name} Eval") if tree is not None else None):
        for node in group.nodes if group is not None else ():
            if node.bl_idname == "ShaderNodeTexImage" and node.image is not None and node.image not in found:
                found.append(node.image)
    return found


def forget_offset(obj):
    if OFFSET_PROPERTY in obj:
        del obj[OFFSET_PROPERTY]

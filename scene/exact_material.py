"""Switching a glass material between the UV lookup and the Exact search (scene.exact_nodes builds it).

The atlas image node of the UV material stays the material's active node, so
Workbench's Solid/Texture shading keeps showing the ReflectionUV mapping. A
baked set's search reads image sequences instead of the live images.
"""

import bpy

from .exact_nodes import ROWS_NODE, search_group
from .material import play_sequence
from .glass_objects import BAKE_KEY

GROUP_NODE = "CGR Exact"
DATA_KEY = "cgr_exact_data"  # marks the data image (scene.camera_data_image)
IMAGE_NODE = "CGR Reflection"  # the UV material's atlas node (scene.material.IMAGE_NODE)
# Which build of the search a group holds: raised whenever its nodes change, so files saved
# with an earlier one get the current search at their next update.
VERSION_KEY = "cgr_exact_version"
TREE_VERSION = 2


def use_sequences(material, atlas_sequence, data_sequence, last_frame):
    """Point every image node of a material's search at baked sequences (frame number = file number)."""
    tree = bpy.data.node_groups.get(group_name(material))
    if tree is None:
        return False
    for group in (tree, bpy.data.node_groups.get(f"{tree.name} Eval")):
        for node in group.nodes if group is not None else ():
            if node.bl_idname != "ShaderNodeTexImage" or node.image is None:
                continue
            node.image = data_sequence if node.image.get(DATA_KEY) else atlas_sequence
            play_sequence(node, last_frame)
    return True


def group_name(material):
    return f"{GROUP_NODE} {material.name}"


def _group_images(tree):
    """(atlas, data) images the search groups of a material read."""
    atlas = data = None
    for group in (tree, bpy.data.node_groups.get(f"{tree.name} Eval")):
        if group is None:
            continue
        for node in group.nodes:
            if node.bl_idname == "ShaderNodeTexImage" and node.image is not None:
                if node.image.get(DATA_KEY):
                    data = node.image
                else:
                    atlas = node.image
    return atlas, data


# material name -> what configure last left it as (pointers, rows): an unchanged set skips the walk over its nodes.
_configured = {}


def configure(material, atlas, data, rows, enabled):
    """Switch a glass material between the UV lookup and the Exact search; builds the groups when needed."""
    nodes, links = material.node_tree.nodes, material.node_tree.links
    uv_node = nodes.get(IMAGE_NODE)
    emission = next((n for n in nodes if n.bl_idname == "ShaderNodeEmission"), None)
    if uv_node is None or emission is None:
        return
    group_node = nodes.get(GROUP_NODE)
    if not enabled:
        _configured.pop(material.name, None)
        if group_node is not None:
            nodes.remove(group_node)
        if not emission.inputs["Color"].is_linked or emission.inputs["Color"].links[0].from_node != uv_node:
            links.new(uv_node.outputs["Color"], emission.inputs["Color"])
        return
    name = group_name(material)
    tree = bpy.data.node_groups.get(name)
    state = (tree.as_pointer() if tree is not None else 0, atlas.as_pointer(), data.as_pointer(), rows,
             group_node.as_pointer() if group_node is not None else 0)
    if _configured.get(material.name) == state and group_node is not None and group_node.node_tree == tree:
        return  # as the last update left it: nothing to look at again
    baked = tree is not None and any(image is not None and image.get(BAKE_KEY) for image in _group_images(tree))
    # A live tree an earlier version built is rebuilt (a baked one reads its own sequences as they were written).
    if tree is None or (not baked and (_group_images(tree) != (atlas, data) or tree.get(VERSION_KEY) != TREE_VERSION)):
        tree = search_group(name, atlas, data, rows)
        tree[VERSION_KEY] = TREE_VERSION
    count = tree.nodes.get(ROWS_NODE)
    if count is not None and count.outputs[0].default_value != float(rows):
        count.outputs[0].default_value = float(rows)
    if group_node is None:
        group_node = nodes.new("ShaderNodeGroup")
        group_node.name = group_node.label = GROUP_NODE
        group_node.location = (uv_node.location.x, uv_node.location.y + 250)
    if group_node.node_tree != tree:
        group_node.node_tree = tree
    if not emission.inputs["Color"].is_linked or emission.inputs["Color"].links[0].from_node != group_node:
        links.new(group_node.outputs["Color"], emission.inputs["Color"])
    # Workbench's Texture colour shows the active image node: the UV mapping.
    if nodes.active != uv_node:
        nodes.active = uv_node
    _configured[material.name] = (tree.as_pointer(), atlas.as_pointer(), data.as_pointer(), rows,
                                  group_node.as_pointer())

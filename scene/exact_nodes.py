"""The Exact curvature's search, unrolled in shader nodes: the node groups core.exact.search describes in numpy.

Shader node trees have no loops in any Blender this add-on supports (4.2 to
5.3: repeat zones exist for geometry nodes only), so the search is unrolled:
one group per step kind, instanced LINEAR_STEPS and SECANT_STEPS times. The
groups that read an image hold it, and node sockets cannot carry images, so
each glass set has its own groups, named after its material
(scene.exact_material switches a material to them).

Per pixel the search reads: the face attribute facet_index (plus the
object's "cgr_facet_offset" where a set has several objects), seven texels
of the set's data image (scene.camera_data_image) at that facet's row, then
one atlas texel per search step (its alpha holds the view depth), four for
the colour and one for the flat mapping. Two images, three samplers (atlas
linear, atlas and data closest).

Cycles runs every node for every sample that meets the glass, so the steps
carry as little as they can: a linear step keeps only where each bracket
starts (a minimum), and the bracket's far end and values are worked out
once after the last one.
"""

import bpy

from ..core import exact
from .mesh_io import FACET_ATTRIBUTE, UV_MAP

ROWS_NODE = "CGR Exact Rows"
OFFSET_PROPERTY = "cgr_facet_offset"

STATE = ("lo", "g_lo", "d_lo", "hi", "g_hi")  # a bracket, as the secant steps refine it (d_lo: the stored depth at lo)
# The linear steps' state (core.exact.search): the previous sample (t, whether the ray lay behind the stored depth there,
# and that depth) and where two brackets start: the first where the stored depth is continuous, and the first of any kind.
LINEAR_STATE = ("prev_t", "prev_behind", "prev_d", "smooth_lo", "first_lo")
RAY = (("h_start", "NodeSocketVector"), ("h_dir", "NodeSocketVector"), ("tau", "NodeSocketFloat"),
       ("rect_lo", "NodeSocketVector"), ("rect_hi", "NodeSocketVector"))


class _Builder:
    """Small helpers over one node tree."""

    def __init__(self, tree):
        self.tree, self.nodes, self.links = tree, tree.nodes, tree.links
        self.x = 0

    def node(self, kind, **props):
        node = self.nodes.new(kind)
        for key, value in props.items():
            setattr(node, key, value)
        node.location = (self.x, 0)
        self.x += 30
        return node

    def feed(self, socket, value):
        if isinstance(value, (int, float)):
            socket.default_value = value
        elif isinstance(value, tuple):
            socket.default_value = value
        else:
            self.links.new(value, socket)

    def math(self, operation, a, b=None, c=None):
        node = self.node("ShaderNodeMath", operation=operation)
        for index, value in enumerate((a, b, c)):
            if value is not None:
                self.feed(node.inputs[index], value)
        return node.outputs[0]

    def vmath(self, operation, a, b=None, c=None, scale=None, out=0):
        node = self.node("ShaderNodeVectorMath", operation=operation)
        for index, value in enumerate((a, b, c)):
            if value is not None:
                self.feed(node.inputs[index], value)
        if scale is not None:
            self.feed(node.inputs["Scale"], scale)
        return node.outputs[out]

    def combine(self, x, y, z=0.0):
        node = self.node("ShaderNodeCombineXYZ")
        for index, value in enumerate((x, y, z)):
            self.feed(node.inputs[index], value)
        return node.outputs[0]

    def separate(self, vector):
        node = self.node("ShaderNodeSeparateXYZ")
        self.feed(node.inputs[0], vector)
        return node.outputs

    def image(self, image, vector, interpolation):
        node = self.node("ShaderNodeTexImage", image=image, interpolation=interpolation, extension="EXTEND")
        self.feed(node.inputs["Vector"], vector)
        return node.outputs["Color"], node.outputs["Alpha"]

    def group(self, tree, inputs):
        node = self.node("ShaderNodeGroup")
        node.node_tree = tree
        for name, value in inputs.items():
            self.feed(node.inputs[name], value)
        return node.outputs


def _new_group(name, inputs, outputs):
    tree = bpy.data.node_groups.get(name)
    if tree is not None:
        bpy.data.node_groups.remove(tree)
    tree = bpy.data.node_groups.new(name, "ShaderNodeTree")
    for socket_name, kind in inputs:
        tree.interface.new_socket(socket_name, in_out="INPUT", socket_type=kind)
    for socket_name, kind in outputs:
        tree.interface.new_socket(socket_name, in_out="OUTPUT", socket_type=kind)
    b = _Builder(tree)
    return tree, b, b.node("NodeGroupInput").outputs, b.node("NodeGroupOutput").inputs


def _clamped_uv(b, h, rect_lo, rect_hi, texel=None):
    """(uv clamped into the tile, depth w) of homogeneous h; with texel (an atlas texel's width):
    and 1 where the clamp moved it by more than exact.OUTSIDE_TEXELS."""
    _x, _y, z = b.separate(h)
    # h / w, its third coordinate 1 (the rectangle's too).
    uv = b.vmath("SCALE", h, scale=b.math("DIVIDE", 1.0, z))
    clamped = b.vmath("MINIMUM", b.vmath("MAXIMUM", uv, rect_lo), rect_hi)
    if texel is None:
        return clamped, z
    moved = b.vmath("DISTANCE", uv, clamped, out=1)
    return clamped, z, b.math("GREATER_THAN", moved, b.math("MULTIPLY", texel, exact.OUTSIDE_TEXELS))


def _eval_group(name, atlas):
    """t -> (g, stored depth, uv): the search function at one point of the ray (core.exact.search's evaluate)."""
    tree, b, gin, gout = _new_group(name, (("t", "NodeSocketFloat"),) + RAY,
                                    (("g", "NodeSocketFloat"), ("depth", "NodeSocketFloat"),
                                     ("uv", "NodeSocketVector")))
    h = b.vmath("MULTIPLY_ADD", gin["h_dir"], gin["t"], gin["h_start"])
    uv, depth_here = _clamped_uv(b, h, gin["rect_lo"], gin["rect_hi"])
    _color, depth = b.image(atlas, uv, "Closest")
    b.feed(gout["g"], b.math("SUBTRACT", depth_here, depth))
    b.feed(gout["depth"], depth)
    b.feed(gout["uv"], uv)
    return tree


def _mix(b, old, new, weight, other):
    """new weight + old other, other = 1 - weight, weight 0 or 1.

    Not old + weight (new - old): with old at FAR_T that loses new to float32
    rounding (1e9 - 1e9 + 3 is 0).
    """
    return b.math("MULTIPLY_ADD", new, weight, b.math("MULTIPLY", old, other))


def _pick(b, factor, when_zero, when_one):
    """when_one where factor is 1, when_zero where it is 0: one Mix node (both values finite and alike in size)."""
    node = b.node("ShaderNodeMix", data_type="FLOAT")
    b.feed(node.inputs[0], factor)
    b.feed(node.inputs[2], when_zero)
    b.feed(node.inputs[3], when_one)
    return node.outputs[0]


def _state_sockets(names=STATE):
    return tuple((name, "NodeSocketFloat") for name in names)


def _earliest(b, starts, prev_t, change):
    """min(starts, prev_t where change is 1, else FAR_T): where the first such bracket starts (t >= 0)."""
    candidate = b.math("MAXIMUM", prev_t, b.math("MULTIPLY_ADD", change, -exact.FAR_T, exact.FAR_T))
    return b.math("MINIMUM", starts, candidate)


def _linear_group(name, evaluate):
    tree, b, gin, gout = _new_group(name, (("t", "NodeSocketFloat"),) + _state_sockets(LINEAR_STATE) + RAY,
                                    _state_sockets(LINEAR_STATE))
    ray = {key: gin[key] for key, _kind in RAY}
    t = gin["t"]
    evaluated = b.group(evaluate, dict(ray, t=t))
    behind = b.math("GREATER_THAN", evaluated["g"], 0.0)
    crossing = b.math("GREATER_THAN", behind, gin["prev_behind"])
    # Continuous: the stored depth did not jump towards the camera (core.exact.DEPTH_JUMP).
    d_t = evaluated["depth"]
    continuous = b.math("LESS_THAN", gin["prev_d"], b.math("MULTIPLY", d_t, exact.DEPTH_JUMP))
    b.feed(gout["smooth_lo"], _earliest(b, gin["smooth_lo"], gin["prev_t"], b.math("MULTIPLY", crossing, continuous)))
    b.feed(gout["first_lo"], _earliest(b, gin["first_lo"], gin["prev_t"], crossing))
    b.feed(gout["prev_t"], t)
    b.feed(gout["prev_behind"], behind)
    b.feed(gout["prev_d"], d_t)
    return tree


def _secant_group(name, evaluate):
    tree, b, gin, gout = _new_group(name, _state_sockets() + RAY,
                                    _state_sockets() + (("uv", "NodeSocketVector"), ("t", "NodeSocketFloat")))
    ray = {key: gin[key] for key, _kind in RAY}
    denominator = b.math("SUBTRACT", gin["g_lo"], gin["g_hi"])
    # Math DIVIDE gives 0 for a zero denominator: the step stays at lo.
    fraction = b.math("MINIMUM", b.math("MAXIMUM", b.math("DIVIDE", gin["g_lo"], denominator), 0.0), 1.0)
    t = b.math("MULTIPLY_ADD", b.math("SUBTRACT", gin["hi"], gin["lo"]), fraction, gin["lo"])
    evaluated = b.group(evaluate, dict(ray, t=t))
    g = evaluated["g"]
    above = b.math("GREATER_THAN", g, 0.0)
    b.feed(gout["hi"], _pick(b, above, gin["hi"], t))
    b.feed(gout["g_hi"], _pick(b, above, gin["g_hi"], g))
    b.feed(gout["lo"], _pick(b, above, t, gin["lo"]))
    b.feed(gout["g_lo"], _pick(b, above, g, gin["g_lo"]))
    b.feed(gout["d_lo"], _pick(b, above, evaluated["depth"], gin["d_lo"]))
    b.feed(gout["uv"], evaluated["uv"])
    b.feed(gout["t"], t)
    return tree


def _next_sample(b, lo, tau):
    """core.exact.next_sample: the linear sample after the one at lo."""
    c = b.math("DIVIDE", lo, b.math("MAXIMUM", tau, 1e-30))
    s = b.math("ADD", b.math("DIVIDE", c, b.math("ADD", c, 1.0)), 1.0 / (exact.LINEAR_STEPS + 1.0))
    return b.math("DIVIDE", b.math("MULTIPLY", tau, s), b.math("SUBTRACT", 1.0, s))


def search_group(name, atlas, data, rows):
    """Position, normal, view -> reflected colour: the whole per-pixel lookup."""
    evaluate = _eval_group(f"{name} Eval", atlas)
    linear = _linear_group(f"{name} Linear", evaluate)
    secant = _secant_group(f"{name} Secant", evaluate)
    tree, b, _gin, gout = _new_group(name, (), (("Color", "NodeSocketColor"), ("Hit", "NodeSocketFloat")))
    geometry = b.node("ShaderNodeNewGeometry").outputs
    facet = b.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=FACET_ATTRIBUTE)
    offset = b.node("ShaderNodeAttribute", attribute_type="OBJECT", attribute_name=OFFSET_PROPERTY)
    count = b.node("ShaderNodeValue")
    count.name = count.label = ROWS_NODE
    count.outputs[0].default_value = float(rows)
    row = b.math("ADD", facet.outputs["Fac"], offset.outputs["Fac"])
    v = b.math("DIVIDE", b.math("ADD", row, 0.5), count.outputs[0])
    texels = [b.image(data, b.combine((k + 0.5) / exact.DATA_WIDTH, v), "Closest") for k in range(exact.ROW_TEXELS)]
    position = geometry["Position"]
    # The view ray is -Incoming; reflected about the smooth (interpolated) normal.
    direction = b.vmath("REFLECT", b.vmath("SCALE", geometry["Incoming"], scale=-1.0), geometry["Normal"])

    offsets = b.separate(texels[5][0])

    def affine(k, point, with_offset):
        value = b.vmath("DOT_PRODUCT", texels[k][0], point, out=1)
        return b.math("ADD", value, offsets[k]) if with_offset else value

    h_start = b.combine(*(affine(k, position, True) for k in range(3)))
    h_dir = b.combine(*(affine(k, direction, False) for k in range(3)))
    tau = texels[3][1]
    rect = b.separate(texels[4][0])
    # z = 1: the third coordinate of h / w, so the clamp leaves it (and the outside test) alone.
    rect_lo = b.combine(rect[0], rect[1], 1.0)
    rect_hi = b.combine(rect[2], texels[4][1], 1.0)
    ray = dict(h_start=h_start, h_dir=h_dir, tau=tau, rect_lo=rect_lo, rect_hi=rect_hi)
    start = b.group(evaluate, dict(ray, t=0.0))
    state = dict(prev_t=0.0, prev_behind=b.math("GREATER_THAN", start["g"], 0.0), prev_d=start["depth"],
                 smooth_lo=exact.FAR_T, first_lo=exact.FAR_T)
    for c_k in exact.linear_steps():
        out = b.group(linear, dict(ray, t=b.math("MULTIPLY", tau, float(c_k)), **state))
        state = {key: out[key] for key in LINEAR_STATE}
    # The continuous bracket where there is one, else the first; its far end is the next sample.
    use_smooth = b.math("LESS_THAN", state["smooth_lo"], exact.FAR_T * 0.5)
    lo = _mix(b, state["first_lo"], state["smooth_lo"], use_smooth, b.math("SUBTRACT", 1.0, use_smooth))
    found = b.math("LESS_THAN", lo, exact.FAR_T * 0.5)
    hi = _next_sample(b, lo, tau)
    at_lo = b.group(evaluate, dict(ray, t=lo))
    state = dict(lo=lo, g_lo=at_lo["g"], d_lo=at_lo["depth"], hi=hi, g_hi=b.group(evaluate, dict(ray, t=hi))["g"])
    t_hit = lo
    for _ in range(exact.SECANT_STEPS):
        last = b.group(secant, dict(ray, **state))
        state = {key: last[key] for key in STATE}
        t_hit = last["t"]
    texel = b.separate(texels[6][0])[2]
    uv_hit, _w, outside_hit = _clamped_uv(b, b.vmath("MULTIPLY_ADD", h_dir, t_hit, h_start), rect_lo, rect_hi, texel)
    uv_far, _w, outside_far = _clamped_uv(b, h_dir, rect_lo, rect_hi, texel)
    # A final bracket whose near side saw the world: the ray passed behind a silhouette into the sky.
    found = b.math("MULTIPLY", found, b.math("LESS_THAN", state["d_lo"], exact.SKY_DEPTH * 0.5))
    uv = b.vmath("ADD", uv_far, b.vmath("SCALE", b.vmath("SUBTRACT", uv_hit, uv_far), scale=found))
    searched = _bilinear(b, atlas, uv, texels[6][0])
    # What lies outside the pane's image it never saw: the flat mapping (ReflectionUV, which
    # continues into the neighbouring panes' tiles) shows it, not a smear of the tile's border.
    outside = b.math("ADD", outside_far, b.math("MULTIPLY", found, b.math("SUBTRACT", outside_hit, outside_far)))
    flat_uv = b.node("ShaderNodeUVMap", uv_map=UV_MAP).outputs["UV"]
    flat, _alpha = b.image(atlas, flat_uv, "Linear")
    color = b.node("ShaderNodeMix", data_type="RGBA")
    b.feed(color.inputs["Factor"], outside)
    b.feed(color.inputs[6], searched)
    b.feed(color.inputs[7], flat)
    b.feed(gout["Color"], color.outputs[2])
    b.feed(gout["Hit"], b.math("MULTIPLY", found, b.math("SUBTRACT", 1.0, outside)))
    return tree


def _bilinear(b, atlas, uv, size):
    """The atlas colour at uv, filtered by hand from four nearest-texel reads.

    EEVEE filters a Linear image node with mipmaps chosen from the screen
    derivatives of its coordinates, and the search's coordinates jump
    between neighbouring pixels (pane borders, sample brackets): it blurs.
    Nearest reads take no mipmap; Cycles and EEVEE give the same colour.
    """
    width, height, inv_w = b.separate(size)
    texel = b.vmath("MULTIPLY", uv, b.combine(width, height, 1.0))
    texel = b.vmath("SUBTRACT", texel, (0.5, 0.5, 0.0))
    base = b.vmath("FLOOR", texel)
    fraction = b.vmath("SUBTRACT", texel, base)
    fx, fy, _fz = b.separate(fraction)
    inverse = b.combine(inv_w, b.math("DIVIDE", 1.0, height), 0.0)
    taps = []
    for dy in (0.5, 1.5):
        for dx in (0.5, 1.5):
            at = b.vmath("MULTIPLY", b.vmath("ADD", base, (dx, dy, 0.0)), inverse)
            taps.append(b.image(atlas, at, "Closest")[0])
    bottom = b.vmath("ADD", taps[0], b.vmath("SCALE", b.vmath("SUBTRACT", taps[1], taps[0]), scale=fx))
    top = b.vmath("ADD", taps[2], b.vmath("SCALE", b.vmath("SUBTRACT", taps[3], taps[2]), scale=fx))
    return b.vmath("ADD", bottom, b.vmath("SCALE", b.vmath("SUBTRACT", top, bottom), scale=fy))

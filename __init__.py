# SPDX-License-Identifier: GPL-3.0-or-later
"""Curved Glass Reflections: live reflections on curved glass.

Implements Hirano, Mukai & Kosugi, "A Rendering Method of Reflection on a
Curved Transparent Object": the glass is cut into planar facets, each facet
gets a virtual camera at the eye mirrored across its plane, every camera is
rendered offscreen on the GPU and mapped back onto its facet.

Package layout:
- core/            pure geometry and planning (numpy, mathutils; no bpy)
- render/          GPU drawing: context, shaders, batches, the atlas renderer
- scene/           bpy data: properties, mesh I/O, cameras, material, handlers
- operators/       one operator per file, thin adapters over core and scene
- panels/          the sidebar UI
- sample_scenes/   scripts that build the paper's room and a façade
- farm/            render-farm job descriptions (Open Job Description, Flamenco)
"""


def _modules():
    # Imported here rather than at the top so that core/ stays importable in
    # plain Python, without bpy, for its own tests.
    from .scene import properties, farm_properties, handlers
    from . import operators, panels, cli

    return (properties, farm_properties, operators, panels, handlers, cli)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()

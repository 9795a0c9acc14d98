# SPDX-License-Identifier: GPL-3.0-or-later
"""Curved Glass Reflections: live reflections on curved glass.

Implements Hirano, Mukai & Kosugi, "A Rendering Method of Reflection on a
Curved Transparent Object": the glass is cut into planar facets, each facet
gets a virtual camera at the eye mirrored across its plane, every camera is
rendered offscreen on the GPU and mapped back onto its facet.
"""

from . import properties, handlers, operators, panels, cli

_modules = (properties, operators, panels, handlers, cli)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()

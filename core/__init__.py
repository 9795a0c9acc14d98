"""Pure geometry and planning: numpy and mathutils only, never bpy.

- facets:     cutting glass into planar facets and fitting their planes
- mirror:     mirroring the eye across a facet plane
- projection: the virtual cameras (WINDOW and the paper's eq.(2)/(7))
- atlas:      packing facet tiles into one reflection image
"""

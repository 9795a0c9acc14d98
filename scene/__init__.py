"""Blender data the add-on reads and writes: properties, the glass mesh,
facet cameras, the glass material, the update pipeline and its handlers."""

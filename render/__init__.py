"""GPU drawing: the headless context, shaders, per-mesh batches and the
atlas renderer that draws every facet camera into one image."""

"""Session state that is not saved: GPU caches and the stats the panel shows.

Nothing here holds a Python reference to Blender data, only names, so undo,
redo and file loads cannot leave it pointing at freed memory.
"""

from dataclasses import dataclass, field

from ..core.frames_ahead import FramesAhead
from ..render.atlas_renderer import OffscreenPool
from ..render.scene_batches import BatchCache
from .glass_objects import forget_glass_scan


@dataclass
class GlassStats:
    facets: int = 0
    groups: int = 0
    rendered: int = 0
    draw_ms: float = 0.0
    readback_ms: float = 0.0
    upload_ms: float = 0.0
    texture_bytes: int = 0
    status: str = ""
    error: str = ""
    note: str = ""  # how the last update was drawn, when worth saying (scene/renderers.py)
    eye: str = ""  # whose eye the last update was drawn for, in words
    supersampling: int = 1  # samples per pane texel along each axis the last update drew with
    supersampling_wanted: int = 1  # what the set's anti-aliasing asked for (more than the GPU's limits allowed)
    pane_scale: int = 1  # Exact's pane images drawn at this many texels per glass texel along each axis
    draw_calls: int = 0  # objects drawn into the panes by the last update, summed over panes
    search_ms: float = 0.0  # of draw_ms, Exact's search with its casts and bookkeeping (0 under the other modes)
    drawn_in_part: int = 0  # of the panes redrawn, those drawn only where objects changed (scene/pane_changes.py)
    correction_stats: object = None  # core.correction.CorrectionStats of the last update, when it ran

    @property
    def correction(self):
        """What the curvature correction did, in words ("" when it is off)."""
        return self.correction_stats.summary() if self.correction_stats is not None else ""

    @property
    def correction_ms(self):
        return self.correction_stats.extra.get("ms", 0.0) if self.correction_stats is not None else 0.0


# Exact's frustum rays of a glass are kept in Runtime.rays beside its Follow Curve corner rays, under its name
# with this added.
EXACT_FRUSTA = "\x00exact"


@dataclass
class Runtime:
    batch_cache: object = None
    offscreens: object = None
    stats: dict = field(default_factory=dict)  # glass name -> GlassStats
    last_uv: dict = field(default_factory=dict)  # glass name -> bytes of the last UVs written
    gpu_fallback: bool = False  # the GPU cannot draw here: the render engine renders reflections
    force_engine_fallback: bool = False  # render with the engine even with a GPU (tests, scripts)
    fits: dict = field(default_factory=dict)  # glass name -> (geometry key, fitted facets)
    meshes: dict = field(default_factory=dict)  # glass name -> (input key, mesh_io.GlassMesh fields)
    set_geometry: dict = field(default_factory=dict)  # first member's name -> (members' keys, SetGeometry)
    reads: dict = field(default_factory=dict)  # glass name -> its last read for planning (scene/views.py)
    previous: dict = field(default_factory=dict)  # atlas image name -> (pixels, {group: view key}[, Exact's state])
    prerendered: FramesAhead = field(default_factory=FramesAhead)  # (atlas image name, frame) -> GlassFrame
    facet_indices: dict = field(default_factory=dict)  # mesh name -> mesh_io.read_facet_index result
    rays: dict = field(default_factory=dict)  # glass name (+ EXACT_FRUSTA) -> core.correction.ReflectionRays
    bvh: dict = field(default_factory=dict)  # atlas image name -> core.ray_scene.RayScene cache
    triangles: object = None  # ray_targets.TriangleCache
    shaded_triangles: object = None  # ray_targets.TriangleCache with surfaces, for Exact's cast rays
    viewers: dict = field(default_factory=dict)  # scene session_uid -> ViewState of its viewport navigated last
    render_progress: tuple = None  # (frames done, frames) while rendering with reflections
    # Atlas image names drawn in this session: undo, reading one back, gives it pixels older than the last drawn.
    drawn_images: set = field(default_factory=set)

    def caches(self):
        if self.batch_cache is None:
            self.batch_cache = BatchCache()
        if self.offscreens is None:
            self.offscreens = OffscreenPool()
        return self.batch_cache, self.offscreens

    def stats_for(self, name):
        stats = self.stats.get(name)
        if stats is None:
            stats = self.stats[name] = GlassStats()
        return stats

    def reset(self):
        forget_glass_scan()
        if self.batch_cache is not None:
            self.batch_cache.clear()
        if self.offscreens is not None:
            self.offscreens.release()
        self.batch_cache = None
        self.offscreens = None
        self.stats.clear()
        self.last_uv.clear()
        self.prerendered.clear()
        self.previous.clear()
        self.fits.clear()
        self.meshes.clear()
        self.set_geometry.clear()
        self.reads.clear()
        self.rays.clear()
        self.facet_indices.clear()
        self.bvh.clear()
        self.drawn_images.clear()
        self.viewers.clear()
        for triangles in (self.triangles, self.shaded_triangles):
            if triangles is not None:
                triangles.clear()


RUNTIME = Runtime()

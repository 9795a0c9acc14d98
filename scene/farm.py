"""Writing a render-farm job for the open scene: one service for the panel and the CLI.

The job goes into a folder of its own: the scene copied in (scene/NAME.blend)
and the engine's files (farm/openjd_bundle.py, farm/flamenco_job.py). It is
written into a hidden temporary folder beside the target and renamed at the
end, so a failure leaves nothing half-written; a folder that already holds
files is refused rather than mixed with a new job.
"""

import dataclasses
import glob
import json
import os
import re
import shutil
import tempfile

import bpy

from ..core.listing import quoted_names
from ..farm import flamenco_job, openjd_bundle
from .bake import corrected_glass, sanitize
from .glass_objects import ATLAS_KEY, BAKE_KEY, glass_objects
from .glass_sets import glass_sets

ENGINES = ("OPENJD", "FLAMENCO")


class FarmError(Exception):
    """A problem the user can fix, said in one sentence."""


@dataclasses.dataclass(frozen=True)
class FarmRequest:
    engine: str  # one of ENGINES
    first: int
    last: int
    chunk_size: int
    folder: str  # absolute
    step: int = 1  # the scene's Frame Step: the frames rendered are first, first + step, ...


@dataclasses.dataclass(frozen=True)
class FarmResult:
    folder: str
    files: tuple  # paths relative to folder
    render_tasks: int
    next_steps: str
    notes: tuple = ()  # what the farm will do otherwise than a render here (job_notes)


def _pattern(path, sequences):
    """A glob for every file a path Blender reads stands for: a UDIM image's tiles, an image sequence's frames."""
    if "<UDIM>" in path or "<UVTILE>" in path:
        return path.replace("<UDIM>", "[0-9]" * 4).replace("<UVTILE>", "u*_v*")
    if path in sequences:
        folder, name = os.path.split(path)
        return os.path.join(folder, re.sub(r"\d+(?=\.[^.]*$)", lambda m: "[0-9]" * len(m.group()), name))
    return None


def outside_files():
    """(the paths Blender reads from outside the file, every file they stand for), both absolute and sorted.

    Blender's own list (bpy.utils.blend_paths: images not packed, fonts, IES files, libraries, caches),
    less the add-on's bake; a UDIM image's tiles and an image sequence's frames each count. The job's copy
    of the scene reads them where they are: a bundle moved to other storage, or a worker that does not see
    them there, renders without them (a newcomer run: missing textures, with rc 0).
    """
    ours = {os.path.normpath(bpy.path.abspath(image.filepath)) for image in bpy.data.images
            if image.get(ATLAS_KEY) or image.get(BAKE_KEY)}
    sequences = {os.path.normpath(bpy.path.abspath(image.filepath)) for image in bpy.data.images
                 if image.source == "SEQUENCE"}
    paths = sorted({os.path.normpath(path) for path in bpy.utils.blend_paths(absolute=True, packed=False)} - ours)
    files = set()
    for path in paths:
        pattern = _pattern(path, sequences)
        files.update(glob.glob(glob.escape(os.path.dirname(pattern)) + os.sep + os.path.basename(pattern))
                     if pattern else [path] if os.path.isfile(path) else [])
    return paths, sorted(files)


def job_notes(scene, outside):
    """What a farm job of scene renders otherwise than a render here, and why (none: ())."""
    notes = []
    flattened = corrected_glass(scene)
    if flattened:
        notes.append(f"the farm's bake shows Follow Curve glass as Flat Panes (its baked frames share one UV map): "
                     f"{quoted_names(flattened, 3)}; set it to Exact, which bakes as it renders here")
    if outside:
        notes.append(f"the scene reads {len(outside)} file{'s' if len(outside) != 1 else ''} from outside the job "
                     f"({quoted_names([os.path.basename(p) for p in outside], 3)}): the workers must find "
                     "them at the same place, or pack them into the .blend first (File > External Data > Pack "
                     "Resources)")
    paper = [m.name for members in glass_sets(scene) if members[0].curved_glass.projection == "PAPER"
             for m in members]
    if paper:
        notes.append(f"Paper-projection glass bakes its mapping for one camera position: "
                     f"{quoted_names(paper, 3)}; where the camera moves, use the Window projection")
    return tuple(notes)


def check_request(scene, request):
    """Raise FarmError for anything that would make a job that cannot run."""
    if request.engine not in ENGINES:
        raise FarmError(f"unknown farm engine {request.engine!r}; choose OPENJD or FLAMENCO")
    if not glass_objects(scene):
        raise FarmError("the scene has no facetized glass: run Facetize first (a farm job would only "
                        "render the scene without reflections)")
    if scene.camera is None:
        raise FarmError("the scene has no camera to render from")
    if request.chunk_size < 1:
        raise FarmError(f"the chunk size must be at least 1 frame, not {request.chunk_size}")
    if request.step < 1:
        raise FarmError(f"the frame step must be at least 1, not {request.step}")
    if request.last < request.first:
        raise FarmError(f"the frame range {request.first}-{request.last} is reversed")
    if request.first < scene.frame_start or request.last > scene.frame_end:
        raise FarmError(f"the frames {request.first}-{request.last} lie outside the scene's range "
                        f"{scene.frame_start}-{scene.frame_end}")
    if not os.path.isabs(request.folder):
        raise FarmError(f"the output folder must be an absolute path, not {request.folder!r}")
    if os.path.exists(request.folder):
        if not os.path.isdir(request.folder):
            raise FarmError(f"the output folder {request.folder} is a file")
        try:
            entries = os.listdir(request.folder)
        except OSError as error:
            raise FarmError(f"cannot read the output folder {request.folder}: {error.strerror}") from None
        if entries:
            raise FarmError(f"the output folder {request.folder} is not empty: choose a new or empty folder")
    existing = os.path.dirname(request.folder)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise FarmError(f"cannot write the output folder {request.folder}: {existing} is a file")
    if not os.access(existing, os.W_OK):
        raise FarmError(f"cannot write the output folder {request.folder}: {existing} is not writable")


def _scene_name():
    stem = os.path.splitext(os.path.basename(bpy.data.filepath))[0]
    return sanitize(stem or "scene")


def _make_staging(folder):
    parent = os.path.dirname(folder.rstrip(os.sep)) or os.sep
    try:
        os.makedirs(parent, exist_ok=True)
        return tempfile.mkdtemp(prefix="." + os.path.basename(folder.rstrip(os.sep)) + ".partial-", dir=parent)
    except OSError as error:
        raise FarmError(f"cannot write the output folder {folder}: {error.strerror or error}") from None


def _write_json(path, document):
    with open(path, "w", encoding="utf-8") as stream:
        json.dump(document, stream, indent=2)
        stream.write("\n")


def _copy_scene(path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    # copy=True: the open file keeps its own path; relative_remap keeps the
    # scene's own relative paths (textures) pointing where they did.
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False, copy=True, relative_remap=True)


def _documents(request, scene_name, outside):
    if request.engine == "OPENJD":
        return openjd_bundle.bundle_documents(scene_name, request.first, request.last, request.chunk_size,
                                              request.step, outside)
    blendfile = os.path.join(request.folder, openjd_bundle.scene_file(scene_name))
    return {flamenco_job.JOB_FILE: flamenco_job.job_submission(
        scene_name, blendfile, request.first, request.last, request.chunk_size, request.folder, request.step)}


def write_farm_job(scene, request):
    """Write the job for request into request.folder; returns a FarmResult."""
    if os.path.isabs(request.folder):
        request = dataclasses.replace(request, folder=os.path.normpath(request.folder))
    check_request(scene, request)
    scene_name = _scene_name()
    outside, outside_listed = outside_files()
    staging = _make_staging(request.folder)
    try:
        files = [openjd_bundle.scene_file(scene_name)]
        _copy_scene(os.path.join(staging, files[0]))
        for name, document in _documents(request, scene_name, outside_listed).items():
            _write_json(os.path.join(staging, name), document)
            files.append(name)
        if request.engine == "FLAMENCO":
            name = os.path.basename(flamenco_job.JOB_TYPE_SCRIPT)
            shutil.copyfile(flamenco_job.JOB_TYPE_SCRIPT, os.path.join(staging, name))
            files.append(name)
        # mkdtemp makes the folder private; farm workers run as other users.
        os.chmod(staging, 0o755)
        if os.path.isdir(request.folder):
            os.rmdir(request.folder)  # empty: checked above
        os.replace(staging, request.folder)
    except (OSError, RuntimeError) as error:
        shutil.rmtree(staging, ignore_errors=True)
        detail = getattr(error, "strerror", None) or str(error).strip().splitlines()[-1]
        raise FarmError(f"writing the farm job into {request.folder} failed: {detail}") from None
    module = openjd_bundle if request.engine == "OPENJD" else flamenco_job
    chunks = openjd_bundle.frame_chunks(request.first, request.last, request.chunk_size, request.step)
    return FarmResult(request.folder, tuple(files), len(chunks), module.next_steps(request.folder),
                      job_notes(scene, outside))

"""The subcommands behind `blender -b --command curved_glass <subcommand> ...`.

Under the bpy module the same commands run through `main(argv)`; the script
tools/cgr.py is that entry point for a plain Python with the bpy module.
Every command prints one clear line and returns non-zero on bad input.
"""

import argparse
import os
import re
import sys
import time

import bpy

from . import sample_scenes
from .core.blend_header import saved_version
from .core.listing import quoted_names
from .core.safe_write import write_then_rename
from .scene import bake, farm
from .scene.animation_render import render_frames
from .scene.errors import GlassError
from .scene.facetize import facetize
from .scene.glass_objects import glass_objects
from .scene.update import update_glass

PROG = "curved_glass"


class CommandError(Exception):
    """A problem the user can fix, reported as one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # main() prints the program's name once; the subcommand's goes with the hint.
        raise CommandError(f"{message} (see {self.prog} --help)")


def scene_frames(scene):
    """The scene's frame range, in its frame step (as Render Animation takes it)."""
    return range(scene.frame_start, scene.frame_end + 1, max(scene.frame_step, 1))


def parse_frames(text, scene=None):
    """'A-B' or 'N' to a range, in the scene's frame step; checked against the scene's range when given."""
    try:
        if "-" in text.strip("-"):
            first, last = (int(part) for part in text.split("-", 1))
        else:
            first = last = int(text)
    except ValueError:
        raise CommandError(f"--frames must look like 1-24 or 12, not {text!r}") from None
    if last < first:
        raise CommandError(f"--frames {text} is reversed: the first frame must not exceed the last")
    if scene is not None and (first < scene.frame_start or last > scene.frame_end):
        raise CommandError(
            f"--frames {text} lies outside the scene's range {scene.frame_start}-{scene.frame_end}"
        )
    return range(first, last + 1, max(scene.frame_step, 1) if scene is not None else 1)


def writable_folder(path):
    path = os.path.abspath(path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as error:
        raise CommandError(f"cannot create the output folder {path}: {error.strerror}") from None
    if not os.access(path, os.W_OK):
        raise CommandError(f"the output folder {path} is not writable")
    return path


def open_blend(path):
    if not os.path.isfile(path):
        raise CommandError(f"no such file: {path}")
    saved = saved_version(path)
    newer = saved is not None and saved > tuple(bpy.app.version[:2])
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path))
    except RuntimeError as error:
        if newer:  # Blender's own line says "not a blend file"
            raise CommandError(f"cannot open {path}: it was saved by Blender {saved[0]}.{saved[1]}, which this "
                               f"Blender ({bpy.app.version_string}) cannot read: open it with Blender "
                               f"{saved[0]}.{saved[1]} or newer") from None
        raise CommandError(f"cannot open {path}: {str(error).splitlines()[0]}") from None
    if newer:  # Blender only warns, in its own output
        print(f"{PROG}: note: {path} was saved by Blender {saved[0]}.{saved[1]}, newer than this one "
              f"({bpy.app.version_string}): what that version added is lost here, and frames may differ")
    return bpy.context.scene


def engine_choices(error):
    """The engines Blender names when it refuses one (its own and those add-ons register): its TypeError's list."""
    found = re.search(r"not found in \((.*)\)", str(error))
    return ", ".join(re.findall(r"'([^']+)'", found.group(1))) if found else str(error).strip()


def missing_images():
    """Names of the images the file reads from disk that are not there (they render pink)."""
    return sorted(image.name for image in bpy.data.images
                  if image.source in {"FILE", "SEQUENCE"} and image.packed_file is None and image.filepath
                  and image.users and not os.path.exists(bpy.path.abspath(image.filepath, library=image.library)))


def note_missing_images(path):
    missing = missing_images()
    if missing:
        print(f"{PROG}: note: {path} reads images that are not on this machine: {quoted_names(missing, 5)} "
              "(they render pink)")


def _progress(done, total, label):
    print(f"{PROG}: {label} {done}/{total}", flush=True)


def command_sample(args):
    if args.name not in sample_scenes.SCENES:
        raise CommandError(f"unknown sample {args.name!r}; choose from {', '.join(sorted(sample_scenes.SCENES))}")
    out = os.path.abspath(args.out)
    if not out.endswith(".blend"):
        raise CommandError(f"--out must name a .blend file, not {args.out}")
    writable_folder(os.path.dirname(out) or ".")
    # read_homefile, not read_factory_settings: the latter also resets the
    # preferences, which unloads this very extension in a real Blender.
    bpy.ops.wm.read_homefile(use_empty=True)
    options = {}
    if args.name == "paper_room":
        options["radius_cm"] = float("inf") if args.radius_cm <= 0 else args.radius_cm
    built = sample_scenes.build(args.name, bpy.context.scene, **options)
    scene = bpy.context.scene
    if args.facetize:
        _facetize_sample(scene, built, args.facets, args.resolution)
    _save_blend(out)
    print(f"{PROG}: wrote {args.name} to {out}")
    return 0


def _save_blend(path, relative_remap=True):
    write_then_rename(path, lambda temporary: bpy.ops.wm.save_as_mainfile(
        filepath=temporary, check_existing=False, copy=True, relative_remap=relative_remap))


def _facetize_sample(scene, built, facets, resolution):
    glass = built["glass"]
    glass = glass if isinstance(glass, list) else [glass]
    values = {"facets": facets, "method": "STRIPS", "tolerance": 1.0, "projection": "WINDOW",
              "resolution": resolution}
    shared = scene.curved_glass
    try:
        result = facetize(glass, scene, bpy.context.evaluated_depsgraph_get(), values, shared.share_angle,
                          shared.share_distance)
        update_glass(result.objects[0], scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
    except GlassError as error:
        raise CommandError(f"facetize failed on the sample scene: {error}") from None
    shared.live = True


def command_render(args):
    out = writable_folder(args.out)
    scene = open_blend(args.file)
    frames = parse_frames(args.frames, scene) if args.frames else scene_frames(scene)
    if scene.camera is None:
        raise CommandError(f"{args.file} has no scene camera to render from")
    if args.samples is not None and args.samples < 1:
        raise CommandError(f"--samples must be 1 or more, not {args.samples}")
    note_missing_images(args.file)
    if not glass_objects(scene):
        print(f"{PROG}: note: {args.file} has no facetized glass; rendering without reflections")
    if args.engine:
        try:
            scene.render.engine = args.engine
        except TypeError as error:
            raise CommandError(f"unknown --engine {args.engine!r}; choose from {engine_choices(error)}") from None
    if args.samples and scene.render.engine == "CYCLES":
        scene.cycles.samples = args.samples
    scene.render.filepath = os.path.join(out, "frame_")
    scene.render.image_settings.file_format = "PNG"
    start = time.perf_counter()
    try:
        written = render_frames(scene, frames, progress=lambda d, t: _progress(d, t, "rendered frame"))
    except RuntimeError as error:
        raise CommandError(f"rendering failed: {str(error).strip().splitlines()[-1]}") from None
    except GlassError as error:
        raise CommandError(f"rendering stopped: {error}") from None
    print(f"{PROG}: wrote {len(written)} frames to {out} in {time.perf_counter() - start:.1f} s")
    return 0


def command_bake(args):
    out = writable_folder(args.out)
    scene = open_blend(args.file)
    frames = parse_frames(args.frames, scene) if args.frames else scene_frames(scene)
    note_missing_images(args.file)
    flattened = bake.corrected_glass(scene)
    if flattened:
        print(f"curved_glass bake: curvature set to Flat Panes on {', '.join(flattened)} "
              "(baked frames share one UV map)")
    try:
        written = bake.bake_sequence(scene, frames, out, args.format,
                                     progress=lambda d, t: _progress(d, t, "baked frame"))
    except (bake.BakeError, GlassError) as error:
        raise CommandError(str(error)) from None
    if args.save:
        target = os.path.abspath(args.save)
        if args.relative_paths:
            bake.relative_sequence_paths()
        _save_blend(target)
        print(f"{PROG}: saved the baked scene to {target}")
    print(f"{PROG}: baked {len(written)} frames into {out}")
    return 0


def command_farm(args):
    scene = open_blend(args.file)
    if args.frames:
        frames = parse_frames(args.frames, scene)
        first, last = frames.start, frames.stop - 1
    else:
        first, last = scene.frame_start, scene.frame_end
    request = farm.FarmRequest(engine=args.engine.upper(), first=first, last=last,
                               chunk_size=args.chunk, folder=os.path.abspath(args.out),
                               step=max(scene.frame_step, 1))
    try:
        result = farm.write_farm_job(scene, request)
    except farm.FarmError as error:
        raise CommandError(str(error)) from None
    engine = {"openjd": "an Open Job Description", "flamenco": "a Flamenco"}[args.engine]
    print(f"{PROG}: wrote {engine} job for frames {first}-{last} ({result.render_tasks} render "
          f"tasks) into {result.folder}: {', '.join(result.files)}")
    for note in result.notes:
        print(f"{PROG}: note: {note}")
    print(f"{PROG}: next: {result.next_steps}")
    return 0


def command_bench(args):
    # Only here: the benchmark package is large, and no other command needs it.
    from .bench_runner import run_bench

    return run_bench(quick=args.quick, out=writable_folder(args.out))


def build_parser():
    parser = _Parser(prog=PROG, description="Curved Glass Reflections from the command line.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    p = sub.add_parser("sample", help="write a sample scene")
    p.add_argument("name", help="paper_room or facade")
    p.add_argument("--out", required=True, help="the .blend file to write")
    p.add_argument("--radius-cm", type=float, default=80.0, help="paper_room window radius; 0 is flat")
    p.add_argument("--facetize", action="store_true", help="facetize the glass and turn live updates on")
    p.add_argument("--facets", type=int, default=0, help="panes with --facetize; 0 is automatic")
    p.add_argument("--resolution", type=int, default=256, help="pixels per pane with --facetize")
    p.set_defaults(run=command_sample)

    p = sub.add_parser("render", help="render frames, updating reflections before each")
    p.add_argument("file", help="the .blend file")
    p.add_argument("--frames", help="A-B or N; default: the scene's range")
    p.add_argument("--out", default="out/render", help="folder for the frames")
    p.add_argument("--engine", help="override the file's render engine")
    p.add_argument("--samples", type=int, help="Cycles samples")
    p.set_defaults(run=command_render)

    p = sub.add_parser("bake", help="write reflection atlases as an image sequence for render farms")
    p.add_argument("file", help="the .blend file")
    p.add_argument("--frames", help="A-B or N; default: the scene's range")
    p.add_argument("--out", default="out/bake", help="folder for the image sequence")
    p.add_argument("--format", choices=("PNG", "OPEN_EXR"), default="OPEN_EXR")
    p.add_argument("--save", help="also save the scene, using the baked sequence, to this .blend")
    p.add_argument("--relative-paths", action="store_true",
                   help="with --save: the saved .blend reads the sequence relative to itself (shared storage)")
    p.set_defaults(run=command_bake)

    p = sub.add_parser("farm", help="write a render-farm job: bake, then render the baked file in chunks")
    p.add_argument("engine", choices=("openjd", "flamenco"),
                   help="openjd: an Open Job Description bundle; flamenco: a Flamenco job type and job")
    p.add_argument("file", help="the .blend file with facetized glass")
    p.add_argument("--frames", help="A-B or N; default: the scene's range")
    p.add_argument("--chunk", type=int, default=1, help="frames per render task")
    p.add_argument("--out", required=True, help="a new or empty folder for the job")
    p.set_defaults(run=command_farm)

    p = sub.add_parser("bench", help="the benchmark (see bench/README.md)")
    p.add_argument("--quick", action="store_true", help="the subset that runs in a few minutes")
    p.add_argument("--out", default="bench", help="folder for results.json, results.md and plots")
    p.set_defaults(run=command_bench)
    return parser


def main(argv):
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv))
        if getattr(args, "run", None) is None:
            parser.print_help()
            return 2
        return args.run(args)
    except CommandError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    except SystemExit as exit_:  # --help
        return int(exit_.code or 0)

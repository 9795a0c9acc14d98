"""The demo: the paper's room with an R = 80 cm window, through the falling apple.

    python tools/demo.py [--out out/demo] [--frames 1-24] [--samples 8]

Builds the room, facetizes the curved glass into the paper's 40 facets,
updates the reflections on every frame of the apple's fall, renders each
frame with Cycles, and writes frames, a contact sheet and a timing line.
"""

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cgr import end_process, import_addon  # noqa: E402


def contact_sheet(paths, out_path, columns=6):
    import bpy
    import numpy as np

    tiles = []
    for path in paths:
        image = bpy.data.images.load(path)
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        tiles.append(pixels.reshape(h, w, 4)[::2, ::2])
        bpy.data.images.remove(image)
    th, tw = tiles[0].shape[:2]
    rows = (len(tiles) + columns - 1) // columns
    sheet = np.ones((rows * th, columns * tw, 4), dtype=np.float32)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        # Image rows run bottom-up: the first frame goes top left.
        y = (rows - 1 - r) * th
        sheet[y:y + th, c * tw:(c + 1) * tw] = tile
    image = bpy.data.images.new("Contact Sheet", sheet.shape[1], sheet.shape[0], alpha=True)
    image.pixels.foreach_set(sheet.ravel())
    image.filepath_raw = out_path
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/demo")
    parser.add_argument("--frames", default="1-24")
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--facets", type=int, default=40)
    parser.add_argument("--resolution", type=int, default=256)
    args = parser.parse_args(argv)
    try:
        import bpy
    except ImportError:
        print("demo: the bpy module is missing: run `make setup` first", file=sys.stderr)
        return 1
    addon = import_addon()
    addon.register()
    try:
        from curved_glass_reflections import sample_scenes
        from curved_glass_reflections.cli_commands import CommandError, parse_frames, writable_folder
        from curved_glass_reflections.render.gpu_context import GPUUnavailable, renderer_name
        from curved_glass_reflections.scene.update import update_all
        from curved_glass_reflections.scene.runtime import RUNTIME

        try:
            out = writable_folder(args.out)
            frames = parse_frames(args.frames)
        except CommandError as error:
            print(f"demo: {error}", file=sys.stderr)
            return 1
        bpy.ops.wm.read_factory_settings(use_empty=True)
        built = sample_scenes.build("paper_room", bpy.context.scene, radius_cm=80.0)
        scene = bpy.context.scene
        glass = built["glass"]
        for obj in bpy.context.view_layer.objects:
            obj.select_set(obj == glass)
        bpy.context.view_layer.objects.active = glass
        try:
            print(f"demo: GPU: {renderer_name()}")
        except GPUUnavailable as error:
            print(f"demo: {error}", file=sys.stderr)
            return 1
        result = bpy.ops.curved_glass.facetize(facets=args.facets, resolution=args.resolution)
        if result != {"FINISHED"}:
            print("demo: facetize failed", file=sys.stderr)
            return 1
        # A mirror-like setting, as in the paper's figures.
        settings = glass.curved_glass
        settings.use_fresnel = False
        settings.reflectivity = 0.85
        from curved_glass_reflections.scene import material

        material.apply_settings(settings.material, settings)
        scene.render.engine = "CYCLES"
        scene.cycles.samples = args.samples
        scene.cycles.device = "CPU"
        scene.render.image_settings.file_format = "PNG"
        blend = os.path.join(out, "paper_room_r80.blend")
        bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
        updates, renders, paths = [], [], []
        for frame in frames:
            scene.frame_set(frame)
            start = time.perf_counter()
            update_all(scene, bpy.context.evaluated_depsgraph_get(), for_render=True)
            updates.append((time.perf_counter() - start) * 1000.0)
            stats = RUNTIME.stats[glass.name]
            path = os.path.join(out, f"frame_{frame:04d}.png")
            scene.render.filepath = path
            start = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            renders.append(time.perf_counter() - start)
            paths.append(path)
            print(f"demo: frame {frame}: reflections {updates[-1]:.1f} ms "
                  f"(draw {stats.draw_ms:.1f} / readback {stats.readback_ms:.1f} / upload {stats.upload_ms:.1f}), "
                  f"render {renders[-1]:.1f} s", flush=True)
        sheet = os.path.join(out, "contact_sheet.png")
        contact_sheet(paths, sheet)
        line = (f"paper room R=80 cm, {len(settings.facet_data)} facets at {args.resolution} px, "
                f"{len(paths)} frames: reflection update median {statistics.median(updates):.1f} ms "
                f"(min {min(updates):.1f}, max {max(updates):.1f}); Cycles {args.samples} spp "
                f"{scene.render.resolution_x}x{scene.render.resolution_y} median {statistics.median(renders):.2f} s/frame")
        with open(os.path.join(out, "timing.txt"), "w") as handle:
            handle.write(line + "\n")
        print(f"demo: {line}")
        print(f"demo: frames, contact_sheet.png, timing.txt and {os.path.basename(blend)} are in {out}")
        return 0
    finally:
        addon.unregister()


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # The bpy module can deadlock in its static destructors at exit.
    end_process(code)

"""An Open Job Description job bundle: template, parameter values, asset references.

The layout is the job-bundle convention (template.json, parameter_values.json,
asset_references.json beside the files they name). PATH parameters default to
paths relative to the template's folder, which Open Job Description resolves
against that folder, so the bundle can be moved as a whole.

Two steps: Bake runs the add-on's `bake` subcommand once over the whole range
(it is cheap next to the render, and one process writing the baked .blend
means no chunks racing on it or disagreeing on the sequence's length); Render
depends on Bake and renders the baked .blend in `-s A -e B -a` chunks, which
needs no add-on on the worker.
"""

SPECIFICATION = "jobtemplate-2023-09"
TEMPLATE_FILE = "template.json"
PARAMETER_VALUES_FILE = "parameter_values.json"
ASSET_REFERENCES_FILE = "asset_references.json"
SCENE_FOLDER = "scene"
BAKE_FOLDER = "bake"
RENDER_FOLDER = "render"
# Blender replaces the #### with the frame number and adds the extension.
FRAME_PATTERN = "frame_####"


def frame_chunks(first, last, size, step=1):
    """[(start, end), ...] covering the frames first, first + step, ... up to last, each at most size of them.

    Each chunk starts and ends on a frame of the step, so `-s START -e END -j STEP -a` renders exactly its
    frames (the scene's Frame Step: the bake bakes no frame between them).
    """
    if size < 1:
        raise ValueError(f"the chunk size must be at least 1, not {size}")
    if step < 1:
        raise ValueError(f"the frame step must be at least 1, not {step}")
    if last < first:
        raise ValueError(f"the frame range {first}-{last} is empty")
    frames = range(first, last + 1, step)
    return [(frames[i], frames[min(i + size, len(frames)) - 1]) for i in range(0, len(frames), size)]


def step_args(step):
    """Blender's render arguments for a frame step (none for every frame)."""
    return ["-j", str(step)] if step > 1 else []


def scene_file(scene_name):
    return f"{SCENE_FOLDER}/{scene_name}.blend"


def baked_scene_file(scene_name):
    # Inside the bake folder, which the bake creates: the baked .blend then
    # reads its sequences by a path with no folder at all.
    return f"{BAKE_FOLDER}/{scene_name}_baked.blend"


def _path_parameter(name, default, object_type, data_flow, description):
    return {"name": name, "type": "PATH", "objectType": object_type, "dataFlow": data_flow,
            "default": default, "description": description}


def job_template(scene_name, first, last, chunk_size, step=1):
    """The job template as a dict (JSON is a valid Open Job Description template format)."""
    chunks = frame_chunks(first, last, chunk_size, step)
    blender = "{{Param.BlenderCommand}}"
    return {
        "specificationVersion": SPECIFICATION,
        "name": f"Curved Glass: {scene_name} frames {first}-{last}",
        "description": "Bake the curved-glass reflections, then render the baked scene in frame chunks.",
        "parameterDefinitions": [
            {"name": "BlenderCommand", "type": "STRING", "default": "blender",
             "description": "The Blender executable on the workers (the Bake step needs the "
                            "Curved Glass Reflections extension enabled in it)."},
            _path_parameter("SceneFile", scene_file(scene_name), "FILE", "IN", "The scene to bake."),
            _path_parameter("BakeFolder", BAKE_FOLDER, "DIRECTORY", "INOUT",
                            "The baked reflection sequences and the baked .blend."),
            _path_parameter("BakedSceneFile", baked_scene_file(scene_name), "FILE", "INOUT",
                            "The baked .blend the Render step renders."),
            _path_parameter("RenderFolder", RENDER_FOLDER, "DIRECTORY", "OUT", "The rendered frames."),
        ],
        "steps": [
            {
                "name": "Bake",
                "script": {"actions": {"onRun": {
                    "command": blender,
                    "args": ["-b", "--command", "curved_glass", "bake", "{{Param.SceneFile}}",
                             "--frames", f"{first}-{last}", "--out", "{{Param.BakeFolder}}",
                             "--save", "{{Param.BakedSceneFile}}", "--relative-paths"],
                }}},
            },
            {
                "name": "Render",
                "dependencies": [{"dependsOn": "Bake"}],
                "parameterSpace": {
                    "taskParameterDefinitions": [
                        {"name": "ChunkStart", "type": "INT", "range": [start for start, _ in chunks]},
                        {"name": "ChunkEnd", "type": "INT", "range": [end for _, end in chunks]},
                    ],
                    "combination": "(ChunkStart, ChunkEnd)",
                },
                "script": {"actions": {"onRun": {
                    "command": blender,
                    "args": ["-b", "{{Param.BakedSceneFile}}",
                             "-o", "{{Param.RenderFolder}}/" + FRAME_PATTERN, "-F", "PNG",
                             "-s", "{{Task.Param.ChunkStart}}", "-e", "{{Task.Param.ChunkEnd}}",
                             *step_args(step), "-a"],
                }}},
            },
        ],
    }


def parameter_values(template):
    """Every job parameter at its default, in the job-bundle parameter-values form."""
    return {"parameterValues": [{"name": p["name"], "value": p["default"]}
                                for p in template["parameterDefinitions"]]}


def asset_references(scene_name, outside=()):
    """The bundle's inputs and outputs; outside: absolute paths of the files the scene reads from elsewhere
    (textures, libraries), for a farm that uploads a job's inputs (Deadline Cloud's job attachments)."""
    return {"assetReferences": {
        "inputs": {"filenames": [scene_file(scene_name), *outside], "directories": []},
        "outputs": {"directories": [BAKE_FOLDER, RENDER_FOLDER]},
    }}


def bundle_documents(scene_name, first, last, chunk_size, step=1, outside=()):
    """{file name in the bundle: JSON document} for everything but the scene copy."""
    template = job_template(scene_name, first, last, chunk_size, step)
    return {
        TEMPLATE_FILE: template,
        PARAMETER_VALUES_FILE: parameter_values(template),
        ASSET_REFERENCES_FILE: asset_references(scene_name, outside),
    }


def next_steps(folder):
    return (f"Move {folder} to shared storage if the workers need it there, then run it locally with "
            f"`openjd run {folder}/{TEMPLATE_FILE}` (add -p BlenderCommand=PATH for another Blender) "
            "or submit the folder with your farm's job-bundle client")

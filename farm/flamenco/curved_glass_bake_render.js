// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type "curved-glass-bake-render" (Flamenco names a job type
// after its file): bake the Curved Glass Reflections, then render the baked
// .blend in frame chunks. Put this file in the `scripts` folder next to the
// flamenco-manager executable and restart the Manager.
//
// The bake is one task over the whole range: it is cheap next to the render,
// and a single process writes the baked .blend (chunks would race on it).
// Every render task depends on it and needs no add-on on its worker.

const JOB_TYPE = {
    label: "Curved Glass: Bake and Render",
    description: "Bake curved-glass reflections to image sequences, then render the baked file in chunks",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frames to bake and render: one range A-B, or a single frame N" },
        { key: "chunk_size", type: "int32", default: 1, propargs: { min: 1 },
          description: "Frames per render task" },
        { key: "output_folder", type: "string", subtype: "dir_path", required: true,
          description: "Folder on shared storage for the bake (bake/) and the frames (render/)" },
        // Set by the Flamenco add-on when it submits the file.
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "The .blend with facetized glass" },
    ],
};

// Blender's `#` run becomes the frame number; the extension is added.
const FRAME_PATTERN = "frame_######";

function compileJob(job) {
    const settings = job.settings;
    const range = parseFrameRange(settings.frames);
    const chunkSize = settings.chunk_size;
    if (!Number.isInteger(chunkSize) || chunkSize < 1) {
        throw `chunk_size must be a whole number of at least 1, not ${chunkSize}`;
    }
    if (!settings.output_folder) {
        throw "output_folder is empty: choose a folder on the shared storage";
    }
    if (!settings.blendfile) {
        throw "blendfile is empty: submit a saved .blend";
    }
    const bakeFolder = path.join(settings.output_folder, "bake");
    const bakedFile = path.join(bakeFolder, path.stem(settings.blendfile) + "_baked.blend");
    const renderPattern = path.join(settings.output_folder, "render", FRAME_PATTERN);

    const bakeTask = author.Task("bake-reflections", "blender");
    bakeTask.addCommand(author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: ["--command", "curved_glass", "bake"],
        blendfile: settings.blendfile,
        args: ["--frames", `${range.first}-${range.last}`, "--out", bakeFolder,
               "--save", bakedFile, "--relative-paths"],
    }));
    job.addTask(bakeTask);

    for (const chunk of frameChunker(`${range.first}-${range.last}`, chunkSize)) {
        const [start, end] = chunkBounds(chunk);
        const task = author.Task(`render-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: bakedFile,
            args: ["--render-output", renderPattern, "--render-format", "PNG",
                   "-s", String(start), "-e", String(end), "-a"],
        }));
        task.addDependency(bakeTask);
        job.addTask(task);
    }
}

// One range only: the bake takes a single A-B range, and the baked sequence
// covers it without gaps.
function parseFrameRange(frames) {
    const text = String(frames === undefined || frames === null ? "" : frames).trim();
    const match = /^(-?\d+)(?:\s*(?:-|\.\.)\s*(-?\d+))?$/.exec(text);
    if (!match) {
        throw `frames must be one range like 1-24 or a single frame like 12, not '${text}'`;
    }
    const first = parseInt(match[1], 10);
    const last = match[2] === undefined ? first : parseInt(match[2], 10);
    if (last < first) {
        throw `frames '${text}' holds no frames: the first frame is after the last`;
    }
    return { first: first, last: last };
}

// frameChunker gives "A-B" for a run of frames, "A" for one frame.
function chunkBounds(chunk) {
    const match = /^(-?\d+)(?:-(-?\d+))?$/.exec(chunk);
    if (!match) {
        throw `unexpected frame chunk '${chunk}'`;
    }
    const start = parseInt(match[1], 10);
    return [start, match[2] === undefined ? start : parseInt(match[2], 10)];
}

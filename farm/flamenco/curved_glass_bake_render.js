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
        { key: "frame_step", type: "int32", default: 1, propargs: { min: 1 },
          eval: "C.scene.frame_step",
          evalInfo: { showLinkButton: true, description: "Scene frame step" },
          description: "Render every this many frames, from the first (the bake bakes those alone)" },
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
    const step = settings.frame_step === undefined ? 1 : settings.frame_step;
    if (!Number.isInteger(step) || step < 1) {
        throw `frame_step must be a whole number of at least 1, not ${step}`;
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

    for (const [start, end] of steppedChunks(range, step, chunkSize)) {
        const chunk = start === end ? `${start}` : `${start}-${end}`;
        const task = author.Task(`render-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: bakedFile,
            args: ["--render-output", renderPattern, "--render-format", "PNG",
                   "-s", String(start), "-e", String(end), ...(step > 1 ? ["-j", String(step)] : []), "-a"],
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
    if (first < 0) {
        throw `frames '${text}' starts below frame 0, which the bake cannot take`;
    }
    if (last < first) {
        throw `frames '${text}' holds no frames: the first frame is after the last`;
    }
    return { first: first, last: last };
}

// [start, end] of each chunk of at most chunkSize frames of first, first + step, ... up to last: each
// starts and ends on a frame of the step, so `-s start -e end -j step -a` renders exactly its frames.
function steppedChunks(range, step, chunkSize) {
    const frames = [];
    for (let frame = range.first; frame <= range.last; frame += step) {
        frames.push(frame);
    }
    const chunks = [];
    for (let i = 0; i < frames.length; i += chunkSize) {
        chunks.push([frames[i], frames[Math.min(i + chunkSize, frames.length) - 1]]);
    }
    return chunks;
}

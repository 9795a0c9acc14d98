// A small stand-in for the Flamenco Manager's job compiler, to run a job type
// script under node the way the Manager runs it under Goja:
//
//   node tests/flamenco_standin.js JOB_TYPE.js '{"settings": {...}}'
//
// It gives the script the globals Flamenco gives (author.Task, author.Command,
// task.addCommand, task.addDependency, job.addTask, frameChunker, path,
// print), loads it as one script, calls compileJob(job) and prints
// {"job_type": JOB_TYPE, "tasks": [...]} as JSON. A script that throws prints
// "error: MESSAGE" on stderr and exits 1, as a failed compilation.
//
// frameChunker follows Flamenco's own (internal/manager/job_compilers):
// "1-10,20..25,40" is exploded into sorted unique frames, cut into runs of at
// most chunkSize frames, and each run is merged back: "A-B" for consecutive
// frames, "A" for one, comma-joined otherwise. An empty range or a chunk size
// below 1 throws.

"use strict";

const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

function frameRangeExplode(frameRange) {
    const frames = new Set();
    for (const part of frameRange.split(",")) {
        const text = part.trim();
        if (text === "") continue;
        const match = /^(-?\d+)(?:(?:-|\.\.)(-?\d+))?$/.exec(text);
        if (!match) throw new Error(`invalid range "${frameRange}": cannot parse "${text}"`);
        const start = parseInt(match[1], 10);
        const end = match[2] === undefined ? start : parseInt(match[2], 10);
        if (end < start) throw new Error(`invalid range "${frameRange}": ${text} ends before it starts`);
        for (let frame = start; frame <= end; frame++) frames.add(frame);
    }
    return Array.from(frames).sort((a, b) => a - b);
}

function frameRangeMerge(frames) {
    const runs = [];
    let start = frames[0];
    let previous = frames[0];
    for (const frame of frames.slice(1).concat([null])) {
        if (frame !== null && frame === previous + 1) {
            previous = frame;
            continue;
        }
        runs.push(start === previous ? `${start}` : `${start}-${previous}`);
        start = previous = frame;
    }
    return runs.join(",");
}

function frameChunker(frameRange, chunkSize) {
    frameRange = String(frameRange).trim();
    if (frameRange.length === 0) throw new Error(`invalid range "${frameRange}": empty range`);
    if (!(chunkSize >= 1)) throw new Error(`invalid chunk size, must be positive number: ${chunkSize}`);
    const frames = frameRangeExplode(frameRange);
    if (frames.length === 0) throw new Error(`invalid range "${frameRange}": empty range`);
    const chunks = [];
    for (let i = 0; i < frames.length; i += chunkSize) {
        chunks.push(frameRangeMerge(frames.slice(i, i + chunkSize)));
    }
    return chunks;
}

// Flamenco's `path` module: POSIX joins, plus stem().
const path = {
    join: (...parts) => nodePath.posix.join(...parts),
    basename: (p) => nodePath.posix.basename(p),
    dirname: (p) => nodePath.posix.dirname(p),
    stem: (p) => nodePath.posix.basename(p, nodePath.posix.extname(p)),
};

class Task {
    constructor(name, type) {
        if (typeof name !== "string" || name === "") throw new Error("a task needs a name");
        this.name = name;
        this.type = type;
        this.commands = [];
        this.dependencies = [];
    }
    addCommand(command) {
        this.commands.push(command);
    }
    addDependency(task) {
        if (!(task instanceof Task)) throw new Error(`${this.name}: addDependency needs a task`);
        this.dependencies.push(task);
    }
}

const author = {
    Task: (name, type) => new Task(name, type),
    Command: (name, parameters) => ({ name: name, parameters: parameters }),
};

function main(argv) {
    const [scriptPath, jobText] = argv;
    const job = Object.assign({ name: "test job", priority: 50, created: "2026-01-01T00:00:00Z" },
                              JSON.parse(jobText));
    const tasks = [];
    job.addTask = (task) => {
        if (!(task instanceof Task)) throw new Error("job.addTask needs a task");
        tasks.push(task);
    };
    const context = vm.createContext({ author, frameChunker, path, print: (...a) => console.error(...a) });
    // `const JOB_TYPE` does not become a property of the context: the
    // script's last expression hands it back.
    const jobType = vm.runInContext(fs.readFileSync(scriptPath, "utf8") + "\n;JOB_TYPE;", context,
                                    { filename: scriptPath });
    context.compileJob(job);
    const names = new Set();
    for (const task of tasks) {
        if (names.has(task.name)) throw new Error(`two tasks are named ${task.name}`);
        names.add(task.name);
        for (const dependency of task.dependencies) {
            if (!tasks.includes(dependency)) throw new Error(`${task.name} depends on a task not in the job`);
        }
    }
    const out = tasks.map((task) => ({
        name: task.name, type: task.type, commands: task.commands,
        dependencies: task.dependencies.map((d) => d.name),
    }));
    process.stdout.write(JSON.stringify({ job_type: jobType, tasks: out }) + "\n");
}

if (require.main === module) {
    try {
        main(process.argv.slice(2));
    } catch (error) {
        process.stderr.write(`error: ${error instanceof Error ? error.message : String(error)}\n`);
        process.exit(1);
    }
} else {
    module.exports = { frameChunker };  // for checking the stand-in itself
}

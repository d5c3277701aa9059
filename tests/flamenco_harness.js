// Runs a Flamenco 3 job compiler script as Flamenco Manager does, against the job-type API as
// Flamenco documents it (https://flamenco.blender.org/usage/job-types/ and its commands page):
// globals `author` (Task, Command), `frameChunker`, `print`, `path`; the script defines JOB_TYPE
// and compileJob(job). Usage: node flamenco_harness.js SCRIPT.js SETTINGS.json
// Prints {"job_type": JOB_TYPE, "tasks": [...]} as JSON. (Flamenco's own Manager, a Go program
// with its own JavaScript engine, is not run here: this stands in for what it calls.)
const fs = require("fs");
const vm = require("vm");
const nodePath = require("path");

// Flamenco's frameChunker: a frame list ('1-10', '3, 5-10, 47') cut into chunks of at most
// `size` frames in order, each written as its runs ('1-4', '5,7-9').
function frameChunker(frames, size) {
    const list = [];
    for (const part of String(frames).split(",")) {
        const text = part.trim();
        if (!text) continue;
        const m = text.match(/^(-?\d+)(?:-(-?\d+))?$/);
        if (!m) throw `bad frame range ${text}`;
        const a = parseInt(m[1]), b = m[2] === undefined ? a : parseInt(m[2]);
        for (let f = a; f <= b; f++) list.push(f);
    }
    const chunks = [];
    for (let i = 0; i < list.length; i += size) {
        const chunk = list.slice(i, i + size), runs = [];
        let start = chunk[0], prev = chunk[0];
        for (const f of chunk.slice(1).concat([null])) {
            if (f !== null && f === prev + 1) { prev = f; continue; }
            runs.push(start === prev ? `${start}` : `${start}-${prev}`);
            start = prev = f;
        }
        chunks.push(runs.join(","));
    }
    return chunks;
}

const tasks = [];
const context = {
    print: (...args) => process.stderr.write(args.map(String).join(" ") + "\n"),
    frameChunker,
    path: { join: nodePath.join, dirname: nodePath.dirname, basename: nodePath.basename },
    author: {
        Task: (name, type) => ({ name, type, commands: [], dependencies: [],
                                 addCommand(c) { this.commands.push(c); },
                                 addDependency(t) { this.dependencies.push(t.name); } }),
        Command: (name, parameters) => ({ name, parameters }),
    },
};
vm.createContext(context);
vm.runInContext(fs.readFileSync(process.argv[2], "utf8") + "\n;this.JOB_TYPE = JOB_TYPE;", context);
const settings = {};
for (const s of context.JOB_TYPE.settings) if (s.default !== undefined) settings[s.key] = s.default;
Object.assign(settings, JSON.parse(fs.readFileSync(process.argv[3], "utf8")));
const job = { settings, created: new Date(0), addTask: (t) => tasks.push(t) };
context.compileJob(job);
process.stdout.write(JSON.stringify({ job_type: context.JOB_TYPE, tasks }));

// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type: render a range of frames with the Localized GI engine, a chunk of frames a
// task, on workers whose Blender has the gi_addon extension installed and enabled
// (`blender --command extension install-file -r user_default --enable gi_addon-<version>.zip`).
//
// Put this file in the `scripts` folder beside the flamenco-manager executable; the job type then
// shows in the Flamenco add-on's job types as "Localized GI Render". Each task runs
//
//     {blender} {blenderArgs} --addons bl_ext.user_default.gi_addon <file.blend> -E LOCALIZED_GI
//         --render-output <out> --render-format <format> --render-frame <first>..<last>
//
// Blender's own Output › Overwrite and Placeholders (saved in the .blend) decide what happens to
// frames already written: with Overwrite off and Placeholders on, a range interrupted on one
// worker and given again, to it or another, renders only the frames that are missing.

const JOB_TYPE = {
    label: "Localized GI Render",
    description: "Render frames with the Localized GI engine (the gi_addon extension)",
    settings: [
        // Settings the artist chooses in the Flamenco add-on:
        {
            key: "frames",
            type: "string",
            required: true,
            eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
            evalInfo: { showLinkButton: true, description: "Scene frame range" },
            description: "Frames to render: '47', '1-30', '3, 5-10, 47-327'",
        },
        {
            key: "chunk_size",
            type: "int32",
            default: 4,
            description: "Frames a task renders in one Blender process (the engine keeps meshes, " +
                "images, compiled shaders and unchanged cube maps from one frame to the next)",
            visible: "submission",
        },
        {
            key: "render_output_root",
            type: "string",
            subtype: "dir_path",
            required: true,
            visible: "submission",
            description: "Folder the frames are written to, in a folder named after the job",
        },
        {
            key: "addon_module",
            type: "string",
            default: "bl_ext.user_default.gi_addon",
            visible: "submission",
            description: "The extension's module on the workers (bl_ext.<repository>.gi_addon)",
        },
        // Settings the add-on fills in from the scene:
        {
            key: "render_output_path",
            type: "string",
            subtype: "file_path",
            editable: false,
            eval: "str(Path(abspath(settings.render_output_root), jobname, '######'))",
            description: "Final file path of the frames, '#'s standing for the frame number",
        },
        {
            key: "format",
            type: "string",
            required: true,
            eval: "C.scene.render.image_settings.file_format",
            visible: "web",
        },
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "Path of the .blend file to render" },
    ],
};

function compileJob(job) {
    const settings = job.settings;
    if (!settings.render_output_path) {
        throw "no render output path: set the Render Output Root";
    }
    for (const task of renderTasks(settings)) {
        job.addTask(task);
    }
}

// One task a chunk of frames: Blender's --render-frame takes 'A..B' and lists 'A,B'.
function renderTasks(settings) {
    const tasks = [];
    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const task = author.Task(`render-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: ["--addons", settings.addon_module],
            blendfile: settings.blendfile,
            args: [
                "-E", "LOCALIZED_GI",
                "--render-output", settings.render_output_path,
                "--render-format", settings.format,
                "--render-frame", chunk.replaceAll("-", ".."),
            ],
        }));
        tasks.push(task);
    }
    return tasks;
}

"""Run a function where Blender's `gpu` module works, outside of a real render.

In background mode `gpu` is only available inside `render()` of an engine with
`bl_use_gpu_context = True` (docs/design.md, bpy 5.0.1 traps). Tests and benchmarks that evaluate GLSL (the numpy
twins' parity tests, shader timings) use `run_in_gpu_context`: it registers a throw-away engine,
renders one 1×1 frame with it on a temporary scene, calls the function inside that render and hands
back its result or re-raises its exception.
"""
from __future__ import annotations

import bpy

_ENGINE_ID = "GI_ADDON_GPU_CONTEXT"


def run_in_gpu_context(fn, *args, **kwargs):
    """Call fn(*args, **kwargs) with a live GPU context and return its result."""
    outcome: dict = {}

    class _ContextEngine(bpy.types.RenderEngine):
        bl_idname = _ENGINE_ID
        bl_label = "gi_addon GPU context"
        bl_use_gpu_context = True

        def render(self, depsgraph):
            try:
                outcome["value"] = fn(*args, **kwargs)
            except BaseException as exc:  # render() swallows exceptions: carry it out
                outcome["error"] = exc

    bpy.utils.register_class(_ContextEngine)
    scene = bpy.data.scenes.new("gi_addon_gpu_context")
    camera = bpy.data.objects.new("gi_addon_gpu_context", bpy.data.cameras.new("gi_addon_gpu_context"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    try:
        scene.render.engine = _ENGINE_ID
        scene.render.resolution_x = scene.render.resolution_y = 1
        scene.render.resolution_percentage = 100
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(write_still=False, scene=scene.name)
    finally:
        camera_data = camera.data
        bpy.data.scenes.remove(scene)
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(camera_data)
        bpy.utils.unregister_class(_ContextEngine)
    if "error" in outcome:
        raise outcome["error"]
    if "value" not in outcome:
        raise RuntimeError("the GPU context render did not run")
    return outcome["value"]

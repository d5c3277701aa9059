"""Node-graph materials: what shading a procedural material per sample costs, what compiling
many of them costs, and how close the result is to Cycles.

1. Shading cost. A plane and a sphere under a sun from the side, 160×120, the preview preset
   (indirect light on): once with a plain Principled BSDF of constant colour and roughness, once
   with a 21-node procedural one (Object coordinates through a Mapping into a Brick texture and
   a Checker, a Color Ramp on a Gradient, Overlay and Multiply mixes, a Math chain driving the
   roughness and a Bump of the bricks' mortar). Each timed on its second render (the first
   compiles), with Cycles (512 samples, and 16 with its denoiser) on the same scenes.
2. Compiling. 100 small objects, each with its own procedural material (a checker of another
   scale and colour: 100 programs), against the same 100 sharing one: the first render (which
   compiles the passes with the programs) and the second (compiled programs reused).
Writes bench/results/materials.md and .json. Run: .venv/bin/python bench/materials.py
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import render_passes  # noqa: E402
from gi_addon.export.depsgraph import export_scene  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402

SIZE = (160, 120)
REFERENCE_SAMPLES = 512
OBJECTS = 100


def _base_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=6, location=(0.0, 0.0, 0.0))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, location=(0.4, 0.3, 0.8), segments=48, ring_count=24)
    bpy.ops.object.shade_smooth()
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.6, -5.0, 3.2), (1.05, 0.0, 0.08)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.rotation_euler = 3.0, (0.8, 0.3, 0.6)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("w")
    world.color = (0.05, 0.06, 0.08)
    scene.world = world
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    return scene


def procedural(material) -> int:
    """The 21-node material (nodes counted without the output)."""
    tree = material.node_tree
    n, link = tree.nodes.new, tree.links.new
    bsdf = tree.nodes["Principled BSDF"]
    coords, mapping = n("ShaderNodeTexCoord"), n("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.4)
    brick, checker, gradient, ramp = n("ShaderNodeTexBrick"), n("ShaderNodeTexChecker"), \
        n("ShaderNodeTexGradient"), n("ShaderNodeValToRGB")
    brick.inputs["Scale"].default_value, checker.inputs["Scale"].default_value = 2.0, 1.5
    ramp.color_ramp.elements[0].color, ramp.color_ramp.elements[1].color = (0.7, 0.3, 0.1, 1), (0.2, 0.3, 0.6, 1)
    overlay, multiply = n("ShaderNodeMix"), n("ShaderNodeMix")
    overlay.data_type = multiply.data_type = 'RGBA'
    overlay.blend_type, multiply.blend_type = 'OVERLAY', 'MULTIPLY'
    split, sine, scale, remap = n("ShaderNodeSeparateXYZ"), n("ShaderNodeMath"), n("ShaderNodeMath"), \
        n("ShaderNodeMapRange")
    scale.operation, scale.inputs[1].default_value, sine.operation = 'MULTIPLY', 3.0, 'SINE'
    remap.inputs["From Min"].default_value, remap.inputs["To Min"].default_value = -1.0, 0.25
    remap.inputs["To Max"].default_value = 0.7
    hsv, invert, bw, bump = n("ShaderNodeHueSaturation"), n("ShaderNodeInvert"), n("ShaderNodeRGBToBW"), \
        n("ShaderNodeBump")
    invert.inputs["Fac"].default_value = 0.2
    bump.inputs["Distance"].default_value = 0.05
    value, combine, vmath = n("ShaderNodeValue"), n("ShaderNodeCombineXYZ"), n("ShaderNodeVectorMath")
    value.outputs[0].default_value = 0.6
    link(coords.outputs["Object"], mapping.inputs["Vector"])
    link(mapping.outputs["Vector"], vmath.inputs[0])
    link(combine.outputs["Vector"], vmath.inputs[1])
    link(value.outputs[0], combine.inputs["X"])
    link(vmath.outputs["Vector"], brick.inputs["Vector"])
    link(mapping.outputs["Vector"], checker.inputs["Vector"])
    link(mapping.outputs["Vector"], gradient.inputs["Vector"])
    link(gradient.outputs["Fac"], ramp.inputs["Fac"])
    link(ramp.outputs["Color"], overlay.inputs["A"])
    link(checker.outputs["Color"], overlay.inputs["B"])
    link(overlay.outputs["Result"], multiply.inputs["A"])
    link(brick.outputs["Color"], multiply.inputs["B"])
    link(multiply.outputs["Result"], hsv.inputs["Color"])
    link(hsv.outputs["Color"], invert.inputs["Color"])
    link(invert.outputs["Color"], bsdf.inputs["Base Color"])
    link(coords.outputs["Object"], split.inputs["Vector"])
    link(split.outputs["X"], scale.inputs[0])
    link(scale.outputs[0], sine.inputs[0])
    link(sine.outputs[0], remap.inputs["Value"])
    link(remap.outputs["Result"], bsdf.inputs["Roughness"])
    link(brick.outputs["Fac"], bw.inputs["Color"])
    link(bw.outputs["Val"], bump.inputs["Height"])
    link(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return len(tree.nodes) - 2     # less the Principled BSDF and the output


def shading_scene(kind: str):
    scene = _base_scene()
    material = bpy.data.materials.new(kind)
    nodes = 1
    if kind == "procedural":
        nodes = procedural(material)
    else:
        bsdf = material.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (0.25, 0.18, 0.12, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.45
    for obj in scene.objects:
        if obj.type == 'MESH':
            obj.data.materials.append(material)
    return scene, nodes


def ours_twice(make):
    """(Combined, first render s, second render s) at the preview preset."""
    times, image = [], None
    for _ in range(2):
        scene = make()
        start = time.perf_counter()
        image = render_passes(scene, preset='PREVIEW')["Combined"][..., :3]
        times.append(time.perf_counter() - start)
    return image, times[0], times[1]


def cycles(scene, samples, denoise=False):
    ref = render_cycles(scene, samples, os.path.join(tempfile.gettempdir(), "bench_materials.exr"), passes=[],
                        resolution=SIZE, resolution_percentage=100, denoise=denoise)
    return ref["Combined"][..., :3], ref.pop("_render_seconds")


def measure_shading() -> dict:
    rows = {}
    for kind in ("plain", "procedural"):
        truth, truth_s = cycles(shading_scene(kind)[0], REFERENCE_SAMPLES)
        quick, quick_s = cycles(shading_scene(kind)[0], 16, denoise=True)
        image, first, second = ours_twice(lambda: shading_scene(kind)[0])
        rows[kind] = {"nodes": shading_scene(kind)[1], "ours_first_s": first, "ours_s": second,
                      "rel_mse": rel_mse(image, truth), "flip": flip_ldr(image, truth),
                      "cycles_reference_s": truth_s, "cycles_denoised_16_s": quick_s,
                      "cycles_denoised_16_rel_mse": rel_mse(quick, truth)}
        print(kind, rows[kind], flush=True)
    return rows


def many_scene(distinct: bool):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    shared = None
    for i in range(OBJECTS):
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=((i % 10) - 4.5, (i // 10) - 4.5, 0.0))
        obj = bpy.context.object
        if distinct or shared is None:
            material = bpy.data.materials.new(f"m{i}")
            checker = material.node_tree.nodes.new("ShaderNodeTexChecker")
            checker.inputs["Scale"].default_value = 2.0 + 0.1 * i
            checker.inputs["Color1"].default_value = (0.2 + 0.006 * i, 0.5, 0.3, 1.0)
            material.node_tree.links.new(checker.outputs["Color"],
                                         material.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
            shared = material
        obj.data.materials.append(shared)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.0, -9.0, 9.0), (0.8, 0.0, 0.0)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.rotation_euler = (0.6, 0.2, 0.4)
    scene.collection.objects.link(sun)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.gi_addon.indirect_light = False
    return scene


def measure_compiling() -> dict:
    rows = {}
    for distinct in (False, True):
        _, first, second = ours_twice(lambda: many_scene(distinct))
        programs = len(export_scene(bpy.context.evaluated_depsgraph_get()).patterns)
        rows["distinct" if distinct else "shared"] = {"first_s": first, "second_s": second,
                                                      "programs": programs}
        print(distinct, rows, flush=True)
    return rows


def main():
    gi_addon.register()
    # Compile the passes without programs once, so the first renders below pay only for theirs.
    ours_twice(lambda: shading_scene("plain")[0])
    shading = measure_shading()
    compiling = measure_compiling()
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "materials.json").write_text(json.dumps(
        {"size": SIZE, "reference_samples": REFERENCE_SAMPLES, "shading": shading,
         "compiling": compiling, "objects": OBJECTS}, indent=1))
    p, q = shading["plain"], shading["procedural"]
    lines = [f"# Node-graph materials, {SIZE[0]}×{SIZE[1]}, preview preset",
             "", "This machine (2 cores, Mesa llvmpipe), times in the same run.", "",
             "## Shading cost: a plane and a sphere, sun from the side, indirect light on", "",
             "| material | nodes | ours (s) | relMSE vs Cycles | FLIP | Cycles "
             f"{REFERENCE_SAMPLES} spp (s) | Cycles + denoiser 16 spp (s, relMSE) |", "|---|---|---|---|---|---|---|"]
    for name, r in shading.items():
        lines.append(f"| {name} | {r['nodes']} | {r['ours_s']:.2f} | {r['rel_mse']:.2e} | {r['flip']:.4f} | "
                     f"{r['cycles_reference_s']:.1f} | {r['cycles_denoised_16_s']:.2f}, "
                     f"{r['cycles_denoised_16_rel_mse']:.2e} |")
    lines += ["", f"The procedural material costs {q['ours_s'] / p['ours_s']:.2f}× the plain one's frame "
              f"(first render, compiling its programs: {q['ours_first_s']:.2f} s).", "",
              f"## Compiling: {OBJECTS} objects", "",
              "| materials | programs | first render (s) | second render (s) |", "|---|---|---|---|"]
    for name, r in compiling.items():
        label = f"{OBJECTS} distinct procedural" if name == "distinct" else "one procedural, shared"
        lines.append(f"| {label} | {r['programs']} | {r['first_s']:.2f} | {r['second_s']:.2f} |")
    (out / "materials.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()

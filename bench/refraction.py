"""Glass through distance impostors against classic refraction and Cycles.

Two scenes, 160×120, the preview preset: a glass sphere on a checker floor under the forest HDRI
(the trees, the sky and the floor each show through it), and a glass block (a turned cube) in a
room of coloured walls lit by a sun through its open side and the same HDRI. Each with a Glass
BSDF (colour (1, 0.8, 0.6), IOR 1.45), a Principled BSDF of Transmission 1, and a rough Glass BSDF
(roughness 0.3). For each, our render with the impostor search (the rays through the object found
in its self map, the rays leaving it solved in its environment capture) and with classic
refraction (the same exits, the environment infinitely far), against Cycles at 1024 samples and 8
bounces: relMSE and FLIP over the glass object's pixels, FLIP over the whole image, and the time
of our second render (the first compiles) against Cycles at 64 samples in the same run.
Writes bench/results/refraction.md and .json. Run: .venv/bin/python bench/refraction.py
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import gi_addon  # noqa: E402
from cycles_render import render_cycles  # noqa: E402
from engine_render import render_passes  # noqa: E402
from image_metrics import flip_ldr, rel_mse  # noqa: E402
from test_glass import forest_scene, glass_material, glass_scene  # noqa: E402

SIZE = (160, 120)
REFERENCE_SAMPLES = 1024
TIMED_SAMPLES = 64
SHADERS = (("glass", 0.0), ("principled", 0.0), ("glass", 0.3))


def _wall(name, corners, colour):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(corners, [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    material = bpy.data.materials.new(name)
    material.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*colour, 1.0)
    mesh.materials.append(material)
    return obj


def block_room(kind: str, roughness: float):
    """A turned glass cube (pass index 1) in a room open towards the camera and the sun."""
    scene = forest_scene()
    _wall("floor", [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)], (0.7, 0.7, 0.65))
    _wall("back", [(-3, 3, 0), (3, 3, 0), (3, 3, 3), (-3, 3, 3)], (0.2, 0.35, 0.7))
    _wall("left", [(-3, -3, 0), (-3, 3, 0), (-3, 3, 3), (-3, -3, 3)], (0.75, 0.15, 0.1))
    bpy.ops.mesh.primitive_cube_add(size=1.4, location=(0.2, 0.4, 0.75), rotation=(0.25, 0.15, 0.6))
    cube = bpy.context.object
    cube.pass_index = 1
    cube.data.materials.append(glass_material(kind, roughness))
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle, sun.rotation_euler = 3.0, 0.05, (0.9, 0.0, 2.2)
    scene.collection.objects.link(sun)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (1.2, -5.5, 2.6), (1.22, 0.0, 0.2)
    scene.camera = cam
    return scene


SCENES = {"sphere on a checker floor, forest HDRI": glass_scene, "block in a room, sun and HDRI": block_room}


def measure(make, kind, roughness, tmp: Path) -> dict:
    scene = make(kind, roughness)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    truth = render_cycles(scene, REFERENCE_SAMPLES, str(tmp / "truth.exr"), passes=["Object Index"], max_bounces=8)
    timed = render_cycles(scene, TIMED_SAMPLES, str(tmp / "timed.exr"), passes=["Object Index"], max_bounces=8)
    mask = np.rint(truth["Object Index"][..., 0]) == 1
    ref = truth["Combined"][..., :3]
    row = {"glass_pixels": int(mask.sum()), "cycles_64_s": timed["_render_seconds"],
           "cycles_64_rel_mse": rel_mse(timed["Combined"][..., :3], ref, mask)}
    for method in ("linear_secant", "classic"):
        scene.gi_addon.reflection_method = method
        render_passes(scene, preset='PREVIEW')
        start = time.perf_counter()
        image = render_passes(scene, preset='PREVIEW')["Combined"][..., :3]
        row[method] = {"seconds": time.perf_counter() - start, "rel_mse": rel_mse(image, ref, mask),
                       "flip_glass": flip_ldr(image, ref, mask), "flip_image": flip_ldr(image, ref)}
    return row


def main():
    gi_addon.register()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in SCENES.items():
            for kind, roughness in SHADERS:
                key = f"{name} | {kind} {roughness}"
                rows[key] = measure(make, kind, roughness, Path(tmp))
                print(key, rows[key], flush=True)
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "refraction.json").write_text(json.dumps(
        {"size": SIZE, "reference_samples": REFERENCE_SAMPLES, "rows": rows}, indent=1))
    lines = [f"# Glass: distance impostors against classic refraction, {SIZE[0]}×{SIZE[1]}, preview preset",
             "", f"Cycles at {REFERENCE_SAMPLES} samples, 8 bounces, is the truth; this machine (2 cores, "
             "Mesa llvmpipe), times in the same run. relMSE and FLIP over the glass object's pixels; "
             "FLIP of the whole image beside them.", "",
             "| scene | shader | impostors: relMSE / FLIP (glass) / FLIP (image) | classic: relMSE / FLIP (glass) "
             "/ FLIP (image) | classic ÷ impostors (relMSE) | ours (s) | Cycles 64 samples (s, relMSE) |",
             "|---|---|---|---|---|---|---|"]
    for key, r in rows.items():
        scene, shader = key.split(" | ")
        a, c = r["linear_secant"], r["classic"]
        lines.append(f"| {scene} | {shader.replace('glass 0.0', 'Glass BSDF').replace('principled 0.0', 'Principled Transmission').replace('glass 0.3', 'Glass BSDF, roughness 0.3')} "
                     f"| {a['rel_mse']:.2e} / {a['flip_glass']:.3f} / {a['flip_image']:.3f} "
                     f"| {c['rel_mse']:.2e} / {c['flip_glass']:.3f} / {c['flip_image']:.3f} "
                     f"| {c['rel_mse'] / max(a['rel_mse'], 1e-12):.1f} | {a['seconds']:.2f} "
                     f"| {r['cycles_64_s']:.2f}, {r['cycles_64_rel_mse']:.2e} |")
    (out / "refraction.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""The viewport session (gi_addon/viewport.py) on the sample scenes: how long Blender's draw is held.

Per scene, at the scene's camera and 320 × 240, with the Viewport settings' defaults (Preview
quality, 16 samples, a redraw budget of 100 ms), as Blender would drive it: view_draw again and
again until the session is done, the seconds inside each draw recorded (median, 95th
percentile, maximum), and the time to the first image and to full quality; then the same after
a view move (a 5° turn), after a moved object (its first reflective object, else its first
mesh, 0.1 m) and after a material edit (that object's first material, its colour), each with
what the session redid. In the same process: the Draft preset's whole frame
(pipeline.render_frame) at the same size, the figure the issue holds a redraw to (no redraw
longer than a tenth of it). The scenes' edits are exported
before the session runs (view_update's work, timed apart: it is the main thread's too).

Writes bench/results/viewport.{md,json}. Run: .venv/bin/python bench/viewport.py
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

SIZE = (320, 240)
SCENES = ("cornell_metals", "mirror_box", "diffuse_room", "rough_metals_hdri", "lights_area_rectangle")


def edits(name):
    """The scene exported as it is, after moving an object, and after editing its material:
    [(label, exported, updates, export seconds)]."""
    from engine_render import open_sample
    from gi_addon.core.planner import plan_captures
    from gi_addon.core.quality import preset
    from gi_addon.export.depsgraph import export_scene
    from gi_addon.export.mesh import MeshCache
    from gi_addon.viewport import SceneUpdate
    open_sample(name, SIZE)
    cache = MeshCache()

    def export():
        bpy.context.view_layer.update()
        start = time.perf_counter()
        exported = export_scene(bpy.context.evaluated_depsgraph_get(), cache)
        return exported, time.perf_counter() - start

    first, seconds = export()
    out = [("start", first, [], seconds)]
    targets = plan_captures(first, preset('draft'))
    meshes = [o for o in bpy.context.scene.objects if o.type == 'MESH']
    obj = next((o for o in meshes if targets and o.name == targets[0].name), None) or meshes[-1]
    obj.location.x += 0.1
    exported, seconds = export()
    out.append((f"moved {obj.name}", exported, [SceneUpdate(obj.name, "Object", transform=True)], seconds))
    # The first diffuse material (a metal's colour may come from its measured n + ik).
    material = next(m for m in bpy.data.materials if m.node_tree and any(
        n.bl_idname in ("ShaderNodeBsdfDiffuse", "ShaderNodeBsdfPrincipled") for n in m.node_tree.nodes))
    for node in material.node_tree.nodes:
        for key in ("Base Color", "Color"):
            if node.bl_idname in ("ShaderNodeBsdfDiffuse", "ShaderNodeBsdfPrincipled") and \
                    key in node.inputs and not node.inputs[key].is_linked:
                c = node.inputs[key].default_value
                node.inputs[key].default_value = (0.9 * c[0], 0.8 * c[1], 0.6 * c[2], 1.0)
    exported, seconds = export()
    out.append((f"edited {material.name}", exported, [SceneUpdate(material.name, "Material", shading=True)], seconds))
    return out


def run(name):
    from gi_addon import pipeline
    from gi_addon.core.quality import Viewport, preset, viewport_quality
    from gi_addon.frame import RenderSettings
    from gi_addon.viewport import ViewportSession, ViewState
    from gpu_context import run_in_gpu_context
    steps = edits(name)
    settings = Viewport()
    quality = viewport_quality(settings.viewport_quality, preset('preview'))
    cam = steps[0][1].camera
    view = ViewState.of(np.linalg.inv(cam.world_from_camera), cam.projection, *SIZE, cam.ortho)
    c, s = math.cos(math.radians(5.0)), math.sin(math.radians(5.0))
    turn = np.eye(4)
    turn[:2, :2] = ((c, -s), (s, c))
    turned = ViewState.of(np.array(view.view_from_world) @ turn, view.clip_from_view, *SIZE, cam.ortho)

    def refine(session, view_state):
        seconds = []
        while True:
            t = time.perf_counter()
            session.draw(view_state)
            seconds.append(time.perf_counter() - t)
            if session.error:
                raise RuntimeError(session.error)
            if session.done:
                break
            time.sleep(0.0005)      # what Blender does between redraws, roughly
        return {"draws": len(seconds), "median_ms": 1e3 * float(np.median(seconds)),
                "p95_ms": 1e3 * float(np.percentile(seconds, 95)), "max_ms": 1e3 * max(seconds),
                "first_image_s": session.first_image_at, "full_quality_s": session.full_quality_at,
                "redone": {k: v for k, v in session.redone.items()}}

    def go():
        start = time.perf_counter()
        frame = pipeline.render_frame(steps[0][1], quality, RenderSettings(*SIZE, 1.5))
        frame_s = time.perf_counter() - start
        session = ViewportSession(quality, settings.viewport_samples, settings.viewport_budget / 1e3)
        rows = []
        try:
            session.update(steps[0][1])
            rows.append(("open", refine(session, view), 0.0))
            session.redone = session._nothing_redone()
            rows.append(("view turned 5°", refine(session, turned), 0.0))
            for label, exported, updates, export_s in steps[1:]:
                session.update(exported, updates)
                rows.append((label, refine(session, turned), export_s))
        finally:
            session.close()
        return frame_s, frame.timings, rows

    frame_s, timings, rows = run_in_gpu_context(go)
    return {"scene": name, "preview_frame_s": frame_s, "first_export_s": steps[0][3],
            "events": [{"event": label, "export_s": export_s, **r} for label, r, export_s in rows]}


def redone_words(r) -> str:
    words = [f"{r['uploads']} upload" if r["uploads"] else "",
             f"{r['materials']} material" if r["materials"] else "",
             f"shadows of {', '.join(r['shadow_maps'])}" if r["shadow_maps"] else "",
             f"captures {', '.join(r['captures'])}" if r["captures"] else "",
             "light paths" if r["light_paths"] else ""]
    return "; ".join(w for w in words if w) or "nothing"


def table(results) -> str:
    lines = ["| scene | event | draws | median / p95 / max in draw (ms) | first image (s) | full quality (s) | "
             "max draw / preview frame | redone |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        for e in r["events"]:
            lines.append(f"| {r['scene']} | {e['event']} | {e['draws']} | {e['median_ms']:.0f} / {e['p95_ms']:.0f} / "
                         f"{e['max_ms']:.0f} | {e['first_image_s']:.2f} | {e['full_quality_s']:.1f} | "
                         f"{e['max_ms'] / 1e3 / r['preview_frame_s']:.2f} | {redone_words(e['redone'])} |")
    lines.append("")
    lines.append("Preview frame (the whole F12 frame at Preview, same size, same process): " + ", ".join(
        f"{r['scene']} {r['preview_frame_s']:.2f} s" for r in results) + ".")
    return "\n".join(lines)


def main(argv):
    import gi_addon
    gi_addon.register()
    names = argv or SCENES
    results = []
    for name in names:
        results.append(run(name))
        print(json.dumps(results[-1]), flush=True)
    out = ROOT / "bench" / "results"
    header = (f"# Viewport: time inside view_draw\n\n{SIZE[0]} × {SIZE[1]}, Viewport defaults (Preview, 16 samples, "
              "100 ms budget), this machine (2 cores, Mesa llvmpipe). `bench/viewport.py`.\n\n")
    if not argv:
        (out / "viewport.json").write_text(json.dumps({"size": SIZE, "results": results}, indent=1))
        (out / "viewport.md").write_text(header + table(results) + "\n")
    print(table(results))


if __name__ == "__main__":
    main(sys.argv[1:])

"""What a frame needs, decided before it renders: its captures, shadow maps, indirect light and
memory, printed and kept with the result (no bpy here)."""
from __future__ import annotations

import numpy as np

from .core.planner import capture_plan, plan_captures, world_light_share, world_shadow_samples
from .core.quality import Quality
from .core.vpl import light_bounces
from .frame import RenderSettings
from .memory import memory_parts
from .scene import Scene


def indirect_plan(scene: Scene, quality: Quality) -> dict:
    """Whether the frame computes indirect light with VPLs, and with what; or why not."""
    q = quality
    if not q.indirect_light:
        return {"enabled": False, "reason": "Indirect Light is off"}
    from .cpu.vpl import emitter_sources
    lo, hi = scene.bounds()
    if scene.triangle_count == 0:
        return {"enabled": False, "reason": "the scene has no surfaces"}
    used = np.unique(scene.material_index)
    diffuse = [m for m in used if np.any(np.asarray(scene.materials[int(m)].diffuse_color) > 0)]
    if not diffuse:
        return {"enabled": False, "reason": "no surface has a diffuse colour: no VPL can hold light "
                                            "and none receives it (the VPL pass is skipped)"}
    sources = emitter_sources(scene, 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)))
    if not sources:
        return {"enabled": False, "reason": "nothing emits light"}
    bounces = light_bounces(scene, q)
    if bounces == 0:
        return {"enabled": False, "reason": "the scene's Light Paths allow no diffuse bounce"}
    return {"enabled": True, "vpls": q.vpl_count, "bounces": bounces, "seed": q.vpl_seed,
            "sources": [s.name for s in sources], "visibility": q.vpl_visibility,
            "threshold": q.vpl_threshold, "rest": q.vpl_rest, "rest_rate": q.vpl_rest_rate,
            "stride": q.vpl_stride or q.supersampling, "interleave": q.vpl_interleave, "clamp": q.vpl_clamp,
            "compensation": q.vpl_compensation, "capture_visibility": q.vpl_capture_visibility}


def plan_frame(scene: Scene, quality: Quality, targets=None) -> dict:
    """What this frame needs: printed and kept with the result. targets: the frame's capture
    targets if already planned (core/planner.plan_captures)."""
    from .core import lights as lightmath, mesh_lights, world as worldmath
    emitters = mesh_lights.scene_emitters(scene, quality.mesh_lights)
    shadow_maps = 0
    for e in emitters:
        if not (quality.shadows and e.cast_shadow):
            continue
        if e.kind == lightmath.KIND_DISTANT:
            shadow_maps += lightmath.sun_shadow_samples(e, quality.sun_samples, quality.world_samples)
        else:
            shadow_maps += lightmath.shadow_sample_count(e, quality.light_samples)
    world_light = not worldmath.is_black(scene.world)
    if targets is None:
        targets = plan_captures(scene, quality)
    return {"triangles": scene.triangle_count, "objects": len(scene.objects),
            "materials": len(scene.materials), "lights": len(emitters),
            "mesh_lights": [e.name for e in emitters if e.mesh],
            "shadow_maps": shadow_maps,
            "world_light": world_light,
            "world_share": round(world_light_share(scene, quality.mesh_lights), 4) if world_light else 0.0,
            "world_shadow_maps": world_shadow_samples(scene, quality),
            "reflections": [{"object": t.name, "reference_point": list(t.origin),
                             "resolution": t.resolution, "reasons": list(t.reasons),
                             "clusters": t.clusters} for t in targets],
            "no_reflections": capture_plan(scene, quality)[1],
            "indirect": indirect_plan(scene, quality),
            "capture_shadows": {"light_samples": quality.capture_light_samples or quality.light_samples,
                                "world_samples": quality.capture_world_samples or quality.world_samples},
            "memory": memory_parts(RenderSettings(scene.camera.width, scene.camera.height)
                                   if scene.camera is not None else RenderSettings(1, 1),
                                   quality, scene, targets),
            "quality": quality.as_dict()}


def plan_lines(plan: dict, limit: int = 12) -> list[str]:
    """What a rendered frame's plan chose, object by object, in lines for the panel and the CLI:
    the time limit's choice, each object given a cube map (its size, why, its clusters), each
    reflective object left without one and why, the indirect light's VPLs or why there were
    none. At most `limit` object lines, then how many more."""
    lines = []
    if plan.get("time_limit"):
        lines.append(time_limit_words(plan["time_limit"]))
    objects = []
    for r in plan.get("reflections", []):
        clusters = f", {r['clusters']} clusters" if r.get("clusters") else ""
        objects.append(f"{r['object']}: cube map {r['resolution']}² for {', '.join(r['reasons'])}{clusters}")
    for r in plan.get("no_reflections", []):
        objects.append(f"{r['object']}: no cube map ({r['why']})")
    lines += objects[:limit]
    if len(objects) > limit:
        lines.append(f"… and {len(objects) - limit} more objects")
    if "lights" in plan:
        lines.append(f"lights: {plan['lights']}, {plan.get('shadow_maps', 0)} shadow maps"
                     + (f", world: {plan.get('world_shadow_maps', 0)} shadow directions" if plan.get("world_light") else ""))
    indirect = plan.get("indirect") or {}
    if indirect:
        lines.append(f"indirect light: {indirect.get('made', indirect.get('vpls'))} VPLs, "
                     f"{indirect.get('bounces')} bounces" if indirect.get("enabled")
                     else f"indirect light: none ({indirect.get('reason', '')})")
    return lines


def object_plan(plan: dict, name: str) -> str | None:
    """What a rendered frame's plan did for one object, in words; None if it had nothing to plan
    for it (no reflective lobe, no glass)."""
    for r in plan.get("reflections", []):
        if r["object"] == name:
            clusters = f", {r['clusters']} clusters" if r.get("clusters") else ""
            return f"cube map {r['resolution']}² for {', '.join(r['reasons'])}{clusters}"
    for r in plan.get("no_reflections", []):
        if r["object"] == name:
            return f"no cube map: {r['why']}"
    return None


def time_limit_words(record: dict) -> str:
    """The time limit's choice (cost.choose's record) in words, for the render's report and the
    CLI."""
    limit, chose, predicted = record["limit"], record["chose"], record["predicted"]
    held = record.get("margin", 1.0)
    upto = f", up to {predicted * held:.2g} s with the model's margin" if held > 1.0 else ""
    if not record["fits"]:
        return (f"Time limit {limit:g} s: even the fastest settings ('{chose}') are predicted to take "
                f"{predicted:.2g} s{upto}; rendering with those")
    return f"Time limit {limit:g} s: rendering at '{chose}' (predicted {predicted:.2g} s{upto})"

"""Light of rough lobes from the captures, by Quality.glossy_method: 'clusters' (passes/clusters.py,
method III) or a comparison reading the same capture: 'prefiltered' and 'parallax'
(glossy_probe.glsl, from the capture's filtered levels), 'monte_carlo' (glossy_mc.glsl, the
reference). All add into the captures' Glossy Indirect (and Diffuse Indirect) buffers, which a
capture round redoes with the mirror pass."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram
from . import MATERIAL_LIBRARIES, clusters
from .mirror import search_params

PROBE = PassProgram(
    "glossy_probe.glsl", MATERIAL_LIBRARIES + ("lights.glsl", "caps.glsl", "objects.glsl", "capture_levels.glsl"),
    ("out_glossy", "out_diffuse"),
    ParamBlock("ProbeParams", (("origin", "vec4"), ("box_lo", "vec4"), ("box_hi", "vec4"),
                               ("object", "int"), ("face_size", "int"), ("parallax", "int"),
                               ("mirror_roughness", "float"))))
MONTE_CARLO = PassProgram(
    "glossy_mc.glsl", MATERIAL_LIBRARIES + ("objects.glsl", "lights.glsl", "caps.glsl", "mirror_search.glsl"),
    ("out_glossy", "out_diffuse"),
    ParamBlock("MonteCarloParams", (("origin", "vec4"), ("face_size", "float"), ("max_distance", "float"),
                                    ("object", "int"), ("diffuse", "int"), ("search", "ivec4"),
                                    ("samples", "ivec4"))))
MC_SAMPLES_PER_DRAW = 16


def run(renderer, buffers, captures: dict):
    method = renderer.quality.glossy_method
    if method == "clusters":
        clusters.run(renderer, buffers, captures)
    elif method in ("prefiltered", "parallax"):
        _probe(renderer, buffers, captures, method == "parallax")
    elif method == "monte_carlo":
        _monte_carlo(renderer, buffers, captures)


def _probe(renderer, buffers, captures, parallax: bool):
    res, programs, q = renderer.resources, renderer.programs, renderer.quality
    textures = {**res.textures(), **buffers.gbuffer.textures}
    with buffers.cluster_light():
        for obj, capture in captures.items():
            if capture.levels is None:
                continue
            lo, hi = capture.proxy if capture.proxy is not None else (capture.origin, capture.origin)
            for _ in buffers.over(obj):
                programs.draw(PROBE, {**textures, **capture.levels.textures()}, {
                    "origin": (*capture.origin, 0.0), "box_lo": (*lo, 0.0), "box_hi": (*hi, 0.0),
                    "object": obj, "face_size": capture.size, "parallax": int(parallax),
                    "mirror_roughness": q.mirror_roughness})


def _monte_carlo(renderer, buffers, captures):
    res, programs, q = renderer.resources, renderer.programs, renderer.quality
    textures = {**res.textures(), **buffers.gbuffer.textures}
    total = q.monte_carlo_samples
    with buffers.cluster_light():
        for obj, capture in captures.items():
            for first in range(0, total, MC_SAMPLES_PER_DRAW):
                for _ in buffers.over(obj):
                    programs.draw(MONTE_CARLO, {**textures, "cube_map": capture.texture}, {
                        "origin": (*capture.origin, 0.0), "face_size": capture.size,
                        "max_distance": capture.max_distance, "object": obj,
                        "diffuse": int(q.cluster_diffuse), "search": search_params(q),
                        "samples": (first, min(MC_SAMPLES_PER_DRAW, total - first), total, 0)})
                if renderer.test_break():
                    return

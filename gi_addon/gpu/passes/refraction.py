"""Light through glass by distance impostors (refraction.glsl): per captured refractive object,
its samples' rays traced through its self map and solved in its environment capture; what they
find adds to Transmission Indirect."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram
from . import MATERIAL_LIBRARIES
from .mirror import search_params

REFRACTION = PassProgram(
    "refraction.glsl", MATERIAL_LIBRARIES + ("environment.glsl", "world_filtered.glsl", "objects.glsl",
                                            "mirror_search.glsl", "capture_levels.glsl",
                                            "refraction_search.glsl"),
    ("out_transmission",),
    ParamBlock("RefractionParams", (("origin", "vec4"), ("face_size", "float"), ("max_distance", "float"),
                                    ("object", "int"), ("search", "ivec4"), ("mirror_roughness", "float"),
                                    ("levels", "int"), ("self_size", "float"),
                                    ("self_max_distance", "float"))))


def run(renderer, buffers, captures: dict):
    res, programs, q = renderer.resources, renderer.programs, renderer.quality
    textures = {**res.textures(), **buffers.gbuffer.textures}
    with buffers.refraction_light():
        for obj, capture in captures.items():
            if capture.self_map is None:
                continue
            levels = capture.levels.levels if capture.levels is not None else res.empty
            for _ in buffers.over(obj):
                programs.draw(REFRACTION, {**textures, "cube_map": capture.texture, "capture_levels": levels,
                                           "self_map": capture.self_map.texture}, {
                    "origin": (*capture.origin, 0.0), "face_size": capture.size,
                    "max_distance": capture.max_distance, "object": obj,
                    "search": search_params(q), "mirror_roughness": q.mirror_roughness,
                    "levels": int(capture.levels is not None), "self_size": capture.self_map.size,
                    "self_max_distance": capture.self_map.max_distance},
                    world=res.world_params)

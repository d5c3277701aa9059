"""Mirror reflections through distance cube maps (mirror.glsl): per captured object, its map
searched for each sample's reflection ray; the sky found adds to Glossy Direct, surfaces found
(light that scattered there first) to Glossy Indirect."""
from __future__ import annotations

from ...core.quality import REFLECTION_METHODS
from ...core.reflections import min_linear_steps
from ..programs import ParamBlock, PassProgram
from . import MATERIAL_LIBRARIES

MIRROR = PassProgram(
    "mirror.glsl", MATERIAL_LIBRARIES + ("environment.glsl", "world_filtered.glsl", "objects.glsl",
                                        "mirror_search.glsl", "capture_levels.glsl"),
    ("out_direct", "out_indirect"),
    ParamBlock("MirrorParams", (("origin", "vec4"), ("face_size", "float"), ("max_distance", "float"),
                                ("object", "int"), ("search", "ivec4"), ("mirror_roughness", "float"),
                                ("levels", "int"))))


def search_params(quality) -> tuple[int, int, int, int]:
    """(method id, MIN linear steps, MAX linear or iteration steps, secant steps)."""
    method = REFLECTION_METHODS.index(quality.reflection_method)
    return (method, min_linear_steps(quality.search_steps), quality.search_steps, quality.secant_steps)


def run(renderer, buffers, captures: dict):
    res, programs, q = renderer.resources, renderer.programs, renderer.quality
    textures = {**res.textures(), **buffers.gbuffer.textures}
    with buffers.mirror_light():
        for obj, capture in captures.items():
            levels = capture.levels.levels if capture.levels is not None else res.empty
            for _ in buffers.over(obj):
                programs.draw(MIRROR, {**textures, "cube_map": capture.texture, "capture_levels": levels}, {
                    "origin": (*capture.origin, 0.0), "face_size": capture.size,
                    "max_distance": capture.max_distance, "object": obj,
                    "search": search_params(q), "mirror_roughness": q.mirror_roughness,
                    "levels": int(capture.levels is not None)},
                    world=res.world_params)

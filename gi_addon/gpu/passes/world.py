"""Light from the world on surfaces (world_light.glsl): the world shadow directions' visible
fraction, then the world's diffuse light and glossy radiance into Diffuse and Glossy Direct (and,
for the sharp lobes of an object whose first cube map is being captured, into the mirror
pass's buffer)."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram
from ..shadows import accumulate_visibility
from . import MATERIAL_LIBRARIES

WORLD_LIGHT = PassProgram(
    "world_light.glsl", MATERIAL_LIBRARIES + ("environment.glsl", "world_filtered.glsl", "objects.glsl"),
    ("out_diffuse", "out_glossy", "out_mirror"), ParamBlock("WorldLightParams", (("use_shadows", "int"),)))


def run(renderer, buffers, shadows):
    res, programs = renderer.resources, renderer.programs
    textures = {**res.textures(), **buffers.gbuffer.textures, "visibility": buffers.visibility}
    accumulate_visibility(programs, buffers.visibility_fb, buffers.width, buffers.height, textures,
                          shadows.world, 0, glossy=renderer.quality.glossy_world_occlusion)
    with buffers.world_light():
        programs.draw(WORLD_LIGHT, textures, {"use_shadows": int(shadows.world is not None)},
                      world=res.world_params)

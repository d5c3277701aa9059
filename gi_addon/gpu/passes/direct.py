"""Direct light of every lamp (direct.glsl): per emitter, its shadow samples' visible fraction
(shadows.accumulate_visibility), then its diffuse light and glossy radiance added into the view's
Diffuse Direct and Glossy Direct buffers."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram
from ..shadows import accumulate_visibility
from . import MATERIAL_LIBRARIES

DIRECT = PassProgram("direct.glsl", ("lights.glsl",) + MATERIAL_LIBRARIES + ("caps.glsl", "objects.glsl"),
                     ("out_diffuse", "out_glossy"),
                     ParamBlock("DirectParams", (("emitter", "int"), ("use_shadows", "int"))))


def run(renderer, buffers, shadows, test_break=lambda: False) -> bool:
    """False if cancelled between lights."""
    res, programs = renderer.resources, renderer.programs
    textures = {**res.textures(), **buffers.gbuffer.textures, "visibility": buffers.visibility}
    for index in range(len(res.emitters)):
        light_shadows = shadows.lights[index] if index < len(shadows.lights) else None
        accumulate_visibility(programs, buffers.visibility_fb, buffers.width, buffers.height,
                              textures, light_shadows, index)
        with buffers.direct_light():
            programs.draw(DIRECT, textures, {"emitter": index,
                                             "use_shadows": int(bool(light_shadows and light_shadows.count))})
        if test_break():
            return False
    return True

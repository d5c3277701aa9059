"""What needs no light (surface.glsl): Diffuse Color, Glossy Color, Emission, and the world seen
directly (Environment)."""
from __future__ import annotations

from ..programs import PassProgram
from . import MATERIAL_LIBRARIES

SURFACE = PassProgram("surface.glsl", MATERIAL_LIBRARIES + ("environment.glsl",),
                      ("out_diffuse_color", "out_glossy_color", "out_emission", "out_environment",
                       "out_transmission_color"))


def run(renderer, buffers):
    import gpu
    res = renderer.resources
    with buffers.surface_fb.bind():
        gpu.state.viewport_set(0, 0, buffers.width, buffers.height)
        renderer.programs.draw(SURFACE, {**res.textures(), **buffers.gbuffer.textures},
                               world=res.world_params)

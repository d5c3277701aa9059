"""Every sample's outgoing radiance and the colour-weighted diffuse light (compose.glsl), from the
light and colour buffers: what the film filters and what a capture stores."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram

COMPOSE = PassProgram("compose.glsl", (), ("out_combined", "out_diffuse_direct", "out_diffuse_indirect",
                                           "out_glossy_direct", "out_glossy_indirect"),
                      ParamBlock("ComposeParams", (("transparent", "int"),)))


def run(renderer, buffers, transparent: bool = False):
    import gpu
    with buffers.compose_fb.bind():
        gpu.state.viewport_set(0, 0, buffers.width, buffers.height)
        shaded = {f"shaded_{name}": tex for name, tex in buffers.textures.items()}
        renderer.programs.draw(COMPOSE, {**shaded, **buffers.gbuffer.textures},
                               {"transparent": int(transparent)})

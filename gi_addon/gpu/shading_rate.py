"""Adaptive shading on the GPU (the method and its twin: core/shading_rate.py).

`classify` draws shading_rate.glsl over the view's pixel grid and reads the kinds back (one texel
a pixel); `compact` lays out the slots (numpy) and gathers their G-buffer samples
(shading_rate_gather.glsl) into a compact `GBuffer` that the lighting passes shade densely;
`scatter` writes the slots' light back to every sample of the view (shading_rate_scatter.glsl).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import shading_rate as rate
from .gbuffer import GBUFFER_TARGETS, GBuffer
from .programs import ParamBlock, PassProgram
from .resources import read_texture, texture

CLASSIFY = PassProgram("shading_rate.glsl", (), ("out_kind",),
                       ParamBlock("RateParams", (("grid", "ivec4"), ("size", "ivec4"))))
GATHER = PassProgram("shading_rate_gather.glsl", (), ("out_position", "out_normal", "out_geometric", "out_uv"))
# The buffers the lighting passes shade in the compact view (the VPLs' light is the full grid's).
LIGHTING = ("diffuse_direct", "glossy_direct", "mirror_direct", "mirror_indirect", "capture_diffuse",
            "transmission")
SCATTER = PassProgram("shading_rate_scatter.glsl", (), tuple(f"out_{n}" for n in LIGHTING),
                      ParamBlock("ScatterParams", (("grid", "ivec4"),)))
REFINE = PassProgram("shading_rate_refine.glsl", (), ("out_refine",),
                     ParamBlock("RefineParams", (("grid", "ivec4"),)))


@dataclass
class Layout:
    """A view's pixels' kinds and where their light is shaded."""
    ss: int
    origin: tuple            # the view's first sample in the image, mod ss matters
    kinds: np.ndarray        # (rows, columns) EMPTY / COHERENT / EDGE
    slots: np.ndarray        # (rows, columns, 4): first slot, kind
    samples: np.ndarray      # (slot rows, slots width, 4): the view sample each slot shades
    count: int               # slots used
    ranges: dict             # object -> (first, end) slot of its coherent pixels; EDGES: the edges'
    refined: int = 0         # coherent pixels lit again at every sample (refine)
    _slots_texture: object = None

    def slots_texture(self):
        """`slots` on the GPU, uploaded once for the scatter and the refinement."""
        if self._slots_texture is None:
            self._slots_texture = texture(self.slots)
        return self._slots_texture

    def spans(self, obj: int) -> list[tuple[int, int]]:
        """The compact view's rows a pass for object `obj` draws."""
        return rate.row_spans(self.ranges, self.samples.shape[1], obj)

    @property
    def share(self) -> float:
        """Slots over the view's samples."""
        return self.count / max(self.kinds.size * self.ss * self.ss, 1)

    def stats(self) -> dict:
        k = self.kinds
        return {"pixels": int(k.size), "empty": int((k == rate.EMPTY).sum()),
                "coherent": int((k == rate.COHERENT).sum()), "edge": int((k == rate.EDGE).sum()),
                "refined": self.refined, "slots": self.count + self.refined * self.ss * self.ss,
                "samples": int(k.size * self.ss * self.ss)}


def classify(renderer, buffers, ss: int, origin=(0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """The kinds (rows, columns) of a view's pixels, from its G-buffer and its surface pass's
    colours (surface.run first), and the object each pixel's representative sees (-1 none)."""
    import gpu
    g = buffers.gbuffer
    cols, rows, ox, oy = rate.pixel_grid(g.width, g.height, ss, origin)
    target = gpu.types.GPUTexture((cols, rows), format='RGBA32F')
    fb = gpu.types.GPUFrameBuffer(color_slots=(target,))
    with fb.bind():
        gpu.state.viewport_set(0, 0, cols, rows)
        renderer.programs.draw(CLASSIFY, {**renderer.resources.textures(), **g.textures,
                                          "shaded_glossy_color": buffers.textures["glossy_color"],
                                          "shaded_transmission_color": buffers.textures["transmission_color"]},
                               {"grid": (ss, ox, oy, 0), "size": (g.width, g.height, 0, 0)})
    out = np.rint(read_texture(target, cols, rows)).astype(np.int32)
    return out[..., 0], out[..., 1]


def layout(classified: tuple, ss: int, width: int, height: int, origin=(0, 0)) -> Layout:
    """The compact view of classify's (kinds, objects)."""
    kinds, objects = classified
    slots, samples, count, ranges = rate.compact_layout(kinds, ss, width, height, origin, objects=objects)
    return Layout(ss, tuple(origin), kinds, slots, samples, count, ranges)


def compact(renderer, gbuffer: GBuffer, plan: Layout) -> GBuffer:
    """The compact G-buffer of a layout's slots."""
    import gpu
    h, w = plan.samples.shape[:2]
    targets = {k: gpu.types.GPUTexture((w, h), format='RGBA32F') for k in GBUFFER_TARGETS}
    fb = gpu.types.GPUFrameBuffer(color_slots=tuple(targets.values()))
    with fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        renderer.programs.draw(GATHER, {**gbuffer.textures, "rate_samples": texture(plan.samples)})
    return GBuffer(targets, w, h)


def scatter(renderer, compact_buffers, buffers, plan: Layout) -> None:
    """The compact view's light (LIGHTING) written to every sample of the full view's buffers."""
    import gpu
    ox, oy = plan.origin[0] % plan.ss, plan.origin[1] % plan.ss
    fb = gpu.types.GPUFrameBuffer(color_slots=tuple(buffers.textures[n] for n in LIGHTING))
    with fb.bind():
        gpu.state.viewport_set(0, 0, buffers.width, buffers.height)
        renderer.programs.draw(SCATTER, {
            "rate_slots": plan.slots_texture(),
            **{f"shaded_{n}": compact_buffers.textures[n] for n in LIGHTING}},
            {"grid": (plan.ss, ox, oy, compact_buffers.width)})


def refine(renderer, buffers, plan: Layout) -> np.ndarray:
    """The coherent pixels (rows, columns) bool whose first light bends or steps across them
    (shading_rate_refine.glsl, twin core/shading_rate.py refine), from the view's buffers the
    first compact view was written back into."""
    import gpu
    rows, cols = plan.kinds.shape
    ox, oy = plan.origin[0] % plan.ss, plan.origin[1] % plan.ss
    target = gpu.types.GPUTexture((cols, rows), format='RGBA32F')
    fb = gpu.types.GPUFrameBuffer(color_slots=(target,))
    with fb.bind():
        gpu.state.viewport_set(0, 0, cols, rows)
        renderer.programs.draw(REFINE, {"rate_slots": plan.slots_texture(),
                                        **{f"shaded_{n}": buffers.textures[n] for n in LIGHTING}},
                               {"grid": (plan.ss, ox, oy, 0)})
    return read_texture(target, cols, rows)[..., 0] > 0.5


def refined_layout(plan: Layout, refined: np.ndarray, width: int, height: int) -> Layout:
    """The second compact view: the refined pixels at every sample, the rest kept."""
    objects = np.rint(plan.slots[..., 2]).astype(np.int32)
    return layout((np.where(refined, rate.EDGE, rate.KEEP), objects), plan.ss, width, height, plan.origin)

"""A capture filtered for rough lobes on the GPU (capture_box.glsl, capture_ggx.glsl; twin:
core/capture_levels.py): its box pyramid, then its GGX levels, as two stacked atlases the mirror
pass (between the mirror and blend roughness) and the comparison methods read
(capture_levels.glsl)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import capture_levels as levelmath
from .programs import ParamBlock, PassProgram
from .resources import read_texture

CAPTURE_BOX = PassProgram("capture_box.glsl", ("capture_levels.glsl",), ("out_level",),
                          ParamBlock("CaptureBoxParams", (("face_size", "int"),)))
CAPTURE_GGX = PassProgram("capture_ggx.glsl", ("fresnel.glsl", "brdf.glsl", "capture_levels.glsl"),
                          ("out_level",),
                          ParamBlock("CaptureGGXParams", (("face_size", "int"), ("mirror_roughness", "float"))))


@dataclass
class GPULevels:
    boxes: object          # (6S × ΣS/2^k) RGBA32F box pyramid
    levels: object         # (6S × Σ s_j) RGBA32F GGX levels
    size: int
    mirror_roughness: float

    def textures(self) -> dict:
        return {"capture_boxes": self.boxes, "capture_levels": self.levels}

    def numpy(self) -> list[np.ndarray]:
        """The GGX levels read back, (s_j, 6 s_j, 4) each (as core/capture_levels.py gives them)."""
        sizes = levelmath.level_sizes(self.size)
        stack = read_texture(self.levels, 6 * self.size, sum(sizes))
        out, y = [], 0
        for s in sizes:
            out.append(stack[y:y + s, :6 * s].astype(np.float64))
            y += s
        return out


def build(programs, capture, mirror_roughness: float) -> GPULevels:
    """The filtered levels of a GPUCapture."""
    import gpu
    size = capture.size
    width = 6 * size
    boxes = gpu.types.GPUTexture((width, sum(levelmath.box_sizes(size))), format='RGBA32F')
    levels = gpu.types.GPUTexture((width, sum(levelmath.level_sizes(size))), format='RGBA32F')
    steps = ((CAPTURE_BOX, boxes, {"face_size": size}),
             (CAPTURE_GGX, levels, {"face_size": size, "mirror_roughness": mirror_roughness}))
    for spec, target, params in steps:
        fb = gpu.types.GPUFrameBuffer(color_slots=(target,))
        with fb.bind():
            gpu.state.viewport_set(0, 0, target.width, target.height)
            programs.draw(spec, {"cube_map": capture.texture, "capture_boxes": boxes}, params)
    return GPULevels(boxes, levels, size, float(mirror_roughness))

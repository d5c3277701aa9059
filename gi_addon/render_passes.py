"""The one table of render passes: what the engine registers with Blender, what the CLI turns on,
how the film makes each pass from the shaded samples, and so what the EXR holds.

Passes keep Cycles' names and meanings. Light passes hold light without the surface colour: the
film filters the colour-weighted light and the colour separately and divides them, as Cycles
divides its accumulated passes (`safe_divide_even_color`), so Diffuse Direct is zero where a
surface has no diffuse closure. Combined = (Diffuse Direct + Indirect) × Diffuse Color +
(Glossy Direct + Indirect) × Glossy Color + Transmission Indirect × Transmission Color + Emission +
Environment. Depth and Object Index come
from the sample at the pixel centre, unfiltered, as Cycles writes them. Vector (motion vectors,
core/motion.py) is the filtered vectors over the filtered share of samples that have one, as
Cycles divides its samples' sum by their count; it is written only for a scene exported with its
neighbouring frames (Scene.motion). No bpy here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BACKGROUND_DEPTH = 1.0e10        # what Cycles writes to Depth where a pixel sees the world


@dataclass(frozen=True)
class RenderPass:
    name: str                     # Blender's pass name (and the EXR layer's)
    channels: str                 # channel ids, e.g. "RGB"
    kind: str                     # 'COLOR' | 'VECTOR' | 'VALUE' (RenderEngine.register_pass)
    view_layer_property: str | None   # the ViewLayer switch that enables it; None: always on
    source: str                   # the per-sample buffer the film filters (or takes at the centre)
    divide_by: str | None = None  # a light pass: divided by this filtered colour buffer
    nearest: bool = False         # the centre sample, unfiltered
    on_request: bool = False      # only where the view layer turns it on (the CLI does not)


# In the order Cycles writes them into a multilayer EXR.
RENDER_PASSES = (
    RenderPass("Combined", "RGBA", 'COLOR', None, "combined"),
    RenderPass("Depth", "Z", 'VALUE', "use_pass_z", "depth", nearest=True),
    RenderPass("Normal", "XYZ", 'VECTOR', "use_pass_normal", "normal"),
    # Needs the frames before and after exported (Scene.motion): rendered where asked for.
    RenderPass("Vector", "XYZW", 'VECTOR', "use_pass_vector", "motion", divide_by="motion_weight",
               on_request=True),
    RenderPass("Object Index", "X", 'VALUE', "use_pass_object_index", "object_index", nearest=True),
    RenderPass("Diffuse Direct", "RGB", 'COLOR', "use_pass_diffuse_direct",
               "diffuse_direct_weighted", divide_by="diffuse_color"),
    RenderPass("Diffuse Indirect", "RGB", 'COLOR', "use_pass_diffuse_indirect",
               "diffuse_indirect_weighted", divide_by="diffuse_color"),
    RenderPass("Diffuse Color", "RGB", 'COLOR', "use_pass_diffuse_color", "diffuse_color"),
    RenderPass("Glossy Direct", "RGB", 'COLOR', "use_pass_glossy_direct", "glossy_direct_total",
               divide_by="glossy_color"),
    RenderPass("Glossy Indirect", "RGB", 'COLOR', "use_pass_glossy_indirect",
               "glossy_indirect_total", divide_by="glossy_color"),
    RenderPass("Glossy Color", "RGB", 'COLOR', "use_pass_glossy_color", "glossy_color"),
    # Light through glass: Cycles' Transmission Indirect (what a closed glass shows has crossed
    # two interfaces); its Transmission Direct, light from lamps through one rough interface, is
    # not made.
    RenderPass("Transmission Indirect", "RGB", 'COLOR', "use_pass_transmission_indirect",
               "transmission", divide_by="transmission_color"),
    RenderPass("Transmission Color", "RGB", 'COLOR', "use_pass_transmission_color", "transmission_color"),
    RenderPass("Emission", "RGB", 'COLOR', "use_pass_emit", "emission"),
    RenderPass("Environment", "RGB", 'COLOR', "use_pass_environment", "environment"),
)
PASSES = {p.name: p for p in RENDER_PASSES}


def filtered_sources(names=None) -> list[str]:
    """The per-sample buffers the film must filter for the passes `names` (default: all)."""
    wanted = [PASSES[n] for n in (names or PASSES)]
    out = []
    for p in wanted:
        for s in (p.source, p.divide_by):
            if s is not None and not p.nearest and s not in out:
                out.append(s)
    return out


def safe_divide_even_color(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a / b per channel (..., 3), Cycles' way (util/math_float3.h safe_divide_even_color): 0
    where b is 0, and where only some channels of b are 0, those take the mean of the others'
    quotients so a saturated colour still shows its light grey."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    zero = b == 0.0
    q = np.divide(a, b, out=np.zeros_like(a), where=~zero)
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    zx, zy, zz = zero[..., 0], zero[..., 1], zero[..., 2]
    nx = np.where(zx, np.where(zy, z, np.where(zz, y, 0.5 * (y + z))), x)
    ny = np.where(zy, np.where(zx, z, np.where(zz, x, 0.5 * (x + z))), y)
    nz = np.where(zz, np.where(zx, y, np.where(zy, x, 0.5 * (x + y))), z)
    out = np.stack([nx, ny, nz], axis=-1)
    return np.where(np.all(zero, axis=-1, keepdims=True), 0.0, out)


def compose_pixels(filtered: dict[str, np.ndarray], nearest: np.ndarray,
                   pass_indices: np.ndarray | None = None, names=None) -> dict[str, np.ndarray]:
    """Pixel passes (h, w, channels) float32 from the film's filtered buffers (h, w, 4) and the
    centre samples `nearest` (h, w, 2): depth, object index + 1 (0 for the world).

    pass_indices: each object's pass index, for Object Index (0 where none is given)."""
    out = {}
    for name in names or PASSES:
        p = PASSES[name]
        n = len(p.channels)
        if name == "Depth":
            value = nearest[..., 0:1]
        elif name == "Object Index":
            objects = np.rint(nearest[..., 1]).astype(np.int64) - 1
            if pass_indices is None or len(pass_indices) == 0:
                pass_indices = np.zeros(max(int(objects.max(initial=-1)) + 1, 1), np.float32)
            index = np.where(objects >= 0, pass_indices[np.clip(objects, 0, len(pass_indices) - 1)], 0.0)
            value = index[..., None]
        elif p.source not in filtered:
            continue                 # Vector, for a scene exported without its motion
        elif name == "Vector":       # the mean over the samples that have one (Cycles' weight)
            weight = filtered[p.divide_by][..., :1]
            value = np.divide(filtered[p.source], weight, out=np.zeros_like(filtered[p.source]),
                              where=weight > 1e-6)
        elif p.divide_by is not None:
            value = safe_divide_even_color(filtered[p.source][..., :3], filtered[p.divide_by][..., :3])
        else:
            value = filtered[p.source][..., :n]
        out[name] = np.ascontiguousarray(value, dtype=np.float32)
    return out

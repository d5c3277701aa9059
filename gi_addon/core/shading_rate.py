"""Adaptive shading: light a pixel once where all its supersamples see one surface.

A camera view is rasterized at ss × ss samples a pixel and the film filters them the way Cycles
filters its samples. Most pixels see one smooth surface, where the light barely changes inside
the pixel; only edges (silhouettes, creases, material borders, cut-outs, glossy textures) need
every sample. So (gpu/shading_rate.py, shaders/shading_rate.glsl):
1. the surface pass (colours, no light) runs on every sample, then each pixel is classified from
   its samples (`classify`): EMPTY (no sample sees a surface: nothing to light), COHERENT (one
   object and material, shading and geometric normals within `NORMAL_COS` of the pixel's
   representative sample, every sample on its tangent plane within `PLANE_TOL`, its glossy and
   transmission colours within `COLOR_TOL`, and its mirrored view direction within
   `LOBE_SPREAD` · α of the representative's, α the sharpest lobe's (about half its width: a
   mirror, a sharp metal or clear glass shows what it reflects or lets through in detail, as a
   texture would) or EDGE (anything else, and pixels the view cuts);
2. the lighting passes (direct light, the world, mirrors, clusters, glass) shade a compact
   G-buffer (`compact_layout`): one slot for a coherent pixel's representative, ss² for an edge
   pixel's samples;
3. the slots' light is written back to every sample (a coherent pixel's to all of its samples);
4. a coherent pixel whose light bends or steps across it (`refine`: the second difference of
   its and its neighbours' light, along either axis, above `LIGHT_TOL` of their mean: a shadow's
   or a spot cone's edge, a highlight, a lamp's fall-off close by) is lit again at every sample
   in a second compact view, written back over its first light;
then the VPLs' light, compose and the film run on the full grid as before.
The diffuse colour multiplies the light per sample in compose, so textures keep their detail;
what a coherent pixel loses is the variation of its light inside it (a shadow's or highlight's
edge narrower than a pixel). A pixel's representative is its sample (ss // 2, ss // 2), the
centre for odd ss. This module is the numpy twin of the classification and the layout.
"""
from __future__ import annotations

import numpy as np

from .cubemap import oct_decode

EMPTY, COHERENT, EDGE, KEEP = 0, 1, 2, 3     # KEEP: a second pass leaves the pixel as it is
NORMAL_COS = 0.995      # normals within ~5.7° of the representative's
PLANE_TOL = 0.1         # |(x − x_rep) · n_g| ≤ PLANE_TOL · |x − x_rep|: on the representative's plane
COLOR_TOL = 0.05        # glossy / transmission colour within 5 % (of the representative's largest + 0.01)
LOBE_SPREAD = 1.0       # mirrored view directions within α (radians, half the lobe's width) of the representative's
NO_LOBE = 1e30          # a material's sharpest α without any lobe
MAX_SHARE = 0.5         # more slots than this share of the samples: shade the full grid instead
LIGHT_TOL = 0.05        # a coherent pixel's light's second difference above 5 % of the mean: refined
LIGHT_FLOOR = 1e-4      # … of the mean plus this (darkness is not refined for its noise)


def pixel_grid(width: int, height: int, ss: int, origin: tuple) -> tuple[int, int, int, int]:
    """The image pixels a view of width × height samples starting at image sample `origin`
    touches: (columns, rows, ox, oy), pixel (i, j) holding the view's samples
    [i·ss − ox, (i+1)·ss − ox) × [j·ss − oy, …), ox = origin x mod ss."""
    ox, oy = origin[0] % ss, origin[1] % ss
    return -(-(width + ox) // ss), -(-(height + oy) // ss), ox, oy


def sharpest_alpha(materials) -> np.ndarray:
    """Each material's sharpest GGX α (roughness²) over its lobes of some weight and its
    refraction, NO_LOBE without any (what shading_rate.glsl reads from the material table)."""
    out = np.full(max(len(materials), 1), NO_LOBE)
    for i, m in enumerate(materials):
        rough = [l.roughness for l in m.lobes[:3] if np.max(l.weight) > 0.0]
        if m.refraction is not None:
            rough.append(m.refraction.roughness)
        if rough:
            out[i] = min(r * r for r in rough)
    return out


def classify(g_position, g_normal, g_geometric, g_uv, glossy_color, transmission_color,
             alphas, ss: int, origin=(0, 0)) -> np.ndarray:
    """Each pixel's kind (EMPTY, COHERENT, EDGE), (rows, columns) int, from the view's G-buffer
    targets and surface colours, (h, w, 4) arrays with row 0 at the bottom, and each
    material's sharpest α (`sharpest_alpha`)."""
    h, w = g_normal.shape[:2]
    cols, rows, ox, oy = pixel_grid(w, h, ss, origin)
    kinds = np.full((rows, cols), EDGE, np.int32)
    # Pad the view to whole pixels; padded samples are marked outside.
    pad = ((oy, rows * ss - h - oy), (ox, cols * ss - w - ox), (0, 0))
    inside = np.pad(np.ones((h, w, 1), bool), pad)[..., 0]

    def blocks(a):
        a = np.pad(np.asarray(a, np.float64), pad)
        return a.reshape(rows, ss, cols, ss, -1).transpose(0, 2, 1, 3, 4).reshape(rows, cols, ss * ss, -1)

    inside = inside.reshape(rows, ss, cols, ss).transpose(0, 2, 1, 3).reshape(rows, cols, ss * ss)
    n, ng, x = blocks(g_normal), blocks(g_geometric), blocks(g_position)
    v = blocks(oct_decode(np.asarray(g_uv, np.float64)[..., 2:4].reshape(-1, 2)).reshape(h, w, 3))
    colours = np.concatenate([blocks(glossy_color)[..., :3], blocks(transmission_color)[..., :3]], -1)
    covered = (n[..., 3] > 0.5) & inside
    rep = (ss // 2) * ss + ss // 2
    any_covered = covered.any(-1)
    whole = inside.all(-1)
    kinds[~any_covered] = EMPTY
    candidate = whole & covered.all(-1)
    r = lambda a: a[:, :, rep:rep + 1]
    same = (n[..., 3] == r(n)[..., 3]) & (ng[..., 3] == r(ng)[..., 3])
    same &= (n[..., :3] * r(n)[..., :3]).sum(-1) >= NORMAL_COS
    same &= (ng[..., :3] * r(ng)[..., :3]).sum(-1) >= NORMAL_COS
    d = x[..., :3] - r(x)[..., :3]
    same &= np.abs((d * r(ng)[..., :3]).sum(-1)) <= PLANE_TOL * np.sqrt((d * d).sum(-1))
    scale = COLOR_TOL * (r(colours).max(-1) + 0.01)
    same &= np.abs(colours - r(colours)).max(-1) <= scale
    # The mirrored view directions, against the sharpest lobe's width.
    nn = n[..., :3]
    mirrored = 2.0 * (nn * v).sum(-1, keepdims=True) * nn - v
    material = np.clip(np.rint(r(n)[..., 3] - 1.0).astype(int), 0, len(alphas) - 1)
    alpha = np.asarray(alphas, np.float64)[material]
    limit = np.where(alpha >= NO_LOBE, -2.0, np.cos(np.minimum(LOBE_SPREAD * alpha, 3.0)))
    same &= (mirrored * r(mirrored)).sum(-1) >= limit
    kinds[candidate & same.all(-1)] = COHERENT
    return kinds


def pixel_objects(g_normal, g_geometric, ss: int, origin=(0, 0)) -> np.ndarray:
    """The object index all of a pixel's samples that see a surface see, -1 where they see
    several or none (rows, columns) int (what shading_rate.glsl writes beside the kind)."""
    h, w = g_normal.shape[:2]
    cols, rows, ox, oy = pixel_grid(w, h, ss, origin)
    pad = ((oy, rows * ss - h - oy), (ox, cols * ss - w - ox))
    ids = np.where(g_normal[..., 3] > 0.5, np.rint(g_geometric[..., 3] - 1.0), np.nan)
    ids = np.pad(ids, pad, constant_values=np.nan)
    blocks = ids.reshape(rows, ss, cols, ss).transpose(0, 2, 1, 3).reshape(rows, cols, ss * ss)
    high = np.where(np.isnan(blocks), -np.inf, blocks).max(-1)
    low = np.where(np.isnan(blocks), np.inf, blocks).min(-1)
    one = np.isfinite(high) & (high == low)
    first = np.where(one, high, -1.0)
    return np.where(one, first, -1).astype(np.int32)


EDGES = "edges"     # compact_layout's range of the slots of edges that see several objects


def compact_layout(kinds: np.ndarray, ss: int, width: int, height: int, origin=(0, 0),
                   slots_width: int | None = None, objects: np.ndarray | None = None):
    """Where each pixel's light is shaded in the compact G-buffer: (slots, samples, count,
    ranges).

    Pixels whose samples see one object (`objects`, pixel_objects; None: all one) come first,
    by object, its coherent pixels before its edges, then the edges that see several, so that a
    pass for one object draws only its rows and the mixed edges' (ranges). slots (rows, columns, 4)
    float32: (first slot, kind, object, 0) per pixel (an edge pixel's sample (sx, sy) inside it at
    first + sy·ss + sx); samples (slot rows, slots_width, 4) float32: the view sample (x, y)
    each slot shades, (-1, -1) for slots past the last and for an edge pixel's samples outside
    the view; count: the slots used; ranges: {object: (first, end) slot} of its pixels, and
    EDGES: (first, end) of the edges that see several objects."""
    cols, rows, ox, oy = pixel_grid(width, height, ss, origin)
    flat = kinds.ravel()
    obj = np.zeros(flat.size, np.int64) if objects is None else objects.ravel().astype(np.int64)
    # Slot order: each object's coherent pixels then its edges, then the mixed edges (EMPTY
    # pixels take no slot).
    size = np.where(flat == COHERENT, 1, np.where(flat == EDGE, ss * ss, 0))
    single = (size > 0) & (obj >= 0)
    group = np.where(single, 2 * obj + (flat == EDGE), np.iinfo(np.int64).max)
    order = np.argsort(group, kind="stable")
    first = np.empty(flat.size, np.int64)
    first[order] = np.cumsum(size[order]) - size[order]
    count = int(size.sum())
    ranges = {}
    ends = first + size
    for o in np.unique(obj[single]):
        mine = single & (obj == o)
        ranges[int(o)] = (int(first[mine].min()), int(ends[mine].max()))
    ranges[EDGES] = (int(size[single].sum()), count)
    slots = np.zeros((rows, cols, 4), np.float32)
    slots[..., 0] = first.reshape(rows, cols)
    slots[..., 1] = kinds
    slots[..., 2] = obj.reshape(rows, cols)
    sw = slots_width or max(1, min(width, 4096))
    samples = np.full((max(1, -(-count // sw)) * sw, 4), -1.0, np.float32)
    j, i = np.divmod(np.arange(rows * cols), cols)
    base_x, base_y = i * ss - ox, j * ss - oy
    one = flat == COHERENT
    # (classify makes no pixel the view cuts coherent; a representative is kept inside anyway)
    samples[first[one], 0] = np.clip(base_x[one] + ss // 2, 0, width - 1)
    samples[first[one], 1] = np.clip(base_y[one] + ss // 2, 0, height - 1)
    edge = np.flatnonzero(flat == EDGE)
    if edge.size:
        sub = np.arange(ss * ss)
        sx = base_x[edge, None] + sub % ss
        sy = base_y[edge, None] + sub // ss
        ok = (sx >= 0) & (sx < width) & (sy >= 0) & (sy < height)
        at = first[edge, None] + sub
        samples[at[ok], 0] = sx[ok]
        samples[at[ok], 1] = sy[ok]
    return slots, samples.reshape(-1, sw, 4), count, ranges


def row_spans(ranges: dict, slots_width: int, obj: int) -> list[tuple[int, int]]:
    """The compact view's rows (y0, y1) a pass for object `obj` draws: its coherent pixels'
    and the edges', each row once (a pass adds into its buffers: a row drawn twice would
    count twice)."""
    spans = []
    for key in (obj, EDGES):
        a, b = ranges.get(key, (0, 0))
        if b > a:
            spans.append((a // slots_width, (b - 1) // slots_width + 1))
    spans.sort()
    merged = []
    for y0, y1 in spans:
        if merged and y0 <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], y1))
        else:
            merged.append((y0, y1))
    return merged


def _shifted(a: np.ndarray, k: int, axis: int, fill) -> np.ndarray:
    """`a` moved by k (±1) along axis, what comes in `fill`: element i holds a[i − k]."""
    out = np.full_like(a, fill)
    src, dst = [slice(None)] * 2, [slice(None)] * 2
    src[axis], dst[axis] = (slice(0, -k), slice(k, None)) if k > 0 else (slice(-k, None), slice(0, k))
    out[tuple(dst)] = a[tuple(src)]
    return out


def refine(light: np.ndarray, kinds: np.ndarray, objects: np.ndarray) -> np.ndarray:
    """The coherent pixels to light again at every sample (rows, columns) bool, from each
    pixel's light (rows, columns: the luminance of what the light passes gave its
    representative): along x or y, |L(a) − 2 L(p) + L(b)| > LIGHT_TOL · (mean + LIGHT_FLOOR)
    with both neighbours a, b coherent pixels of p's object (what shaders/shading_rate_refine.glsl
    computes)."""
    light = np.asarray(light, np.float64)
    ok = kinds == COHERENT
    out = np.zeros(kinds.shape, bool)
    for axis in (0, 1):
        shift = lambda a, k, fill: _shifted(a, k, axis, fill)
        la, lb = shift(light, 1, 0.0), shift(light, -1, 0.0)
        same = ok & shift(ok, 1, False) & shift(ok, -1, False) & \
            (shift(objects, 1, -2) == objects) & (shift(objects, -1, -2) == objects)
        mean = (la + light + lb) / 3.0
        out |= same & (np.abs(la - 2.0 * light + lb) > LIGHT_TOL * (mean + LIGHT_FLOOR))
    return out


def scatter(slot_values: np.ndarray, slots: np.ndarray, ss: int, width: int, height: int,
            origin=(0, 0), base: np.ndarray | None = None) -> np.ndarray:
    """The view's (h, w, C) samples from the slots' values (slot rows, slots_width, C): what
    shaders/shading_rate_scatter.glsl writes (EMPTY pixels 0; KEEP pixels `base`'s, as they
    were)."""
    cols, rows, ox, oy = pixel_grid(width, height, ss, origin)
    flat = slot_values.reshape(-1, slot_values.shape[-1])
    y, x = np.mgrid[0:height, 0:width]
    i, j = (x + ox) // ss, (y + oy) // ss
    first, kind = slots[j, i, 0].astype(np.int64), slots[j, i, 1].astype(np.int64)
    slot = np.where(kind == EDGE, first + ((y + oy) % ss) * ss + (x + ox) % ss, first)
    out = flat[np.clip(slot, 0, len(flat) - 1)]
    out[kind == EMPTY] = 0.0
    if base is not None:
        out[kind == KEEP] = base[kind == KEEP]
    return out

"""Indirect light from virtual point lights (method IV; twin: core/vpl.py), GPU and CPU together.

Over the points the light is computed at (one per Quality.vpl_stride² samples, vpl_points.glsl;
every sample at stride 1):
1. vpl_total.glsl sums every VPL's unoccluded light and potential per point, TOTAL_BATCH VPLs a
   draw ('unshadowed' stops here);
2. per batch of VPL_BATCH VPLs, vpl_mask.glsl marks the pairs that get a shadow ray
   (significant, or sampled from the rest in proportion to their potential: core/vpl.py triage)
   as bits, VPL_WORD_BITS a float; only those bits come back;
3. the CPU traces those pairs' shadow rays (cpu/raytrace.py occluded_between, its worker
   processes; a call once JOB_RAYS are gathered) on a thread of its own, while the GPU goes on
   with the next batches' masks;
4. as each batch's visibility comes back it is uploaded as bits and vpl_gather.glsl adds the
   light of the batch's traced pairs (significant pairs × V, the sampled rest's radiance / π
   with and without V), visiting only those: the untraced rest's light is the totals' less the
   significant pairs' (vpl_rest_start.glsl starts it at the totals);
   ('shadow_maps', the comparison, replaces 2–4: a low-resolution cube shadow map a VPL on the
   GPU, vpl_shadowed.glsl);
5. vpl_combine.glsl makes each point's light: the significant pairs', and the rest's with the
   visibility the sampled rest had around the point (Quality.vpl_rest_radius), channel by
   channel; interleaved,
   vpl_deinterleave.glsl averages each point's block so that it has every subset;
6. for the camera, bias compensation (Quality.vpl_compensation rounds of vpl_radiance.glsl and
   vpl_compensate.glsl) gives back the diffuse light the clamp took from pairs of points nearer
   than d_c, from the points' own radiance (their direct light: core/vpl.py says why not
   their VPL light);
7. vpl_resolve.glsl gives every sample its points' light (depth- and normal-aware upsampling
   above stride 1) into Diffuse Indirect and Glossy Indirect.
`VPLStats` keeps the counts and the GPU, CPU and overlapping seconds.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ...core import vpl as vplmath
from ..gbuffer import GBUFFER_TARGETS, GBuffer
from ..programs import ParamBlock, PassProgram
from ..resources import adding_into, read_texture, table_rows, texture
from . import MATERIAL_LIBRARIES

# VPLs a mask or gather draw: a float32 holds VPL_WORD_BITS bits exactly, one a VPL, and a draw
# writes VPL_BATCH_WORDS such words a point (an RGBA target's channels). Wider batches spend less
# on each point's set-up (its G-buffer and material) and on draws and read-backs.
VPL_WORD_BITS = 24
VPL_BATCH_WORDS = 4
VPL_BATCH = VPL_WORD_BITS * VPL_BATCH_WORDS
# Shadow rays one call of the tracer takes at least (the batches' pairs gathered until then):
# small calls spend more on handing rays to the workers than on tracing them.
JOB_RAYS = 65536
# VPLs a totals draw (Mesa's llvmpipe stops a loop nest after about 65 000 iterations).
TOTAL_BATCH = 256
RESOLVE_MODES = {"estimated": 0, "dropped": 1, "unshadowed": 2}

LIBRARIES = MATERIAL_LIBRARIES + ("objects.glsl", "vpl_common.glsl")
_SHADING = (("first", "int"), ("count", "int"), ("clamp_distance", "float"), ("min_roughness", "float"),
            ("interleave", "ivec4"))
VPL_POINTS = PassProgram("vpl_points.glsl", (), ("out_position", "out_normal", "out_geometric", "out_uv", "out_direct"),
                         ParamBlock("VPLPointParams", (("stride", "int"), ("size", "ivec4"), ("origin", "ivec4"))))
VPL_TOTAL = PassProgram("vpl_total.glsl", LIBRARIES, ("out_diffuse", "out_glossy", "out_pairs"),
                        ParamBlock("VPLTotalParams", (("first", "int"), ("last", "int"),
                                                      ("clamp_distance", "float"), ("min_roughness", "float"),
                                                      ("interleave", "ivec4"))))
VPL_MASK = PassProgram("vpl_mask.glsl", LIBRARIES, ("out_significant", "out_sampled"),
                       ParamBlock("VPLMaskParams", _SHADING + (("threshold", "float"), ("rest_scale", "float"),
                                                               ("origin", "ivec4"), ("brute_force", "int"))))
GATHER_SUMS = ("out_traced_diffuse", "out_traced_glossy", "out_rest_diffuse", "out_rest_glossy",
               "out_sampled_seen", "out_sampled")
VPL_GATHER = PassProgram("vpl_gather.glsl", LIBRARIES, GATHER_SUMS,
                         ParamBlock("VPLGatherParams", tuple(f for f in _SHADING if f[0] != "count")
                                    + (("rest_scale", "float"),)))   # its bits say which VPLs
VPL_REST_START = PassProgram("vpl_rest_start.glsl", (), GATHER_SUMS)
VPL_SHADOWED = PassProgram("vpl_shadowed.glsl", LIBRARIES + ("shadow_compare.glsl",), ("out_diffuse", "out_glossy"),
                           ParamBlock("VPLShadowedParams", _SHADING + (("resolution", "int"),)))
# VPLs whose cube shadow maps are made and read at once ('shadow_maps'): 6 layers each, under
# the 2048 layers an array texture may have.
SHADOW_MAP_BATCH = 128
VPL_COMBINE = PassProgram("vpl_combine.glsl", ("vpl_filter.glsl",), ("out_diffuse", "out_glossy"),
                          ParamBlock("VPLCombineParams", (("mode", "int"), ("radius", "int"), ("size", "ivec4"))))
VPL_DEINTERLEAVE = PassProgram("vpl_deinterleave.glsl", ("vpl_filter.glsl",), ("out_diffuse", "out_glossy"),
                               ParamBlock("VPLDeinterleaveParams", (("interleave", "int"), ("size", "ivec4"))))
COMPENSATION_LIBRARIES = ("vpl_filter.glsl", "vpl_compensation.glsl")
VPL_RADIANCE = PassProgram("vpl_radiance.glsl", MATERIAL_LIBRARIES + COMPENSATION_LIBRARIES, ("out_radiance",),
                           ParamBlock("VPLRadianceParams", (("size", "ivec4"),)))
VPL_COMPENSATE = PassProgram("vpl_compensate.glsl", COMPENSATION_LIBRARIES, ("out_diffuse", "out_glossy"),
                             ParamBlock("VPLCompensateParams", (("clamp_distance", "float"), ("size", "ivec4"))))
VPL_RESOLVE = PassProgram("vpl_resolve.glsl", ("vpl_filter.glsl",), ("out_diffuse", "out_glossy"),
                          ParamBlock("VPLResolveParams", (("stride", "int"), ("points", "ivec4"), ("origin", "ivec4"))))


class GPUVPLs:
    """A frame's VPLs on the GPU (tables one texel a VPL), the ray tracer their shadow rays go
    to, and the clamp distance. With `interleave` k > 1 the table is core/vpl.py interleaved's:
    k² subsets of `count` rows, one a point of each k × k block (`rows` in all)."""

    def __init__(self, vpls: vplmath.VPLs, tracer, clamp_distance: float, interleave: int = 1):
        vpls, self.count, self.interleave = vplmath.interleaved(vpls, interleave)
        self.rows = vpls.count
        self.vpls = vpls
        self.tracer = tracer
        self.clamp_distance = float(clamp_distance)
        def rows(a):
            a = np.asarray(a, np.float64)
            if a.shape[1] == 3:
                a = np.concatenate([a, np.zeros((len(a), 1))], axis=1)
            return texture(table_rows(a.astype(np.float32)))
        self.textures = {"vpl_position": rows(vpls.position), "vpl_normal": rows(vpls.normal),
                         "vpl_intensity": rows(vpls.intensity), "vpl_glossy": rows(vpls.glossy),
                         "vpl_towards": rows(vpls.towards)}

    def first_rows(self, w: int, h: int, blocks=(0, 0)) -> np.ndarray:
        """(h·w,) the first table row each of a view's w × h points sees; blocks: the view's first
        point in the image's grid of points."""
        y, x = np.mgrid[0:h, 0:w]
        return (vplmath.point_subset(x + blocks[0], y + blocks[1], self.interleave) * self.count).reshape(-1)

    def interleaving(self, blocks=(0, 0)) -> tuple:
        """The shaders' `interleave` parameter (vpl_common.glsl vpl_first_row)."""
        return (self.interleave, self.count, int(blocks[0]), int(blocks[1]))


@dataclass
class VPLStats:
    """What the VPL passes of a frame did (summed over views and tiles)."""
    points: int = 0
    pairs: int = 0                 # pairs of positive potential: brute force's shadow rays
    shadow_rays: int = 0
    potential: float = 0.0         # Σ potentials (luminance), clamped
    clamped_away: float = 0.0      # Σ what the clamp removed
    seconds_gpu: float = 0.0
    seconds_cpu: float = 0.0
    seconds_total: float = 0.0
    views: int = 0

    @property
    def seconds_overlap(self) -> float:
        """Seconds the GPU and CPU parts ran at the same time (what their sum exceeds the wall)."""
        return max(0.0, self.seconds_gpu + self.seconds_cpu - self.seconds_total)

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["seconds_overlap"] = self.seconds_overlap
        d["clamped_share"] = self.clamped_away / (self.potential + self.clamped_away) \
            if self.potential + self.clamped_away > 0 else 0.0
        return d


def _targets(gpu, w, h, count):
    textures = [gpu.types.GPUTexture((w, h), format='RGBA32F') for _ in range(count)]
    fb = gpu.types.GPUFrameBuffer(color_slots=tuple(textures))
    with fb.bind():
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
    return textures, fb


class _Clock:
    """Seconds spent inside its `with` blocks."""

    def __init__(self):
        self.seconds = 0.0

    def __enter__(self):
        self._t = time.perf_counter()

    def __exit__(self, *exc):
        self.seconds += time.perf_counter() - self._t


def first_block(origin, stride: int) -> tuple[int, int]:
    """The block of the image's stride × stride grid that holds a view's first sample `origin`."""
    return origin[0] // max(stride, 1), origin[1] // max(stride, 1)


def points_of(renderer, gbuffer: GBuffer, stride: int, origin=(0, 0), direct=None) -> GBuffer:
    """The G-buffer of the points the VPL light is computed at (the view's own at stride 1): one
    a block of the image's stride × stride grid; `origin`, the view's first sample in the image
    (a tile's), so tiles share the image's points. With the view's Diffuse Direct texture
    `direct` the points' G-buffer holds theirs too, as "vpl_point_direct" (bias compensation)."""
    if stride <= 1:
        if direct is None:
            return gbuffer
        return GBuffer({**gbuffer.textures, "vpl_point_direct": direct}, gbuffer.width, gbuffer.height)
    import gpu
    bx, by = first_block(origin, stride)
    w = -(-(origin[0] + gbuffer.width) // stride) - bx
    h = -(-(origin[1] + gbuffer.height) // stride) - by
    textures, fb = _targets(gpu, w, h, 5)
    with fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        # Without `direct` the shader copies a G-buffer target into its fifth output, unread.
        renderer.programs.draw(VPL_POINTS, {**gbuffer.textures, "shaded_diffuse_direct":
                                            gbuffer.textures["g_uv"] if direct is None else direct},
                               {"stride": stride, "size": (gbuffer.width, gbuffer.height, 0, 0),
                                "origin": (origin[0], origin[1], bx, by)})
    points = dict(zip(GBUFFER_TARGETS, textures))
    if direct is not None:
        points["vpl_point_direct"] = textures[4]
    return GBuffer(points, w, h)


def _inputs(renderer, vp: GPUVPLs, points: GBuffer, blocks=(0, 0)):
    """The textures and the shading parameters the VPL passes read over `points` (blocks: their
    first in the image's grid of points)."""
    return ({**renderer.resources.textures(), **points.textures, **vp.textures},
            {"clamp_distance": vp.clamp_distance, "min_roughness": renderer.quality.mirror_roughness,
             "interleave": vp.interleaving(blocks)})


def unoccluded(renderer, vp: GPUVPLs, points: GBuffer, blocks=(0, 0)) -> list:
    """Step 1: the totals (vpl_total.glsl's three outputs) over `points`, as three textures."""
    import gpu
    textures, shading = _inputs(renderer, vp, points, blocks)
    totals, totals_fb = _targets(gpu, points.width, points.height, 3)
    with adding_into(totals_fb, points.width, points.height):
        for first in range(0, vp.count, TOTAL_BATCH):
            renderer.programs.draw(VPL_TOTAL, textures, {**shading, "first": first,
                                                         "last": min(first + TOTAL_BATCH, vp.count)})
    return totals


def combine(renderer, points: GBuffer, sums, mode: int) -> list:
    """Each point's diffuse light and glossy radiance (vpl_combine.glsl) from the gather's six
    sums (the totals three times for 'unshadowed'), as two textures."""
    import gpu
    w, h = points.width, points.height
    light, fb = _targets(gpu, w, h, 2)
    with fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        renderer.programs.draw(VPL_COMBINE, {**{f"vpl_sum{i}": t for i, t in enumerate(sums)},
                                             "vpl_point_position": points.textures["g_position"],
                                             "vpl_point_normal": points.textures["g_normal"]},
                               {"mode": mode, "radius": renderer.quality.vpl_rest_radius, "size": (w, h, 0, 0)})
    return light


def deinterleave(renderer, points: GBuffer, light, k: int) -> list:
    """Interleaved sampling's filter over the points (vpl_deinterleave.glsl), as two textures."""
    import gpu
    w, h = points.width, points.height
    out, fb = _targets(gpu, w, h, 2)
    with fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        renderer.programs.draw(VPL_DEINTERLEAVE, {"vpl_sum0": light[0], "vpl_sum1": light[1],
                                                  "vpl_point_position": points.textures["g_position"],
                                                  "vpl_point_normal": points.textures["g_normal"]},
                               {"interleave": k, "size": (w, h, 0, 0)})
    return out


def compensate(renderer, points: GBuffer, light, clamp_distance: float, rounds: int) -> list:
    """Bias compensation over the points (vpl_radiance.glsl then vpl_compensate.glsl, `rounds`
    times; twin: core/vpl.py compensate): the diffuse light the clamp removed from pairs nearer
    than clamp_distance, given back from the points' own radiance (their direct light, and what
    the rounds before gave them). `points` must hold "vpl_point_direct" (points_of with the
    view's Diffuse Direct). As two textures."""
    import gpu
    w, h = points.width, points.height
    size = (w, h, 0, 0)
    geometry = {**renderer.resources.textures(), **points.textures,
                "vpl_point_position": points.textures["g_position"],
                "vpl_point_normal": points.textures["g_normal"]}
    out = light
    for _ in range(rounds):
        radiance, radiance_fb = _targets(gpu, w, h, 1)
        with radiance_fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            renderer.programs.draw(VPL_RADIANCE, {**geometry, "vpl_sum0": out[0], "vpl_sum1": light[0]},
                                   {"size": size})
        out, fb = _targets(gpu, w, h, 2)
        with fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            renderer.programs.draw(VPL_COMPENSATE, {**geometry, "vpl_sum0": light[0], "vpl_sum1": light[1],
                                                    "vpl_radiance": radiance[0]},
                                   {"clamp_distance": clamp_distance, "size": size})
    return out


def resolve(renderer, gbuffer: GBuffer, points: GBuffer, light, stride: int, origin=(0, 0), blocks=(0, 0)):
    """Draw each sample's VPL light from the points' `light` (diffuse, glossy textures) into the
    bound targets (vpl_resolve.glsl; twin: core/vpl.py upsample). origin: the view's first
    sample in the image; blocks: its first point in the image's grid of points."""
    renderer.programs.draw(VPL_RESOLVE, {**gbuffer.textures, "vpl_sum0": light[0], "vpl_sum1": light[1],
                                         "vpl_point_position": points.textures["g_position"],
                                         "vpl_point_normal": points.textures["g_normal"]},
                           {"stride": max(stride, 1), "points": (points.width, points.height, 0, 0),
                            "origin": (origin[0], origin[1], *blocks)})


def run(renderer, vp: GPUVPLs, buffers, visibility: str, stride: int, stats: VPLStats,
        origin=(0, 0), compensation: int = 0, bounces: int = 2) -> bool:
    """Add the light of VPLs `vp` to a shaded view's Diffuse and Glossy Indirect; False if
    cancelled. origin: the view's first sample in the image (a tile's); compensation: rounds of
    bias compensation (0: none; it reads the view's Diffuse Direct, so the direct and world
    passes must have run); bounces: the light paths' most (each round of compensation is one
    bounce more: at most that many rounds)."""
    if vp is None or vp.count == 0 or not renderer.resources.has_geometry:
        return True
    q = renderer.quality
    if vp.clamp_distance <= 0.0:
        compensation = 0           # no clamp: nothing to give back
    start = time.perf_counter()
    on_gpu = _Clock()
    with on_gpu:
        points = points_of(renderer, buffers.gbuffer, stride, origin,
                           buffers.textures["diffuse_direct"] if compensation else None)
        blocks = first_block(origin, stride) if stride > 1 else tuple(origin)
        w, h = points.width, points.height
        textures, shading = _inputs(renderer, vp, points, blocks)
        totals = unoccluded(renderer, vp, points, blocks)
    if visibility in ("unshadowed", "shadow_maps"):
        light = totals         # the shadow maps' light; the totals stay for the stats below
        if visibility == "shadow_maps":
            with on_gpu:
                light = _shadow_mapped(renderer, vp, points, textures, shading)
        sums = (light[0], light[1]) * 3    # the last four are not read
        mode = RESOLVE_MODES["unshadowed"]
    else:
        sums = _triaged(renderer, vp, points, textures, shading, totals, visibility, stats, on_gpu, blocks)
        if sums is None:
            return False
        mode = RESOLVE_MODES[q.vpl_rest]
    with on_gpu:
        light = combine(renderer, points, sums, mode)
        if vp.interleave > 1:
            light = deinterleave(renderer, points, light, vp.interleave)
        if compensation:
            light = compensate(renderer, points, light, vp.clamp_distance, min(compensation, bounces))
        with buffers.indirect_light():
            resolve(renderer, buffers.gbuffer, points, light, stride, origin, blocks)
        potential = read_texture(totals[0], w, h)[..., 3]
        clamped = read_texture(totals[1], w, h)[..., 3]
        pairs = read_texture(totals[2], w, h)[..., 0]
        covered = read_texture(points.textures["g_normal"], w, h)[..., 3] > 0.5
    stats.pairs += int(pairs.sum())
    stats.potential += float(potential.sum())
    stats.clamped_away += float(clamped.sum())
    stats.points += int(covered.sum())
    stats.views += 1
    stats.seconds_gpu += on_gpu.seconds
    stats.seconds_total += time.perf_counter() - start
    return True


def _shadow_mapped(renderer, vp: GPUVPLs, points: GBuffer, textures, shading) -> list:
    """The 'shadow_maps' comparison: each VPL a point light with a cube shadow map of
    Quality.vpl_shadow_resolution² a face (gpu/shadows.py, as for lamps), SHADOW_MAP_BATCH at a
    time; the light × each pair's shadow-map test, as two textures."""
    import gpu
    from ..shadows import _ShadowRenderer
    w, h = points.width, points.height
    size = renderer.quality.vpl_shadow_resolution
    light, fb = _targets(gpu, w, h, 2)
    maker = _ShadowRenderer(renderer.resources, renderer.programs, size)
    for first in range(0, vp.rows, SHADOW_MAP_BATCH):
        count = min(SHADOW_MAP_BATCH, vp.rows - first)
        maps = maker.cube_set(vp.vpls.position[first:first + count])
        with adding_into(fb, w, h):
            renderer.programs.draw(VPL_SHADOWED, {**textures, "shadow_maps": maps.maps},
                                   {**shading, "first": first, "count": count, "resolution": size})
        if renderer.test_break():
            break
    return light


def _words(tex, w: int, h: int) -> np.ndarray:
    """(P, VPL_BATCH_WORDS) uint32 of a mask target's float words, VPL_WORD_BITS bits each (VPL
    VPL_WORD_BITS w + j of the batch: bit j of word w)."""
    return np.rint(read_texture(tex, w, h).reshape(-1, VPL_BATCH_WORDS)).astype(np.uint32)


def _pairs(words: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(point, VPL of the batch) of every bit set in (P, VPL_BATCH_WORDS) words, a word at a
    time over the points that have any (no array of a bit a pair is made: at a million points
    those would be a hundred bytes a point)."""
    shifts = np.arange(VPL_WORD_BITS, dtype=np.uint32)
    points, vpls = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for word in range(-(-count // VPL_WORD_BITS)):
        rows = np.flatnonzero(words[:, word])
        r, bit = np.nonzero((words[rows, word, None] >> shifts) & 1)
        points.append(rows[r])
        vpls.append(bit + VPL_WORD_BITS * word)
    return np.concatenate(points), np.concatenate(vpls)


def _visible_words(points, vpls, visible, point_count: int) -> np.ndarray:
    """(point_count, VPL_BATCH_WORDS) words of the pairs (points, vpls) that are visible (each
    pair's bit once: summed, the bits are the words; float64 holds them exactly)."""
    index = points[visible] * VPL_BATCH_WORDS + vpls[visible] // VPL_WORD_BITS
    bits = np.left_shift(1, vpls[visible] % VPL_WORD_BITS).astype(np.float64)
    words = np.bincount(index, weights=bits, minlength=point_count * VPL_BATCH_WORDS)
    return words.reshape(point_count, VPL_BATCH_WORDS)


def _triaged(renderer, vp: GPUVPLs, points: GBuffer, textures, shading, totals, visibility, stats, on_gpu,
             blocks=(0, 0)):
    """Steps 2–4: the six gather sums, None if cancelled (totals: unoccluded's). The GPU's work
    (masks, read-backs, uploads, gathers) is timed by `on_gpu`; the shadow rays run on a thread
    meanwhile."""
    import gpu
    q, programs = renderer.quality, renderer.programs
    w, h = points.width, points.height
    brute = visibility == "brute_force"
    # A pair of the mean potential is sampled at Quality.vpl_rest_rate (core/vpl.py inclusion);
    # brute force traces every pair, 'dropped' samples none.
    sample_rest = not brute and q.vpl_rest == "estimated"
    rest_scale = q.vpl_rest_rate * vp.count if sample_rest else 0.0
    with on_gpu:
        position = read_texture(points.textures["g_position"], w, h)[..., :3].reshape(-1, 3).astype(np.float64)
        total = totals[0]
        sums, sums_fb = _targets(gpu, w, h, 6)
        with sums_fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            programs.draw(VPL_REST_START, {"vpl_sum0": totals[0], "vpl_sum1": totals[1]})
        mask_tex, mask_fb = _targets(gpu, w, h, 2)
    first_row = vp.first_rows(w, h, blocks)
    tracer = vp.tracer
    tracer.start()            # the worker processes fork from this thread, not the tracing one
    cancelled = threading.Event()
    on_cpu = _Clock()

    def trace(pixel, vpl_index):
        with on_cpu:
            return tracer.occluded_between(position[pixel], vp.vpls.position[vpl_index],
                                           test_break=cancelled.is_set)

    def gather(first, significant, sampled, visible):
        with on_gpu:
            # Three rows of words a point: significant, sampled, visible (vpl_gather.glsl).
            bits = np.stack([significant, sampled, visible]).astype(np.float32).reshape(3 * h, w, 4)
            with adding_into(sums_fb, w, h):
                programs.draw(VPL_GATHER, {**textures, "vpl_bits": texture(bits),
                                           "vpl_total": total},
                              {**shading, "first": first, "rest_scale": rest_scale})

    pending = deque()      # (batches, job): the batches one call of the tracer traces, in order
    group, group_rays = [], 0
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="gi_addon shadow rays") as pool:

        def submit():
            nonlocal group, group_rays
            if group:
                pixel = np.concatenate([g[3] for g in group])
                vpl_index = np.concatenate([first_row[pixel_] + first + j for first, _, _, pixel_, j in group])
                pending.append((group, pool.submit(trace, pixel, vpl_index) if len(pixel) else None))
            group, group_rays = [], 0

        try:
            for first in range(0, vp.count, VPL_BATCH):
                count = min(VPL_BATCH, vp.count - first)
                with on_gpu:
                    with mask_fb.bind():
                        gpu.state.viewport_set(0, 0, w, h)
                        programs.draw(VPL_MASK, {**textures, "vpl_total": total},
                                      {**shading, "first": first, "count": count,
                                       "threshold": q.vpl_threshold, "rest_scale": rest_scale,
                                       "origin": (*blocks, 0, 0), "brute_force": int(brute)})
                    significant, sampled = _words(mask_tex[0], w, h), _words(mask_tex[1], w, h)
                pixel, j = _pairs(significant | sampled, count)
                stats.shadow_rays += len(pixel)
                group.append((first, significant, sampled, pixel, j))
                group_rays += len(pixel)
                if group_rays >= JOB_RAYS:
                    submit()
                # Gather what the CPU has finished meanwhile, in order.
                while pending and (pending[0][1] is None or pending[0][1].done()):
                    if not _gather_next(pending, gather, w, h):
                        return None
                if renderer.test_break():
                    return None
            submit()
            while pending:
                if not _gather_next(pending, gather, w, h) or renderer.test_break():
                    return None
        finally:
            if pending:                  # cancelled: the thread's call stops at its next chunk
                cancelled.set()
            stats.seconds_cpu += on_cpu.seconds
    return sums


def _gather_next(pending, gather, w, h) -> bool:
    """Add the oldest call's batches' light once their shadow rays are back; False if they were
    cancelled."""
    group, job = pending.popleft()
    blocked = np.zeros(0, bool)
    if job is not None:
        blocked = job.result()
        if blocked is None:
            return False
    start = 0
    for first, significant, sampled, pixel, j in group:
        visible = _visible_words(pixel, j, ~blocked[start:start + len(pixel)], h * w)
        start += len(pixel)
        gather(first, significant, sampled, visible)
    return True

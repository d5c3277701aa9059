"""Indirect light from virtual point lights (method IV; twin: core/vpl.py), GPU and CPU together.

Over the points the light is computed at (one per Quality.vpl_stride² samples, vpl_points.glsl;
every sample at stride 1):
1. vpl_total.glsl sums every VPL's unoccluded light and potential per point, TOTAL_BATCH VPLs a
   draw ('unshadowed' stops here);
2–4. the triage (vpl_triage.py): per batch of VPLs the GPU marks the pairs that get a shadow ray
   (significant, or sampled from the rest in proportion to their potential), the CPU traces
   them on a thread of its own while the GPU goes on, and the GPU gathers each batch's light as
   its visibility comes back; ('shadow_maps', the comparison, replaces 2–4: a low-resolution
   cube shadow map a VPL on the GPU, vpl_shadowed.glsl);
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

import time
from dataclasses import dataclass

import numpy as np

from ...core import vpl as vplmath, vpl_filters
from ..gbuffer import GBUFFER_TARGETS, GBuffer
from ..programs import ParamBlock, PassProgram
from ..resources import adding_into, cleared_targets, read_texture, table_rows, texture
from . import MATERIAL_LIBRARIES, VPL_LIBRARIES as LIBRARIES, VPL_SHADING
from .vpl_triage import Clock, triaged

# VPLs a totals draw (Mesa's llvmpipe stops a loop nest after about 65 000 iterations).
TOTAL_BATCH = 256
RESOLVE_MODES = {"estimated": 0, "dropped": 1, "unshadowed": 2}

VPL_POINTS = PassProgram("vpl_points.glsl", (), ("out_position", "out_normal", "out_geometric", "out_uv", "out_direct"),
                         ParamBlock("VPLPointParams", (("stride", "int"), ("size", "ivec4"), ("origin", "ivec4"))))
VPL_TOTAL = PassProgram("vpl_total.glsl", LIBRARIES, ("out_diffuse", "out_glossy", "out_pairs"),
                        ParamBlock("VPLTotalParams", (("first", "int"), ("last", "int"),
                                                      ("clamp_distance", "float"), ("min_roughness", "float"),
                                                      ("interleave", "ivec4"))))
VPL_SHADOWED = PassProgram("vpl_shadowed.glsl", LIBRARIES + ("shadow_compare.glsl",), ("out_diffuse", "out_glossy"),
                           ParamBlock("VPLShadowedParams", VPL_SHADING + (("resolution", "int"),)))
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
        vpls, self.count, self.interleave = vpl_filters.interleaved(vpls, interleave)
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
        return (vpl_filters.point_subset(x + blocks[0], y + blocks[1], self.interleave) * self.count).reshape(-1)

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
    textures, fb = cleared_targets(w, h, 5)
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


def inputs(renderer, vp: GPUVPLs, points: GBuffer, blocks=(0, 0)):
    """The textures and the shading parameters the VPL passes read over `points` (blocks: their
    first in the image's grid of points)."""
    return ({**renderer.resources.textures(), **points.textures, **vp.textures},
            {"clamp_distance": vp.clamp_distance, "min_roughness": renderer.quality.mirror_roughness,
             "interleave": vp.interleaving(blocks)})


def unoccluded(renderer, vp: GPUVPLs, points: GBuffer, blocks=(0, 0)) -> list:
    """Step 1: the totals (vpl_total.glsl's three outputs) over `points`, as three textures."""
    textures, shading = inputs(renderer, vp, points, blocks)
    totals, totals_fb = cleared_targets(points.width, points.height, 3)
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
    light, fb = cleared_targets(w, h, 2)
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
    out, fb = cleared_targets(w, h, 2)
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
        radiance, radiance_fb = cleared_targets(w, h, 1)
        with radiance_fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            renderer.programs.draw(VPL_RADIANCE, {**geometry, "vpl_sum0": out[0], "vpl_sum1": light[0]},
                                   {"size": size})
        out, fb = cleared_targets(w, h, 2)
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
    on_gpu = Clock()
    with on_gpu:
        points = points_of(renderer, buffers.gbuffer, stride, origin,
                           buffers.textures["diffuse_direct"] if compensation else None)
        blocks = first_block(origin, stride) if stride > 1 else tuple(origin)
        w, h = points.width, points.height
        textures, shading = inputs(renderer, vp, points, blocks)
        totals = unoccluded(renderer, vp, points, blocks)
    if visibility in ("unshadowed", "shadow_maps"):
        light = totals         # the shadow maps' light; the totals stay for the stats below
        if visibility == "shadow_maps":
            with on_gpu:
                light = _shadow_mapped(renderer, vp, points, textures, shading)
        sums = (light[0], light[1]) * 3    # the last four are not read
        mode = RESOLVE_MODES["unshadowed"]
    else:
        sums = triaged(renderer, vp, points, textures, shading, totals, visibility, stats, on_gpu, blocks)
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
    from ..shadows import ShadowRenderer
    w, h = points.width, points.height
    size = renderer.quality.vpl_shadow_resolution
    light, fb = cleared_targets(w, h, 2)
    maker = ShadowRenderer(renderer.resources, renderer.programs, size)
    for first in range(0, vp.rows, SHADOW_MAP_BATCH):
        count = min(SHADOW_MAP_BATCH, vp.rows - first)
        maps = maker.cube_set(vp.vpls.position[first:first + count])
        with adding_into(fb, w, h):
            renderer.programs.draw(VPL_SHADOWED, {**textures, "shadow_maps": maps.maps},
                                   {**shading, "first": first, "count": count, "resolution": size})
        if renderer.test_break():
            break
    return light



"""The VPL triage on the GPU and the CPU together (steps 2–4 of gpu/passes/vpl.py; twin:
core/vpl.py triage):
2. per batch of VPL_BATCH VPLs, vpl_mask.glsl marks the pairs that get a shadow ray
   (significant, or sampled from the rest in proportion to their potential) as bits
   (core/vpl_bits.py); only those bits come back;
3. the CPU traces those pairs' shadow rays (cpu/raytrace.py occluded_between, its worker
   processes; a call once JOB_RAYS are gathered) on a thread of its own, while the GPU goes on
   with the next batches' masks;
4. as each batch's visibility comes back it is uploaded as bits and vpl_gather.glsl adds the
   light of the batch's traced pairs (significant pairs × V, the sampled rest's radiance / π
   with and without V), visiting only those: the untraced rest's light is the totals' less the
   significant pairs' (vpl_rest_start.glsl starts it at the totals).
"""
from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ...core.vpl_bits import VPL_BATCH, pairs, visible_words, words_of
from ..gbuffer import GBuffer
from ..programs import ParamBlock, PassProgram
from ..resources import adding_into, cleared_targets, read_texture, texture
from . import VPL_LIBRARIES as LIBRARIES, VPL_SHADING

# Shadow rays one call of the tracer takes at least (the batches' pairs gathered until then):
# small calls spend more on handing rays to the workers than on tracing them.
JOB_RAYS = 65536
VPL_MASK = PassProgram("vpl_mask.glsl", LIBRARIES, ("out_significant", "out_sampled"),
                       ParamBlock("VPLMaskParams", VPL_SHADING + (("threshold", "float"), ("rest_scale", "float"),
                                                               ("origin", "ivec4"), ("brute_force", "int"))))
GATHER_SUMS = ("out_traced_diffuse", "out_traced_glossy", "out_rest_diffuse", "out_rest_glossy",
               "out_sampled_seen", "out_sampled")
VPL_GATHER = PassProgram("vpl_gather.glsl", LIBRARIES, GATHER_SUMS,
                         ParamBlock("VPLGatherParams", tuple(f for f in VPL_SHADING if f[0] != "count")
                                    + (("rest_scale", "float"),)))   # its bits say which VPLs
VPL_REST_START = PassProgram("vpl_rest_start.glsl", (), GATHER_SUMS)


class Clock:
    """Seconds spent inside its `with` blocks."""

    def __init__(self):
        self.seconds = 0.0

    def __enter__(self):
        self._t = time.perf_counter()

    def __exit__(self, *exc):
        self.seconds += time.perf_counter() - self._t


def _words(tex, w: int, h: int) -> np.ndarray:
    """(P, VPL_BATCH_WORDS) uint32 words of a mask target (core/vpl_bits.py words_of)."""
    return words_of(read_texture(tex, w, h))


def triaged(renderer, vp, points: GBuffer, textures, shading, totals, visibility, stats, on_gpu,
             blocks=(0, 0)):
    """Steps 2–4 of the VPL pass (gpu/passes/vpl.py): the six gather sums, None if cancelled (totals: unoccluded's). The GPU's work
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
        sums, sums_fb = cleared_targets(w, h, 6)
        with sums_fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            programs.draw(VPL_REST_START, {"vpl_sum0": totals[0], "vpl_sum1": totals[1]})
        mask_tex, mask_fb = cleared_targets(w, h, 2)
    first_row = vp.first_rows(w, h, blocks)
    tracer = vp.tracer
    tracer.start()            # the worker processes fork from this thread, not the tracing one
    cancelled = threading.Event()
    on_cpu = Clock()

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
                pixel, j = pairs(significant | sampled, count)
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
        visible = visible_words(pixel, j, ~blocked[start:start + len(pixel)], h * w)
        start += len(pixel)
        gather(first, significant, sampled, visible)
    return True

"""A capture's glossy clusters on the GPU (cluster_build.glsl; twin: core/clusters.py).

The regions come from the CPU: a uniform clustering's are fixed by the face size, an adaptive
one's are a median cut of the capture's light, read back once. The GPU sums each region's texels
into four K × 1 tables the cluster pass (passes/clusters.py) reads.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import clusters as clustermath
from ..core.quality import CLUSTERINGS
from .programs import ParamBlock, PassProgram
from .resources import read_texture, texture

CLUSTER_BUILD = PassProgram("cluster_build.glsl", (), ("out_direction", "out_radiance", "out_area", "out_sky"),
                            ParamBlock("ClusterBuildParams", (("face_size", "int"),)))
MAX_CLUSTERS = 4096     # one row of the tables
# The most texels a region may have for the GPU to sum it: Mesa's llvmpipe stops a loop nest
# after about 65 000 iterations, silently. Larger regions (a few clusters on a large map) are
# summed on the CPU by the numpy twin instead.
MAX_REGION_TEXELS = 16384


@dataclass
class GPUClusters:
    direction: object      # (K × 1) RGBA32F: mean direction, solid angle (0: a region of sky)
    radiance: object       # mean radiance, root-mean-square distance
    area: object           # vector area, 0
    sky: object            # the region's sky: mean direction, solid angle (0: none)
    count: int             # K, regions of sky included
    origin: np.ndarray
    clustering: str

    def textures(self) -> dict:
        return {"cluster_direction": self.direction, "cluster_radiance": self.radiance,
                "cluster_area": self.area, "cluster_sky": self.sky}

    def numpy(self) -> clustermath.Clusters:
        """The clusters read back, regions of sky left out (as core/clusters.py gives them)."""
        d, r, a, s = (read_texture(t, self.count, 1)[0].astype(np.float64)
                      for t in (self.direction, self.radiance, self.area, self.sky))
        keep, sky = d[:, 3] > 0.0, s[:, 3] > 0.0
        return clustermath.Clusters(np.asarray(self.origin, np.float64), d[keep, :3], r[keep, 3],
                                    r[keep, :3], d[keep, 3], a[keep, :3], s[sky, :3], s[sky, 3])


def region_rows(regions, size: int) -> np.ndarray:
    """(K, 4) float32 rows of the region table: first atlas column, first row, width, height."""
    return np.array([(f * size + c0, r0, c1 - c0, r1 - r0) for f, r0, r1, c0, c1 in regions],
                    np.float32).reshape(-1, 4)


def build(programs, capture, clustering: str, count: int) -> GPUClusters:
    """The clusters of a GPUCapture: `count` of them by `clustering` (core/clusters.regions)."""
    import gpu
    if clustering == "uniform":
        regions = clustermath.uniform_regions(capture.size, clustermath.uniform_side(count))
    elif clustering == "adaptive":
        regions = clustermath.median_cut_regions(capture.numpy(), count)
    else:
        raise ValueError(f"unknown clustering {clustering!r}; choose one of {', '.join(CLUSTERINGS)}")
    k = len(regions)
    if k > MAX_CLUSTERS:
        raise ValueError(f"{k} clusters are more than the {MAX_CLUSTERS} a capture can hold")
    rows = region_rows(regions, capture.size)
    if float((rows[:, 2] * rows[:, 3]).max(initial=0.0)) > MAX_REGION_TEXELS:
        return _from_numpy(clustermath.clusters_of_regions(capture.numpy(), regions), regions, capture, clustering)
    table = texture(rows[None, :, :])
    out = [gpu.types.GPUTexture((k, 1), format='RGBA32F') for _ in range(4)]
    fb = gpu.types.GPUFrameBuffer(color_slots=tuple(out))
    with fb.bind():
        gpu.state.viewport_set(0, 0, k, 1)
        programs.draw(CLUSTER_BUILD, {"cube_map": capture.texture, "capture_ids": capture.ids_texture,
                                      "cluster_regions": table}, {"face_size": capture.size})
    return GPUClusters(*out, k, np.asarray(capture.origin, np.float64), clustering)


def _from_numpy(c: clustermath.Clusters, regions, capture, clustering: str) -> GPUClusters:
    """GPU tables of clusters summed on the CPU: one row a cluster, then one a region's sky
    (rows of nothing where there are fewer; the pass reads each row's surface and sky)."""
    k = max(c.count, len(c.sky_solid_angle), 1)
    direction, radiance, area, sky = (np.zeros((1, k, 4), np.float32) for _ in range(4))
    direction[0, :c.count, :3], direction[0, :c.count, 3] = c.direction, c.solid_angle
    radiance[0, :c.count, :3], radiance[0, :c.count, 3] = c.radiance, c.distance
    area[0, :c.count, :3] = c.vector_area
    j = len(c.sky_solid_angle)
    sky[0, :j, :3], sky[0, :j, 3] = c.sky_direction, c.sky_solid_angle
    return GPUClusters(texture(direction), texture(radiance), texture(area), texture(sky), k,
                       np.asarray(capture.origin, np.float64), clustering)

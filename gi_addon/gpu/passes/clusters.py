"""Glossy and diffuse light from the captures' clusters (clusters.glsl; twin: core/clusters.py):
per captured object that has clusters, its lobes rougher than the mirror share add their GGX
integrated over each cluster's localized cap to Glossy Indirect, and (Quality.cluster_diffuse)
its diffuse lobe the caps' irradiance to Diffuse Indirect (unless the frame has VPLs, whose light,
shadowed, is then its Diffuse Indirect)."""
from __future__ import annotations

from ..programs import ParamBlock, PassProgram
from . import MATERIAL_LIBRARIES

LIBRARIES = MATERIAL_LIBRARIES + ("lights.glsl", "caps.glsl", "objects.glsl", "cluster_common.glsl")
CLUSTERS = PassProgram(
    "clusters.glsl", LIBRARIES, ("out_lobe0", "out_lobe1", "out_lobe2", "out_diffuse"),
    ParamBlock("ClusterParams", (("origin", "vec4"), ("object", "int"), ("first", "int"), ("last", "int"),
                                 ("diffuse", "int"), ("options", "ivec4"))))
CLUSTER_RESOLVE = PassProgram(
    "cluster_resolve.glsl", LIBRARIES, ("out_glossy", "out_diffuse"),
    ParamBlock("ClusterResolveParams", (("object", "int"), ("normalized", "int"))))
# Clusters a draw: Mesa's llvmpipe stops a loop nest after about 65 000 iterations (a cluster
# costs about 150 with two lobes), silently.
CLUSTERS_PER_DRAW = 32


def options(quality) -> tuple[int, int, int, int]:
    """(solid-angle form: 0 point, 1 disc; localized; oriented; point integration)."""
    return (int(quality.cluster_solid_angle == "disc"), int(quality.cluster_localized),
            int(quality.cluster_oriented), int(quality.cluster_integration == "point"))


def run(renderer, buffers, captures: dict):
    res, programs, q = renderer.resources, renderer.programs, renderer.quality
    with_clusters = {obj: c for obj, c in captures.items() if c.clusters is not None}
    if not with_clusters:
        return
    textures = {**res.textures(), **buffers.gbuffer.textures}
    for obj, capture in with_clusters.items():
        cl = capture.clusters
        with buffers.cluster_sums():
            for first in range(0, cl.count, CLUSTERS_PER_DRAW):
                for _ in buffers.over(obj):
                    programs.draw(CLUSTERS, {**textures, **cl.textures()}, {
                        "origin": (*cl.origin, 0.0), "object": obj, "first": first,
                        "last": min(first + CLUSTERS_PER_DRAW, cl.count),
                        "diffuse": int(q.cluster_diffuse and renderer.vpls is None), "options": options(q)})
        sums = {f"shaded_{n}": buffers.textures[n] for n in ("cluster_lobe0", "cluster_lobe1", "cluster_lobe2", "cluster_diffuse")}
        with buffers.cluster_light():
            for _ in buffers.over(obj):
                programs.draw(CLUSTER_RESOLVE, {**textures, **sums},
                              {"object": obj, "normalized": int(q.cluster_normalized)})

"""Every approximation as a knob, in one description; presets are named points on it.

The benchmark measures time and error for each knob; the render settings (properties.py) and the
CLI's --preset choose a preset and may override single knobs.
"""
from __future__ import annotations

from dataclasses import dataclass, replace, asdict

from .vpl import VPL_CAPTURE_VISIBILITY, VPL_REST, VPL_SAMPLING, VPL_VISIBILITY

FRESNEL_MODELS = ('exact', 'schlick', 'lazanyi', 'lazanyi_compensated', 'fitted')
REFLECTION_METHODS = ('classic', 'parallax', 'iteration', 'linear_secant')  # core/reflections.py
# How lobes rougher than the mirror roughness see their surroundings: 'world' only the world (no
# capture for them); 'clusters' method III (core/clusters.py); and the comparisons, which read
# the same capture: 'prefiltered' (the capture filtered for the lobe and looked up as if
# infinitely far), 'parallax' (the same, its direction corrected against a proxy box),
# 'monte_carlo' (many GGX samples a pixel, each found in the full capture by the mirror search).
GLOSSY_METHODS = ('world', 'clusters', 'prefiltered', 'parallax', 'monte_carlo')
CLUSTERINGS = ('uniform', 'adaptive')          # core/clusters.py
CLUSTER_SOLID_ANGLES = ('point', 'disc')
CLUSTER_INTEGRATIONS = ('lobe', 'point')       # core/brdf.py ggx_cap_integral


@dataclass(frozen=True)
class Quality:
    supersampling: int = 3          # ss × ss shading samples per pixel, filtered like Cycles
    shadow_resolution: int = 512    # texels per side of each shadow map face
    light_samples: int = 16         # shadow sample points on each area or sized light
    sun_samples: int = 4            # shadow directions across a sun's disc
    world_samples: int = 64         # shadow directions towards the world
    shadows: bool = True
    shadow_cascades: int = 3        # a sun's orthographic maps fitted to what the camera sees
    world_cascades: int = 2         # the same for each of the world's directions
    fit_shadow_range: bool = True   # lights' cube maps reach what the camera sees, not the scene
    fresnel_model: str = 'exact'    # how conductors' Fresnel is evaluated (core/fresnel.py)
    # Mirrors (core/reflections.py): distance cube maps of objects with sharp reflective lobes.
    reflection_bounces: int = 2     # capture rounds; 0: mirrors reflect only the world
    cube_resolution: int = 128      # texels per side of a capture face
    cube_resolution_from_screen: bool = False  # smaller captures for objects small on screen
    reflection_method: str = 'linear_secant'
    search_steps: int = 24          # iteration steps, or MAX linear steps (MIN = ⌈MAX/3⌉)
    secant_steps: int = 4           # secant steps after the linear search brackets the hit
    mirror_roughness: float = 0.1   # lobes up to this roughness reflect the capture
    # What captures shade with: a face seen only in a mirror needs fewer shadow samples than the
    # camera's view (0: the camera's).
    capture_light_samples: int = 9  # shadow samples per area or sized light, at most
    capture_world_samples: int = 32  # world shadow directions, at most
    capture_shadow_resolution: int = 256  # texels a side of their shadow maps, at most
    world_samples_by_share: bool = True  # world shadow directions scaled by the world's share
    glossy_world_occlusion: bool = True  # the world's glossy light occluded around the reflection
    # Rough glossy lobes (method III): the capture's clusters as localized area lights.
    glossy_method: str = 'clusters'
    clusters: int = 96              # K a capture: 6·m² for uniform (m × m a face), any for adaptive
    clustering: str = 'uniform'
    cluster_solid_angle: str = 'disc'  # the localized solid angle's form (core/clusters.py)
    cluster_localized: bool = True  # False: the clusters as infinitely far, seen from o
    cluster_oriented: bool = True   # the clusters' surfaces seen at their angle (not facing x)
    cluster_normalized: bool = True  # caps rescaled to hold the lobe's albedo (no gaps, no overlaps)
    clusters_from_roughness: bool = True  # more clusters for narrow lobes (core/planner.py cluster_count)
    cluster_integration: str = 'lobe'  # the lobe integrated over each cluster, or point-sampled
    cluster_diffuse: bool = True    # captured objects' diffuse lobes take the clusters' light too
    glossy_cube_resolution: int = 64  # face size of a capture made for glossy lobes only
    glossy_blend_roughness: float = 0.3  # the mirror search hands over to the clusters up to here
    monte_carlo_samples: int = 256  # GGX samples a pixel and lobe of the 'monte_carlo' reference
    # Indirect light (method IV): virtual point lights left by light paths (cpu/vpl.py).
    indirect_light: bool = True
    vpl_count: int = 2304           # VPLs at least (whole light paths)
    vpl_bounces: int = 0            # surfaces a light path meets at most (1: one bounce; 0: as
                                    # the scene's Light Paths allow, Scene.diffuse_bounces)
    vpl_seed: int = 0
    vpl_sampling: str = 'halton'    # where light paths start (core/vpl.py VPL_SAMPLING)
    vpl_glossy_roughness: float = 0.3  # VPLs carry glossy lobes at least this rough
    vpl_glossy_widen: float = 0.6   # and re-emit them at least this rough (no spikes)
    vpl_clamp: float = 0.1          # d_c, × the scene's bounding radius (core/vpl.py)
    vpl_visibility: str = 'triage'  # core/vpl.py VPL_VISIBILITY
    vpl_threshold: float = 0.05     # a pair's share of its point's total that gets a shadow ray
    vpl_rest: str = 'estimated'     # the rest: added with the sampled rest's visibility, or dropped
    vpl_rest_rate: float = 0.05      # the rest traced to estimate its visibility: a pair of a point's
                                    # mean potential at this rate, others in proportion (core/vpl.py)
    vpl_rest_radius: int = 3        # points around a point whose sampled rest it shares
    vpl_stride: int = 0             # points the VPL light is computed at: one per stride² samples
                                    # (0: one a pixel, the supersampling)
    vpl_interleave: int = 6         # k: each point of a k × k block sees 1/k² of the VPLs, then a
                                    # filter over the block gives each all (core/vpl.py interleaved)
    vpl_compensation: int = 1       # rounds of screen-space bias compensation: the light the clamp
                                    # removed, given back from the points the camera sees (0: off)
    vpl_capture_visibility: str = 'triage'  # what captures' texels see of the VPLs
    vpl_shadow_resolution: int = 32  # a VPL's cube shadow map face ('shadow_maps' comparison)
    vpl_capture_count: int = 256    # VPLs captures shade with at most (whole paths, every m-th)
    vpl_capture_stride: int = 2     # their points: one per stride² texels

    def __post_init__(self):
        if self.fresnel_model not in FRESNEL_MODELS:
            raise ValueError(f"unknown Fresnel model {self.fresnel_model!r}; "
                             f"choose one of {', '.join(FRESNEL_MODELS)}")
        for name, allowed in (('reflection_method', REFLECTION_METHODS),
                              ('glossy_method', GLOSSY_METHODS), ('clustering', CLUSTERINGS),
                              ('cluster_solid_angle', CLUSTER_SOLID_ANGLES),
                              ('cluster_integration', CLUSTER_INTEGRATIONS),
                              ('vpl_visibility', VPL_VISIBILITY), ('vpl_rest', VPL_REST),
                              ('vpl_sampling', VPL_SAMPLING),
                              ('vpl_capture_visibility', VPL_CAPTURE_VISIBILITY)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"unknown {name.replace('_', ' ')} {getattr(self, name)!r}; "
                                 f"choose one of {', '.join(allowed)}")
        if not 1 <= self.vpl_interleave <= 8:
            # k² has prime factors 2, 3, 5, 7 only: the light paths' Halton bases are coprime with it.
            raise ValueError(f"quality setting vpl_interleave must lie in 1..8, not {self.vpl_interleave}")
        if not 0 <= self.vpl_compensation <= 4:
            raise ValueError(f"quality setting vpl_compensation must lie in 0..4, not {self.vpl_compensation}")
        if not 0.0 <= self.vpl_rest_rate <= 1.0:
            raise ValueError(f"quality setting vpl_rest_rate must lie in [0, 1], not {self.vpl_rest_rate}")
        if self.clustering == 'uniform':
            m = round((self.clusters / 6) ** 0.5)
            if m < 1 or 6 * m * m != self.clusters:
                raise ValueError(f"a uniform clustering has 6·m² clusters (6, 24, 96, 384, 1536), "
                                 f"not {self.clusters}")
        for name in ('supersampling', 'shadow_resolution', 'light_samples', 'sun_samples',
                     'world_samples', 'cube_resolution', 'clusters', 'glossy_cube_resolution',
                     'monte_carlo_samples', 'vpl_count', 'vpl_capture_count',
                     'vpl_shadow_resolution',
                     'vpl_capture_stride'):
            if getattr(self, name) < 1:
                raise ValueError(f"quality setting {name} must be at least 1")
        for name in ('reflection_bounces', 'search_steps', 'secant_steps', 'mirror_roughness',
                     'capture_light_samples', 'capture_world_samples', 'capture_shadow_resolution',
                     'shadow_cascades', 'world_cascades', 'glossy_blend_roughness', 'vpl_clamp',
                     'vpl_glossy_roughness', 'vpl_glossy_widen',
                     'vpl_threshold', 'vpl_stride', 'vpl_rest_radius', 'vpl_bounces'):
            if not getattr(self, name) >= 0:
                raise ValueError(f"quality setting {name} must not be negative")

    def with_(self, **changes) -> 'Quality':
        return replace(self, **changes)

    def as_dict(self) -> dict:
        return asdict(self)


PRESETS = {
    'preview': Quality(supersampling=1, shadow_resolution=256, light_samples=4, sun_samples=1,
                       shadow_cascades=2, world_cascades=1,
                       world_samples=16, reflection_bounces=1, cube_resolution=64,
                       search_steps=12, secant_steps=2, capture_light_samples=4,
                       capture_world_samples=8, capture_shadow_resolution=128,
                       clusters=24, glossy_cube_resolution=32, vpl_count=256, vpl_interleave=4),
    'default': Quality(),
    'high': Quality(supersampling=4, shadow_resolution=1024, light_samples=36, sun_samples=9,
                    world_samples=144, world_cascades=1, shadow_cascades=4,
                    reflection_bounces=3, cube_resolution=256,
                    search_steps=36, secant_steps=6, capture_light_samples=16,
                    capture_world_samples=64, capture_shadow_resolution=512,
                    clusters=384, glossy_cube_resolution=128, vpl_count=9216),
}


def preset(name: str) -> Quality:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown quality preset {name!r}; choose one of {', '.join(PRESETS)}") from None

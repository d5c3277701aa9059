"""Settings stored in .blend files: the render quality on the scene, reference points on objects."""
from __future__ import annotations

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty)

from .core import quality as q

_PRESET_ITEMS = [(name.upper(), name.title(), f"The '{name}' point of the quality description")
                 for name in q.PRESETS] + [('CUSTOM', "Custom", "Use the settings below")]
_FRESNEL_ITEMS = [
    ('exact', "Exact", "Unpolarised conductor Fresnel from n + ik"),
    ('schlick', "Schlick", "Schlick's approximation from the normal-incidence reflectance"),
    ('lazanyi', "Lazányi", "Schlick rescaled for metals (Lazányi & Szirmay-Kalos 2005)"),
    ('lazanyi_compensated', "Lazányi compensated", "With its error-compensation term (α = 6)"),
    ('fitted', "Fitted", "Our per-material minimax fit"),
]

_REFLECTION_ITEMS = [
    ('classic', "Classic", "Environment mapping: the surroundings infinitely far away"),
    ('parallax', "Parallax", "One step with the stored distance (exact for a wall facing the ray)"),
    ('iteration', "Iteration", "Szirmay-Kalos et al. 2005: iterate on the stored distance, then secant steps"),
    ('linear_secant', "Linear + Secant", "Linear search until the ray crosses the stored surface, then secant steps"),
]


_GLOSSY_ITEMS = [
    ('clusters', "Clusters", "Localized clusters of the object's cube map as small area lights (method III)"),
    ('world', "World Only", "Rough lobes see only the world (no cube map for them)"),
    ('prefiltered', "Prefiltered", "The cube map filtered for the lobe, as if infinitely far (classic probes)"),
    ('parallax', "Parallax Box", "The filtered cube map, its direction corrected against the room's box"),
    ('monte_carlo', "Monte Carlo", "Reference: many lobe samples a pixel, each found in the cube map (slow)"),
]
_CLUSTERING_ITEMS = [
    ('uniform', "Uniform", "m × m clusters a cube face"),
    ('adaptive', "Adaptive", "Median cut of the cube map's light (more clusters where it is bright)"),
]
_SOLID_ANGLE_ITEMS = [
    ('disc', "Disc", "Solid angle of a disc facing the point: bounded however close"),
    ('point', "Point", "Solid angle × distance² / distance from the point²"),
]
_INTEGRATION_ITEMS = [
    ('lobe', "Lobe", "The lobe integrated over each cluster's disc"),
    ('point', "Point", "The lobe sampled at each cluster's centre"),
]
_VPL_VISIBILITY_ITEMS = [
    ('triage', "Triage", "Shadow rays on the CPU only for the pairs that matter (and a sample of the rest)"),
    ('brute_force', "Brute Force", "A shadow ray for every VPL and point (the reference; slow)"),
    ('unshadowed', "Unshadowed", "No shadows: the GPU's sum alone (light leaks through walls)"),
    ('shadow_maps', "Shadow Maps", "A low-resolution cube shadow map a VPL, on the GPU (instant radiosity as usually done)"),
]
_VPL_REST_ITEMS = [
    ('estimated', "Estimated", "The pairs without a shadow ray are added with the visibility of a traced sample of them"),
    ('dropped', "Dropped", "The pairs without a shadow ray are left out"),
]
_VPL_SAMPLING_ITEMS = [
    ('random', "Random", "Light paths start at random points on the lights"),
    ('halton', "Halton", "Light paths start at each light's scrambled Halton points: the first bounce's light varies less with the seed"),
]
_VPL_CAPTURE_ITEMS = [
    ('triage', "Triage", "Cube maps see the VPLs' light with shadow rays, as the camera does"),
    ('unshadowed', "Unshadowed", "Cube maps see the VPLs' light without shadows"),
    ('none', "None", "Cube maps see no indirect light"),
]


class GIAddonSceneSettings(bpy.types.PropertyGroup):
    preset: EnumProperty(name="Quality", items=_PRESET_ITEMS, default='DEFAULT',
                         description="Named quality preset; Custom uses the settings below")
    supersampling: IntProperty(name="Supersampling", default=q.Quality.supersampling, min=1, max=8,
                               description="Shading samples per pixel along each axis")
    shadow_resolution: IntProperty(name="Shadow Resolution", default=q.Quality.shadow_resolution,
                                   min=16, max=4096, description="Texels per side of a shadow map face")
    light_samples: IntProperty(name="Light Samples", default=q.Quality.light_samples, min=1, max=256,
                               description="Shadow sample points on each area or sized light")
    sun_samples: IntProperty(name="Sun Samples", default=q.Quality.sun_samples, min=1, max=64)
    world_samples: IntProperty(name="World Samples", default=q.Quality.world_samples, min=1, max=1024,
                               description="Shadow directions towards the world")
    shadows: BoolProperty(name="Shadows", default=True)
    fresnel_model: EnumProperty(name="Metal Fresnel", items=_FRESNEL_ITEMS, default='exact',
                                description="How the reflectance of conductors is evaluated")
    reflection_method: EnumProperty(name="Mirror Search", items=_REFLECTION_ITEMS,
                                    default=q.Quality.reflection_method,
                                    description="How mirrors find what their reflection rays hit in the distance cube maps")
    reflection_bounces: IntProperty(name="Mirror Bounces", default=q.Quality.reflection_bounces, min=0, max=8,
                                    description="Capture rounds: mirrors see each other this many times; 0 reflects only the world")
    cube_resolution: IntProperty(name="Cube Resolution", default=q.Quality.cube_resolution, min=8, max=2048,
                                 description="Texels per side of each mirror's cube-map face")
    cube_resolution_from_screen: BoolProperty(
        name="Size from Screen", default=q.Quality.cube_resolution_from_screen,
        description="Smaller cube maps for mirrors small on screen (at most Cube Resolution)")
    search_steps: IntProperty(name="Search Steps", default=q.Quality.search_steps, min=0, max=256,
                              description="Iteration steps, or the most linear steps (the fewest are a third)")
    secant_steps: IntProperty(name="Secant Steps", default=q.Quality.secant_steps, min=0, max=64,
                              description="Secant steps once the linear search has bracketed the hit")
    mirror_roughness: FloatProperty(name="Mirror Roughness", default=q.Quality.mirror_roughness,
                                    min=0.0, max=1.0,
                                    description="Lobes up to this roughness reflect their object's cube map")
    glossy_method: EnumProperty(name="Glossy Method", items=_GLOSSY_ITEMS, default=q.Quality.glossy_method,
                                description="How lobes rougher than Mirror Roughness see their surroundings")
    clusters: IntProperty(name="Clusters", default=q.Quality.clusters, min=1, max=4096,
                          description="Clusters a cube map (6, 24, 96, 384 or 1536 for Uniform)")
    clustering: EnumProperty(name="Clustering", items=_CLUSTERING_ITEMS, default=q.Quality.clustering)
    cluster_solid_angle: EnumProperty(name="Solid Angle", items=_SOLID_ANGLE_ITEMS,
                                      default=q.Quality.cluster_solid_angle,
                                      description="How a cluster's solid angle is localized to the shaded point")
    cluster_localized: BoolProperty(name="Localized", default=q.Quality.cluster_localized,
                                    description="Clusters at their stored distances (off: infinitely far)")
    cluster_oriented: BoolProperty(name="Oriented", default=q.Quality.cluster_oriented,
                                   description="A cluster's surface seen at its angle, not facing the point")
    clusters_from_roughness: BoolProperty(name="More for Narrow Lobes", default=q.Quality.clusters_from_roughness,
                                          description="Give captures whose lobes are narrow more clusters than the count above, so a cluster spans a few lobe widths")
    cluster_normalized: BoolProperty(name="Normalized", default=q.Quality.cluster_normalized,
                                     description="Rescale the clusters' light so that overlapping caps or gaps between them neither add nor lose light")
    cluster_integration: EnumProperty(name="Integration", items=_INTEGRATION_ITEMS,
                                      default=q.Quality.cluster_integration)
    cluster_diffuse: BoolProperty(name="Diffuse from Clusters", default=q.Quality.cluster_diffuse,
                                  description="Captured objects' diffuse lobes take the clusters' light too")
    glossy_cube_resolution: IntProperty(name="Glossy Cube Resolution", default=q.Quality.glossy_cube_resolution,
                                        min=8, max=2048,
                                        description="Texels per side of a cube-map face made for glossy lobes only")
    glossy_blend_roughness: FloatProperty(name="Blend Roughness", default=q.Quality.glossy_blend_roughness,
                                          min=0.0, max=1.0,
                                          description="From Mirror Roughness up to this, the mirror search hands over to the clusters")
    indirect_light: BoolProperty(name="Indirect Light", default=q.Quality.indirect_light,
                                 description="Light that surfaces reflect onto others, from virtual point lights (method IV)")
    vpl_count: IntProperty(name="VPLs", default=q.Quality.vpl_count, min=1, max=1_000_000,
                           description="Virtual point lights left by the light paths, at least")
    vpl_bounces: IntProperty(name="Light Bounces", default=q.Quality.vpl_bounces, min=0, max=32,
                             description="Surfaces a light path meets at most (0: as many as the scene's Light Paths allow diffuse bounces)")
    vpl_seed: IntProperty(name="Seed", default=q.Quality.vpl_seed, min=0,
                          description="Seed of the light paths")
    vpl_sampling: EnumProperty(name="Light Path Starts", items=_VPL_SAMPLING_ITEMS, default=q.Quality.vpl_sampling,
                               description="Where the light paths start on the lights")
    vpl_visibility: EnumProperty(name="Indirect Shadows", items=_VPL_VISIBILITY_ITEMS,
                                 default=q.Quality.vpl_visibility,
                                 description="How the VPLs' light is shadowed")
    vpl_threshold: FloatProperty(name="Shadow Threshold", default=q.Quality.vpl_threshold, min=0.0, max=1.0,
                                 description="A VPL whose share of a point's indirect light is above this gets a shadow ray (0: all)")
    vpl_rest: EnumProperty(name="The Rest", items=_VPL_REST_ITEMS, default=q.Quality.vpl_rest)
    vpl_rest_rate: FloatProperty(name="Rest Sampled", default=q.Quality.vpl_rest_rate, min=0.0, max=1.0,
                                 description="Rate at which the other pairs get a shadow ray, to estimate their "
                                             "visibility: a pair of a point's mean potential at this rate, the "
                                             "others in proportion to their potential")
    vpl_rest_radius: IntProperty(name="Rest Radius", default=q.Quality.vpl_rest_radius, min=0, max=8,
                                 description="Points around a point whose sampled shadow rays estimate its other pairs' visibility")
    vpl_clamp: FloatProperty(name="Clamp Distance", default=q.Quality.vpl_clamp, min=0.0, max=10.0,
                             description="Below this distance (× the scene's radius) a VPL's light stops growing: no bright blotches in corners")
    vpl_glossy_roughness: FloatProperty(name="Glossy VPL Roughness", default=q.Quality.vpl_glossy_roughness,
                                        min=0.0, max=10.0,
                                        description="VPLs on lobes at least this rough reflect their light glossily")
    vpl_glossy_widen: FloatProperty(name="Glossy VPL Widening", default=q.Quality.vpl_glossy_widen,
                                    min=0.0, max=1.0,
                                    description="Glossy VPLs re-emit their lobe at least this rough: the same light, spread instead of a bright spot")
    vpl_stride: IntProperty(name="Indirect Stride", default=q.Quality.vpl_stride, min=0, max=16,
                            description="Indirect light computed at one sample of each stride × stride (0: one a pixel)")
    vpl_interleave: IntProperty(name="Interleave", default=q.Quality.vpl_interleave, min=1, max=8,
                                description="Each point of a k × k block shades a different 1/k² of the VPLs, and a filter over the block gives each all of them: k² times the VPLs at the same cost, blurred over k points")
    vpl_compensation: IntProperty(name="Bias Compensation", default=q.Quality.vpl_compensation, min=0, max=4,
                                  description="Rounds of giving back, from what the camera sees, the light the clamp distance takes from corners and contacts (0: off)")
    vpl_capture_visibility: EnumProperty(name="In Cube Maps", items=_VPL_CAPTURE_ITEMS,
                                         default=q.Quality.vpl_capture_visibility,
                                         description="What mirrors and rough metals see of the indirect light")
    vpl_shadow_resolution: IntProperty(name="VPL Shadow Resolution", default=q.Quality.vpl_shadow_resolution,
                                       min=4, max=1024, description="Texels a side of a VPL's cube shadow map face (Shadow Maps)")
    vpl_capture_count: IntProperty(name="Cube Map VPLs", default=q.Quality.vpl_capture_count, min=1, max=1_000_000,
                                   description="VPLs cube maps shade with, at most (every few light paths)")
    vpl_capture_stride: IntProperty(name="Cube Map Stride", default=q.Quality.vpl_capture_stride, min=1, max=16,
                                    description="Indirect light in cube maps computed at one texel of each stride × stride")

    def quality(self) -> q.Quality:
        """The preset, or the settings below for Custom; Fresnel, mirror search, glossy method,
        Indirect Light and its shadows apply to all."""
        if self.preset != 'CUSTOM':
            return q.preset(self.preset.lower()).with_(fresnel_model=self.fresnel_model,
                                                       reflection_method=self.reflection_method,
                                                       glossy_method=self.glossy_method,
                                                       indirect_light=self.indirect_light,
                                                       vpl_visibility=self.vpl_visibility)
        return q.Quality(supersampling=self.supersampling, shadow_resolution=self.shadow_resolution,
                         light_samples=self.light_samples, sun_samples=self.sun_samples,
                         world_samples=self.world_samples, shadows=self.shadows,
                         fresnel_model=self.fresnel_model,
                         reflection_bounces=self.reflection_bounces,
                         cube_resolution=self.cube_resolution,
                         cube_resolution_from_screen=self.cube_resolution_from_screen,
                         reflection_method=self.reflection_method,
                         search_steps=self.search_steps, secant_steps=self.secant_steps,
                         mirror_roughness=self.mirror_roughness, glossy_method=self.glossy_method,
                         clusters=self.clusters, clustering=self.clustering,
                         cluster_solid_angle=self.cluster_solid_angle,
                         cluster_localized=self.cluster_localized,
                         cluster_oriented=self.cluster_oriented,
                         cluster_normalized=self.cluster_normalized,
                         clusters_from_roughness=self.clusters_from_roughness,
                         cluster_integration=self.cluster_integration,
                         cluster_diffuse=self.cluster_diffuse,
                         glossy_cube_resolution=self.glossy_cube_resolution,
                         glossy_blend_roughness=self.glossy_blend_roughness,
                         indirect_light=self.indirect_light, vpl_count=self.vpl_count,
                         vpl_bounces=self.vpl_bounces, vpl_seed=self.vpl_seed,
                         vpl_sampling=self.vpl_sampling,
                         vpl_visibility=self.vpl_visibility, vpl_threshold=self.vpl_threshold,
                         vpl_rest=self.vpl_rest, vpl_rest_rate=self.vpl_rest_rate,
                         vpl_rest_radius=self.vpl_rest_radius,
                         vpl_clamp=self.vpl_clamp, vpl_glossy_roughness=self.vpl_glossy_roughness,
                         vpl_glossy_widen=self.vpl_glossy_widen,
                         vpl_stride=self.vpl_stride, vpl_interleave=self.vpl_interleave,
                         vpl_compensation=self.vpl_compensation,
                         vpl_capture_visibility=self.vpl_capture_visibility,
                         vpl_capture_count=self.vpl_capture_count, vpl_capture_stride=self.vpl_capture_stride,
                         vpl_shadow_resolution=self.vpl_shadow_resolution)


class GIAddonObjectSettings(bpy.types.PropertyGroup):
    use_reference_point: BoolProperty(
        name="Custom Reference Point", default=False,
        description="Capture this object's cube map from the point below instead of its bounding-box centre")
    reference_point: FloatVectorProperty(name="Reference Point", subtype='XYZ', size=3,
                                         description="Cube-map centre in object space")


classes = (GIAddonSceneSettings, GIAddonObjectSettings)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Scene.gi_addon = PointerProperty(type=GIAddonSceneSettings)
    bpy.types.Object.gi_addon = PointerProperty(type=GIAddonObjectSettings)


def unregister():
    del bpy.types.Object.gi_addon
    del bpy.types.Scene.gi_addon
    _unregister_classes()

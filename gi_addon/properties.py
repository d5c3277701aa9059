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

    def quality(self) -> q.Quality:
        """The preset, or the settings below for Custom; Fresnel and mirror search apply to all."""
        if self.preset != 'CUSTOM':
            return q.preset(self.preset.lower()).with_(fresnel_model=self.fresnel_model,
                                                       reflection_method=self.reflection_method)
        return q.Quality(supersampling=self.supersampling, shadow_resolution=self.shadow_resolution,
                         light_samples=self.light_samples, sun_samples=self.sun_samples,
                         world_samples=self.world_samples, shadows=self.shadows,
                         fresnel_model=self.fresnel_model,
                         reflection_bounces=self.reflection_bounces,
                         cube_resolution=self.cube_resolution,
                         cube_resolution_from_screen=self.cube_resolution_from_screen,
                         reflection_method=self.reflection_method,
                         search_steps=self.search_steps, secant_steps=self.secant_steps,
                         mirror_roughness=self.mirror_roughness)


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

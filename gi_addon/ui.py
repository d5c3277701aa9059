"""Panels: our render settings, and Blender's own panels opened to this engine.

Blender's built-in panels show for engines listed in their COMPAT_ENGINES; we add ours to the
render-output, camera, light, world and material panels (as Cycles does, minus the panels of
features we do not have) and take it out again on unregister.
"""
from __future__ import annotations

import bpy

from .engine import ENGINE_ID

# Panels of other engines or of features we do not read.
_EXCLUDED_PANELS = {
    "RENDER_PT_eevee_next_sampling", "RENDER_PT_eevee_sampling", "RENDER_PT_freestyle",
    "RENDER_PT_simplify", "RENDER_PT_gpencil", "DATA_PT_lightprobe",
    "EEVEE_MATERIAL_PT_viewport_settings", "EEVEE_MATERIAL_PT_settings",
    "EEVEE_WORLD_PT_volume", "EEVEE_MATERIAL_PT_volume", "EEVEE_MATERIAL_PT_thickness",
    "DATA_PT_EEVEE_light_shadow", "DATA_PT_EEVEE_light_influence",
    "RENDER_PT_eevee_next_clamping", "RENDER_PT_eevee_next_raytracing",
    "RENDER_PT_eevee_next_volumes", "RENDER_PT_eevee_next_motion_blur",
    "RENDER_PT_eevee_next_depth_of_field", "RENDER_PT_eevee_next_film",
    "RENDER_PT_eevee_next_shadows", "RENDER_PT_eevee_next_indirect_lighting",
    "RENDER_PT_eevee_next_horizon_scan", "RENDER_PT_eevee_next_performance",
}
_EEVEE_PANELS = ("EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface",
                 "EEVEE_WORLD_PT_surface", "EEVEE_WORLD_PT_settings",
                 "DATA_PT_EEVEE_light", "DATA_PT_EEVEE_light_distance")


def _compat_panels():
    for panel in bpy.types.Panel.__subclasses__():
        compat = getattr(panel, "COMPAT_ENGINES", None)
        if compat is None or panel.__name__ in _EXCLUDED_PANELS:
            continue
        if 'BLENDER_RENDER' in compat or panel.__name__ in _EEVEE_PANELS:
            yield panel


class _EnginePanel:
    """A Properties-editor panel of ours, shown while Localized GI is the render engine."""
    bl_label = "Localized GI"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class GI_PT_quality(_EnginePanel, bpy.types.Panel):
    bl_context = "render"

    def draw(self, context):
        settings = context.scene.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "preset")
        col = layout.column()
        col.enabled = settings.preset == 'CUSTOM'
        for name in ("supersampling", "shadow_resolution", "light_samples", "sun_samples",
                     "world_samples", "shadows"):
            col.prop(settings, name)
        layout.prop(settings, "fresnel_model")
        layout.prop(settings, "reflection_method")
        col = layout.column(heading="Mirrors")
        col.enabled = settings.preset == 'CUSTOM'
        for name in ("reflection_bounces", "cube_resolution", "cube_resolution_from_screen",
                     "search_steps", "secant_steps", "mirror_roughness"):
            col.prop(settings, name)
        layout.prop(settings, "glossy_method")
        col = layout.column(heading="Glossy")
        col.enabled = settings.preset == 'CUSTOM' and settings.glossy_method != 'world'
        for name in ("glossy_cube_resolution", "glossy_blend_roughness", "clusters", "clustering",
                     "clusters_from_roughness", "cluster_solid_angle", "cluster_localized", "cluster_oriented", "cluster_normalized",
                     "cluster_integration", "cluster_diffuse"):
            col.prop(settings, name)
        layout.prop(settings, "indirect_light")
        layout.prop(settings, "vpl_visibility")
        col = layout.column(heading="Indirect")
        col.enabled = settings.preset == 'CUSTOM' and settings.indirect_light
        for name in ("vpl_count", "vpl_bounces", "vpl_threshold", "vpl_rest", "vpl_rest_rate",
                     "vpl_rest_radius", "vpl_clamp", "vpl_glossy_roughness", "vpl_glossy_widen", "vpl_stride",
                     "vpl_interleave", "vpl_compensation",
                     "vpl_capture_visibility", "vpl_capture_count", "vpl_capture_stride",
                     "vpl_shadow_resolution", "vpl_seed", "vpl_sampling"):
            col.prop(settings, name)


class GI_PT_object(_EnginePanel, bpy.types.Panel):
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.object is not None

    def draw(self, context):
        settings = context.object.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "use_reference_point")
        row = layout.row()
        row.enabled = settings.use_reference_point
        row.prop(settings, "reference_point")


classes = (GI_PT_quality, GI_PT_object)
_added_to: list = []


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    for panel in _compat_panels():
        if ENGINE_ID not in panel.COMPAT_ENGINES:
            panel.COMPAT_ENGINES.add(ENGINE_ID)
            _added_to.append(panel)


def unregister():
    for panel in _added_to:
        panel.COMPAT_ENGINES.discard(ENGINE_ID)
    _added_to.clear()
    _unregister_classes()

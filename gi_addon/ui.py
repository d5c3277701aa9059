"""Panels: our render settings, and Blender's own panels opened to this engine.

Blender's built-in panels show for engines listed in their COMPAT_ENGINES; we add ours to the
render-output, camera, light, world and material panels (as Cycles does, minus the panels of
features we do not have) and take it out again on unregister.
"""
from __future__ import annotations

import bpy

from .core import quality as q
from .engine import ENGINE_ID
from .properties import CUSTOM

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
    bl_context = "render"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class GI_PT_quality(_EnginePanel, bpy.types.Panel):
    """The preset; the knobs are in the sub-panels below, one a group (core/quality.py GROUPS)."""

    def draw(self, context):
        settings = context.scene.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.prop(settings, "preset")
        if settings.preset == CUSTOM:
            for problem in settings_problems(settings):
                layout.label(text=problem, icon='ERROR')
        from . import operators
        layout.operator(operators.GI_OT_compare_cycles.bl_idname, icon='IMAGE_REFERENCE')
        for line in operators.last_comparison:
            layout.label(text=line)


def settings_problems(settings) -> list[str]:
    """What the Custom settings do not allow (a render would refuse them), for the panel."""
    return q.problems({name: getattr(settings, name) for name in q.FIELDS})


def _group_active(settings, group: q.Group) -> bool:
    if group.header is not None and not getattr(settings, group.header):
        return False
    if group.requires is not None:
        name, values = group.requires
        value = getattr(settings, name)
        return bool(value) if values == 'nonzero' else value in values
    return True


class _KnobPanel(_EnginePanel):
    """A sub-panel of one group of knobs: the knobs that apply on top of every preset are always
    editable, the others under Custom only."""
    bl_parent_id = "GI_PT_quality"
    group = None     # its q.Group

    def draw_header(self, context):
        if self.group.header is not None:
            settings = context.scene.gi_addon
            row = self.layout.row()
            row.enabled = self.group.header in q.EVERY_PRESET or settings.preset == CUSTOM
            row.prop(settings, self.group.header, text="")

    def draw(self, context):
        settings = context.scene.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        active = _group_active(settings, self.group)
        for name in q.knobs_of(self.group.id):
            if name == self.group.header:
                continue
            row = layout.row()
            row.enabled = name in q.EVERY_PRESET or settings.preset == CUSTOM
            row.active = active
            row.prop(settings, name)


def _knob_panel(group: q.Group):
    return type(f"GI_PT_quality_{group.id}", (_KnobPanel, bpy.types.Panel),
                {"bl_label": group.label, "bl_context": "render", "group": group,
                 "bl_options": {'DEFAULT_CLOSED'} if group.closed else set()})


KNOB_PANELS = tuple(_knob_panel(group) for group in q.GROUPS)


class GI_PT_viewport(_EnginePanel, bpy.types.Panel):
    """What the viewport's Rendered shading refines up to (core/quality.py Viewport)."""
    bl_parent_id = "GI_PT_quality"
    bl_label = q.VIEWPORT_GROUP.label

    def draw(self, context):
        settings = context.scene.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        for name in q.VIEWPORT_FIELDS:
            layout.prop(settings, name)


class GI_PT_plan(_EnginePanel, bpy.types.Panel):
    """What the last render chose (plan.plan_lines): the time limit's point, each object's cube
    map or why it has none, the lights' shadow maps, the VPLs."""
    bl_parent_id = "GI_PT_quality"
    bl_label = "Last Render's Plan"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        from . import engine
        from .plan import plan_lines
        lines = plan_lines(engine.last_render.get("plan") or {})
        for line in lines or ["Render a frame (F12) to see what it planned"]:
            self.layout.label(text=line)


class GI_PT_object(_EnginePanel, bpy.types.Panel):
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.object is not None

    def draw(self, context):
        from . import engine
        from .plan import object_plan
        settings = context.object.gi_addon
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "use_reference_point")
        row = layout.row()
        row.enabled = settings.use_reference_point
        row.prop(settings, "reference_point")
        planned = object_plan(engine.last_render.get("plan") or {}, context.object.name)
        if planned:
            layout.label(text=f"Last render: {planned}")


classes = (GI_PT_quality, *KNOB_PANELS, GI_PT_viewport, GI_PT_plan, GI_PT_object)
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

"""Operators: set a Metallic BSDF to a measured metal (core/metals.py presets); compare this
scene's render with Cycles' (compare.py)."""
from __future__ import annotations

import bpy
from bpy.props import EnumProperty, IntProperty

from .core import metals

_METAL_ITEMS = [(name, name.title(), f"Measured n + ik of {name} (gi_addon/data/metals)")
                for name in metals.PRESET_NAMES]


def metallic_node(material):
    """The material's active Metallic BSDF node, or its first one, or None."""
    tree = material.node_tree if material is not None else None
    if tree is None:
        return None
    active = tree.nodes.active
    if active is not None and active.bl_idname == "ShaderNodeBsdfMetallic":
        return active
    return next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfMetallic"), None)


class GI_OT_metal_preset(bpy.types.Operator):
    """Set the material's Metallic BSDF to a measured metal (Physical Conductor IOR and Extinction)"""
    bl_idname = "gi_addon.metal_preset"
    bl_label = "Measured Metal"
    bl_options = {'REGISTER', 'UNDO'}

    metal: EnumProperty(name="Metal", items=_METAL_ITEMS, default="gold")

    @classmethod
    def poll(cls, context):
        material = getattr(context, "material", None)
        if metallic_node(material) is None:
            cls.poll_message_set("The active material has no Metallic BSDF node")
            return False
        return True

    def execute(self, context):
        node = metallic_node(context.material)
        n, k = metals.preset(self.metal)
        node.fresnel_type = 'PHYSICAL_CONDUCTOR'
        node.inputs["IOR"].default_value = [float(v) for v in n]
        node.inputs["Extinction"].default_value = [float(v) for v in k]
        self.report({'INFO'}, f"{context.material.name}: {self.metal} n = "
                              f"{', '.join(f'{v:.3f}' for v in n)}, k = {', '.join(f'{v:.3f}' for v in k)}")
        return {'FINISHED'}


class GI_MT_metal_presets(bpy.types.Menu):
    bl_label = "Measured Metals"
    bl_idname = "GI_MT_metal_presets"

    def draw(self, context):
        for name, label, _ in _METAL_ITEMS:
            self.layout.operator(GI_OT_metal_preset.bl_idname, text=label).metal = name


class GI_PT_material_metal(bpy.types.Panel):
    bl_label = "Measured Metal"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "material"
    bl_parent_id = "EEVEE_MATERIAL_PT_surface"
    COMPAT_ENGINES = {"LOCALIZED_GI"}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES and getattr(context, "material", None) is not None

    def draw(self, context):
        self.layout.menu(GI_MT_metal_presets.bl_idname, text="Set Metallic BSDF to")


# The last comparison's summary lines, for the panel (kept in this session, not in the .blend).
last_comparison: list[str] = []


class GI_OT_compare_cycles(bpy.types.Operator):
    """Render the scene with Localized GI and with Cycles at a reduced size and show the error
    pass by pass (relMSE and FLIP), with FLIP's error image in an Image Editor"""
    bl_idname = "gi_addon.compare_cycles"
    bl_label = "Compare with Cycles"

    samples: IntProperty(name="Cycles Samples", description="Samples a pixel of Cycles' render",
                         default=64, min=1, max=1 << 16)
    percent: IntProperty(name="Size", description="Both renders at this share of the render size",
                         default=50, min=1, max=100, subtype='PERCENTAGE')

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        return True

    def execute(self, context):
        from . import compare
        global last_comparison
        try:
            comparison = compare.compare_with_cycles(context.scene, self.samples, self.percent)
        except (RuntimeError, ValueError) as exc:
            self.report({'ERROR'}, f"Compare with Cycles: {exc}")
            return {'CANCELLED'}
        w, h = comparison.size
        last_comparison = [f"Cycles {comparison.samples} spp at {w}×{h}: ours {comparison.seconds['ours']:.1f} s, "
                           f"Cycles {comparison.seconds['cycles']:.1f} s"]
        for name, error in comparison.rel_mse.items():
            f = comparison.flip.get(name)
            last_comparison.append(f"{name}: " + (f"FLIP {f:.3f}, " if f is not None else "") + f"relMSE {error:.3g}")
        if comparison.note:
            last_comparison.append(comparison.note)
        image = compare.error_image(comparison)
        if image is not None:
            for area in (context.screen.areas if context.screen else ()):
                if area.type == 'IMAGE_EDITOR':
                    area.spaces.active.image = image
                    break
        self.report({'INFO'}, comparison.summary())
        return {'FINISHED'}


classes = (GI_OT_metal_preset, GI_MT_metal_presets, GI_PT_material_metal, GI_OT_compare_cycles)

register, unregister = bpy.utils.register_classes_factory(classes)

"""Settings stored in .blend files: the render quality on the scene, reference points on objects.

The scene's properties are made from the knobs' one declaration (core/quality.py): a property a
knob, with its label, description, range and choices. A preset's values are written into them
when it is chosen, so the panel shows what the preset renders with, and Custom starts from the
preset it leaves.
"""
from __future__ import annotations

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty)

from .core import quality as q

CUSTOM = 'CUSTOM'
PRESET_IDS = tuple(name.upper() for name in q.PRESETS) + (CUSTOM,)
_PRESET_ITEMS = [(name.upper(), name.title(), f"The '{name}' point of the quality settings: "
                  "every setting below as this preset has it")
                 for name in q.PRESETS] + [(CUSTOM, "Custom", "The settings below, starting from "
                                                              "the preset chosen before")]
_DEFAULT_PRESET = PRESET_IDS.index(q.DEFAULT_PRESET.upper())


def _property(name: str):
    """The Blender property of one knob (a quality knob or a viewport one)."""
    f = q.FIELDS.get(name) or q.VIEWPORT_FIELDS[name]
    k = f.metadata["knob"]
    common = dict(name=k.label, description=k.description + (
        " (applies on top of every preset)" if k.every_preset else ""))
    default = f.default
    if isinstance(default, bool):
        return BoolProperty(default=default, **common)
    if k.choices:
        return EnumProperty(items=[(c.id, c.label, c.description) for c in k.choices],
                            default=default, **common)
    if isinstance(default, int):
        return IntProperty(default=default, min=int(k.min), max=int(k.max), subtype=k.subtype, **common)
    return FloatProperty(default=default, min=k.min, max=k.max, subtype=k.subtype, **common)


def _preset_get(self) -> int:
    return self.get("preset", _DEFAULT_PRESET)


def _preset_set(self, value: int) -> None:
    """Choosing a preset writes its values into the knobs (but not those that apply on top of
    every preset); choosing Custom keeps them, so Custom starts from the preset it leaves."""
    leaving = PRESET_IDS[_preset_get(self)]
    chosen = PRESET_IDS[value]
    source = chosen if chosen != CUSTOM else leaving
    if source != CUSTOM:
        base = q.preset(source.lower())
        for name in q.FIELDS:
            if name not in q.EVERY_PRESET and getattr(self, name) != getattr(base, name):
                setattr(self, name, getattr(base, name))
    self["preset"] = value


def _quality(self) -> q.Quality:
    """The frame's Quality: the preset with the knobs that apply on top of every preset, or for
    Custom every knob as set."""
    values = {name: getattr(self, name) for name in q.FIELDS}
    if self.preset != CUSTOM:
        base = q.preset(self.preset.lower())
        return q.Quality.from_values({name: values[name] for name in q.EVERY_PRESET}, base)
    return q.Quality.from_values(values)


def _viewport_quality(self) -> q.Quality:
    """The Quality the viewport refines up to (Viewport Quality: a preset with the methods chosen
    here, or these render settings)."""
    return q.viewport_quality(self.viewport_quality, _quality(self))


def _scene_settings_class():
    annotations = {"preset": EnumProperty(
        name="Quality", items=_PRESET_ITEMS, default=q.DEFAULT_PRESET.upper(), get=_preset_get, set=_preset_set,
        description="Named quality preset; Custom uses the settings below, starting from the "
                    "preset chosen before")}
    annotations.update({name: _property(name) for name in (*q.FIELDS, *q.VIEWPORT_FIELDS)})
    return type("GIAddonSceneSettings", (bpy.types.PropertyGroup,),
                {"__annotations__": annotations, "quality": _quality,
                 "viewport": _viewport_quality,
                 "__doc__": "Localized GI's render settings, one property a quality knob"})


GIAddonSceneSettings = _scene_settings_class()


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
    bpy.types.Scene.gi_addon = PointerProperty(type=GIAddonSceneSettings,
                                               description="Localized GI's render settings")
    bpy.types.Object.gi_addon = PointerProperty(type=GIAddonObjectSettings,
                                                description="Localized GI's settings of this object")


def unregister():
    del bpy.types.Object.gi_addon
    del bpy.types.Scene.gi_addon
    _unregister_classes()

"""Every quality knob is declared once (core/quality.py) and reaches the scene's properties, the
panel, Custom, the CLI and the README from there; a value a knob does not allow is refused,
naming the knob and what it allows."""
from __future__ import annotations

import sys
from dataclasses import fields
from pathlib import Path
from types import SimpleNamespace

import bpy
import pytest

from gi_addon import ui
from gi_addon.__main__ import apply_settings, build_parser, knob_values
from gi_addon.core import quality as q
from gi_addon.properties import CUSTOM, GIAddonObjectSettings, GIAddonSceneSettings


ROOT = Path(__file__).resolve().parents[1]


def other_value(name: str):
    """A value of the knob other than its default, that it allows."""
    f, k = q.FIELDS[name], q.KNOBS[name]
    default = f.default
    if isinstance(default, bool):
        return not default
    if k.choices:
        return next(c.id for c in k.choices if c.id != default)
    if name == 'clusters':
        return 384                      # uniform clusterings have 6·m²
    if isinstance(default, int):
        return default + 1 if default + 1 <= k.max else default - 1
    return 0.5 * (default + k.max) if default < k.max else 0.5 * (k.min + default)


@pytest.fixture
def settings():
    scene = bpy.data.scenes.new("settings test")
    yield scene.gi_addon
    bpy.data.scenes.remove(scene)


def test_every_knob_is_declared_with_a_label_description_group_and_what_it_allows():
    groups = {g.id for g in q.GROUPS}
    for f in fields(q.Quality):
        k = q.KNOBS[f.name]
        assert k.label and len(k.description) > 20, f.name
        assert k.group in groups, f.name
        if isinstance(f.default, str):
            assert f.default in k.ids, f.name
        elif not isinstance(f.default, bool):
            assert k.min is not None and k.max is not None and k.min <= f.default <= k.max, f.name
        # Every preset is a point the knobs allow.
        for preset in q.PRESETS.values():
            assert q.problems({n: getattr(preset, n) for n in q.FIELDS}) == []


def test_every_knob_is_a_scene_property_with_the_declared_range_and_choices():
    props = GIAddonSceneSettings.bl_rna.properties
    for name, k in {**q.KNOBS, **q.VIEWPORT_KNOBS}.items():
        p = props[name]
        assert p.name == k.label and p.description.startswith(k.description), name
        default = {**q.FIELDS, **q.VIEWPORT_FIELDS}[name].default
        if k.choices:
            assert [item.identifier for item in p.enum_items] == list(k.ids)
            assert p.default == default
        elif isinstance(default, bool):
            assert p.type == 'BOOLEAN' and p.default == default
        else:
            assert (p.hard_min, p.hard_max) == pytest.approx((k.min, k.max)), name
            assert p.default == pytest.approx(default), name


def test_every_property_has_a_description():
    for cls in (GIAddonSceneSettings, GIAddonObjectSettings):
        for p in cls.bl_rna.properties:
            if p.identifier != "rna_type":
                assert len(p.description) > 10, (cls.__name__, p.identifier)
    for owner in (bpy.types.Scene, bpy.types.Object):
        assert owner.bl_rna.properties["gi_addon"].description


class _Layout:
    """Records what a panel's draw() lays out: the properties it shows and whether editable."""

    def __init__(self, drawn: list):
        self.drawn = drawn
        self.enabled = self.active = True
        self.use_property_split = self.use_property_decorate = False

    def row(self):
        return _Layout(self.drawn)

    column = row

    def prop(self, owner, name, text=None):
        self.drawn.append((name, self.enabled))

    def label(self, text="", icon='NONE'):
        self.drawn.append(("label", text))

    def operator(self, idname, text=None, icon='NONE'):
        self.drawn.append(("operator", idname))


def _drawn(scene):
    drawn = []
    context = SimpleNamespace(scene=scene, engine="LOCALIZED_GI")
    for panel in (ui.GI_PT_quality, *ui.KNOB_PANELS, ui.GI_PT_viewport):
        me = SimpleNamespace(layout=_Layout(drawn), group=getattr(panel, "group", None))
        if me.group is not None:
            panel.draw_header(me, context)
        panel.draw(me, context)
    return drawn


def test_the_panels_show_every_knob_once_and_only_the_methods_are_editable_under_a_preset():
    scene = bpy.data.scenes.new("panel test")
    try:
        drawn = _drawn(scene)
        names = [name for name, _ in drawn if name not in ("label", "operator")]
        assert sorted(names) == sorted(["preset", *q.FIELDS, *q.VIEWPORT_FIELDS])
        assert ("operator", "gi_addon.compare_cycles") in drawn     # the error on this scene
        editable = {name for name, enabled in drawn if enabled is True}
        assert editable == {"preset", *q.EVERY_PRESET, *q.VIEWPORT_FIELDS}
        scene.gi_addon.preset = CUSTOM
        assert {name for name, enabled in _drawn(scene) if enabled is True} == {
            "preset", *q.FIELDS, *q.VIEWPORT_FIELDS}
        # A Custom setting the knobs do not allow is said in the panel.
        scene.gi_addon.clusters = 100
        labels = [text for name, text in _drawn(scene) if name == "label"]
        assert len(labels) == 1 and "6·m²" in labels[0]
    finally:
        bpy.data.scenes.remove(scene)


def test_every_panel_group_is_a_knobs_group_with_its_header_and_requirements_declared():
    for group in q.GROUPS:
        assert q.knobs_of(group.id), group.id
        if group.header:
            assert q.KNOBS[group.header].group == group.id
            assert isinstance(q.FIELDS[group.header].default, bool)
        if group.requires:
            assert group.requires[0] in q.FIELDS


@pytest.mark.parametrize("name", list(q.FIELDS))
def test_every_knob_is_set_by_the_cli_and_reaches_the_frames_quality(name, settings):
    value = other_value(name)
    text = str(value).lower() if isinstance(value, bool) else str(value)
    args = build_parser().parse_args(["render", "scene.blend", "-o", "out.exr", "--set", f"{name}={text}"])
    values = knob_values(args)
    assert values == {name: value}
    note = apply_settings(settings, None, values)
    quality = settings.quality()
    assert getattr(quality, name) == (pytest.approx(value) if isinstance(value, float) else value)
    # Everything else is the preset's: a method on top of it, any other knob through Custom.
    if name in q.EVERY_PRESET:
        assert note is None and settings.preset == 'PREVIEW'
    else:
        assert settings.preset == CUSTOM and name in note and "'preview' preset" in note
    assert quality.with_(**{name: q.FIELDS[name].default}) == q.PRESETS['preview']


def test_the_named_flags_are_the_methods_and_indirect_off_turns_indirect_light_off(settings):
    args = build_parser().parse_args(["render", "s.blend", "-o", "o.exr", "--fresnel", "schlick",
                                      "--mirror-search", "classic", "--glossy", "world",
                                      "--indirect", "brute_force", "--preset", "draft"])
    values = knob_values(args)
    assert values == {"fresnel_model": "schlick", "reflection_method": "classic",
                      "glossy_method": "world", "vpl_visibility": "brute_force", "indirect_light": True}
    assert apply_settings(settings, args.preset, values) is None
    assert settings.quality() == q.PRESETS['draft'].with_(**values)
    off = knob_values(build_parser().parse_args(["render", "s.blend", "-o", "o.exr", "--indirect", "off"]))
    assert off == {"indirect_light": False}


@pytest.mark.parametrize("preset", list(q.PRESETS))
def test_custom_starts_from_the_preset_it_leaves(preset, settings):
    settings.preset = preset.upper()
    assert settings.vpl_count == q.PRESETS[preset].vpl_count      # the panel shows the preset's
    settings.preset = CUSTOM
    assert settings.quality() == q.PRESETS[preset]
    # A file saved before presets wrote their values holds the preset's number only.
    other = bpy.data.scenes.new("old file").gi_addon
    try:
        other["preset"] = list(q.PRESETS).index(preset)
        other.preset = CUSTOM
        assert other.quality() == q.PRESETS[preset]
    finally:
        bpy.data.scenes.remove(other.id_data)


def test_choosing_a_preset_keeps_the_methods_chosen_on_top_of_it(settings):
    settings.fresnel_model = 'lazanyi'
    settings.preset = 'FINAL'
    assert settings.quality() == q.PRESETS['final'].with_(fresnel_model='lazanyi')


@pytest.mark.parametrize("setting, words", [
    ("clusters=100", ["Clusters (clusters)", "6·m²", "100"]),
    ("supersampling=0", ["Supersampling (supersampling)", "from 1 to 8", "0"]),
    ("cube_resolution=40000", ["Cube Resolution (cube_resolution)", "from 8 to 2048"]),
    ("fresnel_model=perfect", ["Metal Fresnel (fresnel_model)", "exact, schlick", "perfect"]),
    ("shadows=maybe", ["Shadows (shadows)", "on or off"]),
    ("vpl_clamp=nan", ["Clamp Distance (vpl_clamp)", "from 0 to 10"]),
    ("nothing=1", ["no such setting 'nothing'", "vpl_count"]),
    ("vpl_count", ["NAME=VALUE"]),
])
def test_a_value_a_knob_does_not_allow_is_refused_naming_the_knob_and_what_it_allows(setting, words, settings):
    with pytest.raises(q.SettingError) as caught:
        values = knob_values(build_parser().parse_args(["render", "s.blend", "-o", "o.exr", "--set", setting]))
        apply_settings(settings, None, values)
    for word in words:
        assert word in str(caught.value), (word, str(caught.value))


def test_a_custom_setting_the_knobs_do_not_allow_fails_the_render_as_the_users_error():
    from engine_render import open_sample
    from gi_addon import engine
    scene = open_sample("lights_point", (16, 12))
    scene.render.engine = engine.ENGINE_ID
    scene.gi_addon.preset = CUSTOM
    scene.gi_addon.clusters = 100
    engine.last_render = {}
    with pytest.raises(RuntimeError):
        bpy.ops.render.render(write_still=False, scene=scene.name)
    result = engine.last_render
    assert result["status"] == "FAILED"
    assert result["message"].startswith("Clusters (clusters) must be 6·m²"), result["message"]


def test_the_readmes_settings_table_is_the_one_the_declaration_makes():
    sys.path.insert(0, str(ROOT))
    try:
        import dev
    finally:
        sys.path.pop(0)
    current, made = dev.settings_table_in((ROOT / "README.md").read_text(encoding="utf-8"))
    assert current == made, "run python3 dev.py docs"
    assert all(f"`{name}`" in made for name in (*q.FIELDS, *q.VIEWPORT_FIELDS))


def test_the_viewport_refines_up_to_a_preset_with_the_methods_chosen_on_top_of_it(settings):
    """Viewport Quality: a preset keeps the render settings' methods; 'render' is the render's
    own quality, Custom knobs and all."""
    settings.fresnel_model = 'schlick'
    settings.viewport_quality = 'DRAFT'.lower()
    viewport = settings.viewport()
    assert viewport.fresnel_model == 'schlick'
    assert viewport.vpl_count == q.preset('draft').vpl_count != settings.quality().vpl_count
    settings.viewport_quality = 'render'
    assert settings.viewport() == settings.quality()

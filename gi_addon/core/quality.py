"""Every approximation as a knob, declared once; presets are named points on them.

Each field of `Quality` carries its `Knob`: the label and description a user reads, its range or
choices, its group (a sub-panel of Render Properties › Localized GI), whether it applies on top
of every preset (a method, not a quality) and its named CLI flag, if any. Everything that shows a
setting is made from this declaration: the scene properties (properties.py), the panels (ui.py),
the Custom mapping (`Quality.from_values`), the CLI's flags and `--set NAME=VALUE`
(__main__.py) and the README's table of settings (`settings_table`). A value outside what a knob
allows is a `SettingError` naming the knob and what it allows.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import NamedTuple


class SettingError(ValueError):
    """A quality setting with a value its knob does not allow; the message is meant for the user."""


class Choice(NamedTuple):
    id: str
    label: str
    description: str


class Group(NamedTuple):
    """A sub-panel of knobs. header: a bool knob drawn in the sub-panel's header, which turns the
    rest on and off; requires: (knob, values): the knobs matter only while that knob has one of
    these values (the panel greys them out otherwise)."""
    id: str
    label: str
    header: str | None = None
    requires: tuple | None = None
    closed: bool = False


@dataclass(frozen=True)
class Knob:
    label: str
    description: str
    group: str
    min: float | None = None
    max: float | None = None
    choices: tuple[Choice, ...] = ()
    every_preset: bool = False      # a method, applied on top of the chosen preset too
    cli: str | None = None          # its named CLI flag (--NAME); every knob also takes --set
    cli_off: str | None = None      # the flag also takes 'off', which turns this bool knob off
    subtype: str = 'NONE'           # Blender's property subtype ('FACTOR', 'PIXEL', ...)
    unit: str = ''                  # what one unit is, for the table of settings

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.choices)


def knob(default, label: str, description: str, group: str, **options):
    """A Quality field with its Knob."""
    return field(default=default, metadata={"knob": Knob(label, description, group, **options)})


GROUPS = (
    Group('sampling', "Sampling"),
    Group('shadows', "Lights and Shadows", header='shadows'),
    Group('metals', "Metals"),
    Group('mirrors', "Mirrors"),
    Group('capture_shading', "Cube Map Shading", requires=('reflection_bounces', 'nonzero'), closed=True),
    Group('glossy', "Glossy Reflections",
          requires=('glossy_method', ('clusters', 'prefiltered', 'parallax', 'monte_carlo'))),
    Group('indirect', "Indirect Light", header='indirect_light'),
    Group('indirect_shadows', "Indirect Shadows", requires=('indirect_light', (True,))),
    Group('indirect_captures', "Indirect Light in Cube Maps", requires=('indirect_light', (True,)),
          closed=True),
)

FRESNEL_CHOICES = (
    Choice('exact', "Exact", "Unpolarised conductor Fresnel from n + ik"),
    Choice('schlick', "Schlick", "Schlick's approximation from the normal-incidence reflectance"),
    Choice('lazanyi', "Lazányi", "Schlick rescaled for metals (Lazányi & Szirmay-Kalos 2005)"),
    Choice('lazanyi_compensated', "Lazányi compensated", "With its error-compensation term (α = 6)"),
    Choice('fitted', "Fitted", "Our per-material minimax fit"),
)
REFLECTION_CHOICES = (   # core/reflections.py
    Choice('classic', "Classic", "Environment mapping: the surroundings infinitely far away"),
    Choice('parallax', "Parallax", "One step with the stored distance (exact for a wall facing the ray)"),
    Choice('iteration', "Iteration", "Szirmay-Kalos et al. 2005: iterate on the stored distance, then secant steps"),
    Choice('linear_secant', "Linear + Secant",
           "Linear search until the ray crosses the stored surface, then secant steps"),
)
# How lobes rougher than the mirror roughness see their surroundings: 'clusters' is method III
# (core/clusters.py); the others are comparisons reading the same capture, and 'world' makes no
# capture for rough lobes at all.
GLOSSY_CHOICES = (
    Choice('clusters', "Clusters", "Localized clusters of the object's cube map as small area lights (method III)"),
    Choice('world', "World Only", "Rough lobes see only the world (no cube map for them)"),
    Choice('prefiltered', "Prefiltered", "The cube map filtered for the lobe, as if infinitely far (classic probes)"),
    Choice('parallax', "Parallax Box", "The filtered cube map, its direction corrected against the room's box"),
    Choice('monte_carlo', "Monte Carlo", "Reference: many lobe samples a pixel, each found in the cube map (slow)"),
)
CLUSTERING_CHOICES = (   # core/clusters.py
    Choice('uniform', "Uniform", "m × m clusters a cube face: 6·m² clusters (6, 24, 96, 384, 1536)"),
    Choice('adaptive', "Adaptive", "Median cut of the cube map's light (more clusters where it is bright)"),
)
SOLID_ANGLE_CHOICES = (
    Choice('disc', "Disc", "Solid angle of a disc facing the point: bounded however close"),
    Choice('point', "Point", "Solid angle × distance² / distance from the point²"),
)
INTEGRATION_CHOICES = (  # core/brdf.py ggx_cap_integral
    Choice('lobe', "Lobe", "The lobe integrated over each cluster's disc"),
    Choice('point', "Point", "The lobe sampled at each cluster's centre"),
)
VPL_VISIBILITY_CHOICES = (   # core/vpl_triage.py, gpu/passes/vpl_triage.py
    Choice('triage', "Triage", "Shadow rays on the CPU only for the pairs that matter (and a sample of the rest)"),
    Choice('brute_force', "Brute Force", "A shadow ray for every VPL and point (the reference; slow)"),
    Choice('unshadowed', "Unshadowed", "No shadows: the GPU's sum alone (light leaks through walls)"),
    Choice('shadow_maps', "Shadow Maps",
           "A low-resolution cube shadow map a VPL, on the GPU (instant radiosity as usually done)"),
)
VPL_REST_CHOICES = (
    Choice('estimated', "Estimated",
           "The pairs without a shadow ray are added with the visibility of a traced sample of them"),
    Choice('dropped', "Dropped", "The pairs without a shadow ray are left out"),
)
VPL_SAMPLING_CHOICES = (
    Choice('random', "Random", "Light paths start at random points on the lights"),
    Choice('halton', "Halton", "Light paths start at each light's scrambled Halton points: the first "
                               "bounce's light varies less with the seed"),
)
VPL_CAPTURE_CHOICES = (
    Choice('triage', "Triage", "Cube maps see the VPLs' light with shadow rays, as the camera does"),
    Choice('unshadowed', "Unshadowed", "Cube maps see the VPLs' light without shadows"),
    Choice('none', "None", "Cube maps see no indirect light"),
)


def _ids(choices) -> tuple[str, ...]:
    return tuple(c.id for c in choices)


FRESNEL_MODELS = _ids(FRESNEL_CHOICES)          # shaders number them in this order
REFLECTION_METHODS = _ids(REFLECTION_CHOICES)   # likewise
GLOSSY_METHODS = _ids(GLOSSY_CHOICES)
CLUSTERINGS = _ids(CLUSTERING_CHOICES)
CLUSTER_SOLID_ANGLES = _ids(SOLID_ANGLE_CHOICES)
CLUSTER_INTEGRATIONS = _ids(INTEGRATION_CHOICES)
VPL_VISIBILITY = _ids(VPL_VISIBILITY_CHOICES)
VPL_REST = _ids(VPL_REST_CHOICES)
VPL_SAMPLING = _ids(VPL_SAMPLING_CHOICES)
VPL_CAPTURE_VISIBILITY = _ids(VPL_CAPTURE_CHOICES)

UNIFORM_CLUSTER_COUNTS = tuple(6 * m * m for m in range(1, 17))   # 6·m² up to 1536
MAX_SEED = 2**31 - 1


@dataclass(frozen=True)
class Quality:
    # --- sampling ---
    supersampling: int = knob(
        3, "Supersampling", "Shading samples per pixel along each axis (ss × ss a pixel), filtered "
        "with Cycles' pixel filter", 'sampling', min=1, max=8)
    adaptive_shading: bool = knob(
        True, "Adaptive Shading", "Light a pixel once where all its supersamples see one surface "
        "(one object and material, normals within 6°, one glossy colour, what it reflects within "
        "its sharpest lobe's width) and every supersample only at edges and on mirrors; colours "
        "and textures keep every supersample", 'sampling', every_preset=True)
    lens_samples: int = knob(
        32, "Lens Samples", "Points of the camera's aperture a frame with depth of field is seen "
        "from, each a shading pass averaged by the film, the pixel's supersamples shared between "
        "them (only where the camera's Depth of Field is on)", 'sampling', min=1, max=1024)
    shutter_samples: int = knob(
        16, "Shutter Samples", "Times within the shutter a frame with motion blur is seen at, each "
        "a shading pass averaged by the film, the pixel's supersamples shared between them (only "
        "where Motion Blur is on; with depth of field too, the larger of the two counts, each "
        "pass another lens point and time)",
        'sampling', min=1, max=1024)
    time_limit: float = knob(
        0.0, "Time Limit", "Seconds a frame may take, at most (0: no limit): the frame renders at "
        "the best point of the quality ladder (draft, preview, final and the points between, up "
        "to the settings chosen) that the cost model predicts to fit, and says which it chose; "
        "exporting the scene and compiling programs are not counted, as Cycles counts its own",
        'sampling', min=0.0, max=86400.0, every_preset=True, cli='time-limit', unit="s")
    # --- lights and shadows ---
    shadows: bool = knob(True, "Shadows", "Lights and the world cast shadows (off: every light "
                         "reaches every surface it faces)", 'shadows')
    shadow_resolution: int = knob(
        512, "Shadow Resolution", "Texels per side of a shadow map face", 'shadows',
        min=16, max=4096, subtype='PIXEL', unit="texels")
    light_samples: int = knob(
        16, "Light Samples", "Shadow sample points on each area or sized light (a shadow map each)",
        'shadows', min=1, max=256)
    mesh_lights: int = knob(
        16, "Mesh Lights", "Area lights the emissive surfaces become, grouped by place and facing; "
        "the light samples are shared between them by power (0: emission lights the scene only "
        "through the indirect light)", 'shadows', min=0, max=256)
    sun_samples: int = knob(
        4, "Sun Samples", "Shadow directions across a sun's disc (a shadow map each)", 'shadows',
        min=1, max=64)
    world_samples: int = knob(
        64, "World Samples", "Shadow directions towards the world (a shadow map each)", 'shadows',
        min=1, max=1024)
    shadow_cascades: int = knob(
        3, "Sun Cascades", "A sun's orthographic shadow maps nested by distance and fitted to what "
        "the camera sees (0: one map over the whole scene)", 'shadows', min=0, max=8)
    world_cascades: int = knob(
        2, "World Cascades", "The same cascades for each of the world's shadow directions", 'shadows',
        min=0, max=8)
    fit_shadow_range: bool = knob(
        True, "Fit Shadow Range", "Lights' cube shadow maps reach what the camera sees, not the "
        "whole scene (finer depth on large scenes)", 'shadows')
    world_samples_by_share: bool = knob(
        True, "World Samples by Share", "Fewer world shadow directions where the world gives a "
        "small share of the light (World Samples at most)", 'shadows')
    # --- metals ---
    fresnel_model: str = knob(
        'exact', "Metal Fresnel", "How the reflectance of conductors is evaluated (core/fresnel.py)",
        'metals', choices=FRESNEL_CHOICES, every_preset=True, cli='fresnel')
    # --- mirrors (method II, core/reflections.py) ---
    reflection_method: str = knob(
        'linear_secant', "Mirror Search", "How mirrors find what their reflection rays hit in the "
        "distance cube maps", 'mirrors', choices=REFLECTION_CHOICES, every_preset=True,
        cli='mirror-search')
    reflection_bounces: int = knob(
        2, "Mirror Bounces", "Capture rounds: mirrors see each other this many times; 0 reflects only "
        "the world", 'mirrors', min=0, max=8)
    cube_resolution: int = knob(
        128, "Cube Resolution", "Texels per side of each mirror's cube-map face", 'mirrors',
        min=8, max=2048, subtype='PIXEL', unit="texels")
    cube_resolution_from_screen: bool = knob(
        False, "Size from Screen", "Smaller cube maps for mirrors small on screen (at most Cube "
        "Resolution)", 'mirrors')
    search_steps: int = knob(
        24, "Search Steps", "Iteration steps, or the most linear steps of the search (the fewest are "
        "a third)", 'mirrors', min=0, max=256)
    secant_steps: int = knob(
        4, "Secant Steps", "Secant steps once the linear search has bracketed the hit", 'mirrors',
        min=0, max=64)
    mirror_roughness: float = knob(
        0.1, "Mirror Roughness", "Lobes up to this roughness reflect their object's cube map by the "
        "mirror search", 'mirrors', min=0.0, max=1.0, subtype='FACTOR')
    # What captures shade with: a face seen only in a mirror needs fewer shadow samples than the
    # camera's view.
    capture_light_samples: int = knob(
        9, "Light Samples", "Shadow samples per area or sized light in cube-map faces, at most (0: "
        "as the camera)", 'capture_shading', min=0, max=256)
    capture_world_samples: int = knob(
        32, "World Samples", "World shadow directions in cube-map faces, at most (0: as the camera)",
        'capture_shading', min=0, max=1024)
    capture_shadow_resolution: int = knob(
        256, "Shadow Resolution", "Texels a side of the shadow maps cube-map faces shade with, at most "
        "(0: as the camera)", 'capture_shading', min=0, max=4096, subtype='PIXEL', unit="texels")
    # --- rough glossy lobes (method III): the capture's clusters as localized area lights ---
    glossy_method: str = knob(
        'clusters', "Glossy Method", "How lobes rougher than Mirror Roughness see their surroundings",
        'glossy', choices=GLOSSY_CHOICES, every_preset=True, cli='glossy')
    glossy_cube_resolution: int = knob(
        64, "Glossy Cube Resolution", "Texels per side of a cube-map face made for glossy lobes only",
        'glossy', min=8, max=2048, subtype='PIXEL', unit="texels")
    glossy_blend_roughness: float = knob(
        0.3, "Blend Roughness", "From Mirror Roughness up to this, the mirror search hands over to the "
        "clusters", 'glossy', min=0.0, max=1.0, subtype='FACTOR')
    glossy_world_occlusion: bool = knob(
        True, "World Occlusion", "The world's glossy light occluded around the reflected direction "
        "(off: rough lobes see the whole sky)", 'glossy')
    clusters: int = knob(
        96, "Clusters", "Clusters a cube map (6·m² for Uniform: 6, 24, 96, 384, 1536; any count for "
        "Adaptive)", 'glossy', min=1, max=4096)
    clustering: str = knob(
        'uniform', "Clustering", "How a cube map's texels are grouped into clusters", 'glossy',
        choices=CLUSTERING_CHOICES)
    clusters_from_roughness: bool = knob(
        True, "More for Narrow Lobes", "Give captures whose lobes are narrow more clusters than the "
        "count above, so a cluster spans a few lobe widths", 'glossy')
    cluster_solid_angle: str = knob(
        'disc', "Solid Angle", "How a cluster's solid angle is localized to the shaded point",
        'glossy', choices=SOLID_ANGLE_CHOICES)
    cluster_localized: bool = knob(
        True, "Localized", "Clusters at their stored distances (off: infinitely far, seen from the "
        "reference point)", 'glossy')
    cluster_oriented: bool = knob(
        True, "Oriented", "A cluster's surface seen at its angle, not facing the point", 'glossy')
    cluster_normalized: bool = knob(
        True, "Normalized", "Rescale the clusters' light so that overlapping caps or gaps between "
        "them neither add nor lose light", 'glossy')
    cluster_integration: str = knob(
        'lobe', "Integration", "How the lobe is evaluated over a cluster", 'glossy',
        choices=INTEGRATION_CHOICES)
    cluster_diffuse: bool = knob(
        True, "Diffuse from Clusters", "Captured objects' diffuse lobes take the clusters' light too",
        'glossy')
    monte_carlo_samples: int = knob(
        256, "Monte Carlo Samples", "Lobe samples a pixel of the Monte Carlo reference (Glossy Method "
        "Monte Carlo)", 'glossy', min=1, max=65536)
    # --- indirect light (method IV): virtual point lights left by light paths (cpu/vpl.py) ---
    indirect_light: bool = knob(
        True, "Indirect Light", "Light that surfaces reflect onto others, from virtual point lights "
        "(method IV)", 'indirect', every_preset=True)
    vpl_count: int = knob(
        2304, "VPLs", "Virtual point lights left by the light paths, at least (whole paths)",
        'indirect', min=1, max=1_000_000)
    vpl_bounces: int = knob(
        0, "Light Bounces", "Surfaces a light path meets at most (0: as many as the scene's Light "
        "Paths allow diffuse bounces)", 'indirect', min=0, max=32)
    vpl_interleave: int = knob(
        6, "Interleave", "Each point of a k × k block shades a different 1/k² of the VPLs, and a "
        "filter over the block gives each all of them: k² times the VPLs at the same cost, blurred "
        "over k points", 'indirect', min=1, max=8)
    vpl_clamp: float = knob(
        0.1, "Clamp Distance", "Below this distance (× the scene's radius) a VPL's light stops "
        "growing: no bright blotches in corners", 'indirect', min=0.0, max=10.0,
        unit="× scene radius")
    vpl_compensation: int = knob(
        1, "Bias Compensation", "Rounds of giving back, from what the camera sees, the light the "
        "clamp distance takes from corners and contacts (0: off)", 'indirect', min=0, max=4)
    vpl_stride: int = knob(
        0, "Indirect Stride", "Indirect light computed at one sample of each stride × stride (0: one "
        "a pixel)", 'indirect', min=0, max=16)
    vpl_glossy_roughness: float = knob(
        0.3, "Glossy VPL Roughness", "VPLs on lobes at least this rough reflect their light glossily",
        'indirect', min=0.0, max=10.0)
    vpl_glossy_widen: float = knob(
        0.6, "Glossy VPL Widening", "Glossy VPLs re-emit their lobe at least this rough: the same "
        "light, spread instead of a bright spot", 'indirect', min=0.0, max=1.0, subtype='FACTOR')
    vpl_sampling: str = knob(
        'halton', "Light Path Starts", "Where the light paths start on the lights", 'indirect',
        choices=VPL_SAMPLING_CHOICES)
    vpl_seed: int = knob(
        0, "Seed", "Seed of the light paths", 'indirect', min=0, max=MAX_SEED)
    vpl_visibility: str = knob(
        'triage', "Indirect Shadows", "How the VPLs' light is shadowed", 'indirect_shadows',
        choices=VPL_VISIBILITY_CHOICES, every_preset=True, cli='indirect', cli_off='indirect_light')
    vpl_threshold: float = knob(
        0.05, "Shadow Threshold", "A VPL whose share of a point's indirect light is above this gets "
        "a shadow ray (0: all)", 'indirect_shadows', min=0.0, max=1.0, subtype='FACTOR')
    vpl_rest: str = knob(
        'estimated', "The Rest", "What the pairs below the threshold are added with",
        'indirect_shadows', choices=VPL_REST_CHOICES)
    vpl_rest_rate: float = knob(
        0.05, "Rest Sampled", "Rate at which the other pairs get a shadow ray, to estimate their "
        "visibility: a pair of a point's mean potential at this rate, the others in proportion to "
        "their potential", 'indirect_shadows', min=0.0, max=1.0, subtype='FACTOR')
    vpl_rest_radius: int = knob(
        3, "Rest Radius", "Points around a point whose sampled shadow rays estimate its other pairs' "
        "visibility", 'indirect_shadows', min=0, max=8)
    vpl_shadow_resolution: int = knob(
        32, "VPL Shadow Resolution", "Texels a side of a VPL's cube shadow map face (Indirect Shadows "
        "› Shadow Maps)", 'indirect_shadows', min=4, max=1024, subtype='PIXEL', unit="texels")
    vpl_capture_visibility: str = knob(
        'triage', "In Cube Maps", "What mirrors and rough metals see of the indirect light",
        'indirect_captures', choices=VPL_CAPTURE_CHOICES)
    vpl_capture_count: int = knob(
        256, "Cube Map VPLs", "VPLs cube maps shade with, at most (every few light paths)",
        'indirect_captures', min=1, max=1_000_000)
    vpl_capture_stride: int = knob(
        2, "Cube Map Stride", "Indirect light in cube maps computed at one texel of each stride × "
        "stride", 'indirect_captures', min=1, max=16)

    def __post_init__(self):
        for problem in problems({f.name: getattr(self, f.name) for f in fields(self)}):
            raise SettingError(problem)

    def with_(self, **changes) -> 'Quality':
        return replace(self, **changes)

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_values(cls, values: dict, base: 'Quality | None' = None) -> 'Quality':
        """A Quality from knob values as stored (scene properties, CLI text already parsed): every
        knob's value where given, the rest from `base` (default: the default preset). Float
        properties hold float32: their values come back as the decimal the user typed."""
        base = base or cls()
        changes = {}
        for name, value in values.items():
            f = FIELDS.get(name)
            if f is None:
                raise SettingError(f"no such setting {name!r}; the settings are: {', '.join(FIELDS)}")
            if isinstance(f.default, float) and isinstance(value, float):
                value = float(f"{value:.7g}")
            changes[name] = value
        return replace(base, **changes)


def problems(values: dict) -> list[str]:
    """What knob values (every knob's) do not allow, a message each, naming the knob and what it
    allows; [] when all is well."""
    out = [message for name, value in values.items()
           if (message := _value_problem(FIELDS[name], value)) is not None]
    if not out and values['clustering'] == 'uniform' and values['clusters'] not in UNIFORM_CLUSTER_COUNTS:
        out.append(f"{_named('clusters')} must be 6·m² with Uniform clustering (6, 24, 96, 384, "
                   f"1536, …), not {values['clusters']}; or choose Adaptive clustering")
    return out


def _named(name: str) -> str:
    return f"{KNOBS[name].label} ({name})"


def _value_problem(f, value) -> str | None:
    k: Knob = f.metadata["knob"]
    kind = type(f.default)
    if kind is bool:
        ok_type = isinstance(value, bool)
    elif kind is int:
        ok_type = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok_type = isinstance(value, (int, float)) and not isinstance(value, bool) and value == value
    else:
        ok_type = isinstance(value, str)
    if not ok_type:
        return f"{_named(f.name)} must be {allowed(f.name)}, not {value!r}"
    if k.choices and value not in k.ids:
        return f"{_named(f.name)} must be one of {allowed(f.name)}, not {value!r}"
    if (k.min is not None and value < k.min) or (k.max is not None and value > k.max):
        return f"{_named(f.name)} must be {allowed(f.name)}, not {value!r}"
    return None


def allowed(name: str) -> str:
    """What a knob allows, in words: 'exact, schlick, …', '1 … 8', 'on or off'."""
    f, k = FIELDS[name], KNOBS[name]
    kind = type(f.default)
    if kind is bool:
        return "on or off (true or false)"
    if k.choices:
        return ", ".join(k.ids)
    number = "a whole number" if kind is int else "a number"
    lo = "" if k.min is None else f"{k.min:g}"
    hi = "" if k.max is None else f"{k.max:g}"
    return f"{number} from {lo} to {hi}" if lo and hi else number


def parse_value(name: str, text: str):
    """A knob's value from text (the CLI's --set NAME=VALUE), checked against what it allows."""
    f = FIELDS.get(name)
    if f is None:
        raise SettingError(f"no such setting {name!r}; the settings are: {', '.join(FIELDS)}")
    kind = type(f.default)
    text = text.strip()
    try:
        if kind is bool:
            lowered = text.lower()
            if lowered not in ("true", "false", "on", "off", "yes", "no", "1", "0"):
                raise ValueError
            value = lowered in ("true", "on", "yes", "1")
        elif kind is int:
            value = int(text)
        elif kind is float:
            value = float(text)
        else:
            value = text
    except ValueError:
        raise SettingError(f"{_named(name)} must be {allowed(name)}, not {text!r}") from None
    problem = _value_problem(f, value)
    if problem:
        raise SettingError(problem)
    return value


FIELDS = {f.name: f for f in fields(Quality)}
KNOBS: dict[str, Knob] = {name: f.metadata["knob"] for name, f in FIELDS.items()}
# Knobs that apply on top of every preset (a method rather than a quality).
EVERY_PRESET = tuple(name for name, k in KNOBS.items() if k.every_preset)
CLI_OFF = 'off'   # what a flag with cli_off takes to turn its knob off


def knobs_of(group: str) -> list[str]:
    return [name for name, k in KNOBS.items() if k.group == group]


# The presets, cheapest first: points on the measured front of time against error
# (bench/results/tradeoff.md). `preview`, the render settings' default, is Quality()'s values.
PRESETS = {
    'draft': Quality(supersampling=1, lens_samples=8, shutter_samples=8, shadow_resolution=256, light_samples=4, sun_samples=1, mesh_lights=8,
                     shadow_cascades=2, world_cascades=1,
                     world_samples=16, reflection_bounces=1, cube_resolution=64,
                     search_steps=12, secant_steps=2, capture_light_samples=4,
                     capture_world_samples=8, capture_shadow_resolution=128,
                     clusters=24, glossy_cube_resolution=32, vpl_count=256, vpl_interleave=4),
    'preview': Quality(),
    # Redrawn from bench/results/tradeoff.md: its light samples (36), cube resolution (256) and
    # clusters (384) bought at most 0.0006 of FLIP on any of six scenes; without them it is
    # 1.2-3.9x faster at its FLIP (+0.0008 at most). Its VPL count is what pays.
    'final': Quality(supersampling=4, lens_samples=64, shutter_samples=32, shadow_resolution=1024, sun_samples=9, mesh_lights=32,
                     world_samples=144, world_cascades=1, shadow_cascades=4,
                     reflection_bounces=3,
                     search_steps=36, secant_steps=6, capture_light_samples=16,
                     capture_world_samples=64, capture_shadow_resolution=512,
                     glossy_cube_resolution=128, vpl_count=9216),
}
DEFAULT_PRESET = 'preview'
# Names the presets had before draft, preview and final (scripts and farm jobs written then).
FORMER_PRESETS = {'default': 'preview', 'high': 'final'}


# Blender's material, world and light previews (the engine's bl_use_preview): small images made
# again at every edit of what they show, so cheaper than any preset: one sample a pixel (the
# preview is small and Blender draws it smaller), few shadow samples, one mirror bounce with small
# maps, a few VPLs. Not a preset a user picks: the previews' scene is Blender's, not theirs.
MATERIAL_PREVIEW = Quality(supersampling=1, lens_samples=4, shutter_samples=4, shadow_resolution=128, light_samples=4, sun_samples=1,
                           mesh_lights=4, shadow_cascades=0, world_cascades=0, world_samples=8,
                           reflection_bounces=1, cube_resolution=32, search_steps=8, secant_steps=2,
                           capture_light_samples=2, capture_world_samples=4, capture_shadow_resolution=64,
                           clusters=6, glossy_cube_resolution=16, vpl_count=64, vpl_interleave=2,
                           vpl_capture_count=64)


def preset(name: str) -> Quality:
    try:
        return PRESETS[FORMER_PRESETS.get(name, name)]
    except KeyError:
        raise SettingError(f"unknown quality preset {name!r}; choose one of {', '.join(PRESETS)}") from None


# Points of the ladder a time limit chooses from, between two presets (or between draft and
# custom settings), besides the two.
LADDER_BETWEEN = 3


def between(low: Quality, high: Quality, t: float, methods: Quality | None = None) -> Quality:
    """The point a fraction t of the way from `low` to `high`: whole-number knobs geometrically
    (4 → 16 at ½ is 8), others linearly, Uniform cluster counts to the nearest 6·m²; switches
    and choices, and the knobs on top of every preset, as `methods` (default `high`) has them."""
    methods = methods or high
    changes = {}
    for name in FIELDS:
        a, b = getattr(low, name), getattr(high, name)
        if KNOBS[name].every_preset or isinstance(b, (bool, str)):
            changes[name] = getattr(methods, name)
        elif a == b:
            changes[name] = b
        elif isinstance(b, int):
            value = a ** (1.0 - t) * b ** t if a > 0 and b > 0 else a + (b - a) * t
            if KNOBS[name].subtype == 'PIXEL' and _power_of_two(a) and _power_of_two(b):
                value = 2.0 ** round(math.log2(value))      # texture sizes stay powers of two
            changes[name] = int(round(value))
        else:
            changes[name] = float(f"{a + (b - a) * t:.7g}")
    if changes["clustering"] == "uniform":
        changes["clusters"] = min(UNIFORM_CLUSTER_COUNTS,
                                  key=lambda k: abs(math.log(k / max(changes["clusters"], 1))))
    return Quality(**changes)


def _power_of_two(v) -> bool:
    return v > 0 and (v & (v - 1)) == 0


def ladder(top: Quality, top_name: str | None = None) -> list[tuple[str, Quality]]:
    """The points a time limit chooses from, cheapest first, ending at `top`: the presets from
    draft up to `top_name` (a preset's name) and LADDER_BETWEEN points between each two, or for
    custom settings (top_name None) draft and the points between it and them. Every point keeps
    `top`'s switches, choices and knobs on top of every preset."""
    names = list(PRESETS)
    name = FORMER_PRESETS.get(top_name, top_name)
    stops = names[:names.index(name) + 1] if name in PRESETS else [names[0]]
    points = [(n, between(PRESETS[n], PRESETS[n], 1.0, methods=top)) for n in stops]
    if name not in PRESETS:
        points.append(("custom", top))
    out = [points[0]]
    for (la, qa), (lb, qb) in zip(points, points[1:]):
        for k in range(1, LADDER_BETWEEN + 1):
            t = k / (LADDER_BETWEEN + 1)
            out.append((f"{la} → {lb} {round(100 * t)}%", between(qa, qb, t)))
        out.append((lb, qb))
    return out


VIEWPORT_QUALITY_CHOICES = tuple(
    Choice(name, name.title(), f"The '{name}' preset, with the methods chosen on top of every preset")
    for name in PRESETS) + (Choice('render', "Render", "The render's own quality settings"),)


@dataclass(frozen=True)
class Viewport:
    """What the viewport's Rendered shading refines up to (gi_addon/viewport.py): not a frame's
    approximation but how much of the viewport's time it may take. Declared as the knobs are,
    shown in their panel and table; the CLI renders frames and does not read them."""
    viewport_quality: str = knob(
        'draft', "Viewport Quality", "The quality the viewport refines up to", 'viewport',
        choices=VIEWPORT_QUALITY_CHOICES)
    viewport_samples: int = knob(
        16, "Viewport Samples", "Samples a pixel the viewport refines up to, each at another place "
        "in the pixel (and another share of the interleaved VPLs); then it stops", 'viewport',
        min=1, max=4096)
    viewport_budget: float = knob(
        100.0, "Redraw Budget", "Work a redraw starts at most: the viewport's image is refined in "
        "slices of about this time, so Blender stays responsive", 'viewport', min=1.0, max=2000.0,
        unit="ms")


VIEWPORT_FIELDS = {f.name: f for f in fields(Viewport)}
VIEWPORT_KNOBS: dict[str, Knob] = {name: f.metadata["knob"] for name, f in VIEWPORT_FIELDS.items()}
VIEWPORT_GROUP = Group('viewport', "Viewport")


def viewport_quality(viewport_choice: str, render_quality: Quality) -> Quality:
    """The Quality the viewport renders with: a preset with the render settings' methods (the
    knobs chosen on top of every preset), or the render settings themselves."""
    if viewport_choice == 'render':
        return render_quality
    return replace(preset(viewport_choice), **{name: getattr(render_quality, name) for name in EVERY_PRESET})


def settings_table() -> str:
    """The README's table of every knob, grouped as the panel groups them (Markdown)."""
    lines = ["| group | setting | `--set` name | preview (default) | draft / final | allowed | what it does |",
             "|---|---|---|---|---|---|---|"]
    default, previews, highs = PRESETS['preview'], PRESETS['draft'], PRESETS['final']

    def shown(value):
        if isinstance(value, bool):
            return "on" if value else "off"
        return f"{value:g}" if isinstance(value, float) else str(value)

    for group in GROUPS:
        for name in knobs_of(group.id):
            k = KNOBS[name]
            d = getattr(default, name)
            others = " / ".join(shown(getattr(p, name)) for p in (previews, highs))
            if all(getattr(p, name) == d for p in (previews, highs)):
                others = "same"
            flag = f" (`--{k.cli}`)" if k.cli else ""
            every = "; on top of every preset" if k.every_preset else ""
            unit = f" {k.unit}" if k.unit else ""
            lines.append(f"| {group.label} | {k.label} | `{name}`{flag} | {shown(d)}{unit} | {others} | "
                         f"{allowed(name)} | {k.description}{every} |")
    for name, f in VIEWPORT_FIELDS.items():
        k = VIEWPORT_KNOBS[name]
        unit = f" {k.unit}" if k.unit else ""
        what = ", ".join(k.ids) if k.choices else f"{k.min:g} to {k.max:g}"
        lines.append(f"| {VIEWPORT_GROUP.label} | {k.label} | `{name}` (viewport only) | {shown(f.default)}{unit} | "
                     f"same | {what} | {k.description} |")
    return "\n".join(lines)

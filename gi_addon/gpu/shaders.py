"""GLSL sources: the files in `shaders/` beside the `gi_addon` package, and the constants header.

Shader files are plain GLSL (no `#version`): libraries of functions, and one file per pass with
its `main`. Every constant that Python and GLSL must agree on (lobe modes, table layouts, emitter
kinds, Fresnel model and search method ids, sky and hit sentinels) is defined once in Python and
reaches the shaders through `constants_header()`, which every program starts with; no shader file
defines them itself (tests/test_frame_structure.py holds that). This module only reads text, so
it works without a GPU context.
"""
from __future__ import annotations

import functools
from pathlib import Path

SHADER_DIR = Path(__file__).resolve().parents[2] / "shaders"


@functools.lru_cache(maxsize=None)
def load_glsl(name: str) -> str:
    """The text of shaders/<name> ('fresnel.glsl'); FileNotFoundError names the folder searched."""
    path = SHADER_DIR / name
    if not path.is_file():
        raise FileNotFoundError(f"no shader {name!r} in {SHADER_DIR}")
    return path.read_text(encoding="utf-8")


def shared_constants() -> dict[str, int | float]:
    """Name -> value of every constant the shaders share with Python, from where Python keeps it."""
    from .. import render_passes, scene
    from ..core import (brdf, capture_levels, clusters, glossy_lights, layering, lights, quality,
                        patterns, reflections, refraction, shading_rate, shadow_fit, vpl_bits,
                        vpl_compensation, world)
    from . import resources
    values: dict[str, int | float] = {
        "FRESNEL_NONE": scene.FRESNEL_NONE,
        "FRESNEL_DIELECTRIC": scene.FRESNEL_DIELECTRIC,
        "FRESNEL_CONDUCTOR": scene.FRESNEL_CONDUCTOR,
        "FRESNEL_F82": scene.FRESNEL_F82,
        "MAX_LOBES": scene.MAX_LOBES,
        "MATERIAL_TEXELS": resources.MATERIAL_TEXELS,
        "LOBE_OFFSET": resources.LOBE_OFFSET,
        "LOBE_STRIDE": resources.LOBE_STRIDE,
        "LOBE_ENERGY": resources.LOBE_ENERGY,
        "LOBE_BLEND": resources.LOBE_BLEND,
        "LIGHT_TEXELS": resources.LIGHT_TEXELS,
        "HOLDOUT_TEXEL": resources.HOLDOUT_TEXEL,
        "LAYER_TEXEL": resources.LAYER_TEXEL,
        "COAT_TEXEL": resources.COAT_TEXEL,
        "REFRACTION_TEXEL": resources.REFRACTION_TEXEL,
        "LAYER_SAMPLES": layering.LAYER_SAMPLES,
        "TABLE_WIDTH": resources.TABLE_WIDTH,
        "CAPTURE_NONE": resources.CAPTURE_NONE,
        "CAPTURE_READY": resources.CAPTURE_READY,
        "CAPTURE_PENDING": resources.CAPTURE_PENDING,
        "KIND_POINT": lights.KIND_POINT,
        "KIND_DISC": lights.KIND_DISC,
        "KIND_POLYGON": lights.KIND_POLYGON,
        "KIND_DISTANT": lights.KIND_DISTANT,
        "POLYGON_VERTICES": lights.POLYGON_VERTICES,
        "SMALL_CAP": lights.SMALL_CAP,
        "IN_PLANE": lights.IN_PLANE,
        "POINT_CAP": glossy_lights.POINT_CAP,
        "TINY_CAP": glossy_lights.TINY_CAP,
        "SINGULAR_ALPHA": brdf.SINGULAR_ALPHA,
        "MIN_ALPHA": brdf.MIN_ALPHA,
        "MIN_COS": clusters.MIN_COS,
        "CAPTURE_LEVELS": capture_levels.CAPTURE_LEVELS,
        "MIN_LEVEL_SIZE": capture_levels.MIN_LEVEL_SIZE,
        "GGX_FILTER_SAMPLES": capture_levels.GGX_FILTER_SAMPLES,
        "CAP_VERTICES": brdf.CAP_VERTICES,
        "POLYGON_SUBDIVISIONS": brdf.POLYGON_SUBDIVISIONS,
        "POLYGON_GRID": brdf.POLYGON_GRID,
        "ELLIPSE_VERTICES": brdf.ELLIPSE_VERTICES,
        "CAP_SUBDIVISIONS": brdf.CAP_SUBDIVISIONS,
        "MASS_REFINE_ROUNDS": brdf.MASS_REFINE_ROUNDS,
        "MASS_REFINE_COS": brdf.MASS_REFINE_COS,
        "CAP_RING": brdf.CAP_RING,
        "CAP_RING_RADIUS": brdf.CAP_RING_RADIUS,
        "HORIZON_EPS": brdf.HORIZON_EPS,
        "LOBE_SAMPLES": brdf.LOBE_SAMPLES,
        "POINTS_WEIGHT": brdf.POINTS_WEIGHT,
        "ALBEDO_SIZE": brdf.ALBEDO_SIZE,
        "LOBE_REACH": brdf.LOBE_REACH,
        "ROUGH_LEVELS": world.ROUGH_LEVELS,
        "SKY_DISTANCE": reflections.SKY_DISTANCE,
        "SKY_TEST": reflections.SKY_TEST,
        "SKY_RHO": reflections.SKY_RHO,
        "MIN_START": reflections.MIN_START,
        "REFRACTION_START": refraction.START,
        "REFRACTION_BOUNCES": refraction.INTERNAL_BOUNCES,
        "REFRACTION_EDGE_COS": refraction.EDGE_COS,
        "HIT_TOLERANCE": reflections.HIT_TOLERANCE,
        "BACKGROUND_DEPTH": render_passes.BACKGROUND_DEPTH,
        "WORLD_LOBE_DENSITY": world.WORLD_LOBE_DENSITY,
        "CASCADE_MARGIN": shadow_fit.CASCADE_MARGIN,
        "CONE_SEARCH_TAPS": lights.CONE_SEARCH_TAPS,
        "CONE_FILTER_TAPS": lights.CONE_FILTER_TAPS,
        "CONE_MAX_TEXELS": lights.CONE_MAX_TEXELS,
        "CONE_MIN_TEXELS": lights.CONE_MIN_TEXELS,
        "CONE_MAX_SLOPE": lights.CONE_MAX_SLOPE,
        "COMPENSATION_CORE": vpl_compensation.COMPENSATION_CORE,
        "COMPENSATION_RINGS": vpl_compensation.COMPENSATION_RINGS,
        "COMPENSATION_ANGLES": vpl_compensation.COMPENSATION_ANGLES,
        "COMPENSATION_REACH": vpl_compensation.COMPENSATION_REACH,
        "REACH_SCALE": vpl_compensation.REACH_SCALE,
        "ALIKE_STEP": vpl_compensation.ALIKE_STEP,
        "GOLDEN": vpl_compensation.GOLDEN,
        "VPL_WORD_BITS": vpl_bits.VPL_WORD_BITS,
        "VPL_BATCH_WORDS": vpl_bits.VPL_BATCH_WORDS,
        "RATE_EMPTY": shading_rate.EMPTY,
        "RATE_COHERENT": shading_rate.COHERENT,
        "RATE_EDGE": shading_rate.EDGE,
        "RATE_KEEP": shading_rate.KEEP,
        "RATE_LIGHT_TOL": shading_rate.LIGHT_TOL,
        "RATE_LIGHT_FLOOR": shading_rate.LIGHT_FLOOR,
        "RATE_NORMAL_COS": shading_rate.NORMAL_COS,
        "RATE_PLANE_TOL": shading_rate.PLANE_TOL,
        "RATE_COLOR_TOL": shading_rate.COLOR_TOL,
        "RATE_LOBE_SPREAD": shading_rate.LOBE_SPREAD,
        "RATE_NO_LOBE": shading_rate.NO_LOBE,
    }
    values.update(patterns.glsl_constants())
    values["OBJECT_TEXELS"] = resources.OBJECT_TEXELS
    for i, name in enumerate(quality.FRESNEL_MODELS):
        values[f"FRESNEL_MODEL_{name.upper()}"] = i
    for name, i in reflections.METHOD_IDS.items():
        values[f"METHOD_{name.upper()}"] = i
    return values


def _glsl_literal(value) -> str:
    if isinstance(value, (bool, int)) and not isinstance(value, float):
        return str(int(value))
    text = f"{float(value):.9g}"
    return text if any(c in text for c in ".en") else text + ".0"


@functools.lru_cache(maxsize=None)
def constants_header() -> str:
    """`#define NAME value` for every shared constant (see shared_constants)."""
    lines = ["/* Generated from the Python constants (gi_addon/gpu/shaders.py): do not define these"
             " in shader files. */"]
    lines += [f"#define {name} {_glsl_literal(value)}" for name, value in shared_constants().items()]
    return "\n".join(lines) + "\n"


def library(*names: str, defines: dict | None = None, patterns: str | None = None) -> str:
    """The constants header, `defines` and the named shader files, in order: the source a test or
    a pass compiles (e.g. library('common.glsl', 'fresnel.glsl', 'brdf.glsl')). After
    images.glsl come the node functions (patterns.glsl) and the scene's node programs,
    `patterns` (core/patterns.py glsl_programs; None: a scene without any)."""
    head = "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
    parts = []
    for name in names:
        parts.append(load_glsl(name))
        if name == "images.glsl":
            if patterns is not None:
                parts.append(load_glsl("patterns.glsl"))
            parts.append(patterns if patterns is not None else no_patterns())
    return head + constants_header() + "".join(parts)


@functools.lru_cache(maxsize=None)
def no_patterns() -> str:
    """pattern_rgb for a scene without node programs (images only)."""
    from ..core.patterns import glsl_programs
    return glsl_programs([])

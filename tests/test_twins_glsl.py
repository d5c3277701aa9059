"""The shader formulas that had no parity test, held to their numpy twins on the GPU (llvmpipe here):
the glossy and mirror view of a light (direct.glsl: core/glossy_lights.py emitter_cap,
emitter_glossy; core/lights.py emitter_radiance_along), one shadow-map test (shadow_compare.glsl: core/lights.py shadow_compare), the
world's radiance, sharp and rough (environment.glsl, world_filtered.glsl: core/world.py), each
lobe's Fresnel by mode and model (brdf.glsl: core/brdf.py lobe_fresnel), material images in their
atlas (images.glsl: core/textures.py image_rgb), and the compose, capture and film passes
(compose.glsl, capture.glsl, film.glsl, film_nearest.glsl: core/reflections.py shaded_radiance,
capture_from_samples, core/film.py resolve, nearest_sample), the passes through their own
programs. Every GLSL evaluation of the module runs in one GPU-context render (the fixture), and
each test also shows that the compared values are not trivial or that a plausible wrong variant
would fail the same tolerance.
"""
from __future__ import annotations

import inspect
from math import cos, radians, sin
from pathlib import Path

import numpy as np
import pytest

from gi_addon.core import brdf, cubemap, fresnel, glossy_lights, lights, reflections, textures, world as worldmath
from gi_addon.core import film as filmmath
from gi_addon.core.quality import FRESNEL_MODELS, Quality
from gpu_context import run_in_gpu_context
from glsl_evaluate import evaluate_glsl_in_context
from emitter_glsl import EMITTER_BODY, MESH_LIGHTS, emitter_columns
from gi_addon.gpu.shaders import library, load_glsl
from gi_addon.scene import (FRESNEL_CONDUCTOR, FRESNEL_DIELECTRIC, FRESNEL_F82, FRESNEL_NONE,
                            Image, Light, Scene, World)

RNG = np.random.default_rng(2024)
CITY_PATH = Path(__file__).resolve().parents[1] / "sample_scenes" / "hdri" / "city.exr"


def functions_of(shader: str) -> str:
    """A pass shader's functions, without its main (they read only what they are given)."""
    text = load_glsl(shader)
    assert "void main()" in text
    return text.split("void main()")[0]


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation(rx=0.0, ry=0.0, rz=0.0):
    rx, ry, rz = radians(rx), radians(ry), radians(rz)
    x = np.array([[1, 0, 0], [0, cos(rx), -sin(rx)], [0, sin(rx), cos(rx)]])
    y = np.array([[cos(ry), 0, sin(ry)], [0, 1, 0], [-sin(ry), 0, cos(ry)]])
    z = np.array([[cos(rz), -sin(rz), 0], [sin(rz), cos(rz), 0], [0, 0, 1]])
    return z @ y @ x


def frame(position, rx=0.0, ry=0.0, rz=0.0, scale=(1.0, 1.0, 1.0)):
    m = np.eye(4)
    m[:3, :3] = rotation(rx, ry, rz) @ np.diag(scale)
    m[:3, 3] = position
    return m


def empty_scene(world=None, images=()) -> Scene:
    return Scene(np.zeros((0, 3, 3), np.float32), np.zeros((0, 3, 3), np.float32),
                 np.zeros((0, 3, 2), np.float32), np.zeros(0, np.int32), np.zeros(0, np.int32),
                 [], [], [], world or World(), None, list(images))


# --- lights (direct.glsl) -----------------------------------------------------------------------

LIGHTS = {
    "point": Light("point", 'POINT', np.array([50.0, 40, 30]), frame((0.2, -0.1, 2.0))),
    "spot_sized": Light("spot", 'SPOT', np.full(3, 80.0), frame((0.1, 0.2, 1.8), 20, 5),
                        radius=0.3, spot_size=radians(70), spot_blend=0.3),
    "point_sized": Light("sized", 'POINT', np.array([50.0, 50, 50]), frame((0.0, 0.3, 1.5)), radius=0.4),
    "sun": Light("sun", 'SUN', np.full(3, 3.0), frame((0, 0, 5), 30, 10), angle=radians(4)),
    "sun_wide": Light("wide", 'SUN', np.full(3, 2.0), frame((0, 0, 5), -40, 0, 70), angle=radians(40)),
    "area_square": Light("square", 'AREA', np.full(3, 30.0), frame((0.3, -0.2, 1.6), 8, 0, 10),
                         shape='SQUARE', size_x=0.7),
    "area_rectangle": Light("rect", 'AREA', np.full(3, 40.0), frame((0.1, 0, 1.2), 15, -10, 30),
                            shape='RECTANGLE', size_x=1.2, size_y=0.4),
    "area_disk": Light("disk", 'AREA', np.full(3, 40.0), frame((-0.2, 0.1, 1.4), 10, 20, 0),
                       shape='DISK', size_x=0.9),
    "area_ellipse": Light("ellipse", 'AREA', np.full(3, 40.0),            # scaled unevenly
                          frame((0, 0.2, 1.0), -20, 0, 40, (1.3, 0.7, 1)),
                          shape='ELLIPSE', size_x=0.8, size_y=0.5),
}
EMITTERS = {**{name: lights.emitter_from_light(light) for name, light in LIGHTS.items()}, **MESH_LIGHTS}
RAYS_PER_LIGHT = 1500

def light_rays(e, count):
    """Receivers below the light and reflected directions: a third at random, two thirds aimed
    at points around the light (inside and outside its edge), so every branch is exercised."""
    x = RNG.uniform(-1.5, 1.5, (count, 3))
    x[:, 2] = RNG.uniform(-0.5, 0.5, count)
    r = unit(RNG.normal(size=(count, 3)))
    aimed = np.arange(count) % 3 != 0
    if e.kind == lights.KIND_DISTANT:
        c = -e.direction
        t, b = lights.light_basis(c[None])
        spread = np.tan(max(e.radius, radians(1))) * RNG.uniform(0.0, 2.5, count)
        phi = RNG.uniform(0, 2 * np.pi, count)
        toward = unit(c + spread[:, None] * (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b))
    else:
        if e.kind == lights.KIND_POLYGON:
            a, bb = RNG.uniform(-1.6, 1.6, (2, count))
            target = e.position + a[:, None] * e.axis_u + bb[:, None] * e.axis_v
        else:
            target = e.position + 1.6 * max(e.radius, 0.1) * RNG.uniform(-1, 1, (count, 3))
        toward = unit(target - x)
    r[aimed] = toward[aimed]
    return x, r


RAYS = {name: light_rays(e, RAYS_PER_LIGHT) for name, e in EMITTERS.items()}


def glossy_views(x, r):
    """Lobes reflecting the rays r at x: a viewer v at random (above the normal), the normal the
    half vector of v and r, so r is v's mirror direction; roughness 0.05 to 1."""
    v = unit(RNG.normal(size=x.shape))
    v = np.where(np.sum(v * r, axis=1, keepdims=True) < -0.8, -v, v)
    n = unit(v + r)
    alpha = RNG.uniform(0.05, 1.0, len(x)) ** 2
    return n, v, alpha


VIEWS = {name: glossy_views(*RAYS[name]) for name in EMITTERS}


def _light_inputs():
    parts = [{"x": RAYS[k][0], "r": RAYS[k][1], "n": VIEWS[k][0], "v": VIEWS[k][1], "alpha": VIEWS[k][2],
              **emitter_columns(e, RAYS_PER_LIGHT)} for k, e in EMITTERS.items()]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _gpu_lights():
    from gi_addon.gpu.resources import texture
    source = (library("common.glsl", "fresnel.glsl", "brdf.glsl", "lights.glsl", "caps.glsl")
              + functions_of("direct.glsl"))
    inputs = _light_inputs()
    lut = {"ggx_albedo_lut": texture(np.repeat(brdf.albedo_table()[..., None], 4, axis=-1))}
    glossy = evaluate_glsl_in_context(source, EMITTER_BODY + """
      vec3 rep;
      return vec4(emitter_glossy(e, x, n, v, alpha, rep), 0.0);""", inputs, textures=lut)
    rep = evaluate_glsl_in_context(source, EMITTER_BODY + """
      vec3 rep;
      vec3 value = emitter_glossy(e, x, n, v, alpha, rep);
      return vec4(rep, 0.0);""", inputs, textures=lut)
    along = evaluate_glsl_in_context(
        source, EMITTER_BODY + "  return vec4(emitter_radiance_along(e, x, r), 0.0);", inputs, textures=lut)
    split = lambda a: dict(zip(EMITTERS, np.split(a, len(EMITTERS))))
    return split(glossy), split(rep), split(along)


# --- one shadow-map test (shadow_compare.glsl) --------------------------------------------------

SHADOW_SIZE, SHADOW_LAYERS, SHADOW_COUNT = 16, 18, 6000   # three cube maps of six faces


def _shadow_case():
    # Distances with edges (4 × 4 blocks) and noise, one map a layer.
    blocks = RNG.uniform(1.0, 2.0, (SHADOW_LAYERS, SHADOW_SIZE // 4, SHADOW_SIZE // 4))
    maps = np.repeat(np.repeat(blocks, 4, axis=1), 4, axis=2)
    maps += RNG.uniform(0.0, 0.05, maps.shape)
    n = SHADOW_COUNT
    inputs = {"uv": RNG.uniform(-0.15, 1.15, (n, 2)),
              "layer": RNG.integers(0, SHADOW_LAYERS, n).astype(float),
              "receiver": RNG.uniform(0.95, 2.1, n), "bias": RNG.uniform(0.0, 0.03, n)}
    as_gpu_sees = {k: v.astype(np.float32).astype(np.float64) for k, v in inputs.items()}
    return maps.astype(np.float32), as_gpu_sees


SHADOW_MAPS, SHADOW_INPUTS = _shadow_case()


def _shadow_call():
    """The GLSL call: shadow_compare(uv, layer, size, receiver, bias)."""
    return (f"return vec4(shadow_compare(uv, int(layer + 0.5), {SHADOW_SIZE}, receiver, bias), "
            "0.0, 0.0, 0.0);")


def _gpu_shadow():
    import gpu
    maps = SHADOW_MAPS
    layers, h, w = maps.shape
    texture = gpu.types.GPUTexture((w, h), layers=layers, format='R32F',
                                   data=gpu.types.Buffer('FLOAT', maps.size, maps.ravel()))
    source = library("common.glsl", "shadow_compare.glsl")
    textures = {"shadow_maps": ('FLOAT_2D_ARRAY', texture)}
    # The array texture read back through a trivial body too, so its layout is held apart.
    fetched = evaluate_glsl_in_context(
        source, "return vec4(texelFetch(shadow_maps, ivec3(ivec2(p.xy), int(p.z)), 0).r);",
        {"p": np.array([[3, 5, 0], [15, 15, 17], [7, 0, 9]], float)}, textures)
    lit = evaluate_glsl_in_context(source, _shadow_call(), SHADOW_INPUTS, textures)
    cone = evaluate_glsl_in_context(
        source, f"return vec4(shadow_compare_cone(uv, int(layer + 0.5), {SHADOW_SIZE}, receiver, bias, "
        "texel_world, spread, depth_min, rotation, receiver_slope(normal, axis_x, axis_y, travel, texel_world)), "
        "pixel_rotation(pixel), receiver_slope(normal, axis_x, axis_y, travel, texel_world));",
        CONE_INPUTS, textures)
    return lit[:, 0], fetched[:, 0], cone[:, 0], cone[:, 1], cone[:, 2:4]


def _cone_case():
    # Receivers among and behind the blocks (depths 1..2), cones up to tan 1.5 and texels of
    # 0.01..0.08, so penumbrae from none to CONE_MAX_TEXELS; some with no blocker near.
    n = 3000
    inputs = {"uv": RNG.uniform(-0.1, 1.1, (n, 2)), "layer": RNG.integers(0, SHADOW_LAYERS, n).astype(float),
              "receiver": RNG.uniform(1.0, 2.2, n), "bias": RNG.uniform(0.0, 0.03, n),
              "texel_world": RNG.uniform(0.01, 0.08, n), "spread": RNG.uniform(0.0, 1.5, n),
              "depth_min": RNG.uniform(-1.0, 0.9, n), "rotation": RNG.uniform(0.0, 2 * np.pi, n),
              "pixel": RNG.integers(0, 4096, (n, 2)) + 0.5}
    # Receiver planes from facing the light to grazing it (slopes up to CONE_MAX_SLOPE), in a
    # map frame turned about its direction.
    travel = np.tile([0.0, 0.0, -1.0], (n, 1))
    turn = RNG.uniform(0.0, 2 * np.pi, n)
    inputs["axis_x"] = np.stack([np.cos(turn), np.sin(turn), np.zeros(n)], 1)
    inputs["axis_y"] = np.stack([-np.sin(turn), np.cos(turn), np.zeros(n)], 1)
    tilt, phi = np.arccos(RNG.uniform(0.05, 1.0, n)), RNG.uniform(0.0, 2 * np.pi, n)
    inputs["normal"] = np.stack([np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi), np.cos(tilt)], 1)
    inputs["travel"] = travel
    return {k: v.astype(np.float32).astype(np.float64) for k, v in inputs.items()}


CONE_INPUTS = _cone_case()


# --- the world (environment.glsl, world_filtered.glsl) ------------------------------------------

WORLD_ROTATION = rotation(25.0, -10.0, 40.0)
WORLD_COUNT = 6000


def city_image() -> Image:
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(CITY_PATH))
    assert inp, oiio.geterror()
    rgb = inp.read_image("float")
    inp.close()
    pixels = np.ones(rgb.shape[:2] + (4,), np.float32)
    pixels[..., :3] = rgb[::-1, :, :3]   # Blender's row order: row 0 at the bottom
    return Image("city", pixels)


def world_directions(count):
    """Random directions, and map directions right at the u = 0/1 seam and next to the poles."""
    d = unit(RNG.normal(size=(count, 3)))
    k = count // 6
    z = RNG.uniform(-0.95, 0.95, k)
    y = RNG.uniform(-1e-4, 1e-4, k)
    seam = np.stack([-np.sqrt(1 - z * z - y * y), y, z], axis=1)        # map -X: u = 0 = 1
    phi = RNG.uniform(0, 2 * np.pi, k)
    s = RNG.uniform(1e-4, 2e-2, k)
    pole = np.stack([s * np.cos(phi), s * np.sin(phi), np.where(np.arange(k) % 2, 1.0, -1.0)], 1)
    d[:k] = seam @ WORLD_ROTATION.T          # world = R · map
    d[k:2 * k] = unit(pole) @ WORLD_ROTATION.T
    return d


def sun_directions(pixels, count):
    """World directions within two texels of the HDRI's brightest texel (its sun)."""
    h, w = pixels.shape[:2]
    row, col = np.unravel_index(np.argmax(pixels[..., :3].sum(axis=2)), (h, w))
    u = (col + 0.5 + RNG.uniform(-2, 2, count)) / w
    v = (row + 0.5 + RNG.uniform(-2, 2, count)) / h
    phi, theta = np.pi - 2 * np.pi * u, np.pi * (1 - v)            # inverse of equirect_uv
    local = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1)
    return local @ WORLD_ROTATION.T


CITY_WORLD = World(texture=0, strength=1.7, world_from_texture=WORLD_ROTATION)
UNIFORM_WORLD = World(color=np.array([0.3, 0.6, 0.9]))
CITY = [city_image()]
WORLD_DIRS = np.concatenate([world_directions(WORLD_COUNT - 200), sun_directions(CITY[0].pixels, 200)])
ROUGHNESS = np.concatenate([[0.0, 0.25, 0.5, 0.75, 1.0, 1.2, -0.1],
                            RNG.uniform(0.0, 1.0, WORLD_COUNT - 7)])


def _gpu_world(images):
    from gi_addon.gpu.programs import WORLD_PARAMS
    from gi_addon.gpu.resources import SceneResources
    source = library("common.glsl", "environment.glsl", "world_filtered.glsl")
    out = {}
    for name, w in (("city", CITY_WORLD), ("uniform", UNIFORM_WORLD)):
        res = SceneResources(empty_scene(w, images if w.texture >= 0 else ()), Quality())
        tex = {k: res.textures()[k] for k in ("world_map", "world_sh", "world_rough")}
        blocks = {"world_params": (WORLD_PARAMS, res.world_params)}
        inputs = {"d": WORLD_DIRS, "roughness": ROUGHNESS}
        run = lambda expr: evaluate_glsl_in_context(source, expr, inputs, tex, blocks)
        out[name] = {"radiance": run("world_radiance(d)")[:, :3],
                     "rough": run("world_radiance_rough(d, roughness)")[:, :3],
                     "uv": run("vec4(world_map_uv(d), 0.0, 0.0)")[:, :2],
                     "irradiance": run("world_irradiance(d)")[:, :3]}
    return out


def neighbourhood(img, x, y, wrap_x, reach=1):
    """The texels (K, N, C) within `reach` of the four a bilinear lookup at texel coordinates
    x, y mixes (reach 0: those four), for tolerances."""
    h, w = img.shape[:2]
    x0, y0 = np.floor(x - 0.5).astype(int), np.floor(y - 0.5).astype(int)
    offsets = range(-reach, reach + 2)
    cols = [(x0 + i) % w if wrap_x else np.clip(x0 + i, 0, w - 1) for i in offsets]
    rows = [np.clip(y0 + j, 0, h - 1) for j in offsets]
    return np.stack([img[r, c, :3] for r in rows for c in cols]).astype(np.float64)


# --- material images (images.glsl) --------------------------------------------------------------

IMAGE_SIZES = ((5, 3), (16, 9), (7, 11))     # (width, height), packed into one atlas


def _images():
    out = []
    for i, (w, h) in enumerate(IMAGE_SIZES):
        pixels = np.ones((h, w, 4), np.float32)
        pixels[..., :3] = RNG.uniform(0.0, 4.0, (h, w, 3))
        out.append(Image(f"image{i}", pixels))
    return out


IMAGES = _images()


def _image_lookups():
    n = 3000
    index = RNG.integers(-1, len(IMAGES), n)
    uv = RNG.uniform(-2.5, 3.5, (n, 2))
    # The wrap seam and its neighbours, integer uv and texel centres and edges on both axes.
    special = np.array([0.0, 1.0, -1.0, 2.0, 1e-7, -1e-7, 1 - 1e-7, 1 + 1e-6, 0.5, -0.5])
    m = 400
    uv[:m, 0] = special[RNG.integers(0, special.size, m)]
    uv[m:2 * m, 1] = special[RNG.integers(0, special.size, m)]
    for k, (w, h) in enumerate(IMAGE_SIZES):
        sel = slice(2 * m + 100 * k, 2 * m + 100 * (k + 1))
        index[sel] = k
        uv[sel] = (RNG.integers(-w, 2 * w, (100, 2)) + RNG.choice([0.0, 0.5], (100, 2))) / (w, h)
    return index, uv.astype(np.float32).astype(np.float64)


IMAGE_INDEX, IMAGE_UV = _image_lookups()


def _gpu_images():
    from gi_addon.gpu.resources import SceneResources
    res = SceneResources(empty_scene(images=IMAGES), Quality())
    source = library("common.glsl", "fresnel.glsl", "brdf.glsl", "images.glsl",
                     defines={"FRESNEL_MODEL": 0})
    tex = {k: res.textures()[k] for k in ("image_table", "image_atlas")}
    got = evaluate_glsl_in_context(source, "image_rgb(int(floor(index + 0.5)), uv)",
                                   {"index": IMAGE_INDEX.astype(float), "uv": IMAGE_UV}, tex)
    return got[:, :3]


# --- each lobe's Fresnel (brdf.glsl) ------------------------------------------------------------

FRESNEL_COUNT = 4000
MATERIALS = 24      # distinct conductors, so the minimax fit stays cheap


def _fresnel_case():
    n = FRESNEL_COUNT
    mode = np.arange(n) % 4
    cos_theta = np.concatenate([[0.0, 1e-6, 1 / 7, 0.5, 1.0, -0.2, 1.3], RNG.uniform(0, 1, n - 7)])
    a = RNG.uniform(0.0, 1.0, (n, 3))
    b = RNG.uniform(0.0, 1.0, (n, 3))
    metal = RNG.integers(0, MATERIALS, n)
    metal_n = RNG.uniform(0.05, 3.0, (MATERIALS, 3))
    metal_k = RNG.uniform(0.0, 8.0, (MATERIALS, 3))
    conductor = mode == FRESNEL_CONDUCTOR
    a[conductor], b[conductor] = metal_n[metal[conductor]], metal_k[metal[conductor]]
    dielectric = mode == FRESNEL_DIELECTRIC
    a[dielectric, 0] = RNG.uniform(1.0, 2.5, dielectric.sum())   # the IOR; .yz must be ignored
    # param_b: the tinted F0 (Specular Tint up to 2), untinted (F0 itself) on every other row.
    f0 = ((a[dielectric, 0] - 1) / (a[dielectric, 0] + 1)) ** 2
    tint = RNG.uniform(0.0, 2.0, (dielectric.sum(), 3))
    tint[::2] = 1.0
    b[dielectric] = f0[:, None] * tint
    fit = np.zeros((n, 3, fresnel.FIT_PARAMS))
    fit[conductor] = fresnel.fit(metal_n, metal_k)[metal[conductor]]
    return (mode, cos_theta.astype(np.float32).astype(np.float64),
            a.astype(np.float32).astype(np.float64), b.astype(np.float32).astype(np.float64),
            fit.astype(np.float32).astype(np.float64))


FRESNEL_MODE, FRESNEL_COS, FRESNEL_A, FRESNEL_B, FRESNEL_FIT = _fresnel_case()


def _gpu_fresnel():
    # The fitted parameters reach the lobe as material_rows packs them: parameter j of the three
    # channels in fit field j (f0, q1, q2, q3).
    fields = ("fit_f0", "fit_q1", "fit_q2", "fit_q3")
    inputs = {"mode": FRESNEL_MODE.astype(float), "c": FRESNEL_COS, "a": FRESNEL_A, "b": FRESNEL_B}
    inputs.update({f: FRESNEL_FIT[:, :, j] for j, f in enumerate(fields[:FRESNEL_FIT.shape[2]])})
    assign = "".join(f" lobe.{f} = {f};" for f in fields[:FRESNEL_FIT.shape[2]])
    body = ("Lobe lobe; lobe.weight = vec3(1.0); lobe.roughness = 0.5; lobe.texture = -1;"
            " lobe.mode = int(mode + 0.5); lobe.param_a = a; lobe.param_b = b;" + assign +
            " return vec4(lobe_fresnel(lobe, c), 0.0);")
    out = {}
    for i, model in enumerate(FRESNEL_MODELS):
        source = library("common.glsl", "fresnel.glsl", "brdf.glsl", defines={"FRESNEL_MODEL": i})
        out[model] = evaluate_glsl_in_context(source, body, inputs)[:, :3]
    return out


# --- compose, capture and the film (the passes' own programs) -----------------------------------

PASS_H, PASS_W = 7, 13
ORIGIN = np.array([0.3, -0.2, 0.5])


def _view_samples():
    names = ("diffuse_direct", "diffuse_indirect", "glossy_direct", "glossy_indirect",
             "mirror_direct", "mirror_indirect", "capture_diffuse", "diffuse_color", "glossy_color",
             "emission", "environment", "transmission")
    s = {k: RNG.uniform(0.0, 2.0, (PASS_H, PASS_W, 4)).astype(np.float32) for k in names}
    for v in s.values():
        v[..., 3] = 0.0   # what the passes leave there (compose reads emission's alpha as holdout)
    covered = RNG.uniform(size=(PASS_H, PASS_W)) < 0.7
    g_normal = np.zeros((PASS_H, PASS_W, 4), np.float32)
    g_normal[..., :3] = unit(RNG.normal(size=(PASS_H, PASS_W, 3)))
    g_normal[..., 3] = np.where(covered, RNG.integers(1, 4, covered.shape), 0.0)   # material + 1
    g_position = RNG.uniform(-3.0, 3.0, (PASS_H, PASS_W, 4)).astype(np.float32)
    g_position[..., 3] = RNG.uniform(0.5, 9.0, covered.shape)                       # view depth
    g_geometric = np.zeros((PASS_H, PASS_W, 4), np.float32)
    g_geometric[..., :3] = g_normal[..., :3]
    g_geometric[..., 3] = np.where(covered, RNG.integers(1, 6, covered.shape), 0.0)  # object + 1
    g_uv = RNG.uniform(-1, 1, (PASS_H, PASS_W, 4)).astype(np.float32)
    return {**s, "g_normal": g_normal, "g_position": g_position, "g_geometric": g_geometric,
            "g_uv": g_uv}


VIEW = _view_samples()
FILM_CASES = [(ss, width) for ss in (1, 2, 3, 4) for width in (0.01, 1.5, 3.0)]
FILM_W, FILM_H = 7, 5
# Views seen at one sample a pixel, each at another place in it (depth of field, motion blur).
FILM_JITTER_CASES = [(1, 1.5, (0.3, -0.2)), (1, 3.0, (-0.45, 0.41)), (3, 1.5, (-0.4, 0.25))]
FILM_SAMPLES = {ss: RNG.uniform(0.1, 3.0, (FILM_H * ss, FILM_W * ss, 4)).astype(np.float32)
                for ss in (1, 2, 3, 4)}


def _nearest_gbuffer(ss):
    h, w = FILM_H * ss, FILM_W * ss
    covered = RNG.uniform(size=(h, w)) < 0.6
    g = {"g_normal": np.zeros((h, w, 4), np.float32), "g_uv": np.zeros((h, w, 4), np.float32)}
    g["g_normal"][..., 3] = covered
    g["g_position"] = RNG.uniform(0.5, 9.0, (h, w, 4)).astype(np.float32)
    g["g_geometric"] = np.zeros((h, w, 4), np.float32)
    g["g_geometric"][..., 3] = np.where(covered, RNG.integers(1, 9, (h, w)), 0)
    return g


NEAREST = {ss: _nearest_gbuffer(ss) for ss in (1, 2, 3, 4)}


def _gpu_passes():
    import gpu
    from gi_addon.gpu.captures import CAPTURE
    from gi_addon.gpu.gbuffer import GBuffer
    from gi_addon.gpu.passes.compose import COMPOSE
    from gi_addon.gpu.passes.film import Film
    from gi_addon.gpu.programs import Programs
    from gi_addon.gpu.resources import read_texture, texture

    programs = Programs()
    w, h = PASS_W, PASS_H
    inputs = {(k if k.startswith("g_") else f"shaded_{k}"): texture(v) for k, v in VIEW.items()}

    def draw(spec, textures, params, outputs):
        targets = [gpu.types.GPUTexture((w, h), format='RGBA32F') for _ in range(outputs)]
        fb = gpu.types.GPUFrameBuffer(color_slots=tuple(targets))
        with fb.bind():
            gpu.state.viewport_set(0, 0, w, h)
            programs.draw(spec, textures, params)
        return targets

    out = {}
    for transparent in (0, 1):
        targets = draw(COMPOSE, inputs, {"transparent": transparent}, len(COMPOSE.outputs))
        out[f"compose_{transparent}"] = [read_texture(t, w, h) for t in targets]
        if not transparent:
            combined = targets[0]
    atlas, ids = draw(CAPTURE, {**inputs, "shaded_combined": combined}, {"origin": (*ORIGIN, 0.0)}, 2)
    out["capture"] = (read_texture(atlas, w, h), read_texture(ids, w, h))
    def whole_image_film(ss, width, jitter=None):
        # The whole image as one view (a Film that also filters tiles takes the view's size).
        tiles = "samples" in inspect.signature(Film).parameters
        extra = {"samples": (FILM_W * ss, FILM_H * ss)} if tiles else {}
        if jitter is not None:
            extra["jitter"] = jitter
        return Film(programs, FILM_W, FILM_H, ss, width, **extra)

    out["film"] = {}
    for ss, width in FILM_CASES:
        f = whole_image_film(ss, width)
        out["film"][ss, width] = f.read(f.filter(texture(FILM_SAMPLES[ss])))
    out["film_jittered"] = {}
    for ss, width, jitter in FILM_JITTER_CASES:
        f = whole_image_film(ss, width, jitter)
        out["film_jittered"][ss, width, jitter] = f.read(f.filter(texture(FILM_SAMPLES[ss])))
    out["nearest"] = {}
    for ss, g in NEAREST.items():
        f = whole_image_film(ss, 1.5)
        out["nearest"][ss] = f.read(f.nearest(GBuffer.from_arrays(g)))
    return out


# --- the mirror pass's share of a lobe (objects.glsl mirror_share) ------------------------------

SHARE_ROUGHNESS = np.concatenate([np.linspace(0.0, 1.0, 401), [0.1, 0.3, 0.2]])
SHARE_LIMITS = ((0.1, 0.3), (0.05, 0.6), (0.2, 0.2), (0.3, 0.1))   # (limit, end): a blend, a step


def _gpu_mirror_share():
    text = load_glsl("objects.glsl")
    start = text.index("float mirror_share(")
    function = text[start:text.index("\n}\n", start) + 3]
    return {(limit, end): evaluate_glsl_in_context(function, f"mirror_share(r, {limit:.6f}, {end:.6f})",
                                                   {"r": SHARE_ROUGHNESS})[:, 0]
            for limit, end in SHARE_LIMITS}


# Clusters' areas and distances over 18 decades each, every pair (cluster_common.glsl).
SOLID_AREA, SOLID_DISTANCE = (a.ravel() for a in np.meshgrid(10.0 ** np.linspace(-9, 9, 37),
                                                             10.0 ** np.linspace(-9, 9, 37)))


def _gpu_solid_angle():
    text = load_glsl("cluster_common.glsl")
    start = text.index("float localized_solid_angle(")
    function = "#define PI 3.14159265358979\n" + text[start:text.index("\n}\n", start) + 3]
    inputs = {"area": SOLID_AREA, "dist": SOLID_DISTANCE}
    return {form: evaluate_glsl_in_context(function, f"localized_solid_angle(area, dist, {str(form == 'disc').lower()})",
                                           inputs)[:, 0] for form in ("disc", "point")}


@pytest.fixture(scope="module")
def gpu_results():
    def run():
        return {"lights": _gpu_lights(), "shadow": _gpu_shadow(), "world": _gpu_world(CITY),
                "images": _gpu_images(), "fresnel": _gpu_fresnel(), "passes": _gpu_passes(),
                "mirror_share": _gpu_mirror_share(), "solid_angle": _gpu_solid_angle()}

    return run_in_gpu_context(run)


# --- tests: lights ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", [k for k, e in EMITTERS.items() if e.kind != lights.KIND_POINT])
def test_emitter_glossy_glsl_matches_numpy_twin(gpu_results, name):
    """The lobe integrated over a light's cap: within 2 % for 99 % of the lobes that hold at least
    1e-3 of the brightest, the Fresnel direction within 5e-4; a wrong variant, the lobe at the
    light's centre times its irradiance for every cap, would miss by more."""
    e = EMITTERS[name]
    x, r = RAYS[name]
    n, v, alpha = VIEWS[name]
    glossy, rep = gpu_results["lights"][0][name][:, :3], gpu_results["lights"][1][name][:, :3]
    value, direction = glossy_lights.emitter_glossy(e, x, n, v, alpha)
    held = value.max(axis=1) > 1e-3 * value.max()
    assert held.mean() > 0.2
    rel = np.abs(glossy - value)[held].max(axis=1) / value[held].max(axis=1)
    assert np.quantile(rel, 0.99) < 0.02, np.quantile(rel, 0.99)
    # The Fresnel's direction: a rectangle's nearest point on an edge in float32 (5e-4 rad
    # moves the Fresnel by less than 1e-5).
    assert np.abs(rep[held] - direction[held]).max() < 5e-4
    assert np.all(np.isfinite(glossy))
    c, s2, radiance = glossy_lights.emitter_cap(e, x)
    at_centre, _ = brdf.ggx_cap_integral(alpha, n, v, c, s2, integration="point")
    wide = np.sqrt(s2) >= glossy_lights.POINT_CAP * alpha      # caps wide beside the lobe
    if wide[held].mean() > 0.2:
        wrong = np.abs(at_centre[:, None] * radiance - value)[held & wide].max(axis=1) / value[held & wide].max(axis=1)
        assert np.quantile(wrong, 0.5) > 0.05


@pytest.mark.parametrize("name", list(EMITTERS))
def test_emitter_radiance_along_glsl_matches_numpy_twin(gpu_results, name):
    e = EMITTERS[name]
    x, r = RAYS[name]
    got = gpu_results["lights"][2][name][:, :3]
    expect = lights.emitter_radiance_along(e, x, r)
    # Rays grazing the light's edge may fall either side in float32: leave out those within
    # 1e-4 (relative) of it or within 1e-3 of an area light's plane, and no others.
    margin = _edge_margin(e, x, r)
    keep = margin > 1e-4
    assert keep.mean() > 0.98
    np.testing.assert_allclose(got[keep], expect[keep], rtol=2e-6)
    hits = (expect[keep] > 0).any(axis=1).mean()
    if e.kind == lights.KIND_POINT:
        assert not np.any(expect)
    else:
        assert 0.15 < hits < 0.85, hits


def _edge_margin(e, x, r):
    if e.kind == lights.KIND_POINT:
        return np.ones(len(x))
    if e.kind == lights.KIND_DISTANT:
        h = max(e.radius, 1e-6)
        return np.abs(r @ -e.direction - np.cos(h)) / (1 - np.cos(h))
    c = e.position - x
    if e.kind == lights.KIND_DISC:
        t = np.sum(c * r, axis=1)
        return np.abs(np.linalg.norm(c - r * t[:, None], axis=1) / e.radius - 1.0)
    denom = r @ e.direction
    t = (c @ e.direction) / np.where(np.abs(denom) > 1e-30, denom, 1e-30)
    hit = x + r * t[:, None] - e.position
    a = hit @ e.axis_u / (e.axis_u @ e.axis_u)
    b = hit @ e.axis_v / (e.axis_v @ e.axis_v)
    if e.ellipse:
        edge = np.abs(np.hypot(a, b) - 1.0)
    else:
        edge = np.minimum(np.abs(np.abs(a) - 1), np.abs(np.abs(b) - 1))
    return np.where(np.abs(denom) < 1e-3, 0.0, edge)


# --- tests: shadow maps -------------------------------------------------------------------------

def _shadow_twin(maps, inputs, size=SHADOW_SIZE):
    return lights.shadow_compare(maps, inputs["uv"], inputs["layer"].astype(int), size,
                                 inputs["receiver"], inputs["bias"])


def test_shadow_map_array_layers_are_read_where_numpy_holds_them(gpu_results):
    fetched = gpu_results["shadow"][1]
    np.testing.assert_array_equal(fetched, [SHADOW_MAPS[0, 5, 3], SHADOW_MAPS[17, 15, 15],
                                            SHADOW_MAPS[9, 0, 7]])


def test_shadow_compare_glsl_matches_numpy_twin(gpu_results):
    got = gpu_results["shadow"][0]
    expect = _shadow_twin(SHADOW_MAPS, SHADOW_INPUTS)
    error = np.abs(got - expect)
    assert error.max() <= 1e-5, error.max()
    # Penumbrae (fractions strictly between 0 and 1) as well as lit and shadowed receivers.
    partial = (expect > 1e-3) & (expect < 1 - 1e-3)
    assert partial.mean() > 0.05 and (expect == 0).mean() > 0.1 and (expect == 1).mean() > 0.1
    # A twin without the half-texel offset, or one reading the next layer, fails by far.
    shifted = dict(SHADOW_INPUTS, uv=SHADOW_INPUTS["uv"] + 0.5 / SHADOW_SIZE)
    assert np.abs(got - _shadow_twin(SHADOW_MAPS, shifted)).max() > 0.3
    other_layer = dict(SHADOW_INPUTS, layer=(SHADOW_INPUTS["layer"] + 1) % SHADOW_LAYERS)
    assert np.abs(got - _shadow_twin(SHADOW_MAPS, other_layer)).max() > 0.5


def _cone_twin(inputs, **change):
    i = dict(inputs, **change)
    slope = lights.receiver_slope(i["normal"], i["axis_x"], i["axis_y"], i["travel"], i["texel_world"])
    return lights.cone_shadow_compare(SHADOW_MAPS, i["uv"], i["layer"].astype(int), SHADOW_SIZE,
                                      i["receiver"], i["bias"], i["texel_world"], i["spread"],
                                      i["depth_min"], i["rotation"], slope)


def test_cone_shadow_compare_glsl_matches_numpy_twin(gpu_results):
    """A sun direction's soft shadow of its cone: within 1e-4 of the twin where no tap sits on a
    texel's edge (float32 against float64 moves a tap across one for a few in a thousand), soft
    values in between, and a twin with its taps unturned, or its penumbra from the receiver's
    depth instead of the blockers', misses by far."""
    got = gpu_results["shadow"][2]
    expect = _cone_twin(CONE_INPUTS)
    error = np.abs(got - expect)
    assert np.quantile(error, 0.99) <= 1e-4 and np.mean(error > 1e-4) < 0.01, (np.quantile(error, 0.99), np.mean(error > 1e-4))
    soft = (expect > 0.02) & (expect < 0.98) & (np.abs(expect - _shadow_twin(SHADOW_MAPS, CONE_INPUTS)) > 0.05)
    assert soft.mean() > 0.25 and (expect == 1).mean() > 0.1, (soft.mean(), (expect == 1).mean())
    unturned = _cone_twin(CONE_INPUTS, rotation=np.zeros_like(CONE_INPUTS["rotation"]))
    assert np.mean(np.abs(got - unturned) > 0.05) > 0.1
    from_receiver = _cone_twin(CONE_INPUTS, depth_min=CONE_INPUTS["depth_min"] * 0 + 5.0)
    assert np.mean(np.abs(got - from_receiver) > 0.05) > 0.1
    flat = _cone_twin(CONE_INPUTS, normal=np.tile([0.0, 0.0, 1.0], (len(got), 1)))
    assert np.mean(np.abs(got - flat) > 0.05) > 0.05


def test_receiver_slope_glsl_matches_numpy_twin(gpu_results):
    i = CONE_INPUTS
    got = gpu_results["shadow"][4]
    expect = lights.receiver_slope(i["normal"], i["axis_x"], i["axis_y"], i["travel"], i["texel_world"])
    assert np.abs(got - expect).max() <= 1e-4 * np.abs(expect).max()
    assert np.abs(expect / i["texel_world"][:, None]).max() == pytest.approx(lights.CONE_MAX_SLOPE)


def test_pixel_rotation_glsl_matches_numpy_twin(gpu_results):
    got = gpu_results["shadow"][3]
    px = CONE_INPUTS["pixel"]
    expect = lights.pixel_rotation(px[:, 0], px[:, 1])
    turn = np.abs(np.angle(np.exp(1j * (got - expect))))
    assert np.quantile(turn, 0.99) < 1e-3, np.quantile(turn, 0.99)
    assert np.std(expect) > 1.5          # spread over the turn, not one angle


def test_cone_spread_shares_a_suns_cap():
    """Each of K directions stands for 1/K of the cap's solid angle; one direction of a sun of
    angular radius σ is the sun itself (tan σ), and no sun has none."""
    def sun(radius):
        return lights.Emitter("Sun", lights.KIND_DISTANT, np.ones(3), np.zeros(3), np.array([0.0, 0, -1]),
                              radius=radius)
    e = sun(0.2)
    assert lights.cone_spread(e, 1) == pytest.approx(np.tan(0.2), rel=1e-9)
    half = np.arctan([lights.cone_spread(e, k) for k in (4, 16)])
    assert (1 - np.cos(half)) * np.array([4, 16]) == pytest.approx(np.full(2, 1 - np.cos(0.2)), rel=1e-9)
    wide = sun(np.pi)
    assert np.isfinite(lights.cone_spread(wide, 1)) and lights.cone_spread(wide, 32) > 0.2
    assert lights.cone_spread(sun(0.0), 4) == 0.0


def test_shadow_compare_reads_a_tile_of_a_cube_atlas_layer():
    """With a tile origin the same test reads one face of a six-face atlas."""
    atlas = np.concatenate(list(SHADOW_MAPS[:6]), axis=1)[None]        # (1, S, 6S)
    n = 500
    uv, face = RNG.uniform(-0.1, 1.1, (n, 2)), RNG.integers(0, 6, n)
    receiver, bias = RNG.uniform(0.95, 2.1, n), np.full(n, 0.01)
    tiled = lights.shadow_compare(atlas, uv, np.zeros(n, int), SHADOW_SIZE, receiver, bias,
                                  np.stack([face * SHADOW_SIZE, np.zeros(n, int)], 1))
    np.testing.assert_array_equal(tiled, lights.shadow_compare(SHADOW_MAPS, uv, face, SHADOW_SIZE,
                                                               receiver, bias))


# --- tests: the world ---------------------------------------------------------------------------

# How far the GPU's equirect_uv may put a lookup, in radians: atan(y, x) is good to 3.4e-6 on
# llvmpipe, acos to 1.6e-4 (Mesa's approximation; real GPUs do better), and the rotated direction's
# float32 rounding moves u by about 1e-7 / sin θ and, near the poles, v too. Margins of 2-3x.
ATAN_ERROR, ACOS_ERROR, ROTATION_ERROR = 1e-5, 3e-4, 3e-7


def _map_geometry(d, width, height):
    """Texel coordinates (x, y) of world directions in a width × height equirect map, and how
    far (in texels, along x and y) the GPU's coordinates may lie from them."""
    m = d @ WORLD_ROTATION                                        # R^T d
    uv = worldmath.equirect_uv(m)
    sin_theta = np.hypot(m[:, 0], m[:, 1]) / np.linalg.norm(m, axis=1)
    dx = width / (2 * np.pi) * (ATAN_ERROR + ROTATION_ERROR / np.maximum(sin_theta, 1e-7))
    # z rounded by ROTATION_ERROR moves acos(z) by that over sin θ, at most sqrt(2 ROTATION_ERROR).
    dy = height / np.pi * (ACOS_ERROR + np.minimum(ROTATION_ERROR / np.maximum(sin_theta, 1e-7),
                                                   np.sqrt(2 * ROTATION_ERROR)))
    return uv[:, 0] % 1.0 * width, uv[:, 1] * height, dx, dy


def _lookup_tolerance(img, x, y, wrap_x, dx, dy, scale):
    """|GPU − twin| allowed for a bilinear lookup whose coordinates may be off by (dx, dy)
    texels: 1e-5 relative, plus (2⁻⁸ + dx + dy) times the spread of the texels around it (GPUs
    interpolate with 8 fractional bits; a bilinear function moves by at most the largest
    neighbouring difference per texel)."""
    near = neighbourhood(img, x, y, wrap_x, reach=1) * scale
    spread = near.max(axis=0) - near.min(axis=0)
    return 1e-5 * np.abs(near).max(axis=0) + (2.0 ** -8 + dx + dy)[:, None] * spread


def test_world_map_uv_glsl_matches_numpy_twin(gpu_results):
    city = CITY[0].pixels
    h, w = city.shape[:2]
    got = gpu_results["world"]["city"]["uv"].astype(np.float64)
    expect = worldmath.world_map_uv(CITY_WORLD, WORLD_DIRS, w)
    # On the padded map u' and u' ± w/(w + 2) are the same texel (the wrapped columns): compare
    # positions on the circle of the inner w texels, as angles.
    texel = lambda u: u * (w + 2) - 1.0
    du = (texel(got[:, 0]) - texel(expect[:, 0]) + w / 2) % w - w / 2
    _, _, dx, dy = _map_geometry(WORLD_DIRS, w, h)
    assert np.all(np.abs(du) <= dx), np.abs(du / dx).max()
    dv = np.abs(got[:, 1] - expect[:, 1]) * h
    assert np.all(dv <= dy), (dv / dy).max()
    assert np.all((got[:, 0] > 0.5 / (w + 2)) & (got[:, 0] < (w + 1.5) / (w + 2)))
    # The rotation matters: R instead of R^T puts the lookups elsewhere.
    wrong = worldmath.world_map_uv(World(texture=0, world_from_texture=WORLD_ROTATION.T), WORLD_DIRS, w)
    assert np.median(np.abs(wrong[:, 1] - got[:, 1])) > 0.02


def test_world_radiance_glsl_matches_numpy_bilinear_twin(gpu_results):
    city = CITY
    pixels = city[0].pixels
    h, w = pixels.shape[:2]
    g = gpu_results["world"]["city"]
    got = g["radiance"]
    expect = worldmath.world_radiance(CITY_WORLD, city, WORLD_DIRS)
    x, y, dx, dy = _map_geometry(WORLD_DIRS, w, h)
    tol = _lookup_tolerance(pixels, x, y, True, dx, dy, CITY_WORLD.strength)
    excess = np.abs(got - expect) - tol
    assert excess.max() <= 0.0, (excess.max(), WORLD_DIRS[excess.max(axis=1).argmax()])
    assert expect.max() > 1000.0                          # the sun is among the lookups
    # At the GPU's own coordinates the filtering itself agrees to float32 and the filter's bits.
    gx, gy = g["uv"][:, 0].astype(np.float64) * (w + 2) - 1.0, g["uv"][:, 1].astype(np.float64) * h
    at_gpu_uv = worldmath.bilinear(pixels[..., :3], gx, gy, wrap_x=True) * CITY_WORLD.strength
    zero = np.zeros(len(gx))
    assert np.all(np.abs(got - at_gpu_uv) <= _lookup_tolerance(pixels, gx, gy, True, zero, zero,
                                                               CITY_WORLD.strength))
    # The nearest texel (the twin before it was bilinear) fails the same tolerance.
    nearest = pixels[np.clip(y.astype(int), 0, h - 1), np.clip(x.astype(int), 0, w - 1), :3]
    assert (np.abs(got - nearest * CITY_WORLD.strength) > tol).mean() > 0.3


def test_world_radiance_is_seamless_across_u_and_clamped_at_the_poles():
    img = Image("ramp", np.ones((4, 8, 4), np.float32))
    img.pixels[..., 0] = np.arange(8)[None, :]           # columns 0..7
    img.pixels[..., 1] = np.arange(4)[:, None]           # rows 0..3
    world = World(texture=0)
    # Map -X is u = 0 = 1, halfway between the centres of the last and the first column.
    seam = worldmath.world_radiance(world, [img], np.array([[-1.0, 1e-9, 0.0], [-1.0, -1e-9, 0.0]]))
    np.testing.assert_allclose(seam[:, 0], [3.5, 3.5], atol=1e-6)
    # Straight up and down read the edge rows only (clamp to edge, no wrap over the pole).
    poles = worldmath.world_radiance(world, [img], np.array([[1e-6, 0, 1.0], [1e-6, 0, -1.0]]))
    np.testing.assert_allclose(poles[:, 1], [3.0, 0.0], atol=1e-6)


def test_world_radiance_rough_glsl_matches_numpy_twin(gpu_results):
    city = CITY
    pixels = city[0].pixels
    got = gpu_results["world"]["city"]["rough"]
    expect = worldmath.world_radiance_rough(CITY_WORLD, city, WORLD_DIRS, ROUGHNESS)
    levels = worldmath.prefiltered_levels(CITY_WORLD, city)
    rows, width = levels.shape[:2]
    level_rows = rows // worldmath.ROUGH_LEVELS
    x, y, dx, dy = _map_geometry(WORLD_DIRS, *pixels.shape[1::-1])
    tol = _lookup_tolerance(pixels, x, y, True, dx, dy, CITY_WORLD.strength)
    lx, ly, ldx, ldy = _map_geometry(WORLD_DIRS, width, level_rows)
    for level in range(worldmath.ROUGH_LEVELS):
        band_y = np.clip(ly, 0.5, level_rows - 0.5) + level * level_rows
        tol = tol + _lookup_tolerance(levels, lx, band_y, False, ldx, ldy, CITY_WORLD.strength)
    excess = np.abs(got - expect) - tol
    assert excess.max() <= 0.0, excess.max()
    # Roughness matters: the sharp map and the rough levels differ by far more.
    sharp = worldmath.world_radiance(CITY_WORLD, city, WORLD_DIRS)
    rough = ROUGHNESS > 0.5
    assert np.median(np.abs(expect - sharp)[rough] / (sharp[rough] + 1e-3)) > 0.05
    # Interpolating between the wrong levels (a quarter of the range up) fails.
    wrong = worldmath.world_radiance_rough(CITY_WORLD, city, WORLD_DIRS, np.minimum(ROUGHNESS + 0.25, 1))
    assert (np.abs(got - wrong) > tol).mean() > 0.3


def test_world_rough_levels_are_seamless_at_the_u_seam():
    """The levels carry a wrapped column on either side on the GPU (gpu/resources.py), so just
    after u = 0 and just before u = 1 a level reads the same blend of its first and last
    columns; clamped to the edge instead, the two would differ (city.exr: by up to 63 % at
    level 1, before the padding)."""
    levels = worldmath.prefiltered_levels(CITY_WORLD, CITY)
    rows, width = levels.shape[:2]
    uv = np.array([[1e-6, 0.6], [1.0 - 1e-6, 0.6]])
    y = np.full(2, 0.6 / worldmath.ROUGH_LEVELS * rows)           # level 1's band
    got = worldmath.world_rough_level(levels, uv, 1)
    np.testing.assert_allclose(got[0], got[1], rtol=1e-4)
    clamped = worldmath.bilinear(levels[..., :3], np.array([0.5, width - 0.5]), y)
    assert np.abs(clamped[0] - clamped[1]).max() > 1e-3 * np.abs(clamped).max()


def test_uniform_world_glsl_matches_numpy_at_every_roughness(gpu_results):
    g = gpu_results["world"]["uniform"]
    expect = worldmath.world_radiance_rough(UNIFORM_WORLD, [], WORLD_DIRS, ROUGHNESS)
    np.testing.assert_allclose(g["rough"], expect, rtol=1e-6)
    np.testing.assert_allclose(g["radiance"], worldmath.world_radiance(UNIFORM_WORLD, [], WORLD_DIRS),
                               rtol=1e-6)
    color = np.broadcast_to(UNIFORM_WORLD.color, expect.shape)
    np.testing.assert_allclose(expect, color)
    np.testing.assert_allclose(g["irradiance"], np.pi * color, rtol=2e-5)


def test_world_irradiance_glsl_matches_numpy_twin(gpu_results):
    city = CITY
    got = gpu_results["world"]["city"]["irradiance"]
    expect = worldmath.irradiance(CITY_WORLD, city, WORLD_DIRS)
    np.testing.assert_allclose(got, expect, rtol=2e-5, atol=2e-5 * expect.max())
    assert expect.max() > 3 * expect.min()                # lit unevenly: the sun and the sky


# --- tests: images ------------------------------------------------------------------------------

def _below_first_texel_centre():
    """Lookups whose first texel is i0 = −1 on an axis (fract(u)·w < ½ or fract(v)·h < ½): the
    wrap to the image's last column or row."""
    out = np.zeros(len(IMAGE_INDEX), bool)
    for k, image in enumerate(IMAGES):
        h, w = image.pixels.shape[:2]
        sel = IMAGE_INDEX == k
        p = (IMAGE_UV[sel].astype(np.float32) % np.float32(1.0)) * np.array([w, h], np.float32) - 0.5
        out[sel] = np.any(p < 0.0, axis=1)
    return out


def test_image_rgb_glsl_matches_numpy_twin_across_the_atlas(gpu_results):
    got = gpu_results["images"]
    expect = textures.image_rgb(IMAGES, IMAGE_INDEX, IMAGE_UV)
    keep = ~_below_first_texel_centre()
    assert keep.mean() > 0.7
    np.testing.assert_allclose(got[keep], expect[keep], rtol=2e-6, atol=2e-6)
    assert np.all(expect[IMAGE_INDEX < 0] == 1.0) and (IMAGE_INDEX < 0).sum() > 100
    # Real lookups in every image, repeated outside [0, 1] and wrapping from the last texel to
    # the first; a twin that clamps at the edges instead is caught there.
    for k in range(len(IMAGES)):
        assert np.ptp(expect[keep & (IMAGE_INDEX == k)]) > 1.0
    outside = keep & (IMAGE_INDEX >= 0) & np.any((IMAGE_UV < 0) | (IMAGE_UV > 1), axis=1)
    assert outside.sum() > 1000
    seam = keep & (IMAGE_INDEX >= 0) & np.any(np.abs(IMAGE_UV - np.round(IMAGE_UV)) < 1e-6, axis=1)
    assert seam.sum() > 50
    clamped = _image_clamped(IMAGE_INDEX[seam], IMAGE_UV[seam])
    assert np.abs(got[seam] - clamped).max() > 0.5


def test_image_rgb_glsl_wraps_below_the_first_texel_centre(gpu_results):
    """Within half a texel of an image's left or bottom edge the lookup wraps to its last texel
    (images.glsl once did it with %, which GLSL leaves undefined for negative operands)."""
    wrap = _below_first_texel_centre() & (IMAGE_INDEX >= 0)
    assert wrap.sum() > 300
    expect = textures.image_rgb(IMAGES, IMAGE_INDEX[wrap], IMAGE_UV[wrap])
    np.testing.assert_allclose(gpu_results["images"][wrap], expect, rtol=2e-6, atol=2e-6)


def _image_clamped(index, uv):
    out = np.zeros((len(index), 3))
    for i, (k, (u, v)) in enumerate(zip(index, uv)):
        px = IMAGES[k].pixels
        h, w = px.shape[:2]
        x, y = np.clip((u % 1.0) * w - 0.5, 0, w - 1), np.clip((v % 1.0) * h - 0.5, 0, h - 1)
        x0, y0 = int(min(np.floor(x), w - 2)), int(min(np.floor(y), h - 2))
        fx, fy = x - x0, y - y0
        c = px[y0:y0 + 2, x0:x0 + 2, :3].astype(np.float64)
        out[i] = ((c[0, 0] * (1 - fx) + c[0, 1] * fx) * (1 - fy) +
                  (c[1, 0] * (1 - fx) + c[1, 1] * fx) * fy)
    return out


def test_image_rgb_wraps_with_repeat_and_weights_texel_centres():
    img = Image("ramp", np.zeros((2, 4, 4), np.float32))
    img.pixels[..., 0] = np.arange(4)[None, :]
    img.pixels[..., 1] = np.arange(2)[:, None]
    uv = np.array([[0.125, 0.25], [0.0, 0.25], [1.0, 0.25], [-0.875, 0.75], [0.25, 0.0]])
    got = textures.image_rgb([img], np.zeros(len(uv), int), uv)
    np.testing.assert_allclose(got[:, 0], [0.0, 1.5, 1.5, 0.0, 0.5])   # centre, seam (3|0), wrap
    np.testing.assert_allclose(got[:, 1], [0.0, 0.0, 0.0, 1.0, 0.5])   # v = 0 is between rows 1|0


# --- tests: each lobe's Fresnel -----------------------------------------------------------------

def _fresnel_twin(model):
    out = np.zeros((FRESNEL_COUNT, 3))
    for mode in (FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR, FRESNEL_F82):
        sel = FRESNEL_MODE == mode
        out[sel] = brdf.lobe_fresnel(mode, FRESNEL_A[sel], FRESNEL_B[sel], FRESNEL_COS[sel], model,
                                     fit_params=FRESNEL_FIT[sel])
    return out


@pytest.mark.parametrize("model", FRESNEL_MODELS)
def test_lobe_fresnel_glsl_matches_numpy_twin_for_every_mode(gpu_results, model):
    got = gpu_results["fresnel"][model]
    expect = _fresnel_twin(model)
    for mode in (FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR, FRESNEL_F82):
        sel = FRESNEL_MODE == mode
        error = np.abs(got[sel] - expect[sel]).max()
        assert error <= 1e-5, (model, mode, error)
    assert np.all(expect[FRESNEL_MODE == FRESNEL_NONE] == 1.0)
    # Untinted, a dielectric lobe's Fresnel is the real one at the IOR's .x; tinted, it is not.
    sel = FRESNEL_MODE == FRESNEL_DIELECTRIC
    untinted = sel & (np.cumsum(sel) % 2 == 1)
    real = fresnel.exact(FRESNEL_COS[untinted, None], FRESNEL_A[untinted, :1], 0.0)
    np.testing.assert_allclose(expect[untinted], np.broadcast_to(real, (untinted.sum(), 3)), atol=1e-7)
    assert np.abs(expect[sel & ~untinted] - expect[sel & ~untinted][:, :1]).max() > 0.01
    # The define chose this model: every other model's conductor Fresnel is off by far more.
    sel = FRESNEL_MODE == FRESNEL_CONDUCTOR
    for other in FRESNEL_MODELS:
        if {other, model} != {"schlick", "lazanyi"}:   # the same formula, written twice
            if other != model:
                assert np.abs(got[sel] - _fresnel_twin(other)[sel]).max() > 1e-3, (model, other)


def test_lobe_fresnel_fits_the_parameters_itself_when_not_given():
    a, b = np.array([[0.16, 0.42, 1.38]]), np.array([[3.6, 2.47, 1.92]])
    c = np.array([0.3])
    np.testing.assert_allclose(brdf.lobe_fresnel(FRESNEL_CONDUCTOR, a, b, c, 'fitted'),
                               fresnel.fitted(c[:, None], fresnel.fit(a, b)))
    with pytest.raises(ValueError):
        brdf.lobe_fresnel(FRESNEL_CONDUCTOR, a, b, c, 'no such model')


# --- tests: compose, capture, film --------------------------------------------------------------

def _samples(**zeroed):
    s = {k: v.astype(np.float64) for k, v in VIEW.items()}
    for k in zeroed:
        s[k] = np.zeros_like(s[k])
    return s


ALL = ("diffuse_direct", "diffuse_indirect", "glossy_direct", "glossy_indirect", "mirror_direct",
       "mirror_indirect", "capture_diffuse", "emission", "environment", "transmission")


def _only(*keep):
    """The samples with every radiance buffer but `keep` zeroed (the colour kept)."""
    return _samples(**{k: 0 for k in ALL if k not in keep})


def test_compose_glsl_matches_shaded_radiance(gpu_results):
    combined, dd, di, gd, gi = gpu_results["passes"]["compose_0"]
    covered = VIEW["g_normal"][..., 3] > 0.5

    def close(got, samples):
        np.testing.assert_allclose(got[..., :3], reflections.shaded_radiance(samples), rtol=2e-6)

    close(combined, _samples())
    np.testing.assert_array_equal(combined[..., 3], 1.0)
    close(dd, _only("diffuse_direct"))
    close(di, _only("diffuse_indirect", "capture_diffuse"))
    assert np.abs(di[..., :3] - reflections.shaded_radiance(_only("diffuse_indirect"))).max() > 0.1
    close(gd, _only("glossy_direct", "mirror_direct"))
    close(gi, _only("glossy_indirect", "mirror_indirect"))
    # Film > Transparent: no world in Combined, alpha = coverage.
    transparent = gpu_results["passes"]["compose_1"][0]
    close(transparent, _samples(environment=0))
    np.testing.assert_array_equal(transparent[..., 3], covered.astype(np.float32))
    # The world is a real part of Combined here, and leaving out the colour would be caught.
    assert np.abs(combined - transparent)[..., :3].mean() > 0.5
    # So is the light through glass.
    assert np.abs(combined[..., :3] - reflections.shaded_radiance(_samples(transmission=0))).max() > 0.1
    s = _samples()
    s["diffuse_color"] = np.ones_like(s["diffuse_color"])
    assert np.abs(combined[..., :3] - reflections.shaded_radiance(s)).max() > 0.1


def test_capture_glsl_matches_capture_from_samples(gpu_results):
    atlas, ids = gpu_results["passes"]["capture"]
    twin = reflections.capture_from_samples(_samples(), ORIGIN, 0)
    covered = VIEW["g_normal"][..., 3] > 0.5
    np.testing.assert_allclose(atlas[..., :3], twin.atlas[..., :3], rtol=2e-6)
    np.testing.assert_allclose(atlas[..., 3], twin.atlas[..., 3], rtol=2e-6)
    assert np.all(atlas[..., 3][~covered] == reflections.SKY_DISTANCE) and (~covered).any()
    np.testing.assert_array_equal(np.rint(ids[..., 0]).astype(int), twin.ids)
    np.testing.assert_allclose(ids[..., 1], np.where(covered, twin.atlas[..., 3], 0.0), rtol=2e-6)
    # The surfaces' normals, octahedral in .zw (what the clusters' areas are made from).
    normals = np.where(covered[..., None], cubemap.oct_decode(ids[..., 2:4].astype(np.float64)), 0.0)
    np.testing.assert_allclose(normals, twin.normals, atol=2e-6)
    np.testing.assert_allclose(twin.normals[covered], unit(VIEW["g_normal"][..., :3][covered]), atol=1e-6)
    assert np.all(ids[..., 2:4][~covered] == 0.0)
    assert len(twin.seen) >= 3
    wrong = reflections.capture_from_samples(_samples(), ORIGIN + 0.1, 0)
    assert np.abs(atlas[..., 3] - wrong.atlas[..., 3])[covered].max() > 0.05


@pytest.mark.parametrize("ss,width", FILM_CASES)
def test_film_glsl_matches_resolve(gpu_results, ss, width):
    got = gpu_results["passes"]["film"][ss, width]
    expect = filmmath.resolve(FILM_SAMPLES[ss].astype(np.float64), ss, width)
    assert got.shape == (FILM_H, FILM_W, 4)
    np.testing.assert_allclose(got, expect, rtol=1e-5)
    # Another filter width gives another image (except where both pick the same single sample).
    other = filmmath.resolve(FILM_SAMPLES[ss].astype(np.float64), ss, 1.5 if width != 1.5 else 3.0)
    if not (ss == 1 and width == 0.01):
        assert np.abs(got - other).max() > 1e-2


@pytest.mark.parametrize("ss,width,jitter", FILM_JITTER_CASES)
def test_film_glsl_of_a_jittered_view_matches_resolve(gpu_results, ss, width, jitter):
    got = gpu_results["passes"]["film_jittered"][ss, width, jitter]
    expect = filmmath.resolve(FILM_SAMPLES[ss].astype(np.float64), ss, width, jitter)
    np.testing.assert_allclose(got, expect, rtol=1e-5)
    # The jitter moves the weights: the unjittered film is another image.
    assert np.abs(got - filmmath.resolve(FILM_SAMPLES[ss].astype(np.float64), ss, width)).max() > 1e-2


def test_a_jittered_filter_weighs_each_sample_by_its_distance_from_the_pixels_centre():
    """filter_taps(ss, width, jitter): sample t sits (t + ½ + jitter − ss/2)/ss pixels from the
    centre; its weight is Blackman–Harris there (the same filter moved, not another one)."""
    for ss, width, jitter in FILM_JITTER_CASES:
        t, w = filmmath.filter_taps(ss, width, jitter[0])
        np.testing.assert_allclose(w, filmmath.blackman_harris((t + 0.5 + jitter[0] - 0.5 * ss) / ss, width))
        # Every sample within the support is a tap.
        dist = (np.arange(-10, 10) + 0.5 + jitter[0] - 0.5 * ss) / ss
        assert np.count_nonzero(np.abs(dist) < width) == len(t)


@pytest.mark.parametrize("ss", [1, 2, 3, 4])
def test_film_nearest_glsl_matches_nearest_sample(gpu_results, ss):
    from gi_addon.render_passes import BACKGROUND_DEPTH
    g = NEAREST[ss]
    got = gpu_results["passes"]["nearest"][ss]
    covered = g["g_normal"][..., 3] > 0.5
    depth = np.where(covered, g["g_position"][..., 3], BACKGROUND_DEPTH)
    obj = np.where(covered, g["g_geometric"][..., 3], 0.0)
    np.testing.assert_array_equal(got[..., 0], filmmath.nearest_sample(depth, ss))
    np.testing.assert_array_equal(got[..., 1], filmmath.nearest_sample(obj, ss))
    if ss > 1:  # the sample next to the centre one is another sample
        assert np.any(got[..., 0] != depth[ss // 2 - 1::ss, ss // 2 - 1::ss][:FILM_H, :FILM_W])


@pytest.mark.parametrize("limit, end", SHARE_LIMITS)
def test_mirror_share_glsl_matches_numpy_twin(gpu_results, limit, end):
    got = gpu_results["mirror_share"][limit, end]
    expect = reflections.mirror_share(SHARE_ROUGHNESS, limit, end)
    np.testing.assert_allclose(got, expect, atol=1e-6)
    # Not trivial: 1 at and below the limit, 0 past the end, and between them neither.
    assert np.all(expect[SHARE_ROUGHNESS <= limit] == 1.0) and np.all(expect[SHARE_ROUGHNESS >= max(end, limit + 1e-9)] == 0.0)
    between = (SHARE_ROUGHNESS > limit) & (SHARE_ROUGHNESS < end)
    assert (end <= limit) or (0.0 < expect[between].min() and expect[between].max() < 1.0)


@pytest.mark.parametrize("form", ["disc", "point"])
def test_localized_solid_angle_glsl_matches_numpy_over_eighteen_decades(gpu_results, form):
    """A cluster's solid angle in float32, from clusters a nanometre² to 10⁹ m² seen from 1 nm to
    10⁹ m: within 1e-5 of the twin (relative) where the twin is a normal float32; the
    cancelling form 1 − 1/sqrt(1 + x) it replaced, in float32, gave 0 for the far clusters."""
    from gi_addon.core import clusters
    got = gpu_results["solid_angle"][form]
    expect = clusters.localized_solid_angle(SOLID_AREA, SOLID_DISTANCE, form)
    assert np.all(np.isfinite(got))
    normal = expect > 1e-30
    np.testing.assert_allclose(got[normal], expect[normal], rtol=1e-5)
    assert np.all(got[~normal] <= 1e-30)
    if form == "disc":
        x = (SOLID_AREA / (np.pi * SOLID_DISTANCE ** 2)).astype(np.float32)
        old = 2.0 * np.pi * (np.float32(1.0) - np.float32(1.0) / np.sqrt(np.float32(1.0) + x))
        far = normal & (x < 1e-8)
        assert far.sum() > 50 and np.all(old[far] == 0.0) and np.all(got[far] > 0.0)

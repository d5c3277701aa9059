"""Virtual point lights from light paths traced on the CPU (method IV's first step).

Light paths start at every emitter in proportion to its power (luminance of its flux):
- point and spot lights: directions uniform in the spot's cone (the sphere for a point), each
  weighted by the intensity and the spot's smooth edge; a sized point light emits from its
  centre with the intensity of its disc (L·πr², what its soft falloff gives far away);
- area lights: points uniform on the rectangle, square, disk or ellipse, directions
  cosine-distributed about its normal (Lambertian; the Spread is not modelled);
- suns: parallel rays through a disc as wide as the scene's bounding sphere, within the sun's
  angular radius;
- the world: directions drawn from its map's luminance × solid angle (uniform for a plain
  colour), entering through the same disc turned towards them; their flux is L/pdf × the
  disc's area;
- emissive meshes: triangles drawn by emitted power, points uniform on them, directions
  cosine-distributed on either side (Cycles' emission is two-sided).
Each hit on a surface with a diffuse colour or a lobe at least Quality.vpl_glossy_roughness
rough leaves a VPL (position, normal turned towards the light, intensity flux × albedo / π, the
albedo's image texture read at the hit's UV; its strongest such lobe's flux × weight × Fresnel
and α, at least Quality.vpl_glossy_widen², and the direction the light came from: core/vpl.py). Sharper lobes leave none (they
would be spikes, caustics that VPLs cannot carry); the path goes on through them. The path then scatters: diffusely (cosine-distributed) or off one
of the material's GGX lobes (a GGX half vector, weighted by F·G2·(v·h)/((n·v)(n·h))), chosen by
their reflectances, with Russian roulette on the throughput (survival min(1, max weight)), for at
most Quality.vpl_bounces surfaces (by default as many as the scene's Light Paths allow diffuse
bounces). Paths are traced until at least Quality.vpl_count VPLs are
made; every path's flux is the emitters' total over the number of paths started, so the VPLs'
light does not depend on how many came of each. Where and in which direction a path starts
comes from the path's own random numbers, or (Quality.vpl_sampling 'halton') from its source's
scrambled Halton points (core/sequences.py): then the first bounce's VPLs cover the scene evenly
and their light varies less with the seed. How it scatters and whether it survives comes from the
path's own random numbers (core/sequences.PathRandom: the seed, its source, its number), so a
path is the same whatever the other paths do: when an object moves between two frames, only the
paths that meet it change, and a moving light's paths move with it. One seed
(Quality.vpl_seed), so a frame's VPLs are the same on every render. The rays go to the ray tracer's worker processes
(cpu/raytrace.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core import brdf, lights as lightmath, patterns, world as worldmath
from ..core.color import LUMINANCE_WEIGHTS as LUMINANCE
from ..core.cubemap import orthonormal_basis
from ..core.sequences import PathRandom, ScrambledHalton, Stream
from ..core.quality import Quality
from ..core.vpl import VPLs
from ..scene import FRESNEL_F82, Scene
from .raytrace import COORDINATE_SLACK, RayTracer
from .reflections import surface_at

# A path leaves a surface this far off it, relative to the longest edge of the triangle it
# leaves (plus float32's ulps of its coordinates), so it does not hit the surface it leaves: the
# same at any scale, and local (relative to the scene's radius, a sphere 10⁷ m away moved every
# path 10 m off the room's walls, and the room lost its second bounce).
LEAVE_OFFSET = 1e-6
# Rounds of paths at most, when many escape the scene (an open scene under a sun).
MAX_ROUNDS = 8
# A path's own random numbers (PathRandom): dimensions below this are where it starts (a
# source's sample() takes at most 6), then BOUNCE_DIMS a bounce (the lobe chosen, the direction's
# two, Russian roulette).
EMISSION_DIMS = 8
BOUNCE_DIMS = 4


@dataclass
class Source:
    """One emitter as light paths start from it."""
    name: str
    power: np.ndarray                    # (3,) W
    sample: Callable                     # (count, rng) -> origins (n, 3), directions (n, 3), flux (n, 3);
                                         # rng: anything with random(n) and random((n, d)) (a Stream)
    lit: np.ndarray | None = None        # light linking: the objects it lights (bool per object)


def _unit_rows(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _local_to_world(w, local):
    t, b = orthonormal_basis(w)
    return local[..., 0:1] * t + local[..., 1:2] * b + local[..., 2:3] * w


def _cosine_directions(normal, u):
    """Cosine-distributed unit directions (n, 3) about unit normals (n, 3) or (3,)."""
    r, phi = np.sqrt(u[:, 0]), 2.0 * np.pi * u[:, 1]
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1.0 - u[:, 0], 0.0))], -1)
    return _local_to_world(np.broadcast_to(normal, local.shape), local)


def _cone_directions(axis, cos_max, u):
    """Directions uniform in the cone of cos_max about `axis` (3,)."""
    cos_t = 1.0 - u[:, 0] * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = 2.0 * np.pi * u[:, 1]
    local = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], -1)
    return _local_to_world(np.broadcast_to(axis, local.shape), local)


def _disc_points(u):
    """Points (n, 2) uniform on the unit disc."""
    r, phi = np.sqrt(u[:, 0]), 2.0 * np.pi * u[:, 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi)], -1)


def emitter_sources(scene: Scene, centre: np.ndarray, radius: float) -> list[Source]:
    """Every emitter of the scene with its power and how paths start from it; the world and
    suns through a disc of the bounding sphere's radius."""
    sources = []
    R = max(float(radius), 1e-30) * 1.01
    for light in scene.lights:
        e = lightmath.emitter_from_light(light)
        if e is None:
            continue
        sources.append(_light_source(e, centre, R))
        sources[-1].lit = lightmath.lit_objects(e, scene.objects)
    if not worldmath.is_black(scene.world):
        sources.append(_world_source(scene, centre, R))
    emissive = _emissive_source(scene)
    if emissive is not None:
        sources.append(emissive)
    return [s for s in sources if s.power @ LUMINANCE > 0.0 and np.all(np.isfinite(s.power))]


def _light_source(e: lightmath.Emitter, centre, R) -> Source:
    if e.kind in (lightmath.KIND_POINT, lightmath.KIND_DISC):
        intensity = e.emission * (np.pi * e.radius ** 2 if e.kind == lightmath.KIND_DISC else 1.0)
        cos_max = e.spot_cos_half if e.spot_cos_half >= -1.0 else -1.0
        solid = 2.0 * np.pi * (1.0 - cos_max)
        # The spot's edge: its power from a fine quadrature of the attenuation over the cone.
        c = cos_max + (np.arange(4096) + 0.5) / 4096 * (1.0 - cos_max)     # midpoints
        att = lightmath.spot_attenuation(e, np.stack([np.sqrt(1 - c * c), 0 * c, c], -1) @ _frame(e.direction))
        power = intensity * solid * att.mean()

        def sample(n, rng, e=e, intensity=intensity, cos_max=cos_max, solid=solid):
            d = _cone_directions(e.direction, cos_max, rng.random((n, 2)))
            flux = intensity[None] * (lightmath.spot_attenuation(e, d) * solid / n)[:, None]
            return np.broadcast_to(e.position, d.shape).copy(), d, flux
        return Source(e.name, power, sample)
    if e.kind == lightmath.KIND_POLYGON:
        lu, lv = np.linalg.norm(e.axis_u), np.linalg.norm(e.axis_v)
        area = 4.0 * lu * lv * (np.pi / 4.0 if e.ellipse else 1.0)
        power = e.emission * np.pi * area

        def sample(n, rng, e=e, power=power):
            u = rng.random((n, 4))
            if e.ellipse:
                ab = _disc_points(u[:, :2])
            else:
                ab = 2.0 * u[:, :2] - 1.0
            p = e.position + ab[:, :1] * e.axis_u + ab[:, 1:2] * e.axis_v
            d = _cosine_directions(e.direction, u[:, 2:])
            return p, d, np.broadcast_to(power / n, (n, 3)).copy()
        return Source(e.name, power, sample)
    # A sun: parallel light through the disc.
    power = e.emission * np.pi * R * R

    def sample(n, rng, e=e, power=power):
        u = rng.random((n, 4))
        d = _cone_directions(e.direction, np.cos(e.radius), u[:, 2:]) if e.radius > 0 else \
            np.broadcast_to(e.direction, (n, 3)).copy()
        t, b = orthonormal_basis(e.direction)
        disc = _disc_points(u[:, :2]) * R
        p = centre - 2.0 * R * e.direction + disc[:, :1] * t + disc[:, 1:2] * b
        return p, d, np.broadcast_to(power / n, (n, 3)).copy()
    return Source(e.name, power, sample)


def _frame(w):
    """Rows (t, b, w): local (x, y, z) @ it is world."""
    t, b = orthonormal_basis(w)
    return np.stack([t, b, w])


def _world_source(scene: Scene, centre, R) -> Source:
    world, images = scene.world, scene.images
    disc_area = np.pi * R * R
    if world.texture < 0:
        power = np.asarray(world.color, np.float64) * 4.0 * np.pi * disc_area   # ∫ L dω · πR²

        def sample(n, rng):
            u = rng.random((n, 4))
            z = 1.0 - 2.0 * u[:, 2]
            s = np.sqrt(np.maximum(1 - z * z, 0))
            w = np.stack([s * np.cos(2 * np.pi * u[:, 3]), s * np.sin(2 * np.pi * u[:, 3]), z], -1)
            return _through_disc(w, u, centre, R, worldmath.world_radiance(world, images, w)[..., :3]
                                 * (4.0 * np.pi * disc_area / n))
        return Source("World", power, sample)
    # The world's tables, made once a scene (every plan of a frame and a time limit's candidates
    # ask for them).
    if "world_source" not in scene.derived:
        lum, dirs, sa = worldmath.luminance_distribution(world, images)
        img = worldmath.downsample_equirect(images[world.texture].pixels[..., :3].astype(np.float64)
                                             * world.strength, worldmath.SHADOW_MAP_WIDTH)
        scene.derived["world_source"] = (lum, dirs, sa, img)
    lum, dirs, sa, img = scene.derived["world_source"]
    energy = (lum * sa).reshape(-1)
    total = energy.sum()
    h, w_ = lum.shape
    cdf = np.cumsum(energy) / max(total, 1e-300)
    power = (img * sa[..., None]).reshape(-1, 3).sum(axis=0) * disc_area

    def sample(n, rng):
        u = rng.random((n, 4))
        texel = np.minimum(np.searchsorted(cdf, u[:, 2] * cdf[-1], side='right'), h * w_ - 1)
        r, c = np.divmod(texel, w_)
        # A direction inside the texel (its share of the texel's solid angle is not exactly
        # uniform in u and v: the texel is small).
        uu, vv = (c + rng.random(n)) / w_, (r + rng.random(n)) / h
        phi, theta = np.pi - 2.0 * np.pi * uu, np.pi * (1.0 - vv)
        local = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
        d = local @ np.asarray(world.world_from_texture).T
        pdf = energy[texel] / max(total, 1e-300) / sa.reshape(-1)[texel]
        radiance = img.reshape(-1, 3)[texel]
        return _through_disc(d, u, centre, R, radiance / np.maximum(pdf, 1e-300)[:, None] * (disc_area / n))
    return Source("World", power, sample)


def _through_disc(w, u, centre, R, flux):
    """Rays coming from the world directions w (n, 3) through the disc of radius R facing them."""
    t, b = orthonormal_basis(w)
    disc = _disc_points(u[:, :2]) * R
    p = centre + 2.0 * R * w + disc[:, :1] * t + disc[:, 1:2] * b
    return p, -w, flux


def _emissive_source(scene: Scene) -> Source | None:
    emission = np.array([np.asarray(m.emission, np.float64) for m in scene.materials] or np.zeros((0, 3)))
    if not len(emission) or not np.any(emission @ LUMINANCE > 0):
        return None
    tri_emission = emission[scene.material_index]
    keep = np.flatnonzero((tri_emission @ LUMINANCE) > 0)
    corners = scene.positions[keep].astype(np.float64)
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    tri_power = tri_emission[keep] * (2.0 * np.pi * area)[:, None]    # both sides, Lambertian
    weight = tri_power @ LUMINANCE
    if weight.sum() <= 0:
        return None
    cdf = np.cumsum(weight) / weight.sum()
    normals = _unit_rows(cross)

    def sample(n, rng):
        u = rng.random((n, 5))
        k = np.minimum(np.searchsorted(cdf, u[:, 0], side='right'), len(keep) - 1)
        s = np.sqrt(u[:, 1])
        a, b = 1.0 - s, u[:, 2] * s
        c = corners[k]
        p = c[:, 0] * a[:, None] + c[:, 1] * b[:, None] + c[:, 2] * (1.0 - a - b)[:, None]
        side = np.where(u[:, 3] < 0.5, 1.0, -1.0)[:, None]
        d = _cosine_directions(normals[k] * side, np.stack([u[:, 4], rng.random(n)], -1))
        p = p + normals[k] * side * (1e-6 * np.sqrt(area[k]))[:, None]
        prob = weight[k] / weight.sum()
        return p, d, tri_power[k] / (prob * n)[:, None]
    return Source("Emissive meshes", tri_power.sum(axis=0), sample)


def allocate(powers: np.ndarray, count: int) -> np.ndarray:
    """Paths per source (count in all) in proportion to their luminance, largest remainders."""
    lum = np.asarray(powers, np.float64) @ LUMINANCE
    share = lum / lum.sum() * count
    n = np.floor(share).astype(np.int64)
    left = count - n.sum()
    n[np.argsort(-(share - n), kind="stable")[:left]] += 1
    return n


def _albedo(scene: Scene, material, where: patterns.Where):
    """Per hit: the diffuse albedo (n, 3), its texture (image or node program) read there."""
    albedo = np.zeros((len(material), 3))
    for m in np.unique(material):
        sel = material == m
        mat = scene.materials[int(m)]
        albedo[sel] = np.asarray(mat.diffuse_color, np.float64) * patterns.texture_rgb(
            scene.images, scene.patterns, np.full(sel.sum(), mat.diffuse_texture), where.take(sel),
            scene.objects)
    return albedo


def generate(scene: Scene, tracer: RayTracer, quality: Quality, bounces: int, centre=None,
             radius=None, test_break=None, progress=None) -> VPLs | None:
    """At least Quality.vpl_count VPLs of light paths of at most `bounces` surfaces, from the
    seed Quality.vpl_seed; None if cancelled. A VPL's glossy part is its surface's strongest lobe
    at least Quality.vpl_glossy_roughness rough, as if at least vpl_glossy_widen rough. Where
    paths start (Quality.vpl_sampling): 'random' (the seed's random numbers) or 'halton' (each
    source's scrambled Halton points). progress(fraction, words) after each bounce of each round
    (the fraction of the first round's bounces; later rounds trace the paths that escaped)."""
    count, seed, sampling = quality.vpl_count, quality.vpl_seed, quality.vpl_sampling
    glossy_roughness, glossy_widen = quality.vpl_glossy_roughness, quality.vpl_glossy_widen
    test_break = test_break or (lambda: False)
    if centre is None or radius is None:
        lo, hi = scene.bounds()
        centre, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    centre = np.asarray(centre, np.float64)
    sources = emitter_sources(scene, centre, radius)
    if not sources or count <= 0 or bounces <= 0 or scene.triangle_count == 0:
        return VPLs.empty()
    own = PathRandom(seed)
    # Where paths start with 'halton': each source's own scrambled Halton points
    # (core/sequences.py), numbered on over the rounds; everything else a path draws is its own
    # (PathRandom, keyed by the source and the same number).
    emission = [ScrambledHalton((seed, k)) for k in range(len(sources))] if sampling == "halton" else None
    powers = np.array([s.power for s in sources])
    parts, paths, started = [], 0, {s.name: 0 for s in sources}
    made = 0
    batch = max(int(count), 1)
    for round_ in range(MAX_ROUNDS):
        per_source = allocate(powers, batch)
        origins, directions, flux, of_source, keys = [], [], [], [], []
        for k, (source, n) in enumerate(zip(sources, per_source)):
            if n:
                first = started[source.name]
                numbers = np.arange(first, first + int(n))
                keys.append(own.key(k, numbers))
                draw = Stream(emission[k], numbers) if sampling == "halton" else Stream(own, keys[-1])
                o, d, f = source.sample(int(n), draw)
                # A path's flux is its source's power over all the paths the source starts, in
                # every round: kept × this round's n here, divided once all are known (below).
                origins.append(o), directions.append(d), flux.append(f * n)
                of_source.append(np.full(int(n), k))
                started[source.name] += int(n)
        part = _trace_paths(scene, tracer, np.concatenate(origins), np.concatenate(directions),
                            np.concatenate(flux), np.concatenate(of_source), bounces,
                            (own, np.concatenate(keys)),
                            glossy_roughness, glossy_widen, test_break, _first_hit_lit(sources, scene),
                            _bounce_progress(progress, bounces, round_, batch))
        if part is None:
            return None
        parts.append(part[:-1] + (part[-1] + paths,))      # paths numbered over all rounds
        paths += batch
        made += part[0].shape[0]
        if made >= count:
            break
        # Paths that escaped: the next round is sized by this one's VPLs a path.
        rate = made / paths
        batch = int(np.ceil((count - made) / max(rate, 1.0 / (4 * batch)))) if rate > 0 else 4 * batch
        batch = min(batch, 64 * max(count, 1))
    share = np.array([1.0 / max(started[s.name], 1) for s in sources])
    position, normal, intensity, glossy, towards, bounce, src, path = (np.concatenate(a) for a in zip(*parts))
    scale = share[src][:, None]
    glossy[:, :3] *= scale
    return VPLs(position, normal, intensity * scale, bounce.astype(np.int32), paths,
                powers.sum(axis=0), started, glossy, towards, path)


def _first_hit_lit(sources, scene) -> np.ndarray | None:
    """(sources, objects) bool: whether a source's light reaches an object it first hits (light
    linking: a path of a linked light ends on an object the light does not link, whose light it
    never gets, as Cycles' light never reaches it); None when no source is linked."""
    if all(s.lit is None for s in sources):
        return None
    return np.array([np.ones(len(scene.objects), bool) if s.lit is None else s.lit for s in sources])


def _bounce_progress(progress, bounces: int, round_: int, paths: int):
    """What _trace_paths calls after each bounce: generate's progress, in words."""
    if progress is None:
        return None
    more = f", round {round_ + 1} (paths that left the scene, again)" if round_ else ""
    return lambda bounce: progress(1.0 if round_ else (bounce + 1) / bounces,
                                   f"Light paths: bounce {bounce + 1} of {bounces}, {paths} paths{more}")


def _trace_paths(scene, tracer, origins, directions, flux, source, bounces, random,
                 glossy_roughness, glossy_widen, test_break, first_hit_lit=None, progress=None):
    """Trace paths from their sources (index per path); the VPLs they leave: (positions,
    normals, intensities, glossy (colour, α), towards the light, bounce, source index, path
    index), a path's VPLs together, paths in order. random: (PathRandom, each path's key).
    first_hit_lit: _first_hit_lit."""
    own, keys = random
    n_paths = len(origins)
    out_p, out_n, out_i, out_g, out_w, out_b, out_s = [], [], [], [], [], [], []
    alive = np.arange(n_paths)
    o, d, f = origins, _unit_rows(directions), flux
    for bounce in range(bounces):
        if test_break():
            return None
        if not len(alive):
            break
        hits = tracer.closest_hits(o, d, test_break=test_break)
        if hits is None:
            return None
        if progress is not None:
            progress(bounce)
        hit = hits.hit
        if bounce == 0 and first_hit_lit is not None:
            hit = hit.copy()
            hit[hit] = first_hit_lit[source[alive[hit]], scene.object_index[hits.triangle[hit]]]
        alive, o, d, f = alive[hit], o[hit], d[hit], f[hit]
        if not len(alive):
            break
        tri, pos = hits.triangle[hit], hits.position[hit]
        shading, geometric, uv = surface_at(scene, tri, pos, -d)
        material = scene.material_index[tri]
        where = patterns.Where(uv, pos, shading, -d, scene.object_index[tri])
        albedo = _albedo(scene, material, where)
        glossy, alpha = _glossy_at(scene, material, where, shading, -d, glossy_roughness, glossy_widen)
        keep_vpl = np.any(albedo > 0, axis=1) | (alpha > 0)
        out_p.append(pos[keep_vpl]), out_n.append(shading[keep_vpl])
        out_i.append(f[keep_vpl] * albedo[keep_vpl] / np.pi)
        out_g.append(np.concatenate([f[keep_vpl] * glossy[keep_vpl], alpha[keep_vpl, None]], axis=1))
        out_w.append(-d[keep_vpl])
        out_b.append(np.full(keep_vpl.sum(), bounce)), out_s.append(alive[keep_vpl])
        if bounce + 1 == bounces:
            break
        u = own.points(keys[alive], EMISSION_DIMS + BOUNCE_DIMS * bounce, BOUNCE_DIMS)
        d_new, weight = _scatter(scene, material, where, shading, geometric, -d, albedo, u[:, :3])
        survive = u[:, 3] < np.minimum(1.0, weight.max(axis=1))
        keep = survive & (weight.max(axis=1) > 0)
        prob = np.minimum(1.0, weight.max(axis=1))[keep]
        magnitude = np.abs(pos[keep]).max(axis=1, keepdims=True)
        corners = scene.positions[tri[keep]].astype(np.float64)
        edge = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1, keepdims=True)
        leave = (LEAVE_OFFSET * edge + COORDINATE_SLACK * magnitude) * np.sign(
            np.sum(geometric[keep] * d_new[keep], axis=1, keepdims=True))
        o = pos[keep] + geometric[keep] * leave
        d, f, alive = d_new[keep], f[keep] * weight[keep] / prob[:, None], alive[keep]
    if not out_p:
        return (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)),
                np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    path = np.concatenate(out_s)
    order = np.argsort(path, kind="stable")       # a path's VPLs together, paths in order
    return tuple(np.concatenate(a)[order] for a in (out_p, out_n, out_i, out_g, out_w, out_b)) + (
        source[path][order], path[order])


def _lobes_at(scene: Scene, mat, where: patterns.Where):
    """A material's lobes at hits: (lobe, weight (n, 3), param_a (n, 3)), its textures applied
    as lobe_apply_texture does, but for a roughness map (the lobe's average roughness here)."""
    count = len(where.uv)
    out = []
    for lobe in mat.lobes:
        w = np.broadcast_to(np.asarray(lobe.weight, np.float64), (count, 3)).copy()
        a = np.broadcast_to(np.asarray(lobe.param_a, np.float64), (count, 3)).copy()
        if lobe.texture >= 0:
            c = patterns.texture_rgb(scene.images, scene.patterns, np.full(count, lobe.texture),
                                     where, scene.objects)
            if lobe.fresnel_mode == FRESNEL_F82:
                a = a * c
            else:
                w = w * c
        if lobe.weight_texture >= 0:
            w = w * patterns.texture_rgb(scene.images, scene.patterns, np.full(count, lobe.weight_texture),
                                         where, scene.objects)
        out.append((lobe, w, a))
    return out


def _glossy_at(scene: Scene, material, where, n, towards_light, min_roughness: float,
               widen: float = 0.0):
    """The glossy part of each hit's VPL: Φ's factor weight × F(n·ω_i) (n, 3) and α (n,) of its
    strongest lobe at least `min_roughness` rough (0 where it has none), α at least widen²
    (a VPL re-emits the lobe widened: the same light, spread, not a spike; its colour scaled by
    the ratio of the two lobes' directional albedos, so it reflects as much)."""
    colour, alpha = np.zeros((len(material), 3)), np.zeros(len(material))
    cos_i = np.clip(np.sum(n * towards_light, axis=1), 0.0, 1.0)
    for m in np.unique(material):
        sel = np.flatnonzero(material == m)
        best = np.zeros(len(sel))
        for lobe, w, a in _lobes_at(scene, scene.materials[int(m)], where.take(sel)):
            if lobe.roughness < min_roughness:
                continue
            c = w * brdf.lobe_fresnel(lobe.fresnel_mode, a, lobe.param_b, cos_i[sel])
            lum = c @ LUMINANCE
            better = lum > best
            own = max(lobe.roughness ** 2, brdf.MIN_ALPHA)
            wide = max(own, widen ** 2)
            if wide > own:     # the widened lobe keeps the lobe's albedo (it loses more to masking)
                c = c * (brdf.ggx_albedo(own, cos_i[sel]) / np.maximum(brdf.ggx_albedo(wide, cos_i[sel]), 1e-6))[:, None]
            colour[sel[better]], alpha[sel[better]] = c[better], wide
            best = np.maximum(best, lum)
    return colour, alpha


def _scatter(scene, material, where, shading, geometric, v, albedo, u):
    """A new direction (n, 3) per hit and its weight (n, 3): diffuse or one GGX lobe, chosen by
    their reflectances along v; u (n, 3): each path's uniform numbers (the choice, then the
    direction's two)."""
    n = len(material)
    new = np.zeros((n, 3))
    weight = np.zeros((n, 3))
    nv = np.clip(np.sum(shading * v, axis=1), 1e-6, 1.0)
    for m in np.unique(material):
        sel = np.flatnonzero(material == m)
        mat = scene.materials[int(m)]
        options = [albedo[sel]]
        lobes = _lobes_at(scene, mat, where.take(sel))
        for lobe, w, a in lobes:
            options.append(w * brdf.lobe_fresnel(lobe.fresnel_mode, a, lobe.param_b, nv[sel]))
        lum = np.stack([o @ LUMINANCE for o in options], axis=1)
        total = lum.sum(axis=1)
        cdf = np.cumsum(lum, axis=1) / np.maximum(total, 1e-300)[:, None]
        choice = np.minimum((u[sel, :1] > cdf).sum(axis=1), len(options) - 1)
        prob = np.take_along_axis(lum, choice[:, None], 1)[:, 0] / np.maximum(total, 1e-300)
        xi = u[sel, 1:3]
        for k in range(len(options)):
            pick = np.flatnonzero((choice == k) & (prob > 0))
            if not len(pick):
                continue
            rows = sel[pick]
            if k == 0:
                new[rows] = _cosine_directions(shading[rows], xi[pick])
                weight[rows] = albedo[rows] / prob[pick, None]
                continue
            lobe, w, a = lobes[k - 1]
            alpha = max(lobe.roughness ** 2, brdf.MIN_ALPHA)
            h = _local_to_world(shading[rows], brdf.ggx_sample_half(alpha, xi[pick]))
            vh = np.sum(v[rows] * h, axis=1)
            l = 2.0 * vh[:, None] * h - v[rows]
            f = brdf.lobe_fresnel(lobe.fresnel_mode, a[pick], lobe.param_b, np.clip(vh, 0, 1))
            bracket = brdf.ggx_bracket(alpha, shading[rows], v[rows], l)
            new[rows] = l
            weight[rows] = w[pick] * f * bracket[:, None] / prob[pick, None]
        # Directions below the surface the path left end it.
        below = np.sum(new[sel] * geometric[sel], axis=1) <= 0
        weight[sel[below]] = 0.0
    return _unit_rows(new), np.maximum(weight, 0.0)

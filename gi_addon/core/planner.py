"""What a frame needs for its reflections: which objects get distance cube maps, where, how large.

An object gets a capture for one of three reasons, all recorded:
- 'mirror': one of its materials has a sharp reflective lobe (a metal, or a Glossy BSDF, up to
  the quality's mirror roughness), which the mirror pass searches the map for;
- 'glossy': one has a rougher one (method III: the map's clusters light it; Quality.glossy_method
  'clusters', or a comparison method that reads the map);
- 'refraction': one lets light through (glass): the refraction pass solves the rays leaving it
  in the map, and its capture gets a self map of the object's own surface (core/refraction.py).
and something can see it: it is in the camera's view, or, with two or more bounces, in another
capture. Dielectric specular layers (a clear coat, Principled specular) are not reason enough:
their few percent of reflection keep the world's prefiltered light unless their object has a
capture anyway. A mirror's map is Cube Resolution a side; a map only for glossy lobes is Glossy
Cube Resolution, at least what its clusters need (`cluster_resolution`). A clustered map has
Quality.clusters clusters, or more where its narrowest lobe needs them (`cluster_count`). The plan
also says why each reflective object got no map (`skipped_captures`).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..scene import FRESNEL_CONDUCTOR, FRESNEL_F82, FRESNEL_NONE, Scene
from .capture_levels import needs_levels
from .mesh_lights import scene_emitters
from .quality import Quality

MIN_CUBE_RESOLUTION = 16


@dataclass(frozen=True)
class CaptureTarget:
    object_index: int
    name: str
    origin: tuple                 # reference point (world)
    resolution: int               # face size
    reasons: tuple = ("mirror",)  # 'mirror', 'glossy' and/or 'refraction'
    clusters: int = 0             # K, its map's clusters (core/clusters.py); 0: not clustered
    levels: bool = False          # whether its map is filtered for rough lobes (capture_levels)


REFLECTIVE_MODES = (FRESNEL_CONDUCTOR, FRESNEL_F82, FRESNEL_NONE)
# Glossy methods that read an object's capture for its rough lobes (quality.GLOSSY_METHODS).
CAPTURE_GLOSSY_METHODS = ("clusters", "prefiltered", "parallax", "monte_carlo")


def is_sharp(roughness: float, mirror_roughness: float) -> bool:
    """Whether a lobe of this roughness is a mirror's, compared as the shaders compare them: in
    float32, as Blender stores both (a material's 0.1 is a mirror under a Mirror Roughness of 0.1,
    whether the 0.1 came from a preset or from the scene's float property)."""
    return bool(np.float32(roughness) <= np.float32(mirror_roughness))


def is_mirror_material(material, mirror_roughness: float) -> bool:
    return any(is_sharp(l.roughness, mirror_roughness) and float(np.max(l.weight)) > 0.0 and
               l.fresnel_mode in REFLECTIVE_MODES for l in material.lobes)


def refractive_objects(scene: Scene) -> frozenset:
    """The objects with a material that lets light through (glass)."""
    glass = np.array([m.refraction is not None and float(np.max(m.refraction.weight)) > 0.0
                      for m in scene.materials], bool)
    if not glass.any() or scene.triangle_count == 0:
        return frozenset()
    return frozenset(int(i) for i in np.unique(scene.object_index[glass[scene.material_index]]))


def is_glossy_material(material, mirror_roughness: float) -> bool:
    """A material with a reflective lobe rougher than the mirror roughness."""
    return any(not is_sharp(l.roughness, mirror_roughness) and float(np.max(l.weight)) > 0.0 and
               l.fresnel_mode in REFLECTIVE_MODES for l in material.lobes)


# A cluster spans at most this many lobe widths (2α) of the narrowest lobe it shades, when the
# clusters are counted from the roughness (Quality.clusters_from_roughness).
CLUSTER_LOBE_WIDTHS = 3.0
MAX_CLUSTERS_A_SIDE = 16


def glossy_roughness(material, mirror_roughness: float) -> float:
    """The smallest roughness of a material's reflective lobes rougher than the mirror
    roughness (inf if none)."""
    return min((l.roughness for l in material.lobes if not is_sharp(l.roughness, mirror_roughness)
                and float(np.max(l.weight)) > 0.0 and l.fresnel_mode in REFLECTIVE_MODES),
               default=math.inf)


def cluster_count(quality: Quality, roughness: float) -> int:
    """K for a capture whose narrowest clustered lobe has `roughness`: Quality.clusters, or, with
    clusters_from_roughness, at least 6 m² with m a power of two (at most MAX_CLUSTERS_A_SIDE)
    such that a face's 90° over m is at most CLUSTER_LOBE_WIDTHS lobe widths (2α): a narrow
    lobe (copper at 0.2) would otherwise see its clusters as blotches (bench/glossy.py)."""
    k = quality.clusters
    if not quality.clusters_from_roughness or not math.isfinite(roughness):
        return k
    alpha = max(roughness * roughness, 1e-6)
    m = (math.pi / 2.0) / (CLUSTER_LOBE_WIDTHS * 2.0 * alpha)
    m = min(MAX_CLUSTERS_A_SIDE, 2 ** max(0, math.ceil(math.log2(max(m, 1.0)))))
    return max(k, 6 * m * m)


def cluster_resolution(quality: Quality, count: int | None = None) -> int:
    """The least face size `count` clusters (default Quality.clusters) need: two texels a side
    per uniform cluster, or, for an adaptive clustering of K, a face of at least 4·K/6 texels
    (room for the median cut); a power of two, at least MIN_CUBE_RESOLUTION."""
    from .clusters import uniform_side
    count = quality.clusters if count is None else count
    if quality.clustering == "uniform":
        want = 2 * uniform_side(count)
    else:
        want = 2.0 * math.sqrt(count / 6.0)
    return int(max(MIN_CUBE_RESOLUTION, 2 ** math.ceil(math.log2(max(want, 1.0)))))


def screen_box(scene: Scene, lo: np.ndarray, hi: np.ndarray):
    """Pixel extent (width, height) of a box on screen, and whether any of it is in view."""
    cam = scene.camera
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    clip_from_world = np.asarray(cam.projection) @ np.linalg.inv(np.asarray(cam.world_from_camera))
    clip = corners @ clip_from_world.T
    if np.any(clip[:, 3] <= 0.0) and not cam.ortho:
        # A corner behind the camera: the box surrounds or straddles it; treat it as filling it.
        in_view = not np.all(clip[:, 3] <= 0.0)
        return (2.0 * cam.width, 2.0 * cam.height), in_view
    ndc = clip[:, :2] / clip[:, 3:4]
    nlo, nhi = ndc.min(axis=0), ndc.max(axis=0)
    in_view = bool(np.all(nhi >= -1.0) and np.all(nlo <= 1.0))
    size = (np.minimum(nhi, 1.0) - np.maximum(nlo, -1.0)).clip(0.0) * 0.5 * np.array([cam.width, cam.height])
    return tuple(size), in_view


def cube_resolution_for(diameter_px: float, limit: int) -> int:
    """Face size for a mirror `diameter_px` pixels wide: its outline (π·D pixels) shows four
    faces' worth of directions, so a face needs about π·D/4 texels; the next power of two."""
    want = max(math.pi * max(diameter_px, 1.0) / 4.0, MIN_CUBE_RESOLUTION)
    return int(min(limit, 2 ** math.ceil(math.log2(want))))


def plan_captures(scene: Scene, quality: Quality) -> list[CaptureTarget]:
    """The objects that need a distance cube map this frame, in object order."""
    return capture_plan(scene, quality)[0]


def capture_plan(scene: Scene, quality: Quality) -> tuple[list[CaptureTarget], list[dict]]:
    """(the capture targets, and each reflective object left without one: {'object', 'why'})."""
    if scene.triangle_count == 0:
        return [], []
    glossy_on = quality.glossy_method in CAPTURE_GLOSSY_METHODS
    mirror = np.array([is_mirror_material(m, quality.mirror_roughness) for m in scene.materials], bool)
    glossy = np.array([is_glossy_material(m, quality.mirror_roughness) for m in scene.materials], bool)
    glass = refractive_objects(scene)
    if not (mirror.any() or glossy.any() or glass):
        return [], []
    diffuse = np.array([float(np.max(m.diffuse_color)) > 0.0 for m in scene.materials], bool)
    roughest = np.array([glossy_roughness(m, quality.mirror_roughness) for m in scene.materials])
    narrowest = np.full(len(scene.objects), math.inf)
    np.minimum.at(narrowest, scene.object_index, roughest[scene.material_index])
    has = {}
    for reason, flags in (("mirror", mirror), ("glossy", glossy), ("diffuse", diffuse)):
        objects = np.zeros(len(scene.objects), bool)
        objects[scene.object_index[flags[scene.material_index]]] = True
        has[reason] = objects
    has["refraction"] = np.isin(np.arange(len(scene.objects)), list(glass))
    rough_glass = np.array([m.refraction is not None and not is_sharp(m.refraction.roughness, quality.mirror_roughness)
                            for m in scene.materials], bool)
    has["rough glass"] = np.zeros(len(scene.objects), bool)
    has["rough glass"][scene.object_index[rough_glass[scene.material_index]]] = True
    targets, skipped = [], []
    for index in np.flatnonzero(has["mirror"] | has["glossy"] | has["refraction"]):
        info = scene.objects[index]
        reasons = tuple(r for r in ("mirror", "glossy", "refraction") if has[r][index])
        if quality.reflection_bounces < 1:
            skipped.append({"object": info.name, "why": "Mirror Bounces is 0: reflections show only the world"})
            continue
        if reasons == ("glossy",) and not glossy_on:
            skipped.append({"object": info.name,
                            "why": f"its glossy lobes see the world only (Glossy Method '{quality.glossy_method}')"})
            continue
        lo, hi = np.asarray(info.bbox_min, float), np.asarray(info.bbox_max, float)
        origin = info.reference_point if info.reference_point is not None else 0.5 * (lo + hi)
        size, in_view = (screen_box(scene, lo, hi) if scene.camera is not None
                         else ((0.0, 0.0), False))
        if not in_view and quality.reflection_bounces < 2:
            # Nobody sees it: the camera does not, and no capture shows reflective objects.
            skipped.append({"object": info.name, "why": "not in the camera's view (and Mirror Bounces < 2)"})
            continue
        resolution = 0
        if "mirror" in reasons or "refraction" in reasons:
            resolution = quality.cube_resolution
            if quality.cube_resolution_from_screen:
                resolution = cube_resolution_for(max(size), quality.cube_resolution)
        # Clustered for its glossy lobes, or for its diffuse one (Quality.cluster_diffuse).
        clustered = quality.glossy_method == "clusters" and (
            "glossy" in reasons or (quality.cluster_diffuse and bool(has["diffuse"][index])))
        if "glossy" in reasons and glossy_on:
            resolution = max(resolution, quality.glossy_cube_resolution, MIN_CUBE_RESOLUTION)
        count = cluster_count(quality, float(narrowest[index])) if clustered else 0
        if clustered:
            resolution = max(resolution, cluster_resolution(quality, count))
            if quality.clustering == "uniform":
                # Each face's side splits into whole clusters (54 clusters on a 64² face: 66²).
                from .clusters import uniform_side
                side = uniform_side(count)
                resolution = side * math.ceil(resolution / side)
        targets.append(CaptureTarget(int(index), info.name,
                                     tuple(float(v) for v in np.asarray(origin, float)), resolution,
                                     reasons if glossy_on else tuple(r for r in reasons if r != "glossy"), count,
                                     needs_levels(quality) and (("glossy" in reasons and glossy_on)
                                                                 or bool(has["rough glass"][index]))))
    return targets, skipped


def capture_key(scene: Scene, quality: Quality, targets: list[CaptureTarget]) -> str:
    """A digest of everything the captures depend on: the scene without its camera, the capture
    knobs and the targets. Equal keys in two frames mean the captures can be reused."""
    h = hashlib.blake2b(digest_size=16)
    for a in (scene.positions, scene.normals, scene.uvs, scene.material_index, scene.object_index):
        h.update(np.ascontiguousarray(a).tobytes())
    for image in scene.images:
        h.update(np.ascontiguousarray(image.pixels).tobytes())
    h.update(repr((scene.materials, scene.lights, scene.world, scene.diffuse_bounces)).encode())
    # Every knob but the camera's own sampling (and the time limit, already spent choosing the
    # others) shapes what a capture holds.
    knobs = {k: v for k, v in quality.as_dict().items() if k not in ("supersampling", "time_limit")}
    h.update(repr((sorted(knobs.items()), targets)).encode())
    return h.hexdigest()


MIN_WORLD_SAMPLES = 8   # world shadow directions however little light the world gives


def world_light_share(scene: Scene, mesh_lights: int = Quality.mesh_lights) -> float:
    """The world's share of the light at the scene's centre: E_world / (E_world + E_lights).

    E_world = π × the world's mean luminance (exact for a uniform world); E_lights sums each
    light's unoccluded irradiance luminance at the centre of the scene's bounds on a receiver
    facing it. A rough measure of how much the world's shadows can matter in the image."""
    from . import lights as lightmath, world as worldmath
    if worldmath.is_black(scene.world):
        return 0.0
    luminance = np.array([0.2126, 0.7152, 0.0722])
    dirs = lightmath.fibonacci_sphere(512)
    e_world = np.pi * float(np.mean(worldmath.world_radiance(scene.world, scene.images, dirs) @ luminance))
    lo, hi = scene.bounds()
    centre = 0.5 * (lo + hi)[None, :]
    e_lights = 0.0
    for e in scene_emitters(scene, mesh_lights):
        facing = -e.direction if e.kind == lightmath.KIND_DISTANT else e.position - centre[0]
        norm = np.linalg.norm(facing)
        if norm <= 0:
            continue
        irradiance = lightmath.unoccluded_irradiance(e, centre, (facing / norm)[None, :])
        e_lights += float(irradiance[0] @ luminance)
    total = e_world + e_lights
    return e_world / total if total > 0 else 0.0


def world_shadow_samples(scene: Scene, quality: Quality) -> int:
    """World shadow directions for this frame: the quality's, scaled by the square root of the
    world's share of the light when Quality.world_samples_by_share (never below
    MIN_WORLD_SAMPLES). The square root, not the share itself: where a lamp's shadow falls, the
    world is all the light there is, so its shadows must stay smooth however small its share of
    the whole (bench/frame.py measures what each choice costs)."""
    if not quality.shadows or scene.triangle_count == 0:
        return 0
    from . import world as worldmath
    if worldmath.is_black(scene.world):
        return 0
    if not quality.world_samples_by_share:
        return quality.world_samples
    share = world_light_share(scene, quality.mesh_lights)
    wanted = math.ceil(quality.world_samples * math.sqrt(share))
    return int(min(quality.world_samples, max(MIN_WORLD_SAMPLES, wanted)))

"""The scene model: what the renderer needs from Blender, as plain numpy arrays (no bpy here).

Everything here is world space, metres, Blender's scene-linear Rec.709 colours and Blender's light
units, so the GPU passes, the CPU rays and the tests read one description and never touch `bpy`.
The exporter (`gi_addon.export.depsgraph`) fills it from an evaluated depsgraph.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Fresnel modes of a specular lobe.
FRESNEL_NONE = 0        # Glossy BSDF: the lobe colour is the reflectance at every angle.
FRESNEL_DIELECTRIC = 1  # Principled specular layer, coat: param_a[0] is the IOR, param_b the
                        # tinted F0 the Fresnel blends from (to 1) as the real one does from F0(η)
FRESNEL_CONDUCTOR = 2   # Metallic BSDF, Physical Conductor: param_a = n (RGB), param_b = k (RGB).
FRESNEL_F82 = 3         # Principled metallic / Metallic BSDF F82: param_a = F0, param_b = edge tint.

MAX_LOBES = 3           # specular lobes a Material keeps (more are merged into these): a
                        # Principled BSDF's coat, metal and dielectric layer


@dataclass
class SpecularLobe:
    """One GGX microfacet reflection lobe with its Fresnel."""
    weight: np.ndarray            # (3,) multiplies the lobe (mix factors, specular tint)
    roughness: float              # Blender's roughness; GGX alpha = roughness**2
    fresnel_mode: int = FRESNEL_NONE
    param_a: np.ndarray = field(default_factory=lambda: np.ones(3))   # see FRESNEL_* above
    param_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    texture: int = -1             # texture index multiplying param_a (F0/base colour) or weight, -1 none
    multiscatter: np.ndarray | None = None   # Multiscatter GGX: the lobe's average Fresnel Fss
                                             # (3,) (core/layering.py); None: single-scatter GGX
    weight_texture: int = -1      # texture index multiplying weight (a metallic or mix factor map)
    roughness_texture: int = -1   # texture index whose value is the roughness (a roughness map;
                                  # `roughness` is then its average, for the lobe's tables)
    coated: bool = False          # under the material's coat (Material.coat): weighted by it

    def copy(self) -> SpecularLobe:
        return SpecularLobe(self.weight.copy(), self.roughness, self.fresnel_mode, self.param_a.copy(),
                            self.param_b.copy(), self.texture, self.multiscatter,
                            self.weight_texture, self.roughness_texture, self.coated)


@dataclass
class SpecularLayer:
    """The Principled BSDF's dielectric specular layer over its diffuse base, as the diffuse's
    weight sees it (core/layering.py): F0 (tinted), the IOR, the roughness, and whether the lobe
    is Multiscatter GGX."""
    f0: np.ndarray                # (3,)
    ior: float
    roughness: float
    multiscatter: bool = True


@dataclass
class CoatLayer:
    """The Principled BSDF's coat as what lies under it sees it (core/layering.py coat_factor):
    its weight, IOR, roughness and tint. The coat's own reflection is one of the material's
    lobes (FRESNEL_DIELECTRIC, not coated)."""
    weight: float
    ior: float
    roughness: float
    tint: np.ndarray = field(default_factory=lambda: np.ones(3))   # (3,)


@dataclass
class RefractionLobe:
    """Light a glass lets through (Glass and Refraction BSDFs, Principled Transmission), traced
    through the object by its distance impostors (core/refraction.py): its reflection is a
    FRESNEL_DIELECTRIC lobe of the same IOR beside it."""
    weight: np.ndarray            # (3,) the closure's weight (mix factors, the transmission share)
    ior: float                    # η of the object's inside over the outside
    roughness: float
    tint: np.ndarray = field(default_factory=lambda: np.ones(3))   # per interface crossed
    reflection_tint: np.ndarray = field(default_factory=lambda: np.ones(3))  # per internal reflection
    f0: np.ndarray = field(default_factory=lambda: np.full(3, 0.04))   # the Fresnel's tinted F0
    coated: bool = False          # under the material's coat


@dataclass
class Material:
    """A Blender material reduced to Lambert + up to MAX_LOBES GGX lobes + emission."""
    name: str
    diffuse_color: np.ndarray = field(default_factory=lambda: np.full(3, 0.8))  # albedo (3,)
    diffuse_texture: int = -1     # image index multiplying diffuse_color, -1 none
    lobes: list[SpecularLobe] = field(default_factory=list)   # at most MAX_LOBES
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))  # radiance, W/(m² sr) (3,),
                                  # a textured emission's average (what it lights the scene with)
    emission_texture: int = -1    # image index of a textured emission, -1 none
    emission_factor: np.ndarray = field(default_factory=lambda: np.zeros(3))  # what multiplies it
    holdout: float = 0.0          # Holdout shader weight: the pixel's alpha is 1 − this
    diffuse_layer: SpecularLayer | None = None   # what lies over the diffuse (Principled)
    coat: CoatLayer | None = None  # the Principled coat over the lobes marked coated, and over
    diffuse_coated: bool = False   # the diffuse and the emission where these say so
    emission_coated: bool = False
    refraction: RefractionLobe | None = None   # what it lets through (glass), None: opaque
    normal_texture: int = -1      # a node program giving the shading normal (Bump, Normal Map)
    needs_tangents: bool = False  # that program reads the mesh's tangents (tangent space)
    opacity_texture: int = -1     # a node program of the opacity (Alpha, Transparent BSDF),
                                  # -1: opaque; the G-buffer and shadow maps keep a sample by it
    warnings: list[str] = field(default_factory=list)  # named approximations made while reading it

    @property
    def is_metal(self) -> bool:
        return any(l.fresnel_mode in (FRESNEL_CONDUCTOR, FRESNEL_F82) for l in self.lobes)


@dataclass
class Image:
    name: str
    pixels: np.ndarray            # (h, w, 4) float32, scene-linear, row 0 at the bottom (Blender)


@dataclass
class Light:
    """A Blender light in Blender's units (Watts for point/spot/area, W/m² for sun)."""
    name: str
    type: str                     # 'POINT' | 'SPOT' | 'SUN' | 'AREA'
    color: np.ndarray             # (3,) colour × energy (W or W/m²)
    world_from_light: np.ndarray  # (4, 4); the light shines along its -Z axis
    radius: float = 0.0           # point/spot: sphere radius (shadow_soft_size)
    spot_size: float = np.pi / 4  # full cone angle, radians
    spot_blend: float = 0.15
    angle: float = 0.0            # sun: angular diameter, radians
    shape: str = 'SQUARE'         # area: 'SQUARE' | 'RECTANGLE' | 'DISK' | 'ELLIPSE'
    size_x: float = 1.0           # area size in light space (before the object's scale)
    size_y: float = 1.0
    spread: float = np.pi         # area: spread angle, radians (π = Lambertian)
    soft_falloff: bool = True     # point/spot: Blender 4's soft falloff near the sphere
    cast_shadow: bool = True
    normalize: bool = True        # Light.normalize: False = power not divided by emitter area
    receivers: tuple | None = None  # light linking: (included, excluded) object names, None: all
    blockers: tuple | None = None   # shadow linking: the same for the objects that shadow it


@dataclass
class World:
    color: np.ndarray = field(default_factory=lambda: np.zeros(3))  # radiance of a uniform world
    texture: int = -1             # equirectangular Environment Texture image index, -1 none
    strength: float = 1.0         # multiplies the texture (colour already includes it)
    world_from_texture: np.ndarray = field(default_factory=lambda: np.eye(3))  # mapping rotation
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Lens:
    """A camera's depth of field as Cycles reads it (intern/cycles/blender/camera.cpp)."""
    radius: float                  # aperture radius, scene units (Cycles' aperturesize)
    focus_distance: float          # along the view axis, scene units
    blades: int = 0                # polygonal aperture with this many blades (below 3: round)
    rotation: float = 0.0          # radians
    ratio: float = 1.0             # anamorphic: the aperture's x is divided by it


@dataclass
class Camera:
    world_from_camera: np.ndarray  # (4, 4), camera looks along its -Z
    projection: np.ndarray         # (4, 4) OpenGL clip-from-camera, from calc_matrix_camera
    width: int                     # pixels, after resolution_percentage
    height: int
    clip_start: float
    clip_end: float
    ortho: bool = False
    lens: Lens | None = None       # depth of field; None: a pinhole


@dataclass
class ObjectInfo:
    name: str
    first_triangle: int            # triangles [first_triangle, first_triangle + triangle_count)
    triangle_count: int
    bbox_min: np.ndarray           # (3,) world
    bbox_max: np.ndarray
    pass_index: int = 0
    reference_point: np.ndarray | None = None  # cube-map centre override (world), None = bbox centre
    source: str = ""               # the Blender object it is an instance of (its original name)
    object_from_world: np.ndarray | None = None  # (4, 4) for Object, Generated and Normal
                                   # texture coordinates (None: the identity)
    generated: tuple = (np.ones(3), np.zeros(3))  # Generated = object position · [0] + [1]
    random: float = 0.0            # Object Info's Random (Cycles' object random number)
    color: tuple = (1.0, 1.0, 1.0, 1.0)   # the object's Color (Object Info's Color and Alpha)
    location: np.ndarray | None = None    # its origin in the world (Object Info's Location)


@dataclass
class Motion:
    """The frame before and the frame after (the Vector pass, as Cycles writes it without motion
    blur): each triangle corner where it was and will be, world (the current position where an
    object is not in that frame, or not with the same triangles), and the camera then."""
    pre: np.ndarray                # (T, 3, 3) float32, like Scene.positions
    post: np.ndarray
    camera_pre: Camera
    camera_post: Camera


@dataclass
class Blur:
    """Motion blur over the shutter (core/blur.py): Cycles' three motion steps (the shutter's
    open, middle and close, in frames from the frame, one of them the frame itself), each
    triangle corner at each (the frame's place for objects with Motion Blur off or not there
    then) and the camera then (None: the frame's), and the shutter curve."""
    times: tuple                   # (t0, t1, t2), increasing, one of them 0.0 (the frame)
    positions: tuple               # three (T, 3, 3) float32 arrays, like Scene.positions
    cameras: tuple                 # three Camera or None
    curve: np.ndarray | None = None  # the shutter curve at CURVE_POINTS even fractions; None: flat
    normals: tuple | None = None   # three (T, 3, 3) corner normals, like positions; None: the frame's

    @property
    def open(self) -> float:
        return self.times[0]

    @property
    def close(self) -> float:
        return self.times[-1]

    @property
    def frame(self) -> int:
        """The step that is the frame."""
        return self.times.index(0.0)


@dataclass
class Scene:
    positions: np.ndarray          # (T, 3, 3) float32, world
    normals: np.ndarray            # (T, 3, 3) float32, world, Blender's corner normals (unit)
    uvs: np.ndarray                # (T, 3, 2) float32, active UV map (zeros where none)
    material_index: np.ndarray     # (T,) int32 into materials
    object_index: np.ndarray       # (T,) int32 into objects
    materials: list[Material]
    objects: list[ObjectInfo]
    lights: list[Light]
    world: World
    camera: Camera | None
    images: list[Image] = field(default_factory=list)
    patterns: list = field(default_factory=list)   # node programs (core/patterns.py Program)
    warnings: list[str] = field(default_factory=list)
    diffuse_bounces: int = 4      # the scene's Light Paths: diffuse bounces light may make
    motion: Motion | None = None  # where things were and will be, for the Vector pass
    blur: Blur | None = None      # motion blur over the shutter
    tangents: np.ndarray | None = None  # (T, 3, 4) float32 each corner's object-space tangent
                                  # and bitangent sign, where a tangent-space Normal Map needs them
    derived: dict = field(default_factory=dict, repr=False, compare=False)  # computed from it once

    @property
    def triangle_count(self) -> int:
        return int(self.positions.shape[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of all triangles (zeros for an empty scene)."""
        if self.triangle_count == 0:
            return np.zeros(3), np.zeros(3)
        p = self.positions.reshape(-1, 3)
        return p.min(axis=0).astype(np.float64), p.max(axis=0).astype(np.float64)

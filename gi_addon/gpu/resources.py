"""A frame's scene on the GPU: geometry, the material, light and object tables, images, the world.

`SceneResources` uploads an exported `Scene` once per frame and never changes it afterwards
(except the object table, which says which objects have a distance cube map). Table layouts
(`MATERIAL_TEXELS`, `LOBE_STRIDE`, `LIGHT_TEXELS`, `TABLE_WIDTH`) reach the shaders through the
generated constants header. Material images share one atlas (`image_atlas`, read with manual
bilinear filtering and repeat wrapping like Cycles' Image Texture, so there is no limit on their
number), each image's rectangle in `image_table`. The world map and its prefiltered levels are
padded with one wrapped column on either side so hardware bilinear filtering is seamless across
their u = 0/1 seam.
"""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from ..core import lights as lightmath, mesh_lights
from ..core import world as worldmath
from ..core import blur as blurmath, brdf, layering, patterns
from ..scene import FRESNEL_CONDUCTOR, MAX_LOBES, Scene

LOBE_OFFSET = 2           # first lobe texel
LOBE_STRIDE = 16          # weight/roughness, param_a/mode, param_b/texture, 4 fitted-Fresnel params
                          # (the first two's w: the weight and roughness textures),
                          # Multiscatter GGX's Fms/on, its (1 − E)/E curve, its Fresnel's mean
                          # blend s̄ for the Glossy Color (core/layering.py)
LOBE_ENERGY = 7           # the lobe's texel of Fms and whether it is Multiscatter GGX
LOBE_BLEND = 12           # the lobe's first texel of s̄ (layering.glossy_blend_curve)
HOLDOUT_TEXEL = LOBE_OFFSET + LOBE_STRIDE * MAX_LOBES   # x: the Holdout weight
LAYER_TEXEL = HOLDOUT_TEXEL + 1   # 4 texels: the diffuse's layering curve (core/layering.py)
COAT_TEXEL = LAYER_TEXEL + layering.LAYER_SAMPLES // 4   # the coat: tint, weight; IOR, what lies
                          # under it; then 4 texels of its attenuation curve (core/layering.py)
REFRACTION_TEXEL = COAT_TEXEL + 2 + layering.LAYER_SAMPLES // 4   # glass: weight, IOR; tint,
                          # roughness; reflection tint, coated; tinted F0, present (4 texels)
MATERIAL_TEXELS = REFRACTION_TEXEL + 4   # texels per material row: 0 diffuse, 1 emission + lobe
                          # count, lobes, HOLDOUT_TEXEL, LAYER_TEXEL, COAT_TEXEL, REFRACTION_TEXEL
LIGHT_TEXELS = 6          # texels per emitter row (lights.glsl emitter_fetch)
TABLE_WIDTH = 4096        # rows of one-texel tables wrap at this width (object_table)
MAX_TEXTURE_SIZE = 16384  # the largest texture side OpenGL 4.5 drivers commonly allow (llvmpipe)
# An object's distance cube map, as objects.glsl reads the object table.
CAPTURE_NONE, CAPTURE_READY, CAPTURE_PENDING = 0, 1, 2
OBJECT_TEXELS = 1 + patterns.OBJECT_ROWS   # texels per object in object_table: its capture
                          # (objects.glsl), then what texture coordinates and Object Info read
                          # (patterns.glsl, core/patterns.py object_rows)


def texture(array: np.ndarray, fmt: str = 'RGBA32F'):
    """A GPU texture of a (h, w, 4) float array, row 0 at the bottom."""
    import gpu
    a = np.ascontiguousarray(array, dtype=np.float32)
    h, w = a.shape[:2]
    return gpu.types.GPUTexture((w, h), format=fmt, data=gpu.types.Buffer('FLOAT', a.size, a.ravel()))


def read_texture(tex, width: int, height: int, channels: int = 4) -> np.ndarray:
    """A float texture read back as (height, width, channels) float32."""
    buf = tex.read()
    buf.dimensions = width * height * channels
    return np.asarray(buf, dtype=np.float32).reshape(height, width, channels).copy()


def cleared_targets(width: int, height: int, count: int):
    """`count` RGBA32F textures of width × height, cleared to 0, and a framebuffer drawing into
    all of them."""
    import gpu
    textures = [gpu.types.GPUTexture((width, height), format='RGBA32F') for _ in range(count)]
    fb = gpu.types.GPUFrameBuffer(color_slots=tuple(textures))
    with fb.bind():
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
    return textures, fb


@contextmanager
def adding_into(fb, width: int, height: int):
    """Draws inside add (premultiplied additive blending) into framebuffer `fb`'s targets."""
    import gpu
    with fb.bind():
        gpu.state.viewport_set(0, 0, width, height)
        gpu.state.blend_set('ADDITIVE_PREMULT')
        try:
            yield
        finally:
            gpu.state.blend_set('NONE')


def wait_for(tex, layer: int | None = None) -> None:
    """Block until the GPU has finished drawing into `tex` (reads one texel back; `layer` of an
    array texture), so a stage's timing holds its own work and not the next stage's wait."""
    import gpu
    fb = gpu.types.GPUFrameBuffer(color_slots=(tex if layer is None else {"texture": tex, "layer": layer},))
    with fb.bind():
        fb.read_color(0, 0, 1, 1, 4, 0, 'FLOAT')


def table_rows(rows: np.ndarray) -> np.ndarray:
    """A table of one RGBA texel per row, laid out TABLE_WIDTH wide (texel i at (i % W, i / W))."""
    count = max(len(rows), 1)
    width = min(count, TABLE_WIDTH)
    out = np.zeros((-(-count // width) * width, 4), np.float32)
    out[:len(rows)] = rows
    return out.reshape(-1, width, 4)


def pack_atlas(sizes: list[tuple[int, int]]) -> tuple[tuple[int, int], list[tuple[int, int]]]:
    """Shelf packing of (width, height) rectangles: the atlas size and each one's corner.

    Tallest first, left to right, a new shelf when a row is full; the atlas is at most
    MAX_TEXTURE_SIZE on either side (ValueError with the sizes otherwise)."""
    if not sizes:
        return (1, 1), []
    widest = max(w for w, _ in sizes)
    area = sum(w * h for w, h in sizes)
    width = int(min(MAX_TEXTURE_SIZE, max(widest, int(np.ceil(np.sqrt(area))))))
    if widest > MAX_TEXTURE_SIZE:
        raise ValueError(f"an image {widest} pixels wide is wider than the {MAX_TEXTURE_SIZE} a GPU "
                         "texture may be: scale it down")
    order = sorted(range(len(sizes)), key=lambda i: -sizes[i][1])
    corners = [(0, 0)] * len(sizes)
    x = y = shelf = 0
    for i in order:
        w, h = sizes[i]
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        corners[i] = (x, y)
        x += w
        shelf = max(shelf, h)
    height = y + shelf
    if height > MAX_TEXTURE_SIZE:
        raise ValueError(f"the scene's {len(sizes)} images ({area / 1e6:.0f} Mpixels) do not fit "
                         f"one {MAX_TEXTURE_SIZE}² texture atlas: scale some down")
    return (width, max(height, 1)), corners


class SceneResources:
    """GPU textures and buffers of one exported scene, for one quality setting."""

    def __init__(self, scene: Scene, quality):
        import gpu
        self.gpu = gpu
        self.scene = scene
        self.quality = quality
        lo, hi = scene.bounds()
        self.centre = 0.5 * (lo + hi)
        self.radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
        self.emitters = mesh_lights.scene_emitters(scene, quality.mesh_lights)
        self._upload_geometry()
        self.material_table = texture(self.material_rows())
        links, self.link_first = self.light_links()
        self.light_link_table = texture(table_rows(links))
        self.light_table = texture(self.light_rows())
        self._upload_images()
        self._upload_world()
        self.set_object_captures({})
        self.empty = texture(np.zeros((1, 1, 4), np.float32))   # bound where a pass reads nothing
        # The GGX directional albedo (core/brdf.albedo_table; caps.glsl ggx_albedo), in .r.
        self.ggx_albedo_lut = texture(np.repeat(brdf.albedo_table()[..., None], 4, axis=-1))

    @property
    def refractive_objects(self) -> frozenset:
        """The objects one of whose materials lets light through (glass): their captures get a
        self map (gpu/captures.py)."""
        from ..core.planner import refractive_objects
        return refractive_objects(self.scene)

    # --- geometry ---------------------------------------------------------------------------
    def _upload_geometry(self):
        gpu, s = self.gpu, self.scene
        count = s.triangle_count * 3
        self.has_geometry = count > 0
        self.geometry = self.unlit_geometry = None
        if not self.has_geometry:
            return
        fmt = gpu.types.GPUVertFormat()
        for name, n in self._vertex_attributes():
            fmt.attr_add(id=name, comp_type='F32', len=n, fetch_mode='FLOAT')
        vbo = gpu.types.GPUVertBuf(fmt, count)
        for name, values in self._vertex_arrays().items():
            vbo.attr_fill(name, values)
        self.geometry = gpu.types.GPUBatch(type='TRIS', buf=vbo)
        self._vertices = vbo
        # What casts the shadows of mesh lights: the triangles that do not emit (the same vertices).
        emissive = mesh_lights.emissive_triangles(s)
        self.unlit_geometry = self.geometry
        if len(emissive):
            unlit = np.setdiff1d(np.arange(s.triangle_count), emissive)
            self.unlit_geometry = None if not len(unlit) else gpu.types.GPUBatch(
                type='TRIS', buf=vbo, elem=gpu.types.GPUIndexBuf(
                    type='TRIS', seq=(3 * unlit[:, None] + np.arange(3)).astype(np.int32)))

    def _vertex_attributes(self) -> tuple:
        """(name, components) of the G-buffer's vertex attributes: the tangent frames only where
        a tangent-space Normal Map needs them (Scene.tangents)."""
        out = (("position", 3), ("normal", 3), ("face_normal", 3), ("uv", 2), ("index", 2))
        return out + ((("tangent", 4),) if self.scene.tangents is not None else ())

    def _vertex_arrays(self) -> dict:
        """The G-buffer's vertex attributes, a row per triangle corner (float32)."""
        s = self.scene
        e1 = s.positions[:, 1] - s.positions[:, 0]
        e2 = s.positions[:, 2] - s.positions[:, 0]
        fn = np.cross(e1, e2)
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-30)
        ids = np.stack([s.material_index, s.object_index], axis=1).astype(np.float32)
        out = {"position": s.positions.reshape(-1, 3).astype(np.float32),
               "normal": s.normals.reshape(-1, 3).astype(np.float32),
               "face_normal": np.repeat(fn, 3, axis=0).astype(np.float32),
               "uv": s.uvs.reshape(-1, 2).astype(np.float32),
               "index": np.repeat(ids, 3, axis=0)}
        if s.tangents is not None:
            out["tangent"] = s.tangents.reshape(-1, 4).astype(np.float32)
        return out

    def blur_geometry(self):
        """The G-buffer's triangles with each corner's moves to the two motion steps that are not
        the frame (Scene.blur, core/blur.py others), for gbuffer.glsl under MOTION_BLUR; made
        once, from the same arrays."""
        s = self.scene
        if getattr(self, "_blur_of", None) is not s.blur:
            gpu = self.gpu
            fmt = gpu.types.GPUVertFormat()
            for name, n in self._vertex_attributes() + (
                    ("shift_a", 3), ("shift_b", 3), ("turn_a", 3), ("turn_b", 3),
                    ("face_turn_a", 3), ("face_turn_b", 3)):
                fmt.attr_add(id=name, comp_type='F32', len=n, fetch_mode='FLOAT')
            count = s.triangle_count * 3
            vbo = gpu.types.GPUVertBuf(fmt, count)
            for name, values in self._vertex_arrays().items():
                vbo.attr_fill(name, values)
            here = s.positions.reshape(-1, 3).astype(np.float64)
            a, b = blurmath.others(s.blur)
            for name, there in (("shift_a", s.blur.positions[a]), ("shift_b", s.blur.positions[b])):
                vbo.attr_fill(name, (np.asarray(there, np.float64).reshape(-1, 3) - here).astype(np.float32))
            # The normals turn with the corners (the surface is shaded where it is at the frame).
            normals = s.blur.normals or (s.normals,) * 3
            facing = s.normals.reshape(-1, 3).astype(np.float64)
            faces = np.repeat(blurmath.face_normals(s.positions), 3, axis=0).astype(np.float64)
            for name, there in (("turn_a", normals[a]), ("turn_b", normals[b])):
                vbo.attr_fill(name, (np.asarray(there, np.float64).reshape(-1, 3) - facing).astype(np.float32))
            for name, i in (("face_turn_a", a), ("face_turn_b", b)):
                turned = np.repeat(blurmath.face_normals(s.blur.positions[i]), 3, axis=0)
                vbo.attr_fill(name, (turned - faces).astype(np.float32))
            self._blur_batch, self._blur_of = gpu.types.GPUBatch(type='TRIS', buf=vbo), s.blur
        return self._blur_batch

    def motion_geometry(self):
        """The triangles with each corner where it was and will be (Scene.motion), for
        motion.glsl; made once, None without geometry or motion."""
        s = self.scene
        if not self.has_geometry or s.motion is None:
            return None
        if getattr(self, "_motion_of", None) is not s.motion:
            fmt = self.gpu.types.GPUVertFormat()
            for name in ("position", "pre", "post"):
                fmt.attr_add(id=name, comp_type='F32', len=3, fetch_mode='FLOAT')
            vbo = self.gpu.types.GPUVertBuf(fmt, s.triangle_count * 3)
            for name, corners in (("position", s.positions), ("pre", s.motion.pre), ("post", s.motion.post)):
                vbo.attr_fill(name, np.ascontiguousarray(corners, np.float32).reshape(-1, 3))
            self._motion_batch, self._motion_of = self.gpu.types.GPUBatch(type='TRIS', buf=vbo), s.motion
        return self._motion_batch

    def blocker_geometry(self, emitter):
        """What casts an emitter's shadows: the whole scene, or under shadow linking its
        blockers' triangles alone (None: nothing), drawn from the same vertices."""
        lit = lightmath.lit_objects(emitter, self.scene.objects, "blockers")
        if lit is None or self.geometry is None:
            return self.geometry
        kept = np.flatnonzero(lit[self.scene.object_index])
        if not len(kept):
            return None
        return self.gpu.types.GPUBatch(type='TRIS', buf=self._vertices, elem=self.gpu.types.GPUIndexBuf(
            type='TRIS', seq=(3 * kept[:, None] + np.arange(3)).astype(np.int32)))

    # --- tables -----------------------------------------------------------------------------
    def update_materials(self, scene: Scene, changed) -> None:
        """The same scene with the materials numbered `changed` edited (the viewport's): their
        rows made again and the material table uploaded with them, the atlas too where a node
        program's numbers changed."""
        self.scene = scene
        self.material_table = texture(self.material_rows(changed))
        uploaded = self._uploaded_images
        if len(uploaded) != len(scene.images) or any(
                a.pixels is not b.pixels and not np.array_equal(a.pixels, b.pixels)
                for a, b in zip(uploaded, scene.images)):
            self._upload_images()        # a node program's numbers (its constants table)

    def material_rows(self, only=None) -> np.ndarray:
        """(materials, MATERIAL_TEXELS, 4): the layout brdf.glsl's lobe_fetch reads; with `only`,
        the rows made before with those materials' rows made again."""
        from ..core import fresnel
        s, q = self.scene, self.quality
        rows = getattr(self, "_material_rows", None)
        if only is None or rows is None or len(rows) != max(len(s.materials), 1):
            rows, only = np.zeros((max(len(s.materials), 1), MATERIAL_TEXELS, 4), np.float32), range(len(s.materials))
        self._material_rows = mats = rows
        for i in only:
            m = s.materials[i]
            mats[i] = 0.0
            mats[i, 0, :3], mats[i, 0, 3] = m.diffuse_color, m.diffuse_texture
            textured = m.emission_texture >= 0
            mats[i, 1, :3], mats[i, 1, 3] = m.emission_factor if textured else m.emission, len(m.lobes[:MAX_LOBES])
            mats[i, HOLDOUT_TEXEL] = m.holdout, m.emission_texture, m.normal_texture, m.opacity_texture
            mats[i, LAYER_TEXEL:COAT_TEXEL] = layering.attenuation_curve(m.diffuse_layer).reshape(-1, 4)
            if m.coat is not None:
                mats[i, COAT_TEXEL, :3], mats[i, COAT_TEXEL, 3] = m.coat.tint, m.coat.weight
                mats[i, COAT_TEXEL + 1] = m.coat.ior, m.diffuse_coated, m.emission_coated, 1.0
                mats[i, COAT_TEXEL + 2:REFRACTION_TEXEL] = layering.coat_attenuation_curve(m.coat).reshape(-1, 4)
            r = m.refraction
            if r is not None:
                o = REFRACTION_TEXEL
                mats[i, o, :3], mats[i, o, 3] = r.weight, r.ior
                mats[i, o + 1, :3], mats[i, o + 1, 3] = r.tint, r.roughness
                mats[i, o + 2, :3], mats[i, o + 2, 3] = r.reflection_tint, float(r.coated and m.coat is not None)
                mats[i, o + 3, :3], mats[i, o + 3, 3] = r.f0, 1.0
            for l, lobe in enumerate(m.lobes[:MAX_LOBES]):
                o = LOBE_OFFSET + LOBE_STRIDE * l
                mats[i, o, :3], mats[i, o, 3] = lobe.weight, lobe.roughness
                mats[i, o + 1, :3], mats[i, o + 1, 3] = lobe.param_a, lobe.fresnel_mode
                mats[i, o + 2, :3], mats[i, o + 2, 3] = lobe.param_b, lobe.texture
                if lobe.fresnel_mode == FRESNEL_CONDUCTOR and q.fresnel_model == 'fitted':
                    params = np.asarray(fresnel.fit(lobe.param_a, lobe.param_b))  # (3, P)
                    mats[i, o + 3:o + 3 + params.shape[1], :3] = params.T
                mats[i, o + 3, 3], mats[i, o + 4, 3] = lobe.weight_texture, lobe.roughness_texture
                mats[i, o + 5, 3] = float(lobe.coated and m.coat is not None)
                mats[i, o + LOBE_BLEND:o + LOBE_BLEND + layering.LAYER_SAMPLES // 4] = \
                    layering.glossy_blend_curve(lobe).reshape(-1, 4)
                if lobe.multiscatter is not None:
                    alpha = max(lobe.roughness ** 2, brdf.MIN_ALPHA)
                    e = o + LOBE_ENERGY
                    mats[i, e, :3], mats[i, e, 3] = layering.multiscatter_fms(lobe.multiscatter, alpha), 1.0
                    mats[i, e + 1:e + 1 + layering.LAYER_SAMPLES // 4] = layering.missing_curve(alpha).reshape(-1, 4)
        return mats

    def light_links(self) -> tuple[np.ndarray, list[int]]:
        """Light linking: the lit flag of every object for each linked emitter, one after
        another (a table of one texel each), and each emitter's first entry (-1: it lights all)."""
        entries, first = [], []
        for e in self.emitters:
            lit = lightmath.lit_objects(e, self.scene.objects)
            first.append(-1 if lit is None else sum(len(x) for x in entries))
            if lit is not None:
                entries.append(lit.astype(np.float32))
        flat = np.concatenate(entries) if entries else np.zeros(1, np.float32)
        return np.repeat(flat[:, None], 4, axis=1), first

    def light_rows(self) -> np.ndarray:
        """(emitters, LIGHT_TEXELS, 4): the layout lights.glsl's emitter_fetch reads."""
        first = self.link_first
        rows = np.zeros((max(len(self.emitters), 1), LIGHT_TEXELS, 4), np.float32)
        for i, e in enumerate(self.emitters):
            rows[i, 0, :3], rows[i, 0, 3] = e.position, e.kind
            rows[i, 1, :3], rows[i, 1, 3] = e.direction, e.radius
            rows[i, 2, :3], rows[i, 2, 3] = e.axis_u, float(e.ellipse)
            rows[i, 3, :3], rows[i, 3, 3] = e.axis_v, e.spot_cos_half
            rows[i, 4, :3], rows[i, 4, 3] = e.emission, e.spot_smooth_inv
            rows[i, 5, :3] = float(e.two_sided), float(e.mesh), first[i]
        return rows

    def set_object_captures(self, ready: dict[int, tuple], pending: dict[int, tuple] | None = None):
        """Which objects reflect a distance cube map (ready), or will (pending: a first round is
        being captured), with their (mirror roughness, roughness where the clusters take over
        wholly): objects.glsl mirror_share."""
        scene = self.scene
        if "object_rows" not in scene.derived:
            scene.derived["object_rows"] = patterns.object_rows(scene.objects).astype(np.float32)
        rows = np.zeros((max(len(scene.objects), 1), OBJECT_TEXELS, 4), np.float32)
        rows[:, 1:] = scene.derived["object_rows"]
        for state, objects in ((CAPTURE_PENDING, pending or {}), (CAPTURE_READY, ready)):
            for obj, (limit, end) in objects.items():
                rows[obj, 0] = (state, limit, end, 0.0)
        self.object_table = texture(table_rows(rows.reshape(-1, 4)))

    # --- images -----------------------------------------------------------------------------
    def _upload_images(self):
        images = self.scene.images
        self._uploaded_images = list(images)
        sizes = [(img.pixels.shape[1], img.pixels.shape[0]) for img in images]
        (width, height), corners = pack_atlas(sizes)
        rows = np.zeros((max(len(images), 1), 4), np.float32)
        single = len(images) == 1 and (width, height) == sizes[0] and tuple(corners[0]) == (0, 0)
        # One image is its own atlas: no second copy of its pixels (an 8k² image's is 1 GiB).
        atlas = images[0].pixels if single else np.zeros((height, width, 4), np.float32)
        for i, (img, (x, y)) in enumerate(zip(images, corners)):
            h, w = img.pixels.shape[:2]
            if not single:
                atlas[y:y + h, x:x + w] = img.pixels
            rows[i] = (x, y, w, h)
        self.image_atlas = texture(np.ascontiguousarray(atlas, np.float32))
        self.image_table = texture(table_rows(rows))

    # --- world ------------------------------------------------------------------------------
    def _upload_world(self):
        s = self.scene
        w = s.world
        self.world_black = worldmath.is_black(w)
        sh = np.zeros((1, 9, 4), np.float32)
        sh[0, :, :3] = worldmath.irradiance_sh(w, s.images)
        self.world_sh = texture(sh)
        levels = worldmath.prefiltered_levels(w, s.images)
        # One wrapped column on either side, as the world map has, for a seamless u.
        self.world_rough = texture(np.concatenate([levels[:, -1:], levels, levels[:, :1]], axis=1))
        if w.texture >= 0:
            pixels = s.images[w.texture].pixels
            self.world_map = texture(np.concatenate([pixels[:, -1:], pixels, pixels[:, :1]], axis=1))
            color = (w.strength, w.strength, w.strength, 1.0)
        else:
            self.world_map = texture(np.zeros((1, 3, 4)))
            color = (*np.asarray(w.color, float), 0.0)
        rotation = np.eye(4)
        rotation[:3, :3] = np.asarray(w.world_from_texture)
        self.world_params = {"rotation": rotation, "color": color}

    def textures(self) -> dict:
        """The scene's textures by the sampler names the shaders use."""
        return {"material_table": self.material_table, "image_table": self.image_table,
                "image_atlas": self.image_atlas, "light_table": self.light_table,
                "world_map": self.world_map, "world_sh": self.world_sh,
                "world_rough": self.world_rough, "object_table": self.object_table,
                "light_link_table": self.light_link_table,
                "ggx_albedo_lut": self.ggx_albedo_lut}

"""The GPU side of a frame: G-buffer, shadow maps, direct light, world light, mirrors, surface.

`FrameRenderer` uploads an exported `Scene` once per frame (geometry, material and light tables,
images, world maps), renders each light's shadow maps once, and then renders any number of views
with the same shading routine (`render_view`): the camera, and the six faces of each reflective
object's distance cube map (`capture`). `set_captures` chooses the cube maps the mirror pass
reads, so captures can be made in rounds that see the previous round's reflections.
`shade_samples` shades G-buffer samples made elsewhere (the CPU's exact reflection hits).
Every pass is a full-screen fragment shader reading the G-buffer; light passes accumulate with
additive blending. Results are read back to numpy at the shading resolution; the film
(core/film.py) filters them to pixels. Runs only inside a GPU context (engine render()).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import lights as lightmath
from ..core import world as worldmath
from ..core.quality import Quality, REFLECTION_METHODS
from ..core.reflections import CubeCapture, capture_from_samples, min_linear_steps
from ..scene import Scene, FRESNEL_CONDUCTOR
from .shaders import load_glsl

MAX_IMAGES = 8
MATERIAL_TEXELS = 16
LOBE_STRIDE = 7
LIGHT_TEXELS = 5

# Frame data shared by all full-screen passes: a std140 block of vec4/mat4 only.
_FRAME_FIELDS = (("world_rotation", 16), ("world_from_clip", 16), ("shadow_from_world", 16),
                 ("eye", 4), ("eye_forward", 4), ("world_color", 4), ("sample_point", 4),
                 ("travel", 4), ("params", 4), ("viewport", 4), ("flags", 4), ("search", 4))
_INT_FIELDS = ("flags", "search")
_FRAME_STRUCT = "struct FrameData {\n" + "".join(
    f"  {'mat4' if n == 16 else ('ivec4' if name in _INT_FIELDS else 'vec4')} {name};\n"
    for name, n in _FRAME_FIELDS) + "};\n"
_FRAME_DEFINES = """
#define world_rotation frame.world_rotation
#define world_from_clip frame.world_from_clip
#define shadow_from_world frame.shadow_from_world
#define eye frame.eye
#define eye_forward frame.eye_forward
#define world_color frame.world_color
#define sample_point frame.sample_point
#define travel frame.travel
#define sample_params frame.params
#define viewport_size frame.viewport.xy
#define viewport_origin frame.viewport.zw
#define light_index frame.flags.x
#define use_shadows frame.flags.y
#define fresnel_model frame.flags.z
#define search_params frame.search
"""
_SAMPLERS = ("g_position", "g_normal", "g_geometric", "g_uv", "material_table", "light_table",
             "visibility", "shadow_map", "world_map", "world_sh", "world_rough", "object_table",
             "cube_map") + tuple(
                 f"image{i}" for i in range(MAX_IMAGES))
_FRESNEL_IDS = {'exact': 0, 'schlick': 1, 'lazanyi': 2, 'lazanyi_compensated': 3, 'fitted': 4}


SHADING_PASSES = frozenset(("lights", "world", "mirrors", "surface"))


@dataclass
class View:
    """A pinhole or orthographic view: the camera, or one face of a cube capture."""
    clip_from_world: np.ndarray   # (4, 4)
    eye: np.ndarray               # (3,) position (orthographic: any point on the image plane)
    forward: np.ndarray           # (3,) unit viewing direction
    width: int                    # shading samples
    height: int
    ortho: bool = False


@dataclass
class ShadowSample:
    texture: object               # GPUTexture (R32F): cube atlas (6·S × S) or S × S
    directional: bool
    point: np.ndarray             # sample point, or the ortho frame's centre
    travel: np.ndarray            # direction light travels (directional only)
    shadow_from_world: np.ndarray  # (4, 4) (directional only)
    weight: float = 1.0
    radius: float = 1.0            # ortho frame half size (directional only)


def _mat(m) -> list[float]:
    """A numpy 4×4 as the column-major list GLSL mat4 uniforms take."""
    return np.asarray(m, dtype=np.float32).T.ravel().tolist()


def look_at(eye: np.ndarray, forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """view_from_world for a camera at eye looking along forward (right = forward × up)."""
    f = forward / np.linalg.norm(forward)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(0.5 * fov_y)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


# Cube faces in the atlas order +X, -X, +Y, -Y, +Z, -Z with OpenGL's up vectors (common.glsl).
CUBE_FACES = ((np.array([1., 0, 0]), np.array([0., -1, 0])), (np.array([-1., 0, 0]), np.array([0., -1, 0])),
              (np.array([0., 1, 0]), np.array([0., 0, 1])), (np.array([0., -1, 0]), np.array([0., 0, -1])),
              (np.array([0., 0, 1]), np.array([0., -1, 0])), (np.array([0., 0, -1]), np.array([0., -1, 0])))


class FrameRenderer:
    """GPU resources of one frame of one exported scene."""

    def __init__(self, scene: Scene, quality: Quality, test_break=None):
        import gpu
        self.gpu = gpu
        self.scene = scene
        self.quality = quality
        self.test_break = test_break or (lambda: False)
        lo, hi = scene.bounds()
        self.centre = 0.5 * (lo + hi)
        self.radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-6)
        self.emitters = [e for e in (lightmath.emitter_from_light(l) for l in scene.lights) if e]
        self._programs = {}
        self._upload_geometry()
        self._upload_tables()
        self._upload_world()
        self.shadows: list[list[ShadowSample]] = []
        self.world_shadows: list[ShadowSample] = []
        self.set_captures({})
        self._frame_ubo = gpu.types.GPUUniformBuf(self._frame_bytes({}))
        fmt = gpu.types.GPUVertFormat()
        fmt.attr_add(id="pos", comp_type='F32', len=2, fetch_mode='FLOAT')
        vbo = gpu.types.GPUVertBuf(fmt, 3)
        vbo.attr_fill("pos", np.array([(-1, -1), (3, -1), (-1, 3)], np.float32))
        self._fullscreen = gpu.types.GPUBatch(type='TRIS', buf=vbo)

    # --- uploads -------------------------------------------------------------------------
    def _texture(self, array: np.ndarray, fmt='RGBA32F', filtered=False):
        gpu = self.gpu
        a = np.ascontiguousarray(array, dtype=np.float32)
        h, w = a.shape[:2]
        tex = gpu.types.GPUTexture((w, h), format=fmt, data=gpu.types.Buffer('FLOAT', a.size, a.ravel()))
        return tex

    def _upload_geometry(self):
        gpu, s = self.gpu, self.scene
        count = s.triangle_count * 3
        self.has_geometry = count > 0
        if not self.has_geometry:
            return
        p = s.positions.reshape(-1, 3).astype(np.float32)
        e1 = s.positions[:, 1] - s.positions[:, 0]
        e2 = s.positions[:, 2] - s.positions[:, 0]
        fn = np.cross(e1, e2)
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-30)
        fn = np.repeat(fn, 3, axis=0).astype(np.float32)
        ids = np.stack([s.material_index, s.object_index], axis=1).astype(np.float32)
        fmt = gpu.types.GPUVertFormat()
        for name, n in (("position", 3), ("normal", 3), ("face_normal", 3), ("uv", 2), ("index", 2)):
            fmt.attr_add(id=name, comp_type='F32', len=n, fetch_mode='FLOAT')
        vbo = gpu.types.GPUVertBuf(fmt, count)
        vbo.attr_fill("position", p)
        vbo.attr_fill("normal", s.normals.reshape(-1, 3).astype(np.float32))
        vbo.attr_fill("face_normal", fn)
        vbo.attr_fill("uv", s.uvs.reshape(-1, 2).astype(np.float32))
        vbo.attr_fill("index", np.repeat(ids, 3, axis=0))
        self.geometry = gpu.types.GPUBatch(type='TRIS', buf=vbo)

    def _upload_tables(self):
        from ..core import fresnel
        s, q = self.scene, self.quality
        mats = np.zeros((max(len(s.materials), 1), MATERIAL_TEXELS, 4), np.float32)
        for i, m in enumerate(s.materials):
            mats[i, 0, :3], mats[i, 0, 3] = m.diffuse_color, m.diffuse_texture
            mats[i, 1, :3], mats[i, 1, 3] = m.emission, len(m.lobes[:2])
            for l, lobe in enumerate(m.lobes[:2]):
                o = 2 + LOBE_STRIDE * l
                mats[i, o, :3], mats[i, o, 3] = lobe.weight, lobe.roughness
                mats[i, o + 1, :3], mats[i, o + 1, 3] = lobe.param_a, lobe.fresnel_mode
                mats[i, o + 2, :3], mats[i, o + 2, 3] = lobe.param_b, lobe.texture
                if lobe.fresnel_mode == FRESNEL_CONDUCTOR and q.fresnel_model == 'fitted':
                    params = np.asarray(fresnel.fit(lobe.param_a, lobe.param_b))  # (3, 4)
                    mats[i, o + 3:o + 7, :3] = params.T
        self.material_table = self._texture(mats)
        rows = np.zeros((max(len(self.emitters), 1), LIGHT_TEXELS, 4), np.float32)
        for i, e in enumerate(self.emitters):
            rows[i, 0, :3], rows[i, 0, 3] = e.position, e.kind
            rows[i, 1, :3], rows[i, 1, 3] = e.direction, e.radius
            rows[i, 2, :3], rows[i, 2, 3] = e.axis_u, float(e.ellipse)
            rows[i, 3, :3], rows[i, 3, 3] = e.axis_v, e.spot_cos_half
            rows[i, 4, :3], rows[i, 4, 3] = e.emission, e.spot_smooth_inv
        self.light_table = self._texture(rows)
        dummy = np.ones((1, 1, 4), np.float32)
        self.images = []
        for img in s.images[:MAX_IMAGES]:
            self.images.append(self._texture(img.pixels, filtered=True))
        while len(self.images) < MAX_IMAGES:
            self.images.append(self._texture(dummy))

    def _upload_world(self):
        s = self.scene
        w = s.world
        self.world_black = worldmath.is_black(w)
        sh = np.zeros((1, 9, 4), np.float32)
        sh[0, :, :3] = worldmath.irradiance_sh(w, s.images)
        self.world_sh = self._texture(sh)
        self.world_rough = self._texture(worldmath.prefiltered_levels(w, s.images), filtered=True)
        if w.texture >= 0:
            self.world_map = self._texture(s.images[w.texture].pixels, filtered=True)
            self.world_color = (w.strength, w.strength, w.strength, 1.0)
        else:
            self.world_map = self._texture(np.zeros((1, 1, 4)))
            self.world_color = (*np.asarray(w.color, float), 0.0)
        rot = np.eye(4)
        rot[:3, :3] = np.asarray(w.world_from_texture)
        self.world_rotation = rot

    # --- programs ------------------------------------------------------------------------
    def _library(self) -> str:
        model = _FRESNEL_IDS[self.quality.fresnel_model]
        return (f"#define FRESNEL_MODEL {model}\n" + load_glsl("common.glsl") +
                load_glsl("fresnel.glsl") + load_glsl("lights.glsl") + load_glsl("brdf.glsl") +
                load_glsl("textures.glsl"))

    def _fullscreen_program(self, name: str, outputs: tuple[str, ...]):
        if name in self._programs:
            return self._programs[name]
        gpu = self.gpu
        info = gpu.types.GPUShaderCreateInfo()
        info.typedef_source(_FRAME_STRUCT)
        info.uniform_buf(0, "FrameData", "frame")
        info.vertex_in(0, 'VEC2', "pos")
        for slot, sampler in enumerate(_SAMPLERS):
            info.sampler(slot, 'FLOAT_2D', sampler)
        for slot, out in enumerate(outputs):
            info.fragment_out(slot, 'VEC4', out)
        info.vertex_source("void main() { gl_Position = vec4(pos, 0.0, 1.0); }")
        info.fragment_source(_FRAME_DEFINES + self._library() + load_glsl(name))
        program = gpu.shader.create_from_info(info)
        self._programs[name] = program
        return program

    def _geometry_program(self, name: str):
        if name in self._programs:
            return self._programs[name]
        gpu = self.gpu
        info = gpu.types.GPUShaderCreateInfo()
        info.push_constant('MAT4', "clip_from_world")
        iface = gpu.types.GPUStageInterfaceInfo(f"gi_{name.split('.')[0]}_iface")
        iface.smooth('VEC3', "world_position")
        if name == "gbuffer.glsl":
            info.push_constant('VEC4', "eye")
            info.push_constant('VEC4', "eye_forward")
            info.push_constant('FLOAT', "exclude_object")
            for slot, (attr, kind) in enumerate((("position", 'VEC3'), ("normal", 'VEC3'),
                                                ("face_normal", 'VEC3'), ("uv", 'VEC2'),
                                                ("index", 'VEC2'))):
                info.vertex_in(slot, kind, attr)
            iface.smooth('VEC3', "shading_normal")
            iface.smooth('VEC3', "geometric_normal")
            iface.smooth('VEC2', "texcoord")
            iface.flat('VEC2', "ids")
            for slot, out in enumerate(("out_position", "out_normal", "out_geometric", "out_uv")):
                info.fragment_out(slot, 'VEC4', out)
        else:
            info.push_constant('VEC4', "origin")
            info.push_constant('VEC4', "travel")
            info.vertex_in(0, 'VEC3', "position")
            info.fragment_out(0, 'VEC4', "out_depth")
        info.vertex_out(iface)
        src = (load_glsl("common.glsl") if name == "gbuffer.glsl" else "") + load_glsl(name)
        info.vertex_source("#define VERTEX\n" + src)
        info.fragment_source(src)
        program = gpu.shader.create_from_info(info)
        self._programs[name] = program
        return program

    # --- frame data ----------------------------------------------------------------------
    def _frame_bytes(self, values: dict) -> bytes:
        parts = []
        for name, n in _FRAME_FIELDS:
            v = values.get(name)
            if v is None:
                v = np.eye(4) if n == 16 else np.zeros(4)
            v = np.asarray(v)
            if name in _INT_FIELDS:
                parts.append(np.asarray(v, np.int32).ravel()[:4].tobytes())
            elif n == 16:
                parts.append(np.asarray(v, np.float32).T.ravel().tobytes())  # column-major
            else:
                parts.append(np.asarray(v, np.float32).ravel()[:4].tobytes())
        return b"".join(parts)

    def _bind_fullscreen(self, program, frame: dict, textures: dict):
        self._frame_ubo.update(self._frame_bytes(frame))
        program.bind()
        program.uniform_block("frame", self._frame_ubo)
        defaults = {"material_table": self.material_table, "light_table": self.light_table,
                    "world_map": self.world_map, "world_sh": self.world_sh,
                    "world_rough": self.world_rough}
        defaults.update({f"image{i}": t for i, t in enumerate(self.images)})
        defaults.update(textures)
        for sampler in _SAMPLERS:
            program.uniform_sampler(sampler, defaults.get(sampler, self.light_table))

    # --- shadows -------------------------------------------------------------------------
    def build_shadows(self):
        """Render every light's shadow maps (once per frame; every view reuses them)."""
        q = self.quality
        self.shadows = []
        for e in self.emitters:
            samples = []
            if q.shadows and e.cast_shadow and self.has_geometry:
                if e.kind == lightmath.KIND_DISTANT:
                    dirs = lightmath.sun_sample_directions(e, q.sun_samples)
                    samples = [self._render_ortho(d, 1.0) for d in dirs]
                else:
                    count = 1 if e.kind == lightmath.KIND_POINT else q.light_samples
                    points = lightmath.shadow_sample_points(e, count)
                    samples = [self._render_cube(p) for p in points]
            self.shadows.append(samples)
            if self.test_break():
                return
        self.world_shadows = []
        if not self.world_black and q.shadows and self.has_geometry:
            dirs, weights = worldmath.shadow_directions(self.scene.world, self.scene.images, q.world_samples)
            for d, w in zip(dirs, weights):
                if w > 0.0:
                    self.world_shadows.append(self._render_ortho(-d, float(w)))

    def _depth_target(self, w, h):
        key = ("depth", w, h)
        if key not in self._programs:
            self._programs[key] = self.gpu.types.GPUTexture((w, h), format='DEPTH_COMPONENT32F')
        return self._programs[key]

    def _render_cube(self, point: np.ndarray) -> ShadowSample:
        gpu, size = self.gpu, self.quality.shadow_resolution
        tex = gpu.types.GPUTexture((6 * size, size), format='R32F')
        depth = self._depth_target(6 * size, size)
        fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=(tex,))
        far = float(np.linalg.norm(point - self.centre) + self.radius) * 1.01 + 1e-6
        near = far * 1e-5
        proj = perspective(0.5 * np.pi, 1.0, near, far)
        program = self._geometry_program("shadow.glsl")
        with fb.bind():
            fb.clear(color=(3.0e38, 0.0, 0.0, 0.0), depth=1.0)
            gpu.state.depth_test_set('LESS')
            gpu.state.depth_mask_set(True)
            gpu.state.face_culling_set('NONE')
            program.bind()
            program.uniform_float("origin", (*point, 0.0))
            program.uniform_float("travel", (0.0, 0.0, 0.0, 0.0))
            for face, (f, up) in enumerate(CUBE_FACES):
                gpu.state.viewport_set(face * size, 0, size, size)
                program.uniform_float("clip_from_world", _mat(proj @ look_at(point, f, up)))
                self.geometry.draw(program)
            gpu.state.depth_test_set('NONE')
        return ShadowSample(tex, False, np.asarray(point, float), np.zeros(3), np.eye(4))

    def _render_ortho(self, travel: np.ndarray, weight: float) -> ShadowSample:
        gpu, size = self.gpu, self.quality.shadow_resolution
        travel = travel / np.linalg.norm(travel)
        t, b = lightmath._basis(travel[None, :])
        r = self.radius * 1.01
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = t[0] / r, b[0] / r, travel / r
        m[:3, 3] = -m[:3, :3] @ self.centre
        tex = gpu.types.GPUTexture((size, size), format='R32F')
        depth = self._depth_target(size, size)
        fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=(tex,))
        program = self._geometry_program("shadow.glsl")
        with fb.bind():
            fb.clear(color=(3.0e38, 0.0, 0.0, 0.0), depth=1.0)
            gpu.state.depth_test_set('LESS')
            gpu.state.depth_mask_set(True)
            gpu.state.viewport_set(0, 0, size, size)
            program.bind()
            program.uniform_float("origin", (*self.centre, 1.0))
            program.uniform_float("travel", (*travel, 0.0))
            program.uniform_float("clip_from_world", _mat(m))
            self.geometry.draw(program)
            gpu.state.depth_test_set('NONE')
        return ShadowSample(tex, True, self.centre.copy(), travel, m, weight, r)

    # --- views ---------------------------------------------------------------------------
    def render_view(self, view: View, exclude_object: int = -1,
                    passes=SHADING_PASSES) -> dict[str, np.ndarray]:
        """Shade one view; returns float32 arrays (height, width, 4) per buffer.

        exclude_object: an object index left out of the view (a capture's own object);
        passes: which of SHADING_PASSES run (the benchmark times and compares them apart)."""
        g = self._rasterize([view], exclude_object)
        return self._shade(g, view.width, view.height, passes)

    def shade_samples(self, gbuffer: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Shade G-buffer samples made elsewhere: arrays (h, w, 4) named like gbuffer.glsl's
        targets (g_position, g_normal, g_geometric, g_uv with the octahedral view direction)."""
        h, w = gbuffer["g_normal"].shape[:2]
        g = {k: self._texture(gbuffer[k]) for k in ("g_position", "g_normal", "g_geometric", "g_uv")}
        return self._shade(g, w, h)

    def _target(self, w, h):
        return self.gpu.types.GPUTexture((w, h), format='RGBA32F')

    def _rasterize(self, views: list[View], exclude_object: int) -> dict:
        """One G-buffer holding the views side by side (a cube map's six faces: its atlas)."""
        gpu = self.gpu
        w, h = sum(v.width for v in views), views[0].height
        g = {k: self._target(w, h) for k in ("g_position", "g_normal", "g_geometric", "g_uv")}
        depth = gpu.types.GPUTexture((w, h), format='DEPTH_COMPONENT32F')
        fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=tuple(g.values()))
        sky = self._fullscreen_program("sky.glsl", ("out_position", "out_normal", "out_geometric", "out_uv"))
        geometry = self._geometry_program("gbuffer.glsl") if self.has_geometry else None
        with fb.bind():
            fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            x0 = 0
            for view in views:
                eye = (*view.eye, 1.0 if view.ortho else 0.0)
                fwd = (*(view.forward / np.linalg.norm(view.forward)), 0.0)
                gpu.state.viewport_set(x0, 0, view.width, view.height)
                gpu.state.depth_test_set('NONE')
                gpu.state.depth_mask_set(False)
                self._bind_fullscreen(sky, {"eye": eye, "eye_forward": fwd,
                                            "world_from_clip": np.linalg.inv(view.clip_from_world),
                                            "viewport": (view.width, view.height, x0, 0)}, {})
                self._fullscreen.draw(sky)
                if geometry is not None:
                    gpu.state.depth_test_set('LESS')
                    gpu.state.depth_mask_set(True)
                    gpu.state.face_culling_set('NONE')
                    geometry.bind()
                    geometry.uniform_float("clip_from_world", _mat(view.clip_from_world))
                    geometry.uniform_float("eye", eye)
                    geometry.uniform_float("eye_forward", fwd)
                    geometry.uniform_float("exclude_object", float(exclude_object))
                    self.geometry.draw(geometry)
                x0 += view.width
            gpu.state.depth_test_set('NONE')
        return g

    def _shade(self, g: dict, w: int, h: int, passes=SHADING_PASSES) -> dict[str, np.ndarray]:
        """Every light pass, the world, the mirrors and the surface colours over a G-buffer."""
        gpu, q = self.gpu, self.quality
        frame = {"world_color": self.world_color, "world_rotation": self.world_rotation,
                 "viewport": (w, h, 0, 0),
                 "flags": (0, int(q.shadows), _FRESNEL_IDS[q.fresnel_model], 0),
                 "search": self._search_params()}
        out = {k: self._target(w, h) for k in ("diffuse_light", "glossy_radiance", "diffuse_color",
                                               "glossy_color", "emission", "environment")}
        vis = self._target(w, h)
        vis_fb = gpu.types.GPUFrameBuffer(color_slots=(vis,))
        light_fb = gpu.types.GPUFrameBuffer(color_slots=(out["diffuse_light"], out["glossy_radiance"]))
        with light_fb.bind():
            light_fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        textures = {**g, "object_table": self.object_table}

        def add_light(program, values, extra):
            with light_fb.bind():
                gpu.state.viewport_set(0, 0, w, h)
                gpu.state.blend_set('ADDITIVE_PREMULT')
                self._bind_fullscreen(program, values, {**textures, **extra})
                self._fullscreen.draw(program)
                gpu.state.blend_set('NONE')

        if self.has_geometry and "lights" in passes:
            visibility_program = self._fullscreen_program("visibility.glsl", ("out_accum",))
            direct_program = self._fullscreen_program("direct.glsl", ("out_diffuse", "out_glossy"))
            for index, emitter in enumerate(self.emitters):
                samples = self.shadows[index] if index < len(self.shadows) else []
                self._accumulate_visibility(vis_fb, visibility_program, frame, g, samples, index)
                add_light(direct_program, {**frame, "flags": (index, int(bool(samples)), *frame["flags"][2:])},
                          {"visibility": vis})
                if self.test_break():
                    break
        if self.has_geometry and "world" in passes and not self.world_black:
            visibility_program = self._fullscreen_program("visibility.glsl", ("out_accum",))
            world_program = self._fullscreen_program("world.glsl", ("out_diffuse", "out_glossy"))
            self._accumulate_visibility(vis_fb, visibility_program, frame, g, self.world_shadows, 0)
            add_light(world_program, {**frame, "flags": (0, int(bool(self.world_shadows)), *frame["flags"][2:])},
                      {"visibility": vis})
        if self.has_geometry and "mirrors" in passes and self.captures:
            mirror_program = self._fullscreen_program("mirror.glsl", ("out_diffuse", "out_glossy"))
            for obj, (texture, capture) in self.captures.items():
                add_light(mirror_program, {**frame, "sample_point": (*capture.origin, 0.0),
                                           "params": (capture.size, capture.max_distance, obj,
                                                      q.mirror_roughness)},
                          {"cube_map": texture})
        surface_program = self._fullscreen_program(
            "surface.glsl", ("out_diffuse_color", "out_glossy_color", "out_emission", "out_environment"))
        surf_fb = gpu.types.GPUFrameBuffer(color_slots=(out["diffuse_color"], out["glossy_color"],
                                                        out["emission"], out["environment"]))
        with surf_fb.bind():
            surf_fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            if "surface" in passes:
                gpu.state.viewport_set(0, 0, w, h)
                self._bind_fullscreen(surface_program, frame, textures)
                self._fullscreen.draw(surface_program)
        result = {k: self._read(t, w, h) for k, t in out.items()}
        result["position"] = self._read(g["g_position"], w, h)
        result["normal"] = self._read(g["g_normal"], w, h)
        result["ids"] = self._read(g["g_geometric"], w, h)
        result["uv"] = self._read(g["g_uv"], w, h)
        return result

    # --- distance cube maps ------------------------------------------------------------------
    def _search_params(self) -> tuple[int, int, int, int]:
        q = self.quality
        method = REFLECTION_METHODS.index(q.reflection_method)
        return (method, min_linear_steps(q.search_steps), q.search_steps, q.secant_steps)

    def capture(self, object_index: int, origin: np.ndarray, size: int) -> CubeCapture:
        """The distance cube map of one object: its surroundings from `origin`, without itself,
        shaded by the same routine as the camera (with the cube maps set by set_captures)."""
        origin = np.asarray(origin, np.float64)
        far = float(np.linalg.norm(origin - self.centre) + self.radius) * 1.01 + 1e-30
        proj = perspective(0.5 * np.pi, 1.0, far * 1e-6, far)
        views = [View(proj @ look_at(origin, f, up), origin, f, size, size) for f, up in CUBE_FACES]
        g = self._rasterize(views, object_index)
        return capture_from_samples(self._shade(g, 6 * size, size), origin, object_index)

    def set_captures(self, captures: dict[int, CubeCapture]):
        """The cube maps the mirror pass reads from now on (object index -> capture)."""
        self.captures = {obj: (self._texture(c.atlas), c) for obj, c in captures.items()}
        table = np.zeros((max(len(self.scene.objects), 1), 1, 4), np.float32)
        for obj in captures:
            table[obj, 0] = (1.0, self.quality.mirror_roughness, 0.0, 0.0)
        self.object_table = self._texture(table)

    def _accumulate_visibility(self, fb, program, frame, g, samples, emitter_index):
        gpu = self.gpu
        w, h = int(frame["viewport"][0]), int(frame["viewport"][1])
        with fb.bind():
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.state.viewport_set(0, 0, w, h)
            gpu.state.blend_set('ADDITIVE_PREMULT')
            for s in samples:
                values = {**frame,
                          "sample_point": (*s.point, 1.0 if s.directional else 0.0),
                          "travel": (*s.travel, 0.0),
                          "shadow_from_world": s.shadow_from_world,
                          "params": (self.quality.shadow_resolution, s.weight, emitter_index, s.radius)}
                self._bind_fullscreen(program, values, {**g, "shadow_map": s.texture})
                self._fullscreen.draw(program)
            gpu.state.blend_set('NONE')

    def _read(self, tex, w, h) -> np.ndarray:
        buf = tex.read()
        buf.dimensions = w * h * 4
        return np.asarray(buf, dtype=np.float32).reshape(h, w, 4).copy()


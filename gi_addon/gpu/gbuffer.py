"""Views and their G-buffers: what each shading sample sees.

A `View` is the camera, a viewport or one face of a cube capture. `rasterize` draws one or more
views side by side into one `GBuffer` (a cube capture's six faces make its atlas): first the
background pass (sky.glsl) gives every sample the direction it looks along, then the geometry
(gbuffer.glsl) writes position and view depth, normals facing the viewer, material, object, UV
and the direction to the viewer. `GBuffer.from_arrays` uploads samples made elsewhere (the CPU's
exact reflection hits), so any set of samples is shaded by the same passes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .programs import NORMAL_SAMPLERS, ParamBlock, PassProgram
from .resources import read_texture, texture

GBUFFER_TARGETS = ("g_position", "g_normal", "g_geometric", "g_uv")

SKY = PassProgram("sky.glsl", (), ("out_position", "out_normal", "out_geometric", "out_uv"),
                  ParamBlock("SkyParams", (("world_from_clip", "mat4"), ("eye", "vec4"),
                                           ("forward", "vec4"), ("viewport", "vec4"))))


@dataclass
class View:
    """A pinhole or orthographic view: the camera, or one face of a cube capture."""
    clip_from_world: np.ndarray   # (4, 4)
    eye: np.ndarray               # (3,) position (orthographic: any point on the image plane)
    forward: np.ndarray           # (3,) unit viewing direction
    width: int                    # shading samples
    height: int
    ortho: bool = False
    shutter: tuple = (0.0, 0.0)   # motion blur: (w_open, w_close) of each corner's moves (core/blur.py)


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


def cube_views(origin: np.ndarray, size: int, far: float) -> list[View]:
    """The six 90° views of a cube map around origin, faces size² (near = far · 1e-6)."""
    proj = perspective(0.5 * np.pi, 1.0, far * 1e-6, far)
    return [View(proj @ look_at(origin, f, up), origin, f, size, size) for f, up in CUBE_FACES]


def matrix_uniform(m) -> list[float]:
    """A numpy 4×4 as the column-major list GLSL mat4 uniforms take."""
    return np.asarray(m, dtype=np.float32).T.ravel().tolist()


@dataclass
class GBuffer:
    """G-buffer textures (RGBA32F, width × height samples) by the sampler names passes read."""
    textures: dict
    width: int
    height: int

    def read(self, name: str) -> np.ndarray:
        return read_texture(self.textures[name], self.width, self.height)

    @classmethod
    def from_arrays(cls, arrays: dict) -> GBuffer:
        """Samples made elsewhere: arrays (h, w, 4) named like GBUFFER_TARGETS (g_uv holds the
        octahedral direction to the viewer in zw)."""
        h, w = arrays["g_normal"].shape[:2]
        return cls({k: texture(arrays[k]) for k in GBUFFER_TARGETS}, w, h)


def rasterize(resources, programs, views: list[View], exclude_object: int = -1,
              only_object: int = -1) -> GBuffer:
    """One G-buffer holding the views side by side; exclude_object is left out (a capture's own);
    with only_object, that object alone is drawn (a glass's self map)."""
    import gpu
    w, h = sum(v.width for v in views), views[0].height
    targets = {k: gpu.types.GPUTexture((w, h), format='RGBA32F') for k in GBUFFER_TARGETS}
    depth = gpu.types.GPUTexture((w, h), format='DEPTH_COMPONENT32F')
    fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=tuple(targets.values()))
    blurred = any(v.shutter != (0.0, 0.0) for v in views) and resources.scene.blur is not None
    normals = any(m.normal_texture >= 0 or m.opacity_texture >= 0 for m in resources.scene.materials)
    geometry = programs.geometry("gbuffer.glsl", blur=blurred, normals=normals,
                                 tangents=resources.scene.tangents is not None) \
        if resources.has_geometry else None
    if geometry is not None and normals and programs.normal_patterns is not None:
        textures = resources.textures()
        bind_samplers = lambda: [geometry.uniform_sampler(name, textures[name]) for name in NORMAL_SAMPLERS]
    else:
        bind_samplers = lambda: None
    batch = resources.blur_geometry() if blurred and geometry is not None else resources.geometry
    with fb.bind():
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        x0 = 0
        for view in views:
            eye = (*view.eye, 1.0 if view.ortho else 0.0)
            fwd = (*(view.forward / np.linalg.norm(view.forward)), 0.0)
            gpu.state.viewport_set(x0, 0, view.width, view.height)
            gpu.state.depth_test_set('NONE')
            gpu.state.depth_mask_set(False)
            programs.draw(SKY, {}, {"world_from_clip": np.linalg.inv(view.clip_from_world),
                                    "eye": eye, "forward": fwd,
                                    "viewport": (view.width, view.height, x0, 0)})
            if geometry is not None:
                gpu.state.depth_test_set('LESS')
                gpu.state.depth_mask_set(True)
                gpu.state.face_culling_set('NONE')
                geometry.bind()
                bind_samplers()
                geometry.uniform_float("clip_from_world", matrix_uniform(view.clip_from_world))
                geometry.uniform_float("eye", eye)
                geometry.uniform_float("eye_forward", fwd)
                geometry.uniform_float("exclude_object", float(exclude_object))
                geometry.uniform_float("only_object", float(only_object))
                if blurred:
                    geometry.uniform_float("shutter", (*view.shutter, 0.0, 0.0))
                batch.draw(geometry)
            x0 += view.width
        gpu.state.depth_test_set('NONE')
    return GBuffer(targets, w, h)


def rasterize_motion(resources, programs, view: View):
    """The Vector pass of a camera view's samples and the samples that have one (two RGBA32F
    textures: the geometry's vectors, core/motion.py, and 1 where a sample sees a surface; both
    0 where it sees the world, as Cycles 5.0 writes it: motion.glsl)."""
    import gpu
    from ..core import motion
    from .programs import MOTION_PARAMS
    scene = resources.scene
    target = gpu.types.GPUTexture((view.width, view.height), format='RGBA32F')
    weight = gpu.types.GPUTexture((view.width, view.height), format='RGBA32F')
    geometry = resources.motion_geometry()
    depth = gpu.types.GPUTexture((view.width, view.height), format='DEPTH_COMPONENT32F')
    fb = gpu.types.GPUFrameBuffer(depth_slot=depth, color_slots=(target, weight))
    program = programs.geometry("motion.glsl")
    m = scene.motion
    with fb.bind():
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        if geometry is None:
            return target, weight
        gpu.state.viewport_set(0, 0, view.width, view.height)
        gpu.state.depth_test_set('LESS')
        gpu.state.depth_mask_set(True)
        gpu.state.face_culling_set('NONE')
        program.bind()
        program.uniform_float("clip_from_world", matrix_uniform(view.clip_from_world))
        program.uniform_block("pass_params", programs.block(MOTION_PARAMS, {
            "raster_now": motion.raster_from_world(scene.camera),
            "raster_pre": motion.raster_from_world(m.camera_pre),
            "raster_post": motion.raster_from_world(m.camera_post)}))
        geometry.draw(program)
        gpu.state.depth_test_set('NONE')
    return target, weight

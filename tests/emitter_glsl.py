"""Emitters as the GLSL twin tests hand them to lights.glsl: one set of columns per receiver, the
struct filled from them (EMITTER_BODY), and mesh lights made the way the renderer makes them."""
from __future__ import annotations

import numpy as np

from gi_addon.core import mesh_lights
from gi_addon.scene import Material, ObjectInfo, Scene, World

EMITTER_BODY = """
  Emitter e;
  e.kind = int(e_kind + 0.5); e.position = e_position; e.direction = e_direction;
  e.axis_u = e_axis_u; e.axis_v = e_axis_v; e.emission = e_emission;
  e.radius = e_extra.x; e.spot_cos_half = e_extra.y; e.spot_smooth_inv = e_extra.z;
  e.ellipse = e_extra.w > 0.5; e.two_sided = e_flags.x > 0.5; e.mesh = e_flags.y > 0.5;
  e.link = -1;
"""


def emitter_columns(e, count: int) -> dict:
    rep = lambda v: np.broadcast_to(np.asarray(v, np.float64), (count, np.size(v))).copy()
    return {"e_kind": np.full(count, float(e.kind)), "e_position": rep(e.position),
            "e_direction": rep(e.direction), "e_axis_u": rep(e.axis_u), "e_axis_v": rep(e.axis_v),
            "e_emission": rep(e.emission),
            "e_extra": rep([e.radius, e.spot_cos_half, e.spot_smooth_inv, float(e.ellipse)]),
            "e_flags": rep([float(e.two_sided), float(e.mesh), 0.0, 0.0])}


def emissive_scene(triangles, emission=(6.0, 5.0, 4.0), objects=None) -> Scene:
    """A scene of emissive triangles (T, 3, 3) only, one material; `objects` (T,) splits them."""
    t = len(triangles)
    obj = np.zeros(t, np.int32) if objects is None else np.asarray(objects, np.int32)
    count = int(obj.max()) + 1 if t else 1
    return Scene(np.asarray(triangles, np.float32), np.zeros((t, 3, 3), np.float32),
                 np.zeros((t, 3, 2), np.float32), np.zeros(t, np.int32), obj,
                 [Material("Glow", emission=np.asarray(emission, np.float64))],
                 [ObjectInfo(f"Lamp{i}", 0, t, np.zeros(3), np.zeros(3)) for i in range(count)],
                 [], World(), None)


def quad(centre, u, v) -> np.ndarray:
    """Two triangles (2, 3, 3) of the parallelogram centre ± u ± v."""
    c, u, v = (np.asarray(a, np.float64) for a in (centre, u, v))
    p = [c - u - v, c + u - v, c + u + v, c - u + v]
    return np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]])


def box(centre, half) -> np.ndarray:
    """The 12 outward-wound triangles of an axis-aligned box."""
    c, h = np.asarray(centre, np.float64), np.asarray(half, np.float64)
    tris = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3); n[axis] = sign
            a, b = np.zeros(3), np.zeros(3)
            a[(axis + 1) % 3], b[(axis + 2) % 3] = h[(axis + 1) % 3], h[(axis + 2) % 3]
            f = quad(c + n * h[axis], a, b)
            if sign < 0:
                f = f[:, ::-1]
            tris += list(f)
    return np.array(tris)


MESH_LIGHTS = {
    "mesh_panel": mesh_lights.mesh_emitters(emissive_scene(quad((0.2, -0.1, 1.1), (0.5, 0.1, 0.2),
                                                                (-0.05, 0.3, -0.1))), 4)[0],
    # A closed lamp's face: one-sided, the one facing down at the receivers.
    "mesh_box_face": min(mesh_lights.mesh_emitters(emissive_scene(box((0.1, 0.2, 1.3), (0.3, 0.2, 0.15))), 6),
                         key=lambda e: e.direction[2]),
}

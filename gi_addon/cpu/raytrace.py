"""Batches of rays against the scene's triangles on the CPU, with Blender's `mathutils.bvhtree`:
nearest hits (the exact reference for the mirror searches, light paths) and shadow rays (the
visibility of the virtual point lights that matter), spread over worker processes. A `RayTracer`
is built once a frame from a `Scene`; each call takes numpy arrays of rays and returns numpy
arrays, the same whatever the number of workers and the chunking.
"""
from __future__ import annotations

import functools
import multiprocessing.connection
import sys
import weakref
from collections import deque
from dataclasses import dataclass
from itertools import chain
from operator import itemgetter
from typing import Callable

import numpy as np

from ..bulk import collector_paused
from ..scene import Scene
from .workers import CANCEL_POLL_S, FORK_AVAILABLE, Workers, default_workers

FLOAT32_MAX = float(np.finfo(np.float32).max)

# Rays a worker traces per task: small enough that test_break is checked every few milliseconds
# and the workers stay evenly loaded, large enough that handing a task over (a few tenths of a
# millisecond) stays a few percent of tracing it. Measured in bench/raytrace.py. A call of fewer
# than POOL_CHUNKS_PER_WORKER tasks a worker gets smaller ones, down to MIN_POOL_CHUNK_RAYS, so
# that every worker has work.
CHUNK_RAYS = 8192
POOL_CHUNKS_PER_WORKER = 4
MIN_POOL_CHUNK_RAYS = 1024

# Below this many rays a call traces in-process: handing rays to the workers and back costs more
# than they gain. bench/raytrace.py measured the break-even at about 1300 rays on 2 cores when
# each process has a core of its own (both scenes, nearest and shadow rays); rounded up to two
# of the smallest chunks. On a machine whose other sessions keep the cores busy, Linux gives this
# session's processes together one session's share of the CPU, and the workers gain nothing.
MIN_POOL_BATCH = 2048

# occluded_between: the segment is shortened at each end by SEGMENT_EPSILON × its length (so a
# surface an endpoint lies on is not hit; a ratio, so the answer does not depend on the scene's
# scale) plus COORDINATE_SLACK × the endpoints' largest coordinate (the BVH works in float32: a
# point stored on a triangle is off it by a few ulps of its coordinates, whatever the segment's
# length).
SEGMENT_EPSILON = 1e-4
COORDINATE_SLACK = 2.0 ** -17      # 64 float32 ulps



@dataclass
class Hits:
    hit: np.ndarray          # (N,) bool
    position: np.ndarray     # (N, 3) float64 world, origin + distance · unit direction; 0 on a miss
    triangle: np.ndarray     # (N,) int64 scene triangle index, -1 on a miss
    distance: np.ndarray     # (N,) float64 world distance along the unit direction, inf on a miss


def build_tree(positions: np.ndarray, object_index: np.ndarray, exclude_object: int = -1):
    """A BVHTree of the triangles (T, 3, 3) whose object is not `exclude_object` and whose
    corners are finite, and the scene triangle index (K,) of each tree polygon."""
    from mathutils.bvhtree import BVHTree
    positions = np.asarray(positions, np.float32).reshape(-1, 3, 3)
    finite = np.isfinite(positions).all(axis=(1, 2))
    keep = np.flatnonzero(finite & (np.asarray(object_index) != exclude_object))
    # In a fixed random order: Blender's build splits by quickselect on median-of-three pivots,
    # and on a depsgraph's triangles, which come in spatial runs (a grid of instances, a mesh's
    # rows), it took 5.3 s for 1.2 M triangles where the same triangles shuffled take 1.9 s and
    # trace as fast (bench/scale.py's instances).
    keep = keep[np.random.default_rng(0).permutation(keep.size)]
    vertices, corners = shared_vertices(positions[keep].reshape(-1, 3))
    # Python lists: FromPolygons reads a numpy array element by element, about 2x slower. Millions
    # of small lists: made with the collector paused (bulk.py).
    with collector_paused():
        vertex_lists = vertices.tolist()
        polygons = corners.reshape(-1, 3).tolist()
        tree = BVHTree.FromPolygons(vertex_lists, polygons, all_triangles=True, epsilon=0.0)
        del vertex_lists, polygons
    return tree, keep


def shared_vertices(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of float32 corners (N, 3), bit for bit, and each corner's row in them.

    A triangle soup repeats each vertex about six times (once per triangle around it); the tree's
    input lists are most of a frame's peak memory at a million triangles, so they are made from
    the distinct vertices. Rows are grouped by a 64-bit hash of their bits (one sort), and the
    grouping is checked against the corners: if two different rows ever shared a hash, every
    corner stays its own vertex."""
    corners = np.ascontiguousarray(corners, np.float32).reshape(-1, 3)
    n = len(corners)
    if n == 0:
        return corners, np.zeros(0, np.int64)
    # Each row's bits as x|y (8 bytes, unaligned) and z (4), read in place.
    xy = np.ndarray((n,), np.uint64, buffer=corners, strides=(12,))
    z = np.ndarray((n,), np.uint32, buffer=corners, offset=8, strides=(12,))
    key = xy * np.uint64(0x9E3779B97F4A7C15)
    key ^= z.astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
    order = np.argsort(key)
    sorted_key = key[order]
    first = np.empty(n, bool)
    first[0] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=first[1:])
    group = np.cumsum(first)
    group -= 1
    row = np.empty(n, np.int64)
    row[order] = group
    vertices = corners[order[first]]
    if not np.array_equal(vertices[row].view(np.uint32), corners.view(np.uint32)):
        return corners, np.arange(n)
    return vertices, row


# --- rays, a chunk at a time -----------------------------------------------------------------------
# Whoever traces a chunk (this process or a worker) also prepares its rays from the caller's
# float64 arrays: numpy is elementwise, so the answers do not depend on where chunks begin, and
# the preparation runs in parallel too.

def _lengths(v: np.ndarray) -> np.ndarray:
    """Lengths of the rows of (N, 3): NaN where a component is NaN, inf where one is inf."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    squared = x * x + y * y + z * z
    length = np.sqrt(squared)
    # Squares overflow above 1e154 and underflow below 1e-154: those few rows are scaled first.
    # (Component by component: numpy's row reductions over 3 columns cost several times more.)
    rescale = ~((squared > 1e-300) & (squared < 1e300))
    if rescale.any():
        w = v[rescale]
        scale = np.abs(w).max(axis=1)
        safe = np.where((scale > 0) & np.isfinite(scale), scale, 1.0)
        length[rescale] = scale * np.sqrt(np.sum((w / safe[:, None]) ** 2, axis=1))
    return length


def _in_float32_range(p: np.ndarray) -> np.ndarray:
    """(N,) whether every component of the rows of (N, 3) is finite in float32 (NaN is not)."""
    inside = np.abs(p) < FLOAT32_MAX
    return inside[:, 0] & inside[:, 1] & inside[:, 2]


def _prepare_rays(origins, directions, max_distance):
    """Unit directions, max distances and which rays can hit anything (see RayTracer)."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        length = _lengths(directions)
        unit = directions / length[:, None]
        limit = np.broadcast_to(np.asarray(max_distance, np.float64), (len(origins),))
        valid = _in_float32_range(origins) & (length > 0) & (length < np.inf) & (limit > 0)
    return unit, limit, valid


def _segment_rays(points_from, points_to, relative_epsilon):
    """The rays occluded_between traces: start, unit direction, max distance, and validity."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        segment = points_to - points_from
        length = _lengths(segment)
        largest = np.maximum(np.abs(points_from), np.abs(points_to))
        magnitude = np.maximum(np.maximum(largest[:, 0], largest[:, 1]), largest[:, 2])
        cut = relative_epsilon * length + COORDINATE_SLACK * magnitude
        unit = segment / length[:, None]
        start = points_from + cut[:, None] * unit
        limit = length - 2.0 * cut
        valid = _in_float32_range(start) & (length < np.inf) & (limit > 0)
    return start, unit, limit, valid


def _float32_rays(valid, origins, unit, limit):
    """The valid rays as contiguous float32, what the BVH computes in: converting here rounds
    exactly as BVHTree would."""
    if not valid.all():
        origins, unit, limit = origins[valid], unit[valid], limit[valid]
    return (origins.astype(np.float32), unit.astype(np.float32),
            np.minimum(limit, FLOAT32_MAX).astype(np.float32))


def _nearest_chunk(trees, exclude_object, origins, directions, max_distance):
    unit, limit, valid = _prepare_rays(origins, directions, max_distance)
    triangle = np.full(len(origins), -1, np.int64)
    distance = np.full(len(origins), np.inf)
    triangle[valid], distance[valid] = trees.cast(exclude_object, *_float32_rays(valid, origins, unit, limit))
    hit = triangle >= 0
    with np.errstate(invalid="ignore"):       # unit is NaN on rays that were not traced
        position = np.where(hit[:, None], origins + np.where(hit, distance, 0.0)[:, None] * unit, 0.0)
    return triangle, distance, position


def _occluded_chunk(trees, exclude_object, origins, directions, max_distance):
    unit, limit, valid = _prepare_rays(origins, directions, max_distance)
    blocked = np.zeros(len(origins), bool)
    blocked[valid] = trees.blocked(exclude_object, *_float32_rays(valid, origins, unit, limit))
    return (blocked,)


def _between_chunk(trees, exclude_object, points_from, points_to, relative_epsilon):
    start, unit, limit, valid = _segment_rays(points_from, points_to, relative_epsilon)
    blocked = np.zeros(len(start), bool)
    blocked[valid] = trees.blocked(exclude_object, *_float32_rays(valid, start, unit, limit))
    return (blocked,)


_CHUNK_TASKS = {"nearest": _nearest_chunk, "occluded": _occluded_chunk, "between": _between_chunk}


def _answer(trees, message):
    """A worker's answer to a chunk (task, exclude_object, args): its rays traced."""
    task, exclude_object, args = message
    return _CHUNK_TASKS[task](trees, exclude_object, *args)


class _Trees:
    """The scene's trees, built on first use for each excluded object and kept."""

    def __init__(self, positions: np.ndarray, object_index: np.ndarray):
        self.positions = np.asarray(positions, np.float32).reshape(-1, 3, 3)
        self.object_index = np.asarray(object_index).reshape(-1)
        self.objects = set(np.unique(self.object_index).tolist())
        self._trees: dict[int, tuple] = {}

    def key(self, exclude_object: int) -> int:
        """Excluding an object that has no triangles gives the full tree: one cache entry."""
        return int(exclude_object) if int(exclude_object) in self.objects else -1

    @property
    def built(self) -> set:
        return set(self._trees)

    def get(self, exclude_object: int):
        key = self.key(exclude_object)
        if key not in self._trees:
            self._trees[key] = build_tree(self.positions, self.object_index, key)
        return self._trees[key]

    def cast(self, exclude_object: int, origins: np.ndarray, directions: np.ndarray,
             max_distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest hits of float32 rays (unit directions): scene triangle (-1 miss), distance
        (inf miss). The one routine of both the in-process path and the workers."""
        tree, keep = self.get(exclude_object)
        count = len(origins)
        pairs = np.fromiter(chain.from_iterable(map(_INDEX_DISTANCE, _ray_casts(
            tree, origins, directions, max_distance))), np.float64, 2 * count).reshape(count, 2)
        hit = ~np.isnan(pairs[:, 0])
        triangle = np.full(count, -1, np.int64)
        triangle[hit] = keep[pairs[hit, 0].astype(np.int64)]
        distance = np.where(hit, pairs[:, 1], np.inf)
        return triangle, distance

    def blocked(self, exclude_object: int, origins: np.ndarray, directions: np.ndarray,
                max_distance: np.ndarray) -> np.ndarray:
        """Whether each float32 ray hits anything closer than its max_distance."""
        tree, _ = self.get(exclude_object)
        distance = np.fromiter(map(_DISTANCE, _ray_casts(tree, origins, directions, max_distance)),
                               np.float64, len(origins))
        return ~np.isnan(distance)


# What is read of ray_cast's (location, normal, index, distance). A miss is four Nones, which
# numpy stores as NaN in a float array.
_INDEX_DISTANCE = itemgetter(2, 3)
_DISTANCE = itemgetter(3)


def _ray_casts(tree, origins, directions, max_distance):
    """BVHTree.ray_cast over contiguous float32 rays, lazily. It takes one ray a call, so the
    Python around the call is most of the cost: map() runs no bytecode a ray; zip() makes each
    point a tuple of floats read straight from the array's buffer (no per-ray lists from
    tolist(): about 1.5x faster, and no Vector arguments); each result is dropped as soon as it
    is read. The distance argument lets the tree prune everything beyond it."""
    o = iter(memoryview(origins.reshape(-1)))
    d = iter(memoryview(directions.reshape(-1)))
    return map(tree.ray_cast, zip(o, o, o), zip(d, d, d), memoryview(max_distance.reshape(-1)))


class RayTracer:
    """Rays against one scene's triangles; build once a frame, close (or use `with`) after.

    Rays: directions need not be unit (they are normalized here); distances are world units along
    the unit direction. A ray hits any triangle, from either side, at a ray parameter t with
    0 <= t < max_distance (strictly less). Rays with a non-finite or zero direction, a non-finite
    origin (or one beyond float32's range) or a max_distance that is not positive (or NaN) hit
    nothing: misses, never occluded. Triangles with non-finite corners are left out.

    Processes: a call of at least `min_pool_batch` rays is split into chunks traced by worker
    processes (`multiprocessing`, 'fork' start method, a pipe to each; a worker that dies is
    noticed, not waited on forever). The BVHTrees are built here, before the workers fork, and
    reach them through fork: building one in a forked child can hang (Blender builds a large tree
    on its TBB threads, which fork does not copy), so a call that needs a tree the workers lack
    builds it here and forks them again. Workers leave with `os._exit` (multiprocessing's fork
    start does that), so Blender's atexit handlers run in Blender only. Fork is used on Linux only: Windows
    has none, on macOS forking a process that holds Blender's system frameworks is unsafe (Python
    defaults to spawn there), and spawn would import Blender again in every worker. There, and
    whenever the pool cannot start or breaks, the rays are traced in-process with the same
    results, and the reason is kept in `warnings`.

    workers: processes of the pool (default os.cpu_count(), none on one core; 0 traces
    in-process). The pool starts on the first call of at least `min_pool_batch` rays and lives
    until close(); after close() calls still work, in-process. chunk_rays: rays per task (and
    between test_break checks).

    One call at a time: a tracer is not to be shared between threads. Every call takes optional
    `test_break()` (checked between chunks, and every CANCEL_POLL_S while waiting on workers;
    True cancels: the call returns None, as the pipeline's stages do) and `progress(fraction)`
    (after each chunk, fraction of the rays done).
    """

    def __init__(self, scene: Scene, workers: int | None = None, chunk_rays: int = CHUNK_RAYS,
                 min_pool_batch: int = MIN_POOL_BATCH):
        self.positions = np.ascontiguousarray(scene.positions, np.float32).reshape(-1, 3, 3)
        self.object_index = np.ascontiguousarray(scene.object_index, np.int64).reshape(-1)
        if workers is None:
            workers = default_workers()
        self.workers = max(0, int(workers))
        self.chunk_rays = max(1, int(chunk_rays))
        self.min_pool_batch = max(1, int(min_pool_batch))
        self.warnings: list[str] = []
        # Trees are built on first use: a tracer asked only for rays without one object never
        # builds the full tree.
        self._trees = _Trees(self.positions, self.object_index)
        self._pool: Workers | None = None
        self._finalizer = None
        self._closed = False
        if self.workers and not FORK_AVAILABLE:
            self.warnings.append(f"no 'fork' start method on {sys.platform}: rays traced in-process")
            self.workers = 0

    @property
    def triangle_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def pool_running(self) -> bool:
        """Whether worker processes are started (they start with the first large call)."""
        return self._pool is not None

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the running workers (bench/raytrace.py reads their CPU time)."""
        return [p.pid for p in self._pool.processes] if self._pool is not None else []

    # --- pool -----------------------------------------------------------------------------------

    def start(self, exclude_object: int = -1) -> None:
        """Start the worker processes now, from the calling thread (they fork from it), rather
        than on the first large call, with the tree without `exclude_object` (default: the
        full tree) built."""
        self._pool_for(self.min_pool_batch, exclude_object)

    def _pool_for(self, ray_count: int, exclude_object: int = -1) -> Workers | None:
        if self.workers == 0 or self._closed or ray_count < self.min_pool_batch:
            return None
        key = self._trees.key(exclude_object)
        self._trees.get(key)                       # built here, before the workers fork
        if self._pool is not None and key not in self._pool.keys:
            self._stop_pool()                      # forked before this tree: fork them again
        if self._pool is None:
            try:
                self._pool = Workers(self.workers, functools.partial(_answer, self._trees), self._trees.built)
            except Exception as exc:     # OSError; AssertionError inside a daemonic process
                self._pool_failed(f"worker processes did not start ({exc!r}): rays traced in-process")
                return None
            self._finalizer = weakref.finalize(self, self._pool.close)
        return self._pool

    def _pool_failed(self, reason: str) -> None:
        self.warnings.append(reason)
        self.workers = 0
        if self._finalizer is not None:
            self._finalizer.detach()
            self._finalizer = None
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def _stop_pool(self) -> None:
        if self._finalizer is not None:
            self._finalizer()          # closes the pool, once
            self._finalizer = None
        self._pool = None

    def close(self) -> None:
        """Stop the worker processes (the trees in this process stay usable)."""
        self._closed = True
        self._stop_pool()

    def __enter__(self) -> RayTracer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- rays ------------------------------------------------------------------------------------

    def closest_hits(self, origins, directions, max_distance=np.inf, exclude_object: int = -1,
                     test_break: Callable[[], bool] | None = None,
                     progress: Callable[[float], None] | None = None) -> Hits | None:
        """The nearest hit of each ray (origins, directions (N, 3) world) closer than
        max_distance (scalar or (N,)), ignoring the triangles of `exclude_object`."""
        origins, directions, max_distance = _rays_in(origins, directions, max_distance)
        n = len(origins)
        outputs = (np.full(n, -1, np.int64), np.full(n, np.inf), np.zeros((n, 3)))
        if self._run("nearest", outputs, exclude_object, (origins, directions, max_distance),
                     test_break, progress) is None:
            return None
        triangle, distance, position = outputs
        return Hits(triangle >= 0, position, triangle, distance)

    def occluded(self, origins, directions, max_distance, exclude_object: int = -1,
                 test_break: Callable[[], bool] | None = None,
                 progress: Callable[[float], None] | None = None) -> np.ndarray | None:
        """Shadow rays: (N,) True where a triangle lies at 0 <= t < max_distance along the ray.

        For the segment from a point to a light, pass its length minus a small epsilon, and
        start it a little off the surface it leaves: a surface at either end is otherwise hit.
        occluded_between does both with an epsilon relative to the scene's scale."""
        origins, directions, max_distance = _rays_in(origins, directions, max_distance)
        outputs = (np.zeros(len(origins), bool),)
        if self._run("occluded", outputs, exclude_object, (origins, directions, max_distance),
                     test_break, progress) is None:
            return None
        return outputs[0]

    def occluded_between(self, points_from, points_to, relative_epsilon: float = SEGMENT_EPSILON,
                         exclude_object: int = -1, test_break: Callable[[], bool] | None = None,
                         progress: Callable[[float], None] | None = None) -> np.ndarray | None:
        """(N,) True where a triangle blocks the segment between two points (N, 3), such as a
        virtual point light on a wall and a shaded point on the floor.

        Each end is cut by relative_epsilon × the segment's length plus COORDINATE_SLACK × the
        largest endpoint coordinate, so surfaces through the endpoints are not hit and the same
        scene at any scale gives the same answers. Points closer than the two cuts together are
        visible. A ray leaving a surface at a grazing angle stays within float error of it for
        longer than the cut and may still hit it: such pairs carry a tiny cosine weight."""
        a = np.asarray(points_from, np.float64).reshape(-1, 3)
        b = np.asarray(points_to, np.float64).reshape(-1, 3)
        if a.shape != b.shape:
            raise ValueError(f"points_from {a.shape} and points_to {b.shape} differ")
        outputs = (np.zeros(len(a), bool),)
        if self._run("between", outputs, exclude_object, (a, b, float(relative_epsilon)),
                     test_break, progress) is None:
            return None
        return outputs[0]

    def _run(self, task: str, outputs: tuple, exclude_object: int, args: tuple, test_break,
             progress) -> tuple | None:
        """Trace a call's rays in chunks into `outputs` (filled with the answers for misses);
        args: per-ray arrays, sliced per chunk, and scalars, passed whole. None if cancelled."""
        test_break = test_break or (lambda: False)
        progress = progress or (lambda fraction: None)
        count = len(outputs[0])
        if test_break():
            return None
        if count == 0 or self.triangle_count == 0:
            progress(1.0)
            return outputs
        exclude = self._trees.key(exclude_object)

        def chunk_args(s, e):
            return tuple(a[s:e] if isinstance(a, np.ndarray) and a.ndim else a for a in args)

        def store(s, e, result):
            for out, part in zip(outputs, result):
                out[s:e] = part

        pool = self._pool_for(count, exclude)
        size = self.chunk_rays
        if pool is not None:
            share = -(-count // (POOL_CHUNKS_PER_WORKER * self.workers))
            size = min(size, max(MIN_POOL_CHUNK_RAYS, share))
        chunks = deque((s, min(s + size, count)) for s in range(0, count, size))
        done = 0
        if pool is not None:
            busy: dict[int, tuple[int, int]] = {}     # worker -> its chunk
            try:
                pool.drain()
                while chunks or busy:
                    for i, connection in enumerate(pool.connections):
                        if chunks and i not in busy:
                            s, e = chunks.popleft()
                            connection.send((task, exclude, chunk_args(s, e)))
                            busy[i] = (s, e)
                    ready = multiprocessing.connection.wait([pool.connections[i] for i in busy],
                                                            timeout=CANCEL_POLL_S)
                    for connection in ready:
                        i = pool.connections.index(connection)
                        result = connection.recv()
                        s, e = busy.pop(i)
                        store(s, e, result)
                        done += e - s
                    if ready:
                        progress(done / count)
                    if test_break():
                        pool.stale_answers(busy)
                        return None
            except (EOFError, OSError) as exc:     # a worker died, or fork failed
                self._pool_failed(f"a worker process failed ({exc!r}): rays traced in-process")
                chunks.extend(busy.values())
            except BaseException:                   # from test_break or progress, or Ctrl-C
                pool.stale_answers(busy)
                raise
        run_chunk = _CHUNK_TASKS[task]
        while chunks:
            s, e = chunks.popleft()
            store(s, e, run_chunk(self._trees, exclude, *chunk_args(s, e)))
            done += e - s
            progress(done / count)
            if chunks and test_break():
                return None
        return outputs


def _rays_in(origins, directions, max_distance):
    """The caller's rays as float64 (N, 3) arrays, and max_distance as a float or an (N,) array."""
    origins = np.asarray(origins, np.float64).reshape(-1, 3)
    directions = np.asarray(directions, np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ")
    if np.ndim(max_distance) == 0:
        return origins, directions, float(max_distance)
    max_distance = np.asarray(max_distance, np.float64).reshape(-1)
    if max_distance.shape != (len(origins),):
        raise ValueError(f"max_distance {max_distance.shape} does not match {len(origins)} rays")
    return origins, directions, max_distance

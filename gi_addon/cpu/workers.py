"""Worker processes forked from this one, each answering the messages it is sent through a pipe
of its own (the ray tracer's chunks of rays: cpu/raytrace.py), and the C heap's free pages given
back before they fork."""
from __future__ import annotations

import ctypes
import functools
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
from typing import Callable

# How often (seconds) a call waiting on the pool checks test_break while chunks are in flight.
CANCEL_POLL_S = 0.05

FORK_AVAILABLE = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def default_workers() -> int:
    """Worker processes a RayTracer starts by default: one a core, none on one core (a pool would
    only add the hand-over to the same core's work)."""
    cores = os.cpu_count() or 1
    return cores if cores > 1 else 0


def _serve(connection, inherited, answer: Callable) -> None:
    """A forked worker: answer each message it is sent (`answer(message)`, sent back), until it
    is sent None or the pool's end of the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C is Blender's to handle
    for other in inherited:                         # so each pipe closes when its tracer does
        other.close()
    # What `answer` reads came through fork (a Process's arguments are not pickled under fork):
    # the ray tracer's trees come built, since a worker must never build one: Blender builds a
    # large tree on its TBB threads, and TBB inherited through fork can wait forever on threads
    # the child does not have.
    try:
        while (message := connection.recv()) is not None:
            connection.send(answer(message))
    except (EOFError, OSError):
        pass
    # Returning ends the process with os._exit (multiprocessing's fork start): Blender's atexit
    # handlers, inherited with everything else, do not run here.


@functools.lru_cache(maxsize=1)
def _malloc_trim():
    """glibc's malloc_trim, or None (another C library)."""
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None


def release_free_heap() -> None:
    """Give the C heap's free pages back to the system before the workers fork. Pages this
    process shares with its forked workers are copied at its next write to each; after a large
    frame (or in a Blender session holding a large scene) most of the heap is free pages kept
    for reuse, which the frame's next allocations write to, and the frame slows by half
    (bench/results/design_notes.md)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


class Workers:
    """Worker processes forked from this one, one pipe each: a chunk goes straight to an idle
    worker and its answer straight back. (Through a ProcessPoolExecutor's queue threads a chunk
    of 8192 rays and its answer took 2-4 ms on these shared cores, through a pipe 0.35 ms.)
    Each worker has one chunk at most: the next is sent once its answer is read, so neither end
    ever waits on a full pipe while the other does."""

    def __init__(self, count: int, answer: Callable, keys=frozenset()):
        context = multiprocessing.get_context("fork")
        release_free_heap()
        self.keys = frozenset(keys)          # what the workers inherited (the tracer's built trees)
        self.connections, self.processes = [], []
        # Answers still to come from chunks of a cancelled call, per worker (0 or 1).
        self.stale = [0] * count
        try:
            for _ in range(count):
                ours, theirs = context.Pipe()
                process = context.Process(target=_serve, name="gi_addon ray tracer", daemon=True,
                                          args=(theirs, self.connections + [ours], answer))
                process.start()
                theirs.close()
                self.connections.append(ours)
                self.processes.append(process)
        except BaseException:
            self.close()
            raise

    def stale_answers(self, busy) -> None:
        """The chunks these workers are tracing belong to a call that ended without them: their
        answers are to be dropped before the next call's."""
        for i in busy:
            self.stale[i] += 1

    def drain(self) -> None:
        """Read and drop the answers of a cancelled call's chunks (one chunk's time at most)."""
        for i, connection in enumerate(self.connections):
            while self.stale[i]:
                connection.recv()
                self.stale[i] -= 1

    def close(self) -> None:
        for i, connection in enumerate(self.connections):
            try:
                # A worker still sending a cancelled chunk's answer reads None only after.
                while self.stale[i] and connection.poll(10.0):
                    connection.recv()
                    self.stale[i] -= 1
                connection.send(None)
            except (EOFError, OSError):
                pass
            connection.close()
        for process in self.processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.terminate()
                process.join()
        self.connections, self.processes = [], []

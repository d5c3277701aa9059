"""Bulk work in Python objects with the cyclic garbage collector paused.

Building a scene's ray-tracing tree hands Blender's `BVHTree` millions of Python lists, and the
export walks every instance the depsgraph has. None of those objects form reference cycles, but
each allocation counts towards the collector's next run, and each full run walks every object
alive: at 1.2 M triangles the collector took 3 of the 4 s `tolist()` spent making the tree's
input (bench/scale.py). Paused, reference counting still frees everything as it goes; the
collector runs again, as before, when the block ends.
"""
from __future__ import annotations

import contextlib
import gc


@contextlib.contextmanager
def collector_paused():
    """The block runs with the cyclic collector off; it is switched back on after it (only if it
    was on: a caller that turned it off keeps it off), however the block ends."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()

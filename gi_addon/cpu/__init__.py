"""The CPU side of a frame: BVHTree ray tracing over worker processes (raytrace) and the exact
reflection reference the mirror searches are measured against (reflections)."""

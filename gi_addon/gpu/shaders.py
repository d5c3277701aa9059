"""Load the add-on's GLSL sources from the `shaders/` folder beside the `gi_addon` package.

Shader files are plain GLSL libraries of functions (no `main`, no `#version`); passes and tests
prepend them to their own fragment or compute source. This module only reads text, so it works
without a GPU context.
"""
from __future__ import annotations

import functools
from pathlib import Path

SHADER_DIR = Path(__file__).resolve().parents[2] / "shaders"


@functools.lru_cache(maxsize=None)
def load_glsl(name: str) -> str:
    """The text of shaders/<name> ('fresnel.glsl'); FileNotFoundError names the folder searched."""
    path = SHADER_DIR / name
    if not path.is_file():
        raise FileNotFoundError(f"no shader {name!r} in {SHADER_DIR}")
    return path.read_text(encoding="utf-8")

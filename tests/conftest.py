"""pytest inside the bpy module: the add-on registered from source once per session, and the
repository root importable (gi_addon, sample_scenes)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))


@pytest.fixture(scope="session", autouse=True)
def registered_addon():
    import bpy
    import gi_addon
    if not hasattr(bpy.types.Scene, "gi_addon"):
        gi_addon.register()
    yield

"""pytest inside the bpy module: the add-on registered from source once per session, the
repository root importable (gi_addon, sample_scenes), and the test tiers.

Tiers (markers declared in pytest.ini): `slow`, `cycles` (renders with Cycles or EEVEE),
`subprocess` (a Python or CLI process of its own) and `memory` (the memory probe). `--quick`
(`python3 dev.py test --quick`) leaves them out, and, run over the whole suite, checks at the end
that what it ran still imported every module of the add-on and loaded every shader: the quick
tier touches every module and every method, at small sizes."""
from __future__ import annotations

import pkgutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT, ROOT / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

TIERS = ("slow", "cycles", "subprocess", "memory")   # what --quick leaves out
_SHADERS_LOADED: set[str] = set()


def pytest_addoption(parser):
    parser.addoption("--quick", action="store_true",
                     help="the inner loop: leave out the tests marked " + ", ".join(TIERS))


def pytest_configure(config):
    # Record which shaders the tests load (gi_addon/gpu/shaders.load_glsl; every program's
    # source goes through it), for the quick tier's coverage check.
    from gi_addon.gpu import shaders
    load = shaders.load_glsl

    def recorded(name):
        _SHADERS_LOADED.add(name)
        return load(name)

    shaders.load_glsl = recorded


def pytest_collection_modifyitems(config, items):
    if not config.getoption("--quick"):
        return
    kept, left = [], []
    for item in items:
        (left if any(item.get_closest_marker(m) for m in TIERS) else kept).append(item)
    if left:
        config.hook.pytest_deselected(items=left)
        items[:] = kept


def _whole_suite(session) -> bool:
    """Whether the session was started on the whole tests folder, with no selection."""
    config = session.config
    args = [Path(a).resolve() for a in config.args]
    return (args == [ROOT / "tests"] and not config.getoption("keyword")
            and not config.getoption("markexpr"))


def untouched() -> tuple[list[str], list[str]]:
    """Modules of the add-on not imported and shaders not loaded in this process so far."""
    import gi_addon
    modules = [m.name for m in pkgutil.walk_packages(gi_addon.__path__, "gi_addon.")]
    shaders = sorted(p.name for p in (ROOT / "shaders").glob("*.glsl"))
    return ([m for m in modules if m not in sys.modules],
            [s for s in shaders if s not in _SHADERS_LOADED])


def pytest_sessionfinish(session, exitstatus):
    if not (session.config.getoption("--quick") and _whole_suite(session) and exitstatus == 0):
        return
    modules, shaders = untouched()
    if modules or shaders:
        print(f"\nthe quick tier no longer touches modules {modules} and shaders {shaders}: "
              "give them a quick test", file=sys.stderr)
        session.exitstatus = 1


@pytest.fixture(scope="session", autouse=True)
def registered_addon():
    import bpy
    import gi_addon
    if not hasattr(bpy.types.Scene, "gi_addon"):
        gi_addon.register()
    yield

"""Localized GI: a Blender render engine of four GPU global-illumination methods, measured
against Cycles. `register()`/`unregister()` are the extension's entry points."""
from __future__ import annotations

def _modules():
    from . import properties, engine, ui, operators
    return (properties, engine, ui, operators)


def register():
    for module in _modules():
        module.register()


def unregister():
    from .engine import forget_caches
    from .gpu.programs import clear_compiled
    forget_caches()
    clear_compiled()
    for module in reversed(_modules()):
        module.unregister()

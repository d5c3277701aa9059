# The extension's entry point: Blender imports this folder as the add-on package.
from .gi_addon import register, unregister  # noqa: F401

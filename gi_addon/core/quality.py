"""Every approximation as a knob, in one description; presets are named points on it.

The benchmark measures time and error for each knob; the render settings (properties.py) and the
CLI's --preset choose a preset and may override single knobs.
"""
from __future__ import annotations

from dataclasses import dataclass, replace, asdict

FRESNEL_MODELS = ('exact', 'schlick', 'lazanyi', 'lazanyi_compensated', 'fitted')


@dataclass(frozen=True)
class Quality:
    supersampling: int = 3          # ss × ss shading samples per pixel, filtered like Cycles
    shadow_resolution: int = 512    # texels per side of each shadow map face
    light_samples: int = 16         # shadow sample points on each area or sized light
    sun_samples: int = 4            # shadow directions across a sun's disc
    world_samples: int = 64         # shadow directions towards the world
    shadows: bool = True
    fresnel_model: str = 'exact'    # how conductors' Fresnel is evaluated (core/fresnel.py)

    def __post_init__(self):
        if self.fresnel_model not in FRESNEL_MODELS:
            raise ValueError(f"unknown Fresnel model {self.fresnel_model!r}; "
                             f"choose one of {', '.join(FRESNEL_MODELS)}")
        for name in ('supersampling', 'shadow_resolution', 'light_samples', 'sun_samples',
                     'world_samples'):
            if getattr(self, name) < 1:
                raise ValueError(f"quality setting {name} must be at least 1")

    def with_(self, **changes) -> 'Quality':
        return replace(self, **changes)

    def as_dict(self) -> dict:
        return asdict(self)


PRESETS = {
    'preview': Quality(supersampling=1, shadow_resolution=256, light_samples=4, sun_samples=1,
                       world_samples=16),
    'default': Quality(),
    'high': Quality(supersampling=4, shadow_resolution=1024, light_samples=36, sun_samples=9,
                    world_samples=144),
}


def preset(name: str) -> Quality:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown quality preset {name!r}; choose one of {', '.join(PRESETS)}") from None

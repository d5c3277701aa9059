"""The camera's image in tiles: each at most TILE_SAMPLES shading samples with a border as wide as
the pixel filter (and the VPL light's filters) reach, so memory does not grow with the resolution
and the tiles filter as one image (no bpy here)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core.quality import Quality

TILE_SAMPLES = 1 << 20           # shading samples a camera tile holds at most, with its border


@dataclass(frozen=True)
class Tile:
    """A rectangle of image pixels [x0, x1) × [y0, y1) (row 0 at the bottom) and the image
    samples rendered for it: its own and a border as wide as the pixel filter reaches (clipped
    at the image), so tiles filter seamlessly."""
    x0: int
    y0: int
    x1: int
    y1: int
    samples: tuple      # (sx0, sy0, sx1, sy1) image samples

    @property
    def pixels(self) -> tuple:
        return (self.x0, self.y0, self.x1, self.y1)


def filter_reach(ss: int, filter_width: float) -> int:
    """Samples beyond a pixel's own that its filter reads (core/film.filter_taps)."""
    return int(np.ceil(filter_width * ss)) + ss


def vpl_margin(quality: Quality) -> int:
    """Samples beyond the filter's reach a tile's border needs so that its VPL light is the
    whole image's: the points a pixel's light is upsampled from, and those their rest's
    visibility is shared over (Quality.vpl_rest_radius), and the interleaving filter's
    (vpl_interleave − 1), bias compensation's taps (core/vpl.py COMPENSATION_REACH) and one more
    for a block the border cuts."""
    if not quality.indirect_light:
        return 0
    from .core.vpl_compensation import COMPENSATION_REACH
    points = quality.vpl_rest_radius + quality.vpl_interleave + 1
    if quality.vpl_compensation:
        points += COMPENSATION_REACH
    return points * max(quality.vpl_stride or quality.supersampling, 1)


def plan_tiles(region: tuple, width: int, height: int, ss: int, filter_width: float,
               max_samples: int | None = None, margin: int = 0) -> list[Tile]:
    """Tiles covering the pixel region (x0, y0, x1, y1) of a width × height image, each at most
    max_samples (default TILE_SAMPLES) shading samples with its border of the filter's reach
    (and `margin` samples more beyond it), in rows from the bottom (Blender's order)."""
    max_samples = max_samples or TILE_SAMPLES
    # The tiles' pixels are laid out by the filter's reach alone; the margin widens their borders
    # (a few per cent more samples), so turning it on moves no tile.
    side = max(int(np.sqrt(max_samples)) - 2 * filter_reach(ss, filter_width), ss) // ss   # pixels a tile side
    reach = filter_reach(ss, filter_width) + margin
    x0, y0, x1, y1 = region
    tiles = []
    for ty in range(y0, y1, side):
        for tx in range(x0, x1, side):
            px = (tx, ty, min(tx + side, x1), min(ty + side, y1))
            tiles.append(Tile(*px, (max(0, px[0] * ss - reach), max(0, px[1] * ss - reach),
                                    min(width * ss, px[2] * ss + reach),
                                    min(height * ss, px[3] * ss + reach))))
    return tiles


def gather(gathered: dict, passes: dict, tile: Tile, region: tuple) -> None:
    """Copy a tile's pixel passes into the region's images (made at the first tile)."""
    rx0, ry0, rx1, ry1 = region
    for name, data in passes.items():
        if name not in gathered:
            gathered[name] = np.zeros((ry1 - ry0, rx1 - rx0, data.shape[-1]), np.float32)
        gathered[name][tile.y0 - ry0:tile.y1 - ry0, tile.x0 - rx0:tile.x1 - rx0] = data

"""Images as the renderer reads them (the bpy side): each image texture's pixels once a frame,
made scene-linear (gi_addon.core.color), kept across frames while the image is unchanged,
image sequences resolved to the frame's file, and a missing or unreadable file shown as Cycles
shows it (MISSING_TEXTURE_COLOR) with a warning."""
from __future__ import annotations

import os
import re

import bpy
import numpy as np

from ..core.color import decode_byte_rgb, zero_nonfinite_pixels
from ..scene import Image

# What Cycles shows for a texture whose file is missing.
MISSING_TEXTURE_COLOR = np.array([1.0, 0.0, 1.0])


def sequence_file(image: bpy.types.Image, image_user, scene_frame: int) -> str:
    """The file an image sequence shows at `scene_frame`, as Blender picks it
    (BKE_image_user_frame_get): frame - start + 1, cycled or clamped to the duration, plus the
    offset; that number replaces the last run of digits in the file name, zero-padded to it."""
    start = getattr(image_user, "frame_start", 1)
    duration = getattr(image_user, "frame_duration", 0)
    offset = getattr(image_user, "frame_offset", 0)
    number = scene_frame - start + 1
    if duration > 0:
        if getattr(image_user, "use_cyclic", False):
            number %= duration
            number = duration if number == 0 else number
        number = min(max(number, 0), duration)
    number += offset
    path = bpy.path.abspath(image.filepath, library=image.library)
    folder, name = os.path.split(path)
    digits = list(re.finditer(r"\d+", name))
    if not digits:
        return path
    last = digits[-1]
    width = len(last.group())
    return os.path.join(folder, name[:last.start()] + f"{number:0{width}d}" + name[last.end():])


class ImageTable:
    """Scene-wide list of exported images; pixels read once per image (and across frames and
    files when a persistent `cache` dict is given: keyed by the file actually read, its
    modification time and colour space, so a second .blend with the same relative path, or an
    edited file, is read again). `frame` is the scene frame, for image sequences."""

    def __init__(self, cache: dict | None = None, frame: int = 1):
        self.images: list[Image] = []
        self._index: dict = {}
        self._cache = cache if cache is not None else {}
        self._used: set = set()
        self.frame = frame

    def prune(self) -> None:
        """Forget cached pixels this export did not use (images deleted, files changed)."""
        for key in [k for k in self._cache if k not in self._used]:
            del self._cache[key]

    def index_of(self, image: bpy.types.Image, notes: list[str], image_user=None) -> int:
        """Index of the image's scene-linear pixels, or -1 (with a note) if it has none.
        image_user: the node's (frame start, offset, cycling of a sequence)."""
        frame_file = sequence_file(image, image_user, self.frame) if image.source == 'SEQUENCE' else None
        name = image.name if frame_file is None else f"{image.name} [{os.path.basename(frame_file)}]"
        if name in self._index:
            return self._index[name]
        pixels = self._pixels(image, notes, frame_file)
        if pixels is None:
            self._index[name] = -1
            return -1
        self.images.append(Image(name=name, pixels=pixels))
        self._index[name] = len(self.images) - 1
        return self._index[name]

    def mean_color(self, index: int) -> np.ndarray:
        if index < 0:
            return MISSING_TEXTURE_COLOR.copy()
        return self.images[index].pixels[..., :3].reshape(-1, 3).mean(axis=0).astype(np.float64)

    def name(self, index: int) -> str:
        return self.images[index].name

    def _cache_key(self, image: bpy.types.Image, frame_file: str | None):
        colorspace = image.colorspace_settings.name
        if image.packed_file is not None:
            return ("packed", image.name, image.packed_file.size, colorspace)
        if image.source in {'FILE', 'SEQUENCE'}:
            path = frame_file or bpy.path.abspath(image.filepath, library=image.library)
            try:
                mtime = os.stat(path).st_mtime_ns
            except OSError:
                return None   # missing: nothing to cache, the note says why
            return ("file", os.path.realpath(path), mtime, colorspace)
        return None           # generated or viewer images: read every time

    def _pixels(self, image: bpy.types.Image, notes: list[str],
                frame_file: str | None = None) -> np.ndarray | None:
        key = self._cache_key(image, frame_file)
        self._used.add(key)
        cached = self._cache.get(key) if key is not None else None
        if cached is not None and not image.is_dirty:
            return cached
        if frame_file is not None:
            pixels = self._sequence_frame(image, frame_file, notes)
        else:
            if image.source in {'MOVIE', 'TILED'}:
                notes.append(f"image '{image.name}' is a {image.source.lower()}: its current "
                             "frame/first tile is used")
            pixels = self._read(image, notes)
        if pixels is not None and key is not None:
            self._cache[key] = pixels
        return pixels

    def _sequence_frame(self, image, frame_file: str, notes: list[str]) -> np.ndarray | None:
        """One frame of an image sequence: its file loaded into a temporary image datablock
        (removed again: the user's file keeps what it had)."""
        if not os.path.isfile(frame_file):
            notes.append(f"image sequence '{image.name}': frame {self.frame} needs "
                         f"'{frame_file}', which is missing: shown magenta as Cycles does")
            return None
        loaded = bpy.data.images.load(frame_file, check_existing=False)
        try:
            loaded.colorspace_settings.name = image.colorspace_settings.name
            return self._read(loaded, notes, label=image.name)
        finally:
            bpy.data.images.remove(loaded)

    def _read(self, image: bpy.types.Image, notes: list[str], label: str | None = None):
        label = label or image.name
        # `size` asks Blender for the image buffer, which loads the file if it is not loaded yet.
        width, height = image.size[:]
        if not image.has_data or width == 0 or height == 0:
            notes.append(f"image '{label}' has no pixels (file "
                         f"'{bpy.path.abspath(image.filepath) or image.filepath}' missing or "
                         "unreadable): shown magenta as Cycles does")
            return None
        channels = image.channels
        flat = np.empty(width * height * channels, np.float32)
        image.pixels.foreach_get(flat)
        pixels = flat.reshape(height, width, channels)
        if channels != 4:
            rgba = np.ones((height, width, 4), np.float32)
            rgba[..., :min(channels, 3)] = pixels[..., :3]
            if channels == 1:
                rgba[..., 1] = rgba[..., 2] = pixels[..., 0]
            pixels = rgba
        colorspace = image.colorspace_settings.name
        # Blender converts float images to scene linear when it loads them, but hands byte
        # images out as stored (0..1 of the encoded values): decode those ourselves.
        if not image.is_float:
            pixels[..., :3], assumed_srgb = decode_byte_rgb(pixels[..., :3], colorspace)
            if assumed_srgb:
                notes.append(f"image '{label}' in colour space '{colorspace}': decoded as "
                             "sRGB")
        # A byte image's pixels are always finite.
        pixels, nonfinite = zero_nonfinite_pixels(pixels) if image.is_float else (pixels, 0)
        if nonfinite:
            notes.append(f"image '{label}': {nonfinite} pixels with NaN or infinite values "
                         "read as 0, as Cycles reads them")
        return np.ascontiguousarray(pixels, np.float32)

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
from ..core.patterns import PATTERN_BASE, PatternTable, evaluate, is_pattern, sample_domain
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
        self.patterns = PatternTable()   # node programs: texture indices from PATTERN_BASE
        self._means: dict[int, np.ndarray] = {}
        self._index: dict = {}
        self._cache = cache if cache is not None else {}
        self._used: set = set()
        self.frame = frame

    def prune(self) -> None:
        """Forget cached pixels this export did not use (images deleted, files changed)."""
        for key in [k for k in self._cache if k not in self._used]:
            del self._cache[key]

    def index_of(self, image: bpy.types.Image, notes: list[str], image_user=None,
                 unassociated: bool = False) -> int:
        """Index of the image's scene-linear pixels, or -1 (with a note) if it has none.
        image_user: the node's (frame start, offset, cycling of a sequence). Colour and alpha as
        Cycles' Image Texture gives them (`_read`); `unassociated` for a byte image whose node's
        Alpha output is used."""
        frame_file = sequence_file(image, image_user, self.frame) if image.source == 'SEQUENCE' else None
        name = image.name if frame_file is None else f"{image.name} [{os.path.basename(frame_file)}]"
        unassociated = unassociated and not image.is_float
        key = (name, unassociated)
        if key in self._index:
            return self._index[key]
        pixels = self._pixels(image, notes, frame_file, unassociated)
        self._index[key] = self._add(name + (" [unassociated]" if unassociated else ""), pixels)
        return self._index[key]

    def _add(self, name: str, pixels) -> int:
        """The index of these pixels (an image whose two readings are the same is one)."""
        if pixels is None:
            return -1
        for i, known in enumerate(self.images):
            if known.pixels is pixels:
                return i
        self.images.append(Image(name=name, pixels=pixels))
        return len(self.images) - 1

    def table(self, name: str, entries: np.ndarray) -> int:
        """Index of a one-row image of `entries` (n, 4) (a baked Color Ramp), shared by name and
        content."""
        pixels = np.ascontiguousarray(np.asarray(entries, np.float32).reshape(1, -1, 4))
        key = ("table", name, pixels.tobytes())
        if key not in self._index:
            self.images.append(Image(name=name, pixels=pixels))
            self._index[key] = len(self.images) - 1
        return self._index[key]

    def mean_color(self, index: int) -> np.ndarray:
        """An image's average colour; a node program's average over its texture space
        (core/patterns.py sample_domain)."""
        if index < 0:
            return MISSING_TEXTURE_COLOR.copy()
        if is_pattern(index):
            if index not in self._means:
                self._means[index] = evaluate(self.patterns.program(index), sample_domain(),
                                              self.images).mean(axis=0)
            return self._means[index].copy()
        return self.images[index].pixels[..., :3].reshape(-1, 3).mean(axis=0).astype(np.float64)

    def name(self, index: int) -> str:
        if is_pattern(index):
            return f"node program {index - PATTERN_BASE}"
        return self.images[index].name

    def _cache_key(self, image: bpy.types.Image, frame_file: str | None):
        colorspace = (image.colorspace_settings.name, image.alpha_mode)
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

    def _pixels(self, image: bpy.types.Image, notes: list[str], frame_file: str | None = None,
                unassociated: bool = False) -> np.ndarray | None:
        key = self._cache_key(image, frame_file)
        key = key + ("unassociated",) if key is not None and unassociated else key
        self._used.add(key)
        cached = self._cache.get(key) if key is not None else None
        if cached is not None and not image.is_dirty:
            return cached
        if frame_file is not None:
            pixels = self._sequence_frame(image, frame_file, notes, unassociated)
        else:
            if image.source in {'MOVIE', 'TILED'}:
                notes.append(f"image '{image.name}' is a {image.source.lower()}: its current "
                             "frame/first tile is used")
            pixels = self._read(image, notes, unassociated=unassociated)
        if pixels is not None and key is not None:
            self._cache[key] = pixels
        return pixels

    def _sequence_frame(self, image, frame_file: str, notes: list[str],
                        unassociated: bool = False) -> np.ndarray | None:
        """One frame of an image sequence: its file loaded into a temporary image datablock
        (removed again: the user's file keeps what it had)."""
        if not os.path.isfile(frame_file):
            notes.append(f"image sequence '{image.name}': frame {self.frame} needs "
                         f"'{frame_file}', which is missing: shown magenta as Cycles does")
            return None
        loaded = bpy.data.images.load(frame_file, check_existing=False)
        try:
            loaded.colorspace_settings.name = image.colorspace_settings.name
            loaded.alpha_mode = image.alpha_mode
            return self._read(loaded, notes, label=image.name, unassociated=unassociated)
        finally:
            bpy.data.images.remove(loaded)

    def _read(self, image: bpy.types.Image, notes: list[str], label: str | None = None,
              unassociated: bool = False):
        """The image's scene-linear RGBA as Cycles' Image Texture returns it (checked in Cycles
        5.0.1 for byte and float images in each alpha mode). With Straight or Premultiplied
        alpha, a float image comes from Blender with associated (premultiplied) colour, kept (a
        node whose Alpha output is used divides its filtered colour by alpha: the 'image'
        operation of core/patterns.py); a byte image's stored values are premultiplied as 8-bit
        integers before they are decoded, and for such a node (`unassociated`) divided by alpha
        again, still encoded. Channel Packed and None keep the colour as it is."""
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
        associated = getattr(image, "alpha_mode", 'STRAIGHT') in ('STRAIGHT', 'PREMUL') and \
            bool(np.any(pixels[..., 3] < 1.0))
        if not image.is_float:
            if associated:
                levels = np.rint(pixels * np.float32(255.0)).astype(np.int32)
                pixels[..., :3] = ((levels[..., :3] * levels[..., 3:4]) // 255).astype(np.float32) / np.float32(255.0)
                if unassociated:
                    alpha = pixels[..., 3:4]
                    partial = (alpha > 0.0) & (alpha < 1.0)
                    pixels[..., :3] = np.where(partial, pixels[..., :3] / np.where(partial, alpha, 1.0), pixels[..., :3])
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

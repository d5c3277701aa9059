"""The film on the GPU: supersampled buffers filtered to pixels with Cycles' Blackman–Harris
pixel filter, separably (film.glsl, twin gi_addon/core/film.py), and the centre sample of each
pixel for Depth and Object Index (film_nearest.glsl). Only pixel-sized results are read back."""
from __future__ import annotations

import numpy as np

from ...core import film
from ..programs import ParamBlock, PassProgram
from ..resources import read_texture, texture

FILM = PassProgram("film.glsl", (), ("out_filtered",),
                   ParamBlock("FilmParams", (("axis", "int"), ("ss", "int"), ("taps", "int"),
                                             ("extent", "int"))))
NEAREST = PassProgram("film_nearest.glsl", (), ("out_nearest",),
                      ParamBlock("NearestParams", (("ss", "int"),)))


class Film:
    """Filters w·ss × h·ss sample textures to w × h pixels with one filter width."""

    def __init__(self, programs, width: int, height: int, ss: int, filter_width: float):
        import gpu
        self.gpu, self.programs = gpu, programs
        self.width, self.height, self.ss = width, height, ss
        t, w = film.filter_taps(ss, filter_width)
        taps = np.zeros((1, len(t), 4), np.float32)
        taps[0, :, 0], taps[0, :, 1] = t, w
        self.taps, self.tap_count = texture(taps), len(t)
        # Filtering along x first leaves w × h·ss; then along y, w × h.
        self._half = gpu.types.GPUTexture((width, height * ss), format='RGBA32F')
        self._half_fb = gpu.types.GPUFrameBuffer(color_slots=(self._half,))

    def _draw(self, fb, spec, textures, params, w, h):
        with fb.bind():
            self.gpu.state.viewport_set(0, 0, w, h)
            self.programs.draw(spec, textures, params)

    def filter(self, source):
        """The pixel texture (w × h) of one supersampled texture."""
        gpu, ss = self.gpu, self.ss
        out = gpu.types.GPUTexture((self.width, self.height), format='RGBA32F')
        fb = gpu.types.GPUFrameBuffer(color_slots=(out,))
        self._draw(self._half_fb, FILM, {"film_input": source, "film_taps": self.taps},
                   {"axis": 0, "ss": ss, "taps": self.tap_count, "extent": self.width * ss},
                   self.width, self.height * ss)
        self._draw(fb, FILM, {"film_input": self._half, "film_taps": self.taps},
                   {"axis": 1, "ss": ss, "taps": self.tap_count, "extent": self.height * ss},
                   self.width, self.height)
        return out

    def nearest(self, gbuffer):
        """(w × h) texture of (depth, object index + 1) at each pixel's centre sample."""
        gpu = self.gpu
        out = gpu.types.GPUTexture((self.width, self.height), format='RGBA32F')
        fb = gpu.types.GPUFrameBuffer(color_slots=(out,))
        self._draw(fb, NEAREST, gbuffer.textures, {"ss": self.ss}, self.width, self.height)
        return out

    def read(self, tex) -> np.ndarray:
        return read_texture(tex, self.width, self.height)

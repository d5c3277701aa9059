"""The film on the GPU: supersampled buffers filtered to pixels with Cycles' Blackman–Harris
pixel filter, separably (film.glsl, twin gi_addon/core/film.py), and the centre sample of each
pixel for Depth and Object Index (film_nearest.glsl). A view may be one tile of the image: its
samples then start at `sample_origin` and its pixels at `pixel_origin` (image coordinates), and
it holds a border of samples around its pixels as wide as the filter reaches, so tiles filter
seamlessly. Only pixel-sized results are read back."""
from __future__ import annotations

import numpy as np

from ...core import film
from ..programs import ParamBlock, PassProgram
from ..resources import read_texture, texture

FILM = PassProgram("film.glsl", (), ("out_filtered",),
                   ParamBlock("FilmParams", (("axis", "int"), ("ss", "int"), ("taps", "int"),
                                             ("extent", "int"), ("pixel_origin", "int"),
                                             ("sample_origin", "int"))))
NEAREST = PassProgram("film_nearest.glsl", (), ("out_nearest",),
                      ParamBlock("NearestParams", (("ss", "int"), ("pixel_origin", "ivec4"),
                                                   ("sample_origin", "ivec4"))))


class Film:
    """Filters a view's samples to `width` × `height` pixels starting at image pixel
    `pixel_origin`, the view's first sample being image sample `sample_origin`."""

    def __init__(self, programs, width: int, height: int, ss: int, filter_width: float,
                 samples: tuple[int, int], pixel_origin=(0, 0), sample_origin=(0, 0),
                 jitter=(0.0, 0.0)):
        """jitter: (x, y) by which the view's every sample is moved, in samples (the filter's
        weights follow it: core/film.py filter_taps)."""
        import gpu
        self.gpu, self.programs = gpu, programs
        self.width, self.height, self.ss = width, height, ss
        self.samples = samples                      # the view's (width, height) in samples
        self.pixel_origin, self.sample_origin = tuple(pixel_origin), tuple(sample_origin)
        self.taps = []
        for axis in (0, 1):
            t, w = film.filter_taps(ss, filter_width, float(jitter[axis]))
            taps = np.zeros((1, len(t), 4), np.float32)
            taps[0, :, 0], taps[0, :, 1] = t, w
            self.taps.append((texture(taps), len(t)))
        # Filtering along x first leaves width × the view's sample rows; then along y.
        self._half = gpu.types.GPUTexture((width, samples[1]), format='RGBA32F')
        self._half_fb = gpu.types.GPUFrameBuffer(color_slots=(self._half,))

    def _draw(self, fb, spec, textures, params, w, h):
        with fb.bind():
            self.gpu.state.viewport_set(0, 0, w, h)
            self.programs.draw(spec, textures, params)

    def filter(self, source):
        """The pixel texture (width × height) of one supersampled texture of the view."""
        gpu, ss = self.gpu, self.ss
        out = gpu.types.GPUTexture((self.width, self.height), format='RGBA32F')
        fb = gpu.types.GPUFrameBuffer(color_slots=(out,))
        for axis, fbo, src, w, h in ((0, self._half_fb, source, self.width, self.samples[1]),
                                     (1, fb, self._half, self.width, self.height)):
            taps, count = self.taps[axis]
            self._draw(fbo, FILM, {"film_input": src, "film_taps": taps},
                       {"axis": axis, "ss": ss, "taps": count, "extent": self.samples[axis],
                        "pixel_origin": self.pixel_origin[axis],
                        "sample_origin": self.sample_origin[axis]}, w, h)
        return out

    def nearest(self, gbuffer):
        """(width × height) texture of (depth, object index + 1) at each pixel's centre sample."""
        gpu = self.gpu
        out = gpu.types.GPUTexture((self.width, self.height), format='RGBA32F')
        fb = gpu.types.GPUFrameBuffer(color_slots=(out,))
        self._draw(fb, NEAREST, gbuffer.textures,
                   {"ss": self.ss, "pixel_origin": (*self.pixel_origin, 0, 0),
                    "sample_origin": (*self.sample_origin, 0, 0)}, self.width, self.height)
        return out

    def read(self, tex) -> np.ndarray:
        return read_texture(tex, self.width, self.height)

"""Reading Blender's multilayer EXR renders and writing small EXR references, as numpy passes.

Both functions use OpenImageIO, imported only when called: Blender's own Python has no OIIO, and
the add-on must import there. Images are (h, w, c) float32 arrays with row 0 at the TOP of the
image, as EXR and OIIO store them (Blender's render-result and image buffers have row 0 at the
bottom: flip with `np.flipud` when moving between the two).

Pass names are Blender's EXR layer names without the view-layer prefix: "Combined", "Depth",
"Normal", "Object Index", "Diffuse Direct", "Diffuse Indirect", "Diffuse Color", "Glossy Direct",
"Glossy Indirect", "Glossy Color", "Emission", "Environment" (Blender 5.0's names; older
versions wrote "IndexOB" and "Emit"). Cycles writes Depth as 1e10 where a pixel sees no surface. Channels come in the order
R G B A, X Y Z W, U V, then any others alphabetically (EXR itself stores them alphabetically).
"""
from __future__ import annotations

import os

import numpy as np

_CHANNEL_ORDER = {c: i for i, c in enumerate("RGBAXYZWUV")}

# Stored as float32 in references: depth reaches 1e10 on the background (half overflows at
# 65504) and object indices must stay exact.
_FLOAT_PASSES = {"Depth", "Object Index", "Material Index", "IndexOB", "IndexMA", "Position"}


def _split_channel(name: str) -> tuple[str, str, str]:
    """'ViewLayer.Diffuse Direct.R' -> ('ViewLayer', 'Diffuse Direct', 'R')."""
    parts = name.split(".")
    if len(parts) >= 3:
        return parts[0], ".".join(parts[1:-1]), parts[-1]
    if len(parts) == 2:
        return "", parts[0], parts[1]
    return "", "", parts[0]    # a plain 'R', 'G', ... single-layer file


def _channel_key(ch: str):
    return (_CHANNEL_ORDER.get(ch, len(_CHANNEL_ORDER)), ch)


def read_multilayer_exr(path: str) -> dict[str, np.ndarray]:
    """All passes of a (multi-part or single-part) multilayer EXR: {pass: (h, w, c) float32}.

    Blender 5.0 writes one EXR part per pass ('ViewLayer.Combined.R' ...). With a single view
    layer the keys are bare pass names; with several, 'ViewLayer.Pass'. Channels of a plain
    single-layer EXR ('R', 'G', 'B', 'A') come back under the key "Combined".
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(os.fspath(path))
    if inp is None:
        raise OSError(f"cannot open {path}: {oiio.geterror()}")
    found: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    try:
        subimage = 0
        while inp.seek_subimage(subimage, 0):
            spec = inp.spec()
            # The explicit subimage matters: OIIO 3.0's read_image(chbegin, chend, format)
            # reads part 0 whatever seek_subimage chose.
            pixels = inp.read_image(subimage, 0, 0, spec.nchannels, "float")
            if pixels is None:
                raise OSError(f"cannot read {path} part {subimage}: {inp.geterror()}")
            pixels = np.asarray(pixels, dtype=np.float32).reshape(
                spec.height, spec.width, spec.nchannels)
            for index, name in enumerate(spec.channelnames):
                layer, pass_name, channel = _split_channel(name)
                found.setdefault((layer, pass_name or "Combined"), {})[channel] = \
                    pixels[:, :, index]
            subimage += 1
    finally:
        inp.close()

    layers = {layer for layer, _ in found}
    passes = {}
    for (layer, pass_name), channels in found.items():
        key = pass_name if len(layers) == 1 else f"{layer}.{pass_name}".lstrip(".")
        ordered = sorted(channels, key=_channel_key)
        passes[key] = np.ascontiguousarray(
            np.stack([channels[c] for c in ordered], axis=-1), dtype=np.float32)
    return passes


def _channel_names(pass_name: str, nchannels: int) -> list[str]:
    if pass_name in ("Depth",) and nchannels == 1:
        letters = "Z"
    elif pass_name in ("Object Index", "Material Index", "IndexOB", "IndexMA") and nchannels == 1:
        letters = "X"
    elif pass_name in ("Normal", "Position"):
        letters = "XYZ"
    else:
        letters = {1: "V", 2: "UV", 3: "RGB", 4: "RGBA"}.get(nchannels)
    if letters is None:
        raise ValueError(f"pass {pass_name!r} has {nchannels} channels, at most 4 supported")
    return [f"{pass_name}.{c}" for c in letters]


def write_small_exr(path: str, passes: dict[str, np.ndarray], compression: str = "zip") -> None:
    """Write passes {name: (h, w) or (h, w, c)} into one single-part EXR, channels 'Pass.C'.

    Colour passes are stored as half floats, Depth and object/material indices as float32
    (see _FLOAT_PASSES). `compression` is any OpenEXR codec OIIO knows: the lossless "zip"
    by default; "dwaa" is smaller but lossy. `read_multilayer_exr` reads the file back.
    """
    import OpenImageIO as oiio

    if not passes:
        raise ValueError("no passes to write")
    arrays, names, formats = [], [], []
    shape = None
    for pass_name, image in passes.items():
        image = np.asarray(image, dtype=np.float32)
        if image.ndim == 2:
            image = image[:, :, None]
        if shape is None:
            shape = image.shape[:2]
        elif image.shape[:2] != shape:
            raise ValueError(f"pass {pass_name!r} is {image.shape[:2]}, expected {shape}")
        arrays.append(image)
        channel_names = _channel_names(pass_name, image.shape[2])
        names += channel_names
        fmt = oiio.FLOAT if pass_name in _FLOAT_PASSES else oiio.HALF
        formats += [fmt] * len(channel_names)
    data = np.ascontiguousarray(np.concatenate(arrays, axis=-1), dtype=np.float32)

    height, width = shape
    spec = oiio.ImageSpec(width, height, data.shape[2], oiio.FLOAT)
    spec.channelnames = tuple(names)
    spec.channelformats = tuple(oiio.TypeDesc(f) for f in formats)
    spec.attribute("compression", compression)
    out = oiio.ImageOutput.create(os.fspath(path))
    if out is None:
        raise OSError(f"cannot create {path}: {oiio.geterror()}")
    try:
        if not out.open(os.fspath(path), spec):
            raise OSError(f"cannot open {path} for writing: {out.geterror()}")
        if not out.write_image(data):
            raise OSError(f"cannot write {path}: {out.geterror()}")
    finally:
        out.close()

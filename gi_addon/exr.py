"""Read the uncompressed multilayer OpenEXR files Blender writes (no bpy, no OpenImageIO: the
add-on reads its own and Cycles' Render Results back with it inside Blender, whose Python has
neither).

Scanline files only (one part or many: Blender writes a part a pass), compression NONE,
channels of 16-bit or 32-bit float or 32-bit uint, the layout of the OpenEXR file format
(openexr.com, "The OpenEXR File Layout"): magic number and version, each part's header
attributes up to an empty name (a multi-part file's headers end with an empty header), each
part's chunk offset table, then per scanline (its part's number first in a multi-part file) its
y, its byte count and each channel's values in the channel list's (alphabetical) order.
Blender names a multilayer file's channels "<view layer>.<pass>.<channel>" ("ViewLayer.Combined.R").
"""
from __future__ import annotations

import struct

import numpy as np

MAGIC = 20000630
PIXEL_TYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}
# Channel order within a pass, as Blender names them.
CHANNEL_ORDER = "RGBAXYZWUVIDL"


class ExrError(ValueError):
    """A file this reader cannot read; the message says why."""


def _cstring(data: bytes, at: int) -> tuple[str, int]:
    end = data.index(b"\0", at)
    return data[at:end].decode("utf-8", "replace"), end + 1


def _attributes(data: bytes, at: int) -> tuple[dict, int]:
    """One header's attributes {name: (type, raw bytes)} from `at`, and where it ends."""
    attributes = {}
    while True:
        name, at = _cstring(data, at)
        if not name:
            return attributes, at
        kind, at = _cstring(data, at)
        size = struct.unpack_from("<i", data, at)[0]
        at += 4
        attributes[name] = (kind, data[at:at + size])
        at += size


def read_headers(data: bytes) -> tuple[list[dict], int, bool]:
    """Each part's header attributes, where the headers end and whether the file is
    multi-part (its chunks then start with their part's number)."""
    if len(data) < 8 or struct.unpack_from("<i", data, 0)[0] != MAGIC:
        raise ExrError("not an OpenEXR file")
    version = struct.unpack_from("<i", data, 4)[0]
    if version & 0x200:
        raise ExrError("a tiled OpenEXR file (only scanline files are read)")
    if version & 0x800:
        raise ExrError("a deep OpenEXR file (only scanline files are read)")
    multipart = bool(version & 0x1000)
    at, headers = 8, []
    while True:
        header, at = _attributes(data, at)
        headers.append(header)
        if not multipart or data[at:at + 1] == b"\0":
            return headers, at + (1 if multipart else 0), multipart


def _channels(raw: bytes) -> list[tuple[str, np.dtype]]:
    out, at = [], 0
    while raw[at:at + 1] != b"\0":
        name, at = _cstring(raw, at)
        pixel_type, _linear, x_sampling, y_sampling = struct.unpack_from("<iB3xii", raw, at)
        at += 16
        if (x_sampling, y_sampling) != (1, 1):
            raise ExrError(f"channel {name} is subsampled")
        out.append((name, PIXEL_TYPES[pixel_type]))
    return out


def read_channels(path) -> dict[str, np.ndarray]:
    """Every channel of an uncompressed scanline EXR, of every part: {name: (h, w) float32},
    row 0 at the top."""
    with open(path, "rb") as f:
        data = f.read()
    headers, at, multipart = read_headers(data)
    out = {}
    tables = []
    for header in headers:
        if header.get("type", ("", b"scanlineimage\0"))[1].rstrip(b"\0") not in (b"scanlineimage", b""):
            raise ExrError("a tiled or deep part (only scanline parts are read)")
        if header.get("compression", ("", b"\0"))[1][:1] != b"\0":
            raise ExrError("a compressed OpenEXR file (only files written with compression None are read)")
        xmin, ymin, xmax, ymax = struct.unpack("<iiii", header["dataWindow"][1])
        height = ymax - ymin + 1
        chunks = struct.unpack("<i", header["chunkCount"][1])[0] if "chunkCount" in header else height
        tables.append(struct.unpack_from(f"<{chunks}Q", data, at))
        at += 8 * chunks
    for part, (header, offsets) in enumerate(zip(headers, tables)):
        xmin, ymin, xmax, ymax = struct.unpack("<iiii", header["dataWindow"][1])
        width, height = xmax - xmin + 1, ymax - ymin + 1
        channels = _channels(header["channels"][1])
        line = sum(width * d.itemsize for _, d in channels)
        values = {name: np.zeros((height, width), np.float32) for name, _ in channels}
        for offset in offsets:
            at = offset
            if multipart:
                if struct.unpack_from("<i", data, at)[0] != part:
                    raise ExrError(f"a chunk of part {part} names another part")
                at += 4
            y, size = struct.unpack_from("<ii", data, at)
            at += 8
            if size != line:
                raise ExrError(f"scanline {y} holds {size} bytes where {line} were expected")
            row = y - ymin
            for name, dtype in channels:
                values[name][row] = np.frombuffer(data, dtype, width, at)
                at += width * dtype.itemsize
        out.update(values)
    return out


def read_passes(path, layer: str | None = None) -> dict[str, np.ndarray]:
    """The passes of one view layer (default: the first) of a Blender multilayer EXR:
    {pass name: (h, w, channels) float32}, row 0 at the top, channels in R, G, B, A / X, Y, Z
    order."""
    grouped: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for name, values in read_channels(path).items():
        parts = name.split(".")
        if len(parts) >= 3:        # <view layer>.<pass>.<channel>
            key = (parts[0], ".".join(parts[1:-1]))
        else:                      # <pass>.<channel>, or a plain image's <channel>
            key = ("", parts[0] if len(parts) == 2 else "Combined")
        grouped.setdefault(key, {})[parts[-1]] = values
    layers = sorted({k[0] for k in grouped})
    chosen = layer if layer is not None else (layers[0] if layers else "")
    order = lambda c: CHANNEL_ORDER.index(c) if c in CHANNEL_ORDER else len(CHANNEL_ORDER)
    return {p: np.stack([chans[c] for c in sorted(chans, key=order)], -1)
            for (l, p), chans in grouped.items() if l == chosen}

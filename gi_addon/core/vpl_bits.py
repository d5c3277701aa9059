"""The VPL triage's bits (numpy; the CPU side of vpl_mask.glsl's packing and vpl_gather.glsl's
reading): for a batch of VPL_BATCH VPLs, one bit a pair (point, VPL) says whether it gets a
shadow ray, and one whether that ray found the VPL visible. A float32 holds VPL_WORD_BITS bits
exactly, one a VPL, and a draw writes VPL_BATCH_WORDS such words a point (an RGBA target's
channels): VPL VPL_WORD_BITS·w + j of the batch is bit j of word w. Wider batches spend less on
each point's set-up (its G-buffer and material) and on draws and read-backs."""
from __future__ import annotations

import numpy as np

VPL_WORD_BITS = 24
VPL_BATCH_WORDS = 4
VPL_BATCH = VPL_WORD_BITS * VPL_BATCH_WORDS


def words_of(values: np.ndarray) -> np.ndarray:
    """(P, VPL_BATCH_WORDS) uint32 words from a mask target's floats (P·VPL_BATCH_WORDS of them)."""
    return np.rint(np.asarray(values).reshape(-1, VPL_BATCH_WORDS)).astype(np.uint32)


def pairs(words: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(point, VPL of the batch) of every bit set in (P, VPL_BATCH_WORDS) words, a word at a
    time over the points that have any (no array of a bit a pair is made: at a million points
    those would be a hundred bytes a point)."""
    shifts = np.arange(VPL_WORD_BITS, dtype=np.uint32)
    points, vpls = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for word in range(-(-count // VPL_WORD_BITS)):
        rows = np.flatnonzero(words[:, word])
        r, bit = np.nonzero((words[rows, word, None] >> shifts) & 1)
        points.append(rows[r])
        vpls.append(bit + VPL_WORD_BITS * word)
    return np.concatenate(points), np.concatenate(vpls)


def visible_words(points, vpls, visible, point_count: int) -> np.ndarray:
    """(point_count, VPL_BATCH_WORDS) words of the pairs (points, vpls) that are visible (each
    pair's bit once: summed, the bits are the words; float64 holds them exactly)."""
    index = points[visible] * VPL_BATCH_WORDS + vpls[visible] // VPL_WORD_BITS
    bits = np.left_shift(1, vpls[visible] % VPL_WORD_BITS).astype(np.float64)
    words = np.bincount(index, weights=bits, minlength=point_count * VPL_BATCH_WORDS)
    return words.reshape(point_count, VPL_BATCH_WORDS)

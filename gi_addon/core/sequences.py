"""Low-discrepancy points for the light paths' emission (cpu/vpl.py, Quality.vpl_sampling
'halton'): a scrambled Halton sequence.

Dimension d of point i is the radical inverse of i in the base BASES[d], its digits permuted:
each digit position j of each base has its own random permutation of {0 … b − 1} (random digit
scrambling), drawn from a seed. Every point is uniform on [0, 1)^d, as random numbers are, but
the first n points of a source cover it far more evenly, so the VPLs' total light varies much less
from seed to seed.

The bases are the primes from 11: the VPL subsets (core/vpl.py interleaved: every k²-th path,
k ≤ 8) and the captures' paths (VPLs.of_paths: every m-th, m 7-smooth) take every L-th point
with L's prime factors in {2, 3, 5, 7}. For L coprime with a base b the leaped points i = s + L·t
run through every residue mod b^j as t does, so each subset keeps the sequence's evenness. (In
base 2, every 16th point would share its first four digits: one sixteenth of [0, 1).)

Each light path also has random numbers of its own (`PathRandom`): a hash of the seed, the
path's source and its number among that source's paths, and the dimension. A path draws the
same numbers whatever the other paths do, so when an object moves, only the paths that meet it
change (a shared generator shifted every later path's numbers, and every VPL moved), and the
paths of a moving light move with it.
"""
from __future__ import annotations

import numpy as np

BASES = (11, 13, 17, 19, 23, 29, 31, 37)


def radical_inverse(i, base: int) -> np.ndarray:
    """Van der Corput radical inverse of non-negative integers in `base` (Hammersley's second
    axis in base 2; motion blur's shutter order in base 3)."""
    i = np.array(i, np.int64)
    out = np.zeros(i.shape, np.float64)
    scale = 1.0 / base
    while np.any(i):
        out += (i % base) * scale
        i //= base
        scale /= base
    return out


class ScrambledHalton:
    """Points of a Halton sequence in BASES[:dims], each base's digits scrambled by a seed."""

    def __init__(self, seed, dims: int = len(BASES)):
        if dims > len(BASES):
            raise ValueError(f"at most {len(BASES)} dimensions, not {dims}")
        rng = np.random.default_rng(seed)
        self.dims = dims
        # Enough digits that the last one weighs under a double's resolution.
        self.perms = [np.array([rng.permutation(b) for _ in range(int(np.ceil(53 / np.log2(b))))])
                      for b in BASES[:dims]]

    def points(self, index, first: int = 0, count: int | None = None) -> np.ndarray:
        """(n, count) dimensions [first, first + count) of the points with indices `index` (n,)."""
        count = self.dims - first if count is None else count
        if first < 0 or first + count > self.dims:
            raise ValueError(f"dimensions {first}..{first + count} of {self.dims}")
        index = np.asarray(index, np.int64)
        out = np.zeros((len(index), count))
        for c in range(count):
            b, perms = BASES[first + c], self.perms[first + c]
            i, scale = index.copy(), 1.0 / b
            for perm in perms:
                out[:, c] += perm[i % b] * scale
                i //= b
                scale /= b
        return np.minimum(out, np.nextafter(1.0, 0.0))


class Stream:
    """What a source's sample(n, rng) draws from instead of a random generator: random((n, d))
    and random(n) give the next unused dimensions of the points `index` (n,)."""

    def __init__(self, sequence: ScrambledHalton, index):
        self.sequence, self.index, self.used = sequence, np.asarray(index, np.int64), 0

    def random(self, shape):
        flat = np.ndim(shape) == 0
        n, d = (int(shape), 1) if flat else (int(shape[0]), int(shape[1]))
        if n != len(self.index):
            raise ValueError(f"{n} points asked of a stream of {len(self.index)}")
        out = self.sequence.points(self.index, self.used, d)
        self.used += d
        return out[:, 0] if flat else out


def smooth_at_least(n: int) -> int:
    """The smallest integer ≥ n whose prime factors are 2, 3, 5 or 7 (a leap the Halton bases
    are coprime with)."""
    m = max(int(n), 1)
    while True:
        r = m
        for p in (2, 3, 5, 7):
            while r % p == 0:
                r //= p
        if r == 1:
            return m
        m += 1


# splitmix64's constants (Steele, Lea and Flood, "Fast splittable pseudorandom number
# generators", OOPSLA 2014): its finaliser maps consecutive integers to unrelated 64-bit words.
_GOLDEN64 = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 words (wrapping arithmetic)."""
    x = x ^ (x >> np.uint64(30))
    x = x * _MIX1
    x = x ^ (x >> np.uint64(27))
    x = x * _MIX2
    return x ^ (x >> np.uint64(31))


class PathRandom:
    """Random numbers that belong to a light path: key(source, index) names the path (index: its
    number among the source's paths, as the Halton points number them); points(keys, first,
    count) are dimensions [first, first + count) of those paths, uniform on [0, 1), the same
    for a key whatever else is drawn. The interface of ScrambledHalton.points, so a Stream draws
    from it."""

    def __init__(self, seed: int):
        self.seed = int(seed)

    def key(self, source: int, index) -> np.ndarray:
        index = np.asarray(index, np.int64).astype(np.uint64)
        with np.errstate(over="ignore"):
            base = _mix64(np.array([self.seed], np.uint64) * _GOLDEN64 + np.uint64(source + 1))
            return _mix64((index + np.uint64(1)) * _GOLDEN64 ^ base)

    def points(self, keys, first: int = 0, count: int = 1) -> np.ndarray:
        keys = np.asarray(keys, np.uint64)
        dims = np.arange(first, first + count, dtype=np.uint64)
        with np.errstate(over="ignore"):
            words = _mix64(keys[:, None] + (dims[None, :] + np.uint64(1)) * _GOLDEN64)
        return (words >> np.uint64(11)).astype(np.float64) * (1.0 / 2.0 ** 53)

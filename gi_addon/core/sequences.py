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
"""
from __future__ import annotations

import numpy as np

BASES = (11, 13, 17, 19, 23, 29, 31, 37)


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

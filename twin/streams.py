"""Per-point random numbers: each uniform [0, 1) a pure function of (seed, key, sample, dim).

Notes
-----
A map of 10⁶ points is computed in chunks, on threads or on the workers of a cluster; its
numbers must not depend on that split. So no random stream is shared by a batch: every
random number is a counter-based hash of the global ``seed``, the point's ``key`` (its index
in the whole job), the ``sample`` (the path or disc sample of that point) and the ``dim``
(which decision of the sample: a bounce's direction, its Russian roulette, ...). Any subset
of the points, in any order and any batch, gets the same numbers.

The hash is SplitMix64's finaliser (Steele, Lea, Flood 2014), chained over the four words:
h = f(f(f(f(seed) + G·key) + G·sample) + G·dim) with G the 64-bit golden ratio; the top 53
bits give u = (h >> 11) · 2⁻⁵³ ∈ [0, 1). The C kernels (twin/_native/bounce.c) compute the
same function, so both paths draw the same numbers. Integers are taken modulo 2⁶⁴ (a
negative key or seed wraps).

References
----------
G. L. Steele, D. Lea, C. H. Flood, "Fast splittable pseudorandom number generators",
OOPSLA 2014. J. K. Salmon et al., "Parallel random numbers: as easy as 1, 2, 3", SC 2011
(counter-based generators).
"""

from __future__ import annotations

import numpy as np

#: 2⁶⁴ / φ, the increment between the hashed words
GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
#: the ``sample`` word of draws that belong to the point, not to one of its samples
POINT = 0xFFFFFFFF


def _u64(x) -> np.ndarray:
    """Integers (any sign) as uint64 modulo 2⁶⁴."""
    a = np.asarray(x)
    if a.dtype == np.uint64:
        return a
    return a.astype(np.int64).astype(np.uint64)


def mix(h: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (uint64 arithmetic wraps modulo 2⁶⁴)."""
    h = h ^ (h >> np.uint64(30))
    h = h * _M1
    h = h ^ (h >> np.uint64(27))
    h = h * _M2
    return h ^ (h >> np.uint64(31))


def point_hash(seed: int, key) -> np.ndarray:
    """(N,) uint64 state of each point ``key`` under ``seed``: f(f(seed) + G·key)."""
    with np.errstate(over="ignore"):
        s = mix(_u64(np.array([seed % (1 << 64)], dtype=np.uint64)))
        return mix(s + GOLDEN * _u64(key))


def uniform(seed: int, key, sample, dim) -> np.ndarray:
    """Uniforms [0, 1) for broadcast arrays ``key``, ``sample``, ``dim`` (integers)."""
    return uniform_from(point_hash(seed, key), sample, dim)


def uniform_from(state: np.ndarray, sample, dim) -> np.ndarray:
    """Uniforms [0, 1) from :func:`point_hash` states, broadcast with ``sample`` and ``dim``."""
    with np.errstate(over="ignore"):
        h = mix(state + GOLDEN * _u64(sample))
        h = mix(h + GOLDEN * _u64(dim))
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)

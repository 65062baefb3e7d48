"""Seeded random streams for the world's compiled kernels: xoshiro256+ with splitmix64 seeding.

Why not numpy's generators: the kernels run inside numba, many vehicles at once in
parallel, and every vehicle's every random process (each sensor's noise, the turbulence)
must be reproducible from ``SIM_SEED`` alone, whatever the thread or the order in which
vehicles are stepped. So each process owns a stream whose whole state is four uint64
words in a plain array (``state[stream]``); nothing is global.

xoshiro256+ (Blackman & Vigna, 2018) gives the 53-bit uniforms; Box–Muller turns pairs of
them into pairs of standard normals.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit

N_WORDS = 4
_MASK64 = (1 << 64) - 1


def _splitmix64(x: int) -> tuple[int, int]:
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x, z ^ (z >> 31)


def seed_streams(seed: int, n_streams: int) -> np.ndarray:
    """States of ``n_streams`` independent streams from one integer seed, shape (n, 4) uint64.

    Stream ``i`` depends only on (seed, i): adding a stream never changes the others.
    """
    out = np.zeros((n_streams, N_WORDS), dtype=np.uint64)
    for i in range(n_streams):
        s = (int(seed) & _MASK64) ^ ((i + 1) * 0xD1B54A32D192ED03 & _MASK64)
        for j in range(N_WORDS):
            s, z = _splitmix64(s)
            out[i, j] = z
        if not out[i].any():  # the one state xoshiro cannot leave
            out[i, 0] = 1
    return out


@jit
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@jit
def uniform(state, stream):
    """A uniform double in [0, 1) from ``state[stream]`` (advanced in place)."""
    s0 = state[stream, 0]
    s1 = state[stream, 1]
    s2 = state[stream, 2]
    s3 = state[stream, 3]
    result = s0 + s3
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[stream, 0] = s0
    state[stream, 1] = s1
    state[stream, 2] = s2
    state[stream, 3] = s3
    return float(result >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit
def normal_pair(state, stream):
    """Two independent standard normal numbers (Box–Muller)."""
    u1 = 1.0 - uniform(state, stream)  # (0, 1]: log is finite
    u2 = uniform(state, stream)
    r = math.sqrt(-2.0 * math.log(u1))
    a = 2.0 * math.pi * u2
    return r * math.cos(a), r * math.sin(a)


@jit
def fill_normal(state, stream, out, n):
    """Fill ``out[:n]`` with standard normals."""
    i = 0
    while i < n:
        z0, z1 = normal_pair(state, stream)
        out[i] = z0
        if i + 1 < n:
            out[i + 1] = z1
        i += 2

"""Small numeric helpers shared by the compiled control laws."""

import math

from sim_bridge.jit import jit


@jit
def wrap_pi(a):
    """Wrap an angle (rad) to (−π, π]."""
    two_pi = 2.0 * math.pi
    w = a - two_pi * math.floor((a + math.pi) / two_pi)  # in [−π, π)
    if w <= -math.pi:
        w += two_pi
    return w


@jit
def clamp(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)

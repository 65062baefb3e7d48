"""Control allocation: U1..U4 → rotor speeds squared, the inverse of eq 9, clipped.

Clipping each Ω_i² to [0, Ω_max²] is the paper's allocation; the returned flag tells
the controllers (LQI's anti-windup) and the run statistics that a rotor hit a limit.
"""

from sim_bridge.jit import jit

from sim_bridge.vehicle import P_MINV, P_OMEGA_MAX_SQ


@jit
def allocate(u, vp, omega_sq_out):
    """Fill ``omega_sq_out`` (rad²/s²) from ``u`` = [U1..U4]; return True if any rotor clipped."""
    wmax = vp[P_OMEGA_MAX_SQ]
    saturated = False
    for i in range(4):
        w = 0.0
        for j in range(4):
            w += vp[P_MINV + 4 * i + j] * u[j]
        if w < 0.0:
            w = 0.0
            saturated = True
        elif w > wmax:
            w = wmax
            saturated = True
        omega_sq_out[i] = w
    return saturated

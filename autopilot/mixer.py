"""Control allocation: U1..U4 → rotor speeds squared, the inverse of eq 9, within [0, Ω_max²].

When the inverse of eq 9 fits the rotors' range, that is all it does (the paper's
allocation). When it does not, plain per-rotor clipping lets a yaw or thrust demand take
away roll/pitch authority (a clipped LQI flips from a 1.4 m offset), so saturation is
resolved in priority order, as PX4's sequential desaturation does:

1. roll/pitch torque: scaled down only if even alone it spans more than [0, Ω_max²];
2. thrust: moved to the nearest value that keeps every rotor in range;
3. yaw torque: scaled to the room that is left;
4. a final clip to [0, Ω_max²] (only rounding reaches it).

The returned flag (any of these bit) drives LQI's anti-windup and the saturation statistics.
"""

from sim_bridge.jit import jit
from sim_bridge.vehicle import P_MINV, P_OMEGA_MAX_SQ

_EPS = 1e-12


@jit
def allocate(u, vp, omega_sq_out):
    """Fill ``omega_sq_out`` (rad²/s²) from ``u`` = [U1..U4]; return True if saturation was handled."""
    wmax = vp[P_OMEGA_MAX_SQ]
    saturated = False
    # Roll/pitch part a = M⁻¹[:, 1:3] · (U2, U3), and its span.
    a = omega_sq_out  # reuse the output as scratch
    amin, amax = 1e300, -1e300
    for i in range(4):
        a[i] = vp[P_MINV + 4 * i + 1] * u[1] + vp[P_MINV + 4 * i + 2] * u[2]
        amin = min(amin, a[i])
        amax = max(amax, a[i])
    span = amax - amin
    scale = 1.0
    if span > wmax:
        scale = wmax / span
        saturated = True
    # Thrust interval keeping t_i U1 + scale a_i in [0, wmax] for every rotor.
    lo, hi = -1e300, 1e300
    for i in range(4):
        t = vp[P_MINV + 4 * i]
        ai = scale * a[i]
        lo = max(lo, -ai / t)
        hi = min(hi, (wmax - ai) / t)
    u1 = u[0]
    if u1 < lo:
        u1 = lo
        saturated = True
    elif u1 > hi:
        u1 = hi
        saturated = True
    # Yaw with the room that is left.
    s_yaw = 1.0
    for i in range(4):
        base = vp[P_MINV + 4 * i] * u1 + scale * a[i]
        y = vp[P_MINV + 4 * i + 3] * u[3]
        if y > _EPS and base + y > wmax:
            s_yaw = min(s_yaw, max(0.0, (wmax - base) / y))
        elif y < -_EPS and base + y < 0.0:
            s_yaw = min(s_yaw, max(0.0, -base / y))
    if s_yaw < 1.0:
        saturated = True
    for i in range(4):
        w = vp[P_MINV + 4 * i] * u1 + scale * a[i] + s_yaw * vp[P_MINV + 4 * i + 3] * u[3]
        omega_sq_out[i] = min(max(w, 0.0), wmax)
    return saturated

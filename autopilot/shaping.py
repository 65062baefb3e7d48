"""Setpoint shaping: what stands between a client's setpoint and the control laws.

A ground station or script may command anything: a 50 m position step, a velocity
reversal, a yaw flip. The laws of the paper are designed for smooth references (LQI's
linear design alone overshoots a position step by 43 % and asks for 75° of tilt per metre);
PX4 puts a jerk-limited trajectory between setpoint and controller for the same reason.
The shaper turns each command into a reference (position, velocity, acceleration, yaw,
yaw rate; flight-core frame, z up, SI) that respects

* speed: ``MPC_XY_VEL_MAX`` horizontally, ``MPC_Z_VEL_MAX_UP`` / ``MPC_Z_VEL_MAX_DN``;
* acceleration: ``MPC_ACC_HOR`` horizontally, ``MPC_ACC_UP_MAX`` / ``MPC_ACC_DOWN_MAX``;
* jerk: ``MPC_JERK_AUTO`` (norm of the change of acceleration);
* yaw: ``MPC_YAWRAUTO_MAX`` (rate) and ``MPC_YAWRAUTO_ACC`` (its change).

Per axis the command is one of (``AXIS_*``):

* position (with or without velocity/acceleration feed-forward): the reference approaches
  the commanded point, the velocity towards it the largest from which the jerk- and
  acceleration-limited reference can still stop in the distance left (PX4's
  ``computeMaxSpeedFromDistance``), within the speed limits; in the last decimetres, where
  that curve creeps, ``SHAPE_P`` times the distance left, at most ``NEAR_CAP``. The velocity
  is tracked with the acceleration the remaining velocity change allows to reach without
  overshoot (√(2 J Δv + c²) − c), within the limits, at most J per second of change.
  A command that carries feed-forward is a trajectory: while it moves
  continuously (jumps below ``FF_JUMP`` m) the reference *is* the command, exactly, so the
  paper's scenarios and a CSV trajectory fly as given; a jump is approached as above
  and the command taken over again once caught up with.
* velocity: the velocity reference approaches the command within the limits; the position
  reference is the vehicle's own, so no position error or position integrator can fight
  the commanded motion.
* acceleration: the velocity reference integrates the commanded acceleration (within the
  speed limits); the position reference is the vehicle's own.

Yaw: an angle is approached at up to ``MPC_YAWRAUTO_MAX`` (a yaw with a yaw-rate
feed-forward is a trajectory, taken as is while continuous); a yaw rate alone is limited
to ``MPC_YAWRAUTO_MAX`` and its changes to ``MPC_YAWRAUTO_ACC``, the yaw reference
integrating it on a leash of ``YAW_LEASH`` rad from the vehicle's heading.

Everything here is plain scalar code compiled once (``@jit``): it runs every 5 ms step.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.jit import jit
from sim_bridge.state import PSI

from .mathutil import wrap_pi

AXIS_POSITION, AXIS_VELOCITY, AXIS_ACCELERATION = 0, 1, 2
YAW_ANGLE, YAW_RATE = 0, 1

SHAPE_P = 1.0  # 1/s: the final approach, velocity per metre left
NEAR_CAP = 0.1  # m/s: ... at most this fast (the laws fly it without lag worth the name)
T_END = 0.05  # s: time constant of the last bit of a velocity or yaw-rate change
FF_JUMP = 1.0  # m: a feed-forward command farther than this from the reference is approached
FF_YAW_JUMP = 0.3  # rad: the same for a yaw with a yaw-rate feed-forward
YAW_LEASH = 0.3  # rad: a yaw-rate command's yaw reference stays this close to the heading
SNAP_POS, SNAP_VEL, SNAP_ACC = 1e-4, 1e-4, 1e-3  # m, m/s, m/s²: close enough to be exact
CATCH_POS, CATCH_VEL = 0.05, 0.1  # m, m/s: caught up with a feed-forward command (then taken exactly)
CATCH_YAW, CATCH_YAW_RATE = 0.02, 0.1  # rad, rad/s: the same for yaw

# Command layout (per step): what the client asked for, extrapolated to now.
C_P, C_V, C_A = 0, 3, 6  # 3 each
C_YAW, C_YAW_RATE = 9, 10
C_MODE = 11  # 3 axis modes (AXIS_*)
C_YAW_MODE = 14  # YAW_ANGLE / YAW_RATE
C_FF = 15  # 1: the position command carries feed-forward (a trajectory)
C_YAW_FF = 16  # 1: the yaw command carries a yaw-rate feed-forward
N_CMD = 17
# Limits layout.
L_VXY, L_VUP, L_VDN, L_AXY, L_AUP, L_ADN, L_JERK, L_YAW_RATE, L_YAW_ACC = range(9)
N_LIM = 9
# State layout.
S_P, S_V, S_A = 0, 3, 6  # the reference being generated
S_YAW, S_YAW_RATE = 9, 10
S_LOCKED = 11  # 1: taking a feed-forward command as it is
S_YAW_LOCKED = 12
S_MODE = 13  # 3: each axis's mode last step (a change re-anchors that axis)
S_YAW_MODE = 16
N_STATE = 17


@jit
def max_speed_from_distance(jerk, accel, dist):
    """Largest speed from which a jerk- and acceleration-limited stop fits in ``dist`` m."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * dist
    return max(0.0, 0.5 * (-b + math.sqrt(b * b - 4.0 * c)))


@jit
def direction_limit(ux, uy, uz, xy, up, down):
    """The largest magnitude along unit vector u within a horizontal norm limit and up/down limits."""
    m = 1e18
    h = math.sqrt(ux * ux + uy * uy)
    if h > 1e-9:
        m = min(m, xy / h)
    if uz > 1e-9:
        m = min(m, up / uz)
    elif uz < -1e-9:
        m = min(m, down / -uz)
    return m


@jit
def shaper_reset(st, x):
    """Start from the vehicle's state: position and velocity as they are, no acceleration."""
    for i in range(3):
        st[S_P + i] = x[i]
        st[S_V + i] = x[3 + i]
        st[S_A + i] = 0.0
        st[S_MODE + i] = -1.0
    st[S_YAW] = x[PSI]
    st[S_YAW_RATE] = 0.0
    st[S_LOCKED] = 0.0
    st[S_YAW_LOCKED] = 0.0
    st[S_YAW_MODE] = -1.0


@jit
def shaper_step(st, cmd, lim, x, dt, out):
    """Advance the reference by ``dt`` towards ``cmd``; write it (11 floats) to ``out``."""
    for i in range(3):
        mode = cmd[C_MODE + i]
        if mode != st[S_MODE + i]:  # a new kind of command on this axis: shape it from where it is
            st[S_MODE + i] = mode
            st[S_LOCKED] = 0.0
        if mode != AXIS_POSITION:
            st[S_P + i] = x[i]  # velocity and acceleration axes: the vehicle's own position
    ff = cmd[C_FF] != 0.0
    # A feed-forward command is taken as it is while it stays continuous.
    if ff and st[S_LOCKED] != 0.0:
        jump = 0.0
        for i in range(3):
            if cmd[C_MODE + i] == AXIS_POSITION:
                pred = st[S_P + i] + st[S_V + i] * dt + 0.5 * st[S_A + i] * dt * dt
                jump += (cmd[C_P + i] - pred) ** 2
        if math.sqrt(jump) > FF_JUMP:
            st[S_LOCKED] = 0.0
    elif not ff:
        st[S_LOCKED] = 0.0
    locked = ff and st[S_LOCKED] != 0.0
    # Which axes this step shapes, and the velocity each should reach.
    shaped = np.zeros(3)
    vt = np.zeros(3)
    e = np.zeros(3)
    for i in range(3):
        mode = cmd[C_MODE + i]
        if mode == AXIS_POSITION:
            if not locked:
                shaped[i] = 1.0
                e[i] = cmd[C_P + i] - st[S_P + i]
                if ff:
                    vt[i] = cmd[C_V + i]  # a moving target: its own velocity on top
        elif mode == AXIS_VELOCITY:
            shaped[i] = 1.0
            vt[i] = cmd[C_V + i]
        else:
            shaped[i] = 1.0
            vt[i] = st[S_V + i]  # acceleration axes: the acceleration alone moves the velocity
    d = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if d > 1e-12:
        ux, uy, uz = e[0] / d, e[1] / d, e[2] / d
        smax = direction_limit(ux, uy, uz, lim[L_VXY], lim[L_VUP], lim[L_VDN])
        amax = direction_limit(ux, uy, uz, lim[L_AXY], lim[L_AUP], lim[L_ADN])
        # PX4's braking curve, except in the last decimetres, where it creeps (its slope at
        # d → 0 is J / 2A): there an exponential approach at SHAPE_P, at most NEAR_CAP fast.
        near = min(SHAPE_P * d, NEAR_CAP)
        speed = min(max(max_speed_from_distance(lim[L_JERK], amax, d), near), smax)
        vt[0] += ux * speed
        vt[1] += uy * speed
        vt[2] += uz * speed
    h = math.sqrt(vt[0] * vt[0] + vt[1] * vt[1])
    if h > lim[L_VXY]:
        vt[0] *= lim[L_VXY] / h
        vt[1] *= lim[L_VXY] / h
    vt[2] = min(max(vt[2], -lim[L_VDN]), lim[L_VUP])
    # Acceleration that reaches it without overshoot: √(2 J |Δv| + c²) − c along Δv, within the
    # limits. Followed at the jerk limit it lands exactly (its own rate of change never exceeds
    # J); c = J·T_END makes the last centimetres per second settle at rate 1 / T_END.
    dv = np.zeros(3)
    for i in range(3):
        dv[i] = (vt[i] - st[S_V + i]) * shaped[i]
    n = math.sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2])
    jerk = lim[L_JERK]
    ad = np.zeros(3)
    if n > 1e-12:
        wx, wy, wz = dv[0] / n, dv[1] / n, dv[2] / n
        amax = direction_limit(wx, wy, wz, lim[L_AXY], lim[L_AUP], lim[L_ADN])
        c = jerk * T_END
        mag = min(amax, math.sqrt(2.0 * jerk * n + c * c) - c)
        ad[0], ad[1], ad[2] = wx * mag, wy * mag, wz * mag
    for i in range(3):
        if shaped[i] != 0.0 and (cmd[C_MODE + i] == AXIS_ACCELERATION or (ff and cmd[C_MODE + i] == AXIS_POSITION)):
            ad[i] += cmd[C_A + i]
    # Move the acceleration at most J, then integrate exactly over the step.
    jv = np.zeros(3)
    for i in range(3):
        jv[i] = (ad[i] - st[S_A + i]) * shaped[i] / dt
    jn = math.sqrt(jv[0] * jv[0] + jv[1] * jv[1] + jv[2] * jv[2])
    if jn > jerk:
        for i in range(3):
            jv[i] *= jerk / jn
    for i in range(3):
        if shaped[i] == 0.0:  # a continuous feed-forward command: exactly as given
            st[S_P + i] = cmd[C_P + i]
            st[S_V + i] = cmd[C_V + i]
            st[S_A + i] = cmd[C_A + i]
            continue
        j, a0, v0 = jv[i], st[S_A + i], st[S_V + i]
        st[S_P + i] += v0 * dt + 0.5 * a0 * dt * dt + j * dt * dt * dt / 6.0
        st[S_V + i] = v0 + a0 * dt + 0.5 * j * dt * dt
        st[S_A + i] = a0 + j * dt
        mode = cmd[C_MODE + i]
        if mode != AXIS_POSITION:
            st[S_P + i] = x[i]
        if mode == AXIS_ACCELERATION:  # the speed limits hold the integrated velocity too
            lo, hi = (-lim[L_VDN], lim[L_VUP]) if i == 2 else (-lim[L_VXY], lim[L_VXY])
            st[S_V + i] = min(max(st[S_V + i], lo), hi)
    if not ff and d < SNAP_POS:  # at the commanded point and at rest: exactly there
        rest = True
        for i in range(3):
            if cmd[C_MODE + i] == AXIS_POSITION and (abs(st[S_V + i]) > SNAP_VEL or abs(st[S_A + i]) > SNAP_ACC):
                rest = False
        if rest:
            for i in range(3):
                if cmd[C_MODE + i] == AXIS_POSITION:
                    st[S_P + i] = cmd[C_P + i]
                    st[S_V + i] = 0.0
                    st[S_A + i] = 0.0
    if ff and not locked:  # caught up with a moving command: take it as it is from the next step
        caught = True
        for i in range(3):
            if cmd[C_MODE + i] == AXIS_POSITION:
                if abs(cmd[C_P + i] - st[S_P + i]) > CATCH_POS or abs(cmd[C_V + i] - st[S_V + i]) > CATCH_VEL:
                    caught = False
        if caught:
            st[S_LOCKED] = 1.0
    _yaw_step(st, cmd, lim, x, dt)
    for i in range(3):
        out[i] = st[S_P + i]
        out[3 + i] = st[S_V + i]
        out[6 + i] = st[S_A + i]
    out[9] = st[S_YAW]
    out[10] = st[S_YAW_RATE]


@jit
def _yaw_step(st, cmd, lim, x, dt):
    rmax, racc = lim[L_YAW_RATE], lim[L_YAW_ACC]
    mode = cmd[C_YAW_MODE]
    if mode != st[S_YAW_MODE]:
        st[S_YAW_MODE] = mode
        st[S_YAW_LOCKED] = 0.0
    ff = cmd[C_YAW_FF] != 0.0
    if mode == YAW_RATE:
        target = min(max(cmd[C_YAW_RATE], -rmax), rmax)
    else:
        rate_ff = cmd[C_YAW_RATE] if ff else 0.0
        e = wrap_pi(cmd[C_YAW] - st[S_YAW])
        if ff:
            if st[S_YAW_LOCKED] != 0.0:
                if abs(wrap_pi(cmd[C_YAW] - (st[S_YAW] + st[S_YAW_RATE] * dt))) > FF_YAW_JUMP:
                    st[S_YAW_LOCKED] = 0.0
                else:
                    st[S_YAW] = cmd[C_YAW]
                    st[S_YAW_RATE] = rate_ff
                    return
            elif abs(e) < CATCH_YAW and abs(st[S_YAW_RATE] - rate_ff) < CATCH_YAW_RATE:
                st[S_YAW_LOCKED] = 1.0
        else:
            st[S_YAW_LOCKED] = 0.0
        c = racc * T_END
        mag = min(rmax, math.sqrt(2.0 * racc * abs(e) + c * c) - c)
        cap = max(rmax, abs(rate_ff))
        target = min(max(rate_ff + math.copysign(mag, e), -cap), cap)
    r0 = st[S_YAW_RATE]
    r1 = r0 + min(max(target - r0, -racc * dt), racc * dt)
    st[S_YAW] = wrap_pi(st[S_YAW] + 0.5 * (r0 + r1) * dt)
    st[S_YAW_RATE] = r1
    if mode == YAW_ANGLE and not ff and abs(wrap_pi(cmd[C_YAW] - st[S_YAW])) < 1e-4 and abs(r1) < 1e-3:
        st[S_YAW] = cmd[C_YAW]  # at the commanded heading and at rest: exactly there
        st[S_YAW_RATE] = 0.0
    if mode == YAW_RATE:  # leash: the yaw reference stays near the heading
        off = wrap_pi(st[S_YAW] - x[PSI])
        if off > YAW_LEASH:
            st[S_YAW] = wrap_pi(x[PSI] + YAW_LEASH)
        elif off < -YAW_LEASH:
            st[S_YAW] = wrap_pi(x[PSI] - YAW_LEASH)


TILT_ACC_SHARE = 0.7  # of g·tan(CTL_MAX_TILT): the most a reference may accelerate horizontally


def horizontal_accel_limit(p) -> float:
    """``MPC_ACC_HOR``, but no more than ``TILT_ACC_SHARE`` of the acceleration the tilt limit
    gives (g·tan ``CTL_MAX_TILT``): a reference the vehicle cannot follow leaves it behind and
    then overshoots, and the rest of the tilt is what the laws need to correct errors. With the
    defaults (3 m/s², 0.6 rad: 4.7 m/s²) the parameter applies as set."""
    return min(float(p["MPC_ACC_HOR"]), TILT_ACC_SHARE * 9.81 * math.tan(float(p["CTL_MAX_TILT"])))


def limits_from_params(p) -> np.ndarray:
    """The shaping limits (layout ``L_*``, SI) from parameter values (PX4 names; yaw in deg)."""
    lim = np.zeros(N_LIM)
    lim[L_VXY] = float(p["MPC_XY_VEL_MAX"])
    lim[L_VUP] = float(p["MPC_Z_VEL_MAX_UP"])
    lim[L_VDN] = float(p["MPC_Z_VEL_MAX_DN"])
    lim[L_AXY] = horizontal_accel_limit(p)
    lim[L_AUP] = float(p["MPC_ACC_UP_MAX"])
    lim[L_ADN] = float(p["MPC_ACC_DOWN_MAX"])
    lim[L_JERK] = float(p["MPC_JERK_AUTO"])
    lim[L_YAW_RATE] = math.radians(float(p["MPC_YAWRAUTO_MAX"]))
    lim[L_YAW_ACC] = math.radians(float(p["MPC_YAWRAUTO_ACC"]))
    return lim


class Shaper:
    """One vehicle's shaper: its state, and the command it is given each step."""

    def __init__(self, limits: np.ndarray, x) -> None:
        self.lim = np.asarray(limits, dtype=float)
        self.st = np.zeros(N_STATE)
        self.cmd = np.zeros(N_CMD)
        shaper_reset(self.st, np.ascontiguousarray(x, dtype=float))

    def reset(self, x) -> None:
        shaper_reset(self.st, np.ascontiguousarray(x, dtype=float))

    def step(self, x, dt: float, out) -> None:
        shaper_step(self.st, self.cmd, self.lim, x, dt, out)

    @property
    def locked(self) -> bool:
        """True while a feed-forward command is taken exactly as given."""
        return bool(self.st[S_LOCKED])

"""Fly right whatever a client sends: bounded laws, exact allocation, one source of defaults,
setpoint shaping, and the step benchmark's goal. In-process, on the real flight code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import params as P
from autopilot import shaping as S
from autopilot.controllers import LQIController, PDController, controller_names, make_controller
from autopilot.controllers.lqi import G_ILIM
from autopilot.controllers.pd import S_D
from autopilot.controllers.registry import by_name
from autopilot.flight import FlightCore
from autopilot.mixer import SAT_THRUST_HIGH, allocate
from autopilot.simulation import simulate
from autopilot.trajectories import Hover
from sim_bridge.plant import rotor_inputs

NAMES = controller_names()


def hover_at(z=5.0):
    x0 = np.zeros(12)
    x0[2] = z
    return x0


# ---- allocation ------------------------------------------------------------------------------
def test_allocation_leaves_every_command_that_fits_unchanged_and_unflagged(vehicle, vp):
    """10⁵ random commands whose plain inverse of eq 9 fits the rotors, a tenth of them with a
    rotor exactly at a limit: each comes out as that inverse, with no saturation reported."""
    rng = np.random.default_rng(7)
    wmax = vehicle.omega_max**2
    mixer = vehicle.mixer()
    om = np.empty(4)
    altered = flagged = 0
    for k in range(100_000):
        w = rng.uniform(0.0, wmax, 4)
        if k % 10 == 0:
            w[rng.integers(4)] = rng.choice([0.0, wmax])
        u = mixer @ w
        mask = allocate(u, vp, om)
        flagged += mask != 0
        altered += not np.allclose(om, w, rtol=1e-9, atol=1e-6 * wmax)
    assert (altered, flagged) == (0, 0)
    # The case a review found: roll alone would overload a rotor that the yaw demand unloads.
    assert allocate(np.array([9.48, 0.723, 0.0025, 0.0765]), vp, om) == 0
    got = np.empty(4)
    rotor_inputs(om, vp, got)
    assert np.allclose(got, [9.48, 0.723, 0.0025, 0.0765])


def test_allocation_of_commands_that_do_not_fit(vehicle, vp):
    """Rotors stay in range, the roll/pitch asked for is kept whenever it fits at some thrust,
    and the result is continuous in the command."""
    rng = np.random.default_rng(8)
    wmax = vehicle.omega_max**2
    span = vehicle.k_f * vehicle.arm_length * wmax  # the largest roll (or pitch) torque alone
    om, om2, got = np.empty(4), np.empty(4), np.empty(4)
    for _ in range(20_000):
        u = np.array(
            [rng.uniform(-2, 20), rng.uniform(-1, 1) * span, rng.uniform(-1, 1) * span, rng.uniform(-0.5, 0.5)]
        )
        mask = allocate(u, vp, om)
        assert np.all(om >= 0.0) and np.all(om <= wmax)
        rotor_inputs(om, vp, got)
        if abs(u[1]) + abs(u[2]) <= span:  # roll/pitch fits (the diamond the mixer allows)
            assert got[1] == pytest.approx(u[1], abs=1e-9) and got[2] == pytest.approx(u[2], abs=1e-9)
        du = rng.normal(size=4) * 1e-9
        allocate(u + du, vp, om2)
        assert np.abs(om2 - om).max() < 1e-3 * wmax  # no jump
        assert mask != 0 or np.allclose(got, u)


# ---- the laws: bounded, and their memory ------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("step", [0.5, 2.0, 10.0])
def test_raw_laws_settle_from_horizontal_steps(name, step):
    res = simulate(Hover((step, 0.0, 5.0), duration=40.0), make_controller(name), x0=hover_at())
    assert res.ok, res.reason
    x = res.x[:, 0]
    assert abs(x[-1] - step) < 0.02 * step + 0.01  # settled
    # no growing oscillation: the last 10 s swing less than the first overshoot
    assert np.ptp(x[-2000:]) < max(0.2 * step, 0.01)


def test_lqi_integrators_do_not_wind_up_against_the_tilt_clamp():
    """A 10 m step asks for far more tilt than CTL_MAX_TILT. While the clamp holds the outer
    torque on the side the x integrator pushes (the acceleration), that integrator must not
    move; braking, it may integrate back out of the clamp."""
    from autopilot.controllers.lqi import S_SIDE
    from autopilot.simulation import Setup

    ctl = make_controller("lqi")
    s = Setup(ctl.vehicle, hover_at())
    x = s.world.x
    ref = np.zeros(11)
    ref[0:3] = (10.0, 0.0, 5.0)
    pushing = 0
    while x[0] < 5.0:
        s.step(ctl, ref)
        if ctl.state[S_SIDE + 1] > 0:  # the pitch clamp binds on the accelerating side
            pushing += 1
            assert abs(ctl.integrators[0]) < 1e-12
    assert pushing > 200  # the clamp did bind for most of the acceleration (> 1 s)
    assert np.all(np.abs(ctl.integrators) <= ctl.gains[G_ILIM : G_ILIM + 4])


def test_lqi_integrators_stop_on_the_step_that_saturates_not_the_next(vehicle, vp):
    """Code and docs say the same: the increment of a step is dropped if the allocation of that
    same step's command saturates in the direction it pushes."""
    from autopilot.controllers import commit, control

    ctl = LQIController(vehicle)
    x = hover_at(1.0)
    ref = np.zeros(11)
    ref[2] = 30.0  # far above: the z integrator would add thrust
    u = np.empty(4)
    control(ctl.kind, x, ref, ctl.gains, ctl.state, 0.005, u)
    before = ctl.integrators.copy()
    commit(ctl.kind, ctl.gains, ctl.state, u, SAT_THRUST_HIGH)
    assert ctl.integrators[2] == before[2]  # thrust at its top: no more z integral
    control(ctl.kind, x, ref, ctl.gains, ctl.state, 0.005, u)
    commit(ctl.kind, ctl.gains, ctl.state, u, 0)
    assert ctl.integrators[2] > before[2]  # free: it integrates


def test_pd_derivative_has_dc_gain_kd(vehicle):
    """Tustin: a slow ramp of the attitude error gives a derivative of exactly its slope."""
    ctl = PDController(vehicle)
    x = hover_at()
    ref = np.zeros(11)
    ref[0:3] = x[0:3]
    slope = 0.2  # rad/s of yaw error
    for k in range(400):
        ref[9] = slope * 0.005 * k
        ctl.compute(x, ref, 0.005)
    assert ctl.state[S_D + 2] == pytest.approx(slope, rel=1e-6)


# ---- one source for every default -------------------------------------------------------------
def test_the_vehicle_and_the_benchmark_build_the_same_controllers(vehicle):
    core = FlightCore(vehicle, P.ParamStore(None))
    for name in NAMES:
        kind = by_name(name).kind
        bench_ctl = make_controller(name, vehicle)
        assert np.array_equal(core.controllers[kind].gains, bench_ctl.gains), name
        assert core.controllers[kind].info() == bench_ctl.info(), name
    assert core.kind == int(P.BY_NAME["CTL_TYPE"].default)
    pd = PDController(vehicle).params
    assert pd["kp_att"] == P.BY_NAME["PD_ATT_P"].default and pd["max_tilt"] == P.BY_NAME["CTL_MAX_TILT"].default


def test_a_changed_default_reaches_both(vehicle, monkeypatch):
    """Change a parameter's value and both builders follow it (the vehicle through its store,
    the benchmark's make_controller through explicit options with the same names)."""
    store = P.ParamStore(None)
    store.set("CTL_MAX_TILT", 0.5)
    core = FlightCore(vehicle, store)
    assert np.array_equal(core.controllers[2].gains, make_controller("lqi", vehicle, max_tilt=0.5).gains)


# ---- shaping ----------------------------------------------------------------------------------
def _shape(cmd_fn, seconds, x=None, lim=None, dt=0.005):
    lim = S.limits_from_params(P.ParamStore(None)) if lim is None else lim
    x = np.zeros(12) if x is None else x
    sh = S.Shaper(lim, x)
    out = np.zeros(11)
    rows = []
    for k in range(int(seconds / dt)):
        cmd_fn(sh.cmd, k * dt)
        sh.step(x, dt, out)
        rows.append(out.copy())
    return np.array(rows), lim


def _position(target, ff=None):
    def fn(c, t):
        c[:] = 0.0
        c[S.C_P : S.C_P + 3] = target
        if ff is not None:
            c[S.C_V : S.C_V + 3] = ff
            c[S.C_FF] = 1.0

    return fn


@pytest.mark.parametrize(
    "target", [(0.5, 0, 0), (10, 0, 0), (0, 0, 5), (0, 0, -4), (30, -20, 0), (3, 4, 6), (0.02, 0, 0), (100, 0, 10)]
)
def test_shaped_position_steps_respect_the_limits_and_do_not_overshoot(target):
    dt = 0.005
    ref, lim = _shape(_position(target), 120.0)
    p, v, a = ref[:, 0:3], ref[:, 3:6], ref[:, 6:9]
    tol = 1e-6
    assert np.hypot(v[:, 0], v[:, 1]).max() <= lim[S.L_VXY] + tol
    assert v[:, 2].max() <= lim[S.L_VUP] + tol and v[:, 2].min() >= -lim[S.L_VDN] - tol
    assert np.hypot(a[:, 0], a[:, 1]).max() <= lim[S.L_AXY] + 1e-3
    assert a[:, 2].max() <= lim[S.L_AUP] + 1e-3 and a[:, 2].min() >= -lim[S.L_ADN] - 1e-3
    jerk = np.linalg.norm(np.diff(a, axis=0), axis=1) / dt
    assert jerk.max() <= lim[S.L_JERK] * (1 + 1e-6)
    # consistent: position moves by the velocity (to the jerk term), but for the final snap (< 0.1 mm)
    assert np.abs(np.diff(p, axis=0) - 0.5 * (v[1:] + v[:-1]) * dt).max() <= S.SNAP_POS
    u = np.asarray(target, dtype=float) / np.linalg.norm(target)
    overshoot = (p @ u).max() - np.linalg.norm(target)
    assert overshoot < 0.01 * np.linalg.norm(target) + 1e-6
    assert np.array_equal(p[-1], np.asarray(target, dtype=float))  # snapped: exactly there, at rest
    assert np.all(v[-1] == 0.0)


def test_a_continuous_feed_forward_command_is_taken_exactly():
    """Once caught up, a command with velocity feed-forward is the reference, to the bit."""
    w = 0.6

    def fn(c, t):
        c[:] = 0.0
        c[S.C_P : S.C_P + 3] = (3 * math.cos(w * t), 3 * math.sin(w * t), 2.0)
        c[S.C_V : S.C_V + 3] = (-3 * w * math.sin(w * t), 3 * w * math.cos(w * t), 0.0)
        c[S.C_A : S.C_A + 3] = (-3 * w * w * math.cos(w * t), -3 * w * w * math.sin(w * t), 0.0)
        c[S.C_FF] = 1.0
        fn.last = c[0:9].copy()

    x = np.zeros(12)
    x[0:3] = (3.0, 0.0, 2.0)  # already on the path, moving with it: caught at once
    x[3:6] = (0.0, 3 * w, 0.0)
    lim = S.limits_from_params(P.ParamStore(None))
    sh = S.Shaper(lim, x)
    out = np.zeros(11)
    for k in range(2000):
        fn(sh.cmd, k * 0.005)
        sh.step(x, 0.005, out)
        if k > 5:
            assert np.array_equal(out[0:9], fn.last)
    assert sh.locked


def test_a_jump_in_a_feed_forward_command_is_approached_then_taken():
    ref, lim = _shape(_position((20.0, 0.0, 0.0), ff=(1.0, 0.0, 0.0)), 1.0)
    assert abs(ref[-1, 3]) <= lim[S.L_VXY]  # not teleported: approached
    assert ref[:, 0].max() < 2.0


def test_velocity_commands_are_shaped_and_leave_the_position_to_the_vehicle():
    x = np.zeros(12)
    x[0:3] = (7.0, -3.0, 4.0)

    def fn(c, t):
        c[:] = 0.0
        c[S.C_MODE : S.C_MODE + 3] = S.AXIS_VELOCITY
        c[S.C_V : S.C_V + 3] = (2.0, 0.0, 0.0) if t < 3 else (-2.0, 0.0, 0.0)

    ref, lim = _shape(fn, 8.0, x=x)
    assert np.all(ref[:, 0:3] == x[0:3])  # no position error on velocity axes
    assert ref[550, 3] == pytest.approx(2.0, abs=1e-3) and ref[-1, 3] == pytest.approx(-2.0, abs=1e-3)
    assert np.abs(ref[:, 6]).max() <= lim[S.L_AXY] + 1e-3
    assert ref[:, 3].min() >= -2.0 - 1e-6  # the reversal does not overshoot


def test_yaw_steps_and_rates_are_limited():
    def step(c, t):
        c[:] = 0.0
        c[S.C_YAW] = math.pi - 1e-6

    ref, lim = _shape(step, 15.0)
    assert np.abs(ref[:, 10]).max() <= lim[S.L_YAW_RATE] + 1e-9
    assert np.abs(np.diff(ref[:, 10])).max() <= lim[S.L_YAW_ACC] * 0.005 + 1e-9
    assert ref[-1, 9] == pytest.approx(math.pi - 1e-6, abs=1e-9)

    def rate(c, t):
        c[:] = 0.0
        c[S.C_YAW_MODE] = S.YAW_RATE
        c[S.C_YAW_RATE] = 10.0  # rad/s: far beyond MPC_YAWRAUTO_MAX

    ref, lim = _shape(rate, 10.0)
    assert np.abs(ref[:, 10]).max() == pytest.approx(lim[S.L_YAW_RATE])


def test_a_zero_or_negative_shaping_limit_is_refused_with_the_reason():
    from autopilot.vehicle import Vehicle

    v = Vehicle(P.ParamStore(None))
    for name in ("MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_JERK_AUTO", "MPC_Z_VEL_MAX_DN", "MPC_YAWRAUTO_MAX"):
        for bad in (0.0, -1.0):
            why = v.set_param(name, bad)
            assert name in why and "must be > 0" in why, why
        assert v.params[name] == P.BY_NAME[name].default
    lim = v.commander.limits.copy()
    assert v.set_param("MPC_XY_VEL_MAX", 5.0) == ""
    assert v.commander.limits[S.L_VXY] == 5.0 and lim[S.L_VXY] == 12.0  # applied at once, in place


# ---- the step benchmark's goal ----------------------------------------------------------------
def test_step_benchmark_goal():
    """Through the shaping every controller settles from every step with overshoot < 10 % and
    no failsafe; as raw laws every controller settles."""
    from autopilot.steps import goal_met, run_steps

    rows = run_steps()
    bad = [
        r for r in rows if not r["settled"] or (r["how"] == "shaped" and (r["overshoot_pct"] >= 10 or r["failsafe"]))
    ]
    assert not bad, bad
    assert goal_met(rows) == {"shaped": True, "raw": True}


# ---- the auto modes' straight legs -------------------------------------------------------------
@pytest.mark.parametrize(
    ("length", "speed", "accel", "jerk"),
    [
        (20.0, 5.0, 3.0, 4.0),
        (0.3, 5.0, 3.0, 4.0),
        (100.0, 12.0, 9.5, 4.0),
        (5.0, 10.0, 2.0, 80.0),
        (20.0, 5.0, 3.0, math.inf),
    ],
)
def test_line_moves_are_jerk_limited_exact_and_end_at_rest(length, speed, accel, jerk):
    """Go-to, takeoff, land, return and mission legs: position, velocity and acceleration are
    exact derivatives of each other, within the speed, acceleration and jerk limits (MPC_JERK_AUTO;
    an acceleration step is an attitude step, which an acceleration feed-forward passes on at
    once), and the move ends where it was sent, at rest, without overshoot."""
    from autopilot.motion import LineMove

    m = LineMove((0.0, 0.0, 0.0), (length, 0.0, 0.0), speed, accel, 0.0, 0.0, jerk=jerk)
    dt = 1e-3
    ts = np.arange(0.0, m.duration + 0.5, dt)
    out = np.zeros(11)
    s, v, a = (np.empty(len(ts)) for _ in range(3))
    for k, t in enumerate(ts):
        m.fill(t, out, None)
        s[k], v[k], a[k] = out[0], out[3], out[6]
    assert s[-1] == pytest.approx(length, abs=1e-9) and v[-1] == 0.0 and a[-1] == 0.0 and m.done(ts[-1])
    assert s.max() <= length + 1e-9 and v.min() >= -1e-12
    assert v.max() <= speed + 1e-9 and np.abs(a).max() <= accel + 1e-9
    assert np.max(np.abs(np.gradient(s, dt) - v)[2:-2]) < accel * dt
    if math.isfinite(jerk):
        assert np.max(np.abs(np.diff(a))) / dt <= jerk * (1 + 1e-6)
        assert np.max(np.abs(np.gradient(v, dt) - a)[2:-2]) < jerk * dt


@pytest.mark.parametrize("name", NAMES)
def test_hard_auto_moves_with_acceleration_feed_forward_keep_the_tilt_limit(name):
    """CTL_ACC_FF 1 with a large MPC_ACC_HOR: a fast go-to, a stop and a return ask for more
    acceleration than 0.6 rad of tilt gives (g·tan 0.6 = 6.7 m/s²). The feed-forward attitude is
    clamped to the limit with the rest of the law; before, LQR and LQI flew 57–79° and a Return
    ended in the tilt failsafe."""
    from autopilot.commander import Mode
    from autopilot.params import ParamStore
    from autopilot.vehicle import Vehicle

    v = Vehicle(ParamStore(None))
    for k, val in {"CTL_TYPE": by_name(name).kind, "CTL_ACC_FF": 1, "MPC_ACC_HOR": 12.0, "MPC_JERK_AUTO": 40.0}.items():
        assert v.set_param(k, val) == "", k
    c = v.commander
    texts = []
    c.notify = lambda sev, t: texts.append(t)
    assert c.arm()[0] and c.takeoff(10.0)[0]
    tilt = []

    def fly(seconds):
        for _ in range(int(seconds / v.core.dt)):
            v.step()
            tilt.append(max(abs(v.core.truth[6]), abs(v.core.truth[7])))

    fly(14.0)
    assert c.reposition((60.0, 0.0, 10.0), None, 12.0)[0]
    fly(4.0)
    assert c.set_mode(Mode.LOITER)[0]  # brake from speed
    fly(6.0)
    assert c.rtl()[0]
    fly(40.0)
    assert not c.armed and not any("Failsafe" in t or "Emergency" in t for t in texts), texts
    assert math.hypot(v.core.truth[0], v.core.truth[1]) < 0.5
    assert math.degrees(max(tilt)) < math.degrees(0.6) + 4.0, (name, math.degrees(max(tilt)))


def test_a_wind_beyond_what_the_tilt_limit_can_hold_is_accepted_and_said():
    """The paper world has no drag: a side force above m·g·tan(CTL_MAX_TILT) cannot be held and
    blows the vehicle away. A study may want that, so it is accepted; the pilot is told."""
    from autopilot.params import ParamStore
    from autopilot.vehicle import Vehicle

    v = Vehicle(ParamStore(None))
    said = []
    v.commander.notify = lambda sev, t: said.append((sev, t))
    veh = v.core.vehicle
    hold = veh.mass * veh.gravity * math.tan(0.6)
    assert v.set_param("SIM_WIND_N", 0.9 * hold) == "" and said == []
    assert v.set_param("SIM_WIND_E", 0.9 * hold) == ""  # 1.27 × hold together
    assert said and said[-1][0] == "warning" and "exceeds" in said[-1][1] and "CTL_MAX_TILT" in said[-1][1]
    assert v.params["SIM_WIND_E"] == pytest.approx(0.9 * hold)

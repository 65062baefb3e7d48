"""The plant against the paper's equations and physics that has a closed form."""

import math

import numpy as np
import pytest

from autopilot.linear_model import hover_model
from autopilot.mixer import allocate
from sim_bridge.plant import PLANT_NONFINITE, PLANT_OK, plant_step, rigid_body_derivatives, rotor_inputs
from sim_bridge.vehicle import VehicleParams


def deriv(x, u, vp, fext=None):
    fext = np.zeros(3) if fext is None else fext
    out = np.empty(12)
    rigid_body_derivatives(np.asarray(x, float), u[0], u[1], u[2], u[3], 0.0, fext, vp, out)
    return out


def test_hover_stays_put(vehicle, vp):
    x = np.zeros(12)
    x[2] = 2.0
    om = np.full(4, vehicle.hover_omega**2)
    for _ in range(2000):  # 10 s
        assert plant_step(x, om, np.zeros(3), vp, 0.005) == PLANT_OK
    assert np.allclose(x[[0, 1, 3, 4, 5, 6, 7, 8, 9, 10, 11]], 0.0, atol=1e-9)
    assert x[2] == pytest.approx(2.0, abs=1e-9)


def test_linear_model_matches_finite_difference_jacobian(vehicle, vp):
    a, b = hover_model(vehicle)
    x0 = np.zeros(12)
    u0 = np.array([vehicle.mass * vehicle.gravity, 0.0, 0.0, 0.0])
    h = 1e-6
    a_fd = np.zeros((12, 12))
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = h
        a_fd[:, j] = (deriv(x0 + dx, u0, vp) - deriv(x0 - dx, u0, vp)) / (2 * h)
    b_fd = np.zeros((12, 4))
    for j in range(4):
        du = np.zeros(4)
        du[j] = h
        b_fd[:, j] = (deriv(x0, u0 + du, vp) - deriv(x0, u0 - du, vp)) / (2 * h)
    assert np.allclose(a, a_fd, atol=1e-6)
    assert np.allclose(b, b_fd, atol=1e-6)


def test_hover_is_an_equilibrium(vehicle, vp):
    u0 = np.array([vehicle.mass * vehicle.gravity, 0, 0, 0])
    assert np.allclose(deriv(np.zeros(12), u0, vp), 0.0, atol=1e-12)


def test_mixer_round_trip(vehicle, vp):
    rng = np.random.default_rng(1)
    for _ in range(50):
        om_true = rng.uniform(0.1, 0.9, 4) * vehicle.omega_max**2
        u = np.empty(4)
        rotor_inputs(om_true, vp, u)
        assert np.allclose(u, vehicle.mixer() @ om_true)
        om = np.empty(4)
        assert not allocate(u, vp, om)
        assert np.allclose(om, om_true, rtol=1e-10)


def test_allocation_clips_and_reports(vehicle, vp):
    om = np.empty(4)
    assert allocate(np.array([100.0, 0, 0, 0]), vp, om)  # beyond 4 rotors at full speed
    assert np.allclose(om, vehicle.omega_max**2)
    assert allocate(np.array([0.0, 0.5, 0, 0]), vp, om)  # torque with no thrust needs Ω² < 0
    assert om.min() == 0.0


def test_euler_rates_are_the_exact_inverse_of_eq2(vp):
    rng = np.random.default_rng(2)
    for _ in range(50):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        eta_dot_true = rng.normal(size=3)
        w = (
            np.array(
                [
                    [1, 0, -math.sin(theta)],
                    [0, math.cos(phi), math.sin(phi) * math.cos(theta)],
                    [0, -math.sin(phi), math.cos(phi) * math.cos(theta)],
                ]
            )
            @ eta_dot_true
        )  # eq 2
        x = np.zeros(12)
        x[6:9] = phi, theta, psi
        x[9:12] = w
        assert np.allclose(deriv(x, np.zeros(4), vp)[6:9], eta_dot_true, atol=1e-12)


def test_translational_equations_3_to_5(vehicle, vp):
    phi, theta, psi, u1 = 0.2, -0.3, 1.1, 8.0
    x = np.zeros(12)
    x[6:9] = phi, theta, psi
    d = deriv(x, np.array([u1, 0, 0, 0]), vp, fext=np.array([0.5, -0.2, 0.1]))
    m, g = vehicle.mass, vehicle.gravity
    c, s = math.cos, math.sin
    assert d[3] == pytest.approx(u1 / m * (c(phi) * s(theta) * c(psi) + s(phi) * s(psi)) + 0.5 / m)
    assert d[4] == pytest.approx(u1 / m * (c(phi) * s(theta) * s(psi) - s(phi) * c(psi)) - 0.2 / m)
    assert d[5] == pytest.approx(u1 / m * c(phi) * c(theta) - g + 0.1 / m)


def test_rotational_equations_6_to_8(vehicle, vp):
    x = np.zeros(12)
    x[9:12] = 0.4, -0.7, 1.3
    u = np.array([5.0, 0.01, -0.02, 0.003])
    d = deriv(x, u, vp)
    ixx, iyy, izz = vehicle.ixx, vehicle.iyy, vehicle.izz
    p, q, r = x[9:12]
    assert d[9] == pytest.approx((iyy - izz) / ixx * q * r + u[1] / ixx)
    assert d[10] == pytest.approx((izz - ixx) / iyy * p * r + u[2] / iyy)
    assert d[11] == pytest.approx((ixx - iyy) / izz * p * q + u[3] / izz)


def test_free_fall_is_exact_and_ground_holds(vp):
    x = np.zeros(12)
    x[2] = 1.0
    dt = 0.005
    for _ in range(40):  # 0.2 s: z = 1 − g t²/2, exact for RK4 on a polynomial
        plant_step(x, np.zeros(4), np.zeros(3), vp, dt)
    assert x[2] == pytest.approx(1.0 - 0.5 * 9.81 * 0.2**2, abs=1e-12)
    for _ in range(1000):
        plant_step(x, np.zeros(4), np.zeros(3), vp, dt)
        assert x[2] >= 0.0
    assert x[2] == 0.0 and x[5] == 0.0


def test_resting_on_ground_with_tilted_rotors_does_not_slide(vehicle, vp):
    x = np.zeros(12)
    om = np.array([0.5, 0.2, 0.5, 0.2]) * vehicle.hover_omega**2  # yaw torque, little thrust
    for _ in range(400):
        plant_step(x, om, np.zeros(3), vp, 0.005)
    assert x[2] == 0.0 and np.allclose(x[0:2], 0.0)


def test_non_finite_never_leaves_the_plant(vp):
    x = np.zeros(12)
    x[2] = 1.0
    before = x.copy()
    assert plant_step(x, np.array([np.nan, 1.0, 1.0, 1.0]), np.zeros(3), vp, 0.005) == PLANT_NONFINITE
    assert np.array_equal(x, before)
    assert plant_step(x, np.ones(4), np.array([np.inf, 0, 0]), vp, 0.005) == PLANT_NONFINITE
    assert np.array_equal(x, before)


def test_rotor_gyro_term_is_optional(vehicle):
    x = np.zeros(12)
    x[2] = 5.0
    x[9:12] = 0.5, -0.3, 0.0
    om = np.array([1.1, 0.9, 1.1, 0.9]) * vehicle.hover_omega**2  # Ω1−Ω2+Ω3−Ω4 ≠ 0
    runs = {}
    for gyro in (False, True):
        vp = vehicle.replace(rotor_gyro=gyro).to_array()
        xx = x.copy()
        plant_step(xx, om, np.zeros(3), vp, 0.005)
        runs[gyro] = xx
    diff = runs[True] - runs[False]
    assert abs(diff[9]) > 1e-6 and abs(diff[10]) > 1e-6  # p and q change
    assert diff[11] == 0.0  # the gyroscopic torque has no yaw component


@pytest.mark.parametrize("field,value", [("mass", 0.0), ("ixx", -1.0), ("izz", float("nan")), ("k_f", 0.0)])
def test_invalid_vehicle_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        VehicleParams(**{field: value})


def test_singular_mixer_is_refused():
    with pytest.raises(ValueError, match="singular"):
        VehicleParams(k_m=1e-30)


def test_hover_thrust_to_weight():
    v = VehicleParams()
    assert v.hover_omega == pytest.approx(225.7, abs=0.2)
    assert v.thrust_to_weight == pytest.approx(2.01, abs=0.01)


def test_allocation_keeps_roll_pitch_over_yaw_and_thrust(vehicle, vp):
    # A yaw demand far beyond the rotors must not take away the roll torque asked for.
    u = np.array([vehicle.mass * vehicle.gravity, 0.2, 0.0, 5.0])
    om = np.empty(4)
    assert allocate(u, vp, om)
    got = np.empty(4)
    rotor_inputs(om, vp, got)
    assert got[1] == pytest.approx(0.2, rel=1e-9)
    assert got[2] == pytest.approx(0.0, abs=1e-9)
    assert 0 < got[3] < 5.0  # yaw gets what room is left
    assert np.all((om >= 0) & (om <= vehicle.omega_max**2))
    # A roll demand beyond what the rotors can give is scaled, never reversed.
    u = np.array([vehicle.mass * vehicle.gravity, 3.0, 0.0, 0.0])
    allocate(u, vp, om)
    rotor_inputs(om, vp, got)
    assert got[1] == pytest.approx(vehicle.k_f * vehicle.arm_length * vehicle.omega_max**2, rel=1e-9)

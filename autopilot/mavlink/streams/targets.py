"""Set-point and output streams: ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW,
ACTUATOR_OUTPUT_STATUS, so that a ground station or a log shows what is asked beside what is.

* ATTITUDE_TARGET: the attitude the active law flies towards. In the attitude modes that
  is the commanded attitude, rates and thrust; under the position laws, the roll/pitch the
  law commands (PD) or implies (LQR/LQI: its outer torque over its attitude gain), the
  reference yaw and yaw rate, and the collective thrust it asks for, normalised the way
  SET_ATTITUDE_TARGET's thrust is (:mod:`autopilot.attitude`).
* POSITION_TARGET_LOCAL_NED: the reference the position laws fly (after setpoint shaping),
  with the position bits of ``type_mask`` set on axes flown on velocity alone; every bit set
  while attitude is flown.
* SERVO_OUTPUT_RAW / ACTUATOR_OUTPUT_STATUS: each rotor's command as a PWM value, 1000 µs
  for a stopped rotor to 2000 µs at Ω_max, linear in thrust (Ω²); 900 µs disarmed (PX4's
  simulator), but for the rotors a motor test (MAV_CMD_DO_MOTOR_TEST) spins.
* ESC_STATUS: what the ESCs report: each rotor's speed in the world (rpm), the battery's
  voltage, and a current from the battery model's share for that rotor. Off by default, on
  request: PX4 streams it (1 Hz) only from ESC telemetry, which its SITL has not, and
  pymavlink 2.4's XML lacks it (:mod:`autopilot.mavlink.dialect` declares it).
"""

from __future__ import annotations

import math

from sim_bridge.boundary import S_ESC

from ...attitude import thrust_normalised
from ...battery import I_HOVER
from ...controllers.attitude import A_P, A_PHI, A_PSI, A_Q, A_R, A_THETA
from ...flight import ATTITUDE
from .. import frames
from ..dialect import MAVLINK_MSG_ID_ESC_STATUS, MAVLink_esc_status_message
from ..dialect import mavlink as M
from .base import Stream

PWM_DISARMED, PWM_MIN, PWM_MAX = 900, 1000, 2000
# type_mask's position bits for the flight core's axes x east, y north, z up (NED: north is MAVLink's x).
POSITION_BITS = (frames.IGNORE_Y, frames.IGNORE_X, frames.IGNORE_Z)
IGNORE_ALL = 0x1FF | frames.IGNORE_YAW | frames.IGNORE_YAW_RATE


def attitude_target(v):
    """(φ, θ, ψ) rad, (p, q, r) rad/s body FLU, normalised thrust: what the law flies towards."""
    core = v.core
    hover = float(v.params["MPC_THR_HOVER"])
    if core.level == ATTITUDE:
        a = core.aref
        thrust = thrust_normalised(core.u[0], hover, core.vehicle) if core.motors_on else 0.0
        return (a[A_PHI], a[A_THETA], a[A_PSI]), (a[A_P], a[A_Q], a[A_R]), thrust
    ctl = core.controller
    s_phi, s_theta = ctl.target_slots
    phi, theta = (ctl.state[s_phi], ctl.state[s_theta]) if core.motors_on else (0.0, 0.0)
    thrust = thrust_normalised(core.u[0], hover, core.vehicle) if core.motors_on else 0.0
    return (phi, theta, core.ref[9]), (0.0, 0.0, core.ref[10]), thrust


class AttitudeTarget(Stream):
    name, msg_id, rates = "ATTITUDE_TARGET", M.MAVLINK_MSG_ID_ATTITUDE_TARGET, (10.0, 10.0)

    def build(self, v):
        (phi, theta, psi), (p, q, r), thrust = attitude_target(v)
        roll, pitch, yaw = frames.attitude_to_ned(phi, theta, psi)
        quat = frames.quaternion_ned(roll, pitch, yaw)
        rp, rq, rr = frames.rates_to_frd(p, q, r)
        return M.MAVLink_attitude_target_message(v.time_boot_ms, 0, quat, rp, rq, rr, thrust)


class PositionTargetLocalNed(Stream):
    name, msg_id, rates = "POSITION_TARGET_LOCAL_NED", M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, (10.0, 10.0)

    def build(self, v):
        core, c = v.core, v.commander
        r = core.ref
        mask = 0
        if core.level == ATTITUDE:
            mask = IGNORE_ALL
        else:
            for bit, mode in zip(POSITION_BITS, c.motion.axis_modes(), strict=True):
                if mode != 0:  # flown on velocity (or acceleration) alone
                    mask |= bit
        n, e, d = frames.enu_to_ned(r[0], r[1], r[2])
        vn, ve, vd = frames.enu_to_ned(r[3], r[4], r[5])
        an, ae, ad = frames.enu_to_ned(r[6], r[7], r[8])
        return M.MAVLink_position_target_local_ned_message(
            v.time_boot_ms,
            M.MAV_FRAME_LOCAL_NED,
            mask,
            n,
            e,
            d,
            vn,
            ve,
            vd,
            an,
            ae,
            ad,
            frames.yaw_enu_to_ned(r[9]),
            -r[10],
        )


def rotor_pwm(v) -> list[int]:
    core = v.core
    wmax = core.vehicle.omega_max**2
    pwm = [int(round(PWM_MIN + (PWM_MAX - PWM_MIN) * min(max(w / wmax, 0.0), 1.0))) for w in core.omega_sq]
    if v.commander.armed:
        return pwm
    test = core.motor_test  # disarmed: only the rotors under a motor test have an output
    on = test.running() if test is not None else ()
    return [pwm[i] if i in on else PWM_DISARMED for i in range(4)]


class ServoOutputRaw(Stream):
    name, msg_id, rates = "SERVO_OUTPUT_RAW", M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, (10.0, 10.0)

    def build(self, v):
        pwm = rotor_pwm(v) + [0] * 12
        return M.MAVLink_servo_output_raw_message(v.time_usec & 0xFFFFFFFF, 0, *pwm)


class ActuatorOutputStatus(Stream):
    name, msg_id, rates = "ACTUATOR_OUTPUT_STATUS", M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, (0.0, 0.0)

    def build(self, v):
        values = [float(p) for p in rotor_pwm(v)] + [0.0] * 28
        return M.MAVLink_actuator_output_status_message(v.time_usec, 4, values)


class EscStatus(Stream):
    name, msg_id, rates = "ESC_STATUS", MAVLINK_MSG_ID_ESC_STATUS, (0.0, 0.0)

    def build(self, v):
        core = v.core
        omega = core.sens[S_ESC : S_ESC + 4]  # rad/s, as the ESCs report the world's rotors
        rpm = [int(round(float(w) * 60.0 / (2.0 * math.pi))) for w in omega]
        volts = float(v.battery.voltage)
        veh = core.vehicle
        hover_sq = veh.mass * veh.gravity / (4.0 * veh.k_f)  # Ω² of one rotor in hover
        amps = [I_HOVER / 4.0 * (float(w) ** 2 / hover_sq) ** 1.5 for w in omega]  # the battery's law, per rotor
        return MAVLink_esc_status_message(0, v.time_usec, rpm, [volts] * 4, amps)

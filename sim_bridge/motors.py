"""Rotors between command and plant: a command-to-rotor delay (``SIM_ACT_DELAY``), then each
rotor's speed ω following its command through a first-order lag (``SIM_MOT_TAU``), and the
injected motor failures. Both figures 0 (the paper): the command reaches the plant exactly.

Over a step the plant holds Ω² constant (as it holds the command in the paper); with a lag
that is the square of ω's exact mean over the step, ω_c + (ω₀ − ω_c)·τ/Δt·(1 − e^(−Δt/τ)).
"""

from __future__ import annotations

import math

from .jit import jit_inline
from .rng import uniform
from .sensors import FAIL_INTERMITTENT, FAIL_OFF, FAIL_SLOW, FAIL_STUCK, FAIL_WRONG
from .vehicle import P_OMEGA_MAX_SQ
from .world_layout import (
    C_ACT_DELAY,
    C_MOT_TAU,
    MAX_DELAY_STEPS,
    R_FAIL,
    W_CMD,
    W_CMDQ,
    W_CMDQ_HEAD,
    W_FAIL_MOTOR,
    W_OMEGA,
    W_OMSQ,
    W_SENSE,
    W_STUCK_OMEGA,
)

SLOW_TAU = 0.3  # s: a slow (failing) motor's time constant, at least
WRONG_SHARE = 0.5  # a wrong motor gives this share of its commanded speed
INTERMITTENT_CUT = 0.02  # chance per step that an intermittent motor cuts out for that step


@jit_inline
def delayed(wc, ws, cmd, dt):
    """The command as it reaches the rotors over this step, into ``ws[W_CMD:]`` (``cmd`` enters
    the line). A delay of n + f steps (0 ≤ f < 1) applies the command of n steps ago for the
    last 1 − f of the step and the one before it for the first f: the step's mean, exactly."""
    out = W_CMD
    steps = min(max(wc[C_ACT_DELAY] / dt, 0.0), MAX_DELAY_STEPS - 2.0)
    n = int(math.floor(steps))
    f = steps - n
    if n == 0 and f == 0.0:
        for i in range(4):
            ws[out + i] = cmd[i]
        return
    head = int(ws[W_CMDQ_HEAD])
    for i in range(4):
        ws[W_CMDQ + 4 * head + i] = cmd[i]
    a = (head - n) % MAX_DELAY_STEPS
    b = (head - n - 1) % MAX_DELAY_STEPS
    for i in range(4):
        ws[out + i] = (1.0 - f) * ws[W_CMDQ + 4 * a + i] + f * ws[W_CMDQ + 4 * b + i]
    ws[W_CMDQ_HEAD] = (head + 1) % MAX_DELAY_STEPS


@jit_inline
def rotors(wc, ws, rng, vp, dt):
    """Ω² (rad²/s²) each rotor applies over this step (into ``ws[W_OMSQ:]``) for the delayed
    command ``ws[W_CMD:]``."""
    tau = wc[C_MOT_TAU]
    wmax_sq = vp[P_OMEGA_MAX_SQ]
    healthy = ws[W_FAIL_MOTOR] == 0.0 and ws[W_FAIL_MOTOR + 1] == 0.0
    healthy = healthy and ws[W_FAIL_MOTOR + 2] == 0.0 and ws[W_FAIL_MOTOR + 3] == 0.0
    if tau <= 0.0 and healthy:  # the paper's rotors: the command, exactly
        for i in range(4):
            c = min(max(ws[W_CMD + i], 0.0), wmax_sq)
            ws[W_OMSQ + i] = c
            if ws[W_SENSE] != 0.0:  # the ESC telemetry reads it
                ws[W_OMEGA + i] = math.sqrt(c)
        return
    for i in range(4):
        f = int(ws[W_FAIL_MOTOR + i])
        c = min(max(ws[W_CMD + i], 0.0), wmax_sq)
        if f == FAIL_OFF or (f == FAIL_INTERMITTENT and uniform(rng, R_FAIL) < INTERMITTENT_CUT):
            c = 0.0
        elif f == FAIL_WRONG:
            c *= WRONG_SHARE * WRONG_SHARE
        target = math.sqrt(c)
        if f == FAIL_STUCK:
            target = ws[W_STUCK_OMEGA + i]
        t_i = max(tau, SLOW_TAU) if f == FAIL_SLOW else tau
        w0 = ws[W_OMEGA + i]
        if t_i <= 0.0:
            ws[W_OMEGA + i] = target
            ws[W_OMSQ + i] = target * target if f == FAIL_STUCK else c
            continue
        e = math.exp(-dt / t_i)
        mean = target + (w0 - target) * t_i / dt * (1.0 - e)
        ws[W_OMEGA + i] = target + (w0 - target) * e
        ws[W_OMSQ + i] = mean * mean

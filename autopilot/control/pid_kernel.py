"""``autopilot.pid.Pid.update`` compiled, for the vehicles' compiled loops (``quad_kernels``,
``asv_kernels``): one PID per row of a gains array and a state array, the same operations in the same
order as the reference (autopilot/kernels.py says why that gives the same numbers; tests/sitl/test_kernels.py
flies both and fails on any difference)."""

from __future__ import annotations

import math

from autopilot.kernels import njit, py_max, py_min
from autopilot.pid import PidGains

PID_FIELDS = ("kp", "ki", "kd", "out_min", "out_max", "i_limit", "i_zone", "d_filter_s")  # gains_row's order

_max = njit(py_max)
_min = njit(py_min)


def gains_row(g: PidGains) -> list[float]:
    return [float(getattr(g, name)) for name in PID_FIELDS]


def _wrap_pi(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


wrap_pi_c = njit(_wrap_pi)


def _pid(gains, state, i, wrap, setpoint, measurement, dt_s, has_rate, measurement_rate, feedforward):
    """Pid.update for row i; state row: integral, last measurement, has a last measurement (0/1),
    filtered measurement rate."""
    kp, ki, kd, out_min, out_max = gains[i, 0], gains[i, 1], gains[i, 2], gains[i, 3], gains[i, 4]
    i_limit, i_zone, d_filter_s = gains[i, 5], gains[i, 6], gains[i, 7]
    error = setpoint - measurement
    if wrap:
        error = wrap_pi_c(error)
    if not has_rate:
        if state[i, 2] == 0.0 or dt_s <= 0.0:
            rate = 0.0
        else:
            delta = measurement - state[i, 1]
            rate = (wrap_pi_c(delta) if wrap else delta) / dt_s
        if d_filter_s > 0.0 and state[i, 2] != 0.0:
            a = dt_s / (d_filter_s + dt_s)
            state[i, 3] += a * (rate - state[i, 3])
            rate = state[i, 3]
        else:
            state[i, 3] = rate
    else:
        rate = measurement_rate
    state[i, 1] = measurement
    state[i, 2] = 1.0

    p_term = kp * error
    d_term = -kd * rate
    i_term = ki * state[i, 0]
    unsat = p_term + i_term + d_term + feedforward
    saturated_high = unsat >= out_max and error > 0.0
    saturated_low = unsat <= out_min and error < 0.0
    if ki != 0.0 and abs(error) < i_zone and not (saturated_high or saturated_low):
        state[i, 0] += error * dt_s
        if math.isfinite(i_limit):
            lim = i_limit / abs(ki)
            state[i, 0] = _min(_max(state[i, 0], -lim), lim)
        i_term = ki * state[i, 0]
    out = p_term + i_term + d_term + feedforward
    return _min(_max(out, out_min), out_max)


pid_c = njit(_pid)

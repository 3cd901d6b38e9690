"""MEDUSA thruster chain: delay, lag, dead-zone, quantisation, saturation, thrust curve (report 3.1.2)."""

from __future__ import annotations

import math

import pytest

from autopilot import paramfile
from sitl import PARAMS_DIR
from sitl.models.asv import AsvParams
from sitl.models.thruster import Thruster, ThrusterParams, shape_command, thrust_n

DELAY_S = 0.345
POLE_RADPS = 7.2115


@pytest.fixture(scope="module")
def tp() -> ThrusterParams:
    return paramfile.load(AsvParams, PARAMS_DIR, "medusa").thruster


def step_response(tp: ThrusterParams, dt_s: float, command_pct: float, duration_s: float):
    th = Thruster(tp, dt_s)
    t, y = [], []
    for k in range(round(duration_s / dt_s)):
        th.step(command_pct)
        t.append((k + 1) * dt_s)
        y.append(th.output_pct)
    return t, y


def crossing_s(t, y, level):
    for i in range(1, len(y)):
        if y[i - 1] < level <= y[i]:
            return t[i - 1] + (t[i] - t[i - 1]) * (level - y[i - 1]) / (y[i] - y[i - 1])
    raise AssertionError(f"level {level} never reached")


@pytest.mark.parametrize("dt_s", [0.01, 0.004, 0.001])
def test_delay_and_lag_measured_from_a_step(tp: ThrusterParams, dt_s: float) -> None:
    """0.345 s pure delay and a 1/7.2115 s time constant, each within 1 ms, also when the delay is
    a fractional number of steps (34.5 steps at 10 ms, 86.25 at 4 ms)."""
    final = 50.0
    t, y = step_response(tp, dt_s, final, 3.0)
    # Nothing at all comes out before the delay has passed; something does right after.
    first_out = next(i for i, v in enumerate(y) if v != 0.0)
    assert t[first_out - 1] <= DELAY_S + 1e-12 < t[first_out]
    # 63.2 % of the final value is reached one time constant after the delay.
    t63 = crossing_s(t, y, final * (1.0 - math.exp(-1.0)))
    assert abs(t63 - (DELAY_S + 1.0 / POLE_RADPS)) < 1e-3
    # Time constant from the exponential's log slope, delay from where that line meets zero.
    i1 = next(i for i, ti in enumerate(t) if ti >= 0.5)
    i2 = next(i for i, ti in enumerate(t) if ti >= 0.9)
    tau = (t[i2] - t[i1]) / math.log((final - y[i1]) / (final - y[i2]))
    delay = t[i1] + tau * math.log(1.0 - y[i1] / final)
    assert abs(tau - 1.0 / POLE_RADPS) < 1e-3
    assert abs(delay - DELAY_S) < 1e-3
    assert abs(y[-1] - final) < 1e-6


def test_dead_zone(tp: ThrusterParams) -> None:
    """|command| < 8.6 % gives no thrust at all; 8.6 % does (quantised to 9 %)."""
    for cmd in (8.5, -8.5, 4.0, 0.1):
        th = Thruster(tp, 0.01)
        for _ in range(200):
            th.step(cmd)
        assert th.output_pct == 0.0 and th.thrust_n == 0.0
    th = Thruster(tp, 0.01)
    for _ in range(500):
        th.step(-8.6)
    assert abs(th.output_pct + 9.0) < 1e-6
    assert abs(th.thrust_n + 1.77778e-6 * (45 * 9.0) ** 2) < 1e-9


def test_integer_percent_quantisation(tp: ThrusterParams) -> None:
    """Commands are rounded to whole percent, half away from zero, symmetric in sign."""
    assert shape_command(tp, 42.4) == 42.0
    assert shape_command(tp, 42.5) == 43.0
    assert shape_command(tp, -42.5) == -43.0
    assert shape_command(tp, -42.49) == -42.0
    th = Thruster(tp, 0.01)
    for _ in range(1000):
        th.step(42.4)
    assert abs(th.output_pct - 42.0) < 1e-9
    assert abs(th.thrust_n - 1.77778e-6 * (45 * 42.0) ** 2) < 1e-9


def test_saturation_and_thrust_curve(tp: ThrusterParams) -> None:
    """150 % saturates to 100 % -> 4500 RPM -> 36.0 N; reverse thrust is symmetric (F = c RPM|RPM|)."""
    assert shape_command(tp, 150.0) == 100.0
    assert shape_command(tp, -1e9) == -100.0
    th = Thruster(tp, 0.01)
    for _ in range(1000):
        th.step(150.0)
    assert abs(th.thrust_n - 36.0) < 0.01
    assert abs(tp.max_thrust_n - 36.0) < 0.01
    assert thrust_n(tp, -50.0) == -thrust_n(tp, 50.0)
    assert abs(thrust_n(tp, 50.0) - 9.0) < 1e-3  # quadratic: half command, quarter thrust


def test_non_finite_command_gives_zero(tp: ThrusterParams) -> None:
    th = Thruster(tp, 0.01)
    for cmd in (math.nan, math.inf, -math.inf):
        for _ in range(100):
            th.step(cmd)
        assert th.output_pct == 0.0 and th.thrust_n == 0.0


def test_bad_step_is_rejected(tp: ThrusterParams) -> None:
    with pytest.raises(ValueError, match="physics_dt_s"):
        Thruster(tp, 0.0)

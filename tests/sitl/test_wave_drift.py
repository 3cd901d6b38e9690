"""The waves' mean drift (sitl/environment/waves.py, W4): a hull carried by the orbital velocity sampled where
it is drifts with the horizontal half of the Stokes drift, sum c_i^2 w_i k_i a_i^2 / 2, on its own;
SIM_WAVE_DRIFT = 1 adds the other (heave) half, so the hull drifts with the whole Stokes drift of a surface
particle, sum c_i^2 w_i k_i a_i^2 (deep water), along the waves."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sitl.environment import Environment
from sitl.environment.model import Disturbances
from sitl.environment.params import EnvironmentSettings, WaveMode
from tests.autopilot.firmware_helpers import nav

DT_S = 0.01
SPAN_S = 240.0  # ~90 peak periods of sea state 2


def _drift(settings: EnvironmentSettings) -> tuple[float, float, float]:
    """A free-floating hull's mean velocity over SPAN_S (north, east) and the whole Stokes drift."""
    d = Disturbances(Environment(), DT_S, body_length_m=1.04)
    d.configure(settings)
    n = e = 0.0
    for k in range(int(SPAN_S / DT_S)):
        c = d.sample(k * DT_S, nav(k * DT_S, north_m=n, east_m=e)).current
        n += c.north_mps * DT_S
        e += c.east_mps * DT_S
    w = d.waves
    stokes = float(np.sum(w.hull_factor**2 * w.omega * w.k * w.amp**2))
    return n / SPAN_S, e / SPAN_S, stokes


def test_the_hull_drifts_with_the_stokes_drift():
    """Sea state 2 from the west (toward the east). The oscillating part's displacement stays within about
    the significant height (0.3 m), 0.0013 m/s over SPAN_S; tolerance 15 % of the drift + 0.003 m/s."""
    sea = EnvironmentSettings(wave_mode=WaveMode.IRREGULAR, sea_state=2,
                              wave_from_rad=math.radians(270.0))
    n0, e0, stokes = _drift(sea)
    n1, e1, _ = _drift(dataclasses.replace(sea, wave_drift=True))
    tol = 0.15 * stokes + 0.003
    assert abs(n0) < 0.003 and abs(n1) < 0.003
    assert e0 == pytest.approx(0.5 * stokes, abs=tol)  # the horizontal half, from the kinematics alone
    assert e1 == pytest.approx(stokes, abs=tol)  # the whole drift with SIM_WAVE_DRIFT

"""Random discrete gusts (sitl/environment/gusts.py): MIL-F-8785C's 1-cosine shape, carried by the mean wind,
Poisson arrivals at SIM_GUST_RATE, along the mean wind; off by default and independent of the other
disturbances' random streams."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sitl.environment import Environment
from sitl.environment.gusts import GustTrain, one_minus_cosine_mps
from sitl.environment.model import Disturbances
from sitl.environment.params import EnvironmentSettings
from tests.autopilot.firmware_helpers import nav

DT_S = 0.01
SPAN_S = 1800.0


def test_one_minus_cosine_shape():
    assert one_minus_cosine_mps(-1.0, 4.0, 10.0) == 0.0
    assert one_minus_cosine_mps(10.0, 4.0, 10.0) == pytest.approx(4.0)  # the peak at d_m
    assert one_minus_cosine_mps(5.0, 4.0, 10.0) == pytest.approx(2.0)
    assert one_minus_cosine_mps(20.0, 4.0, 10.0) == 0.0


@pytest.mark.parametrize("seed", [1, 2])
def test_gusts_arrive_at_their_rate_with_their_shape(seed):
    """Drawn peak 1-5 m/s, length 5-40 m, carrying wind 2-8 m/s, rate 5-20 /min over 30 min of 10 ms steps:
    every gust peaks at SIM_GUST_SPD within the sampling step and lasts 2 d_m / V; the number of gusts
    is the Poisson process thinned by the gusts' own duration (an arrival waits for the gust blowing):
    rate_eff = rate / (1 + rate T), within 4 sigma of a Poisson count."""
    rng = np.random.default_rng(seed)
    peak, length, carry, rate = rng.uniform(1, 5), rng.uniform(5, 40), rng.uniform(2, 8), rng.uniform(5, 20)
    train = GustTrain(peak, length, rate, DT_S, np.random.default_rng(seed + 100))
    n = int(SPAN_S / DT_S)
    v = np.array([train.step(carry) for _ in range(n)])
    duration_s = 2.0 * length / carry
    on = v > 0.0
    starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    ends = np.flatnonzero(~on[1:] & on[:-1]) + 1
    assert train.started >= len(starts) > 10
    lengths_s = (ends[: len(starts) - 1] - starts[: len(ends)][: len(starts) - 1]) * DT_S
    # Sampled every 10 ms: the pulse's first and last samples fall within one step of its ends.
    assert np.all(np.abs(lengths_s - duration_s) <= 2 * DT_S + 1e-9)
    for a, b in zip(starts[:-1], ends[: len(starts) - 1], strict=False):
        # The peak within the speed change of one step of the sampled maximum.
        assert abs(v[a:b].max() - peak) <= peak * (math.pi * carry * DT_S / length) ** 2
    expected = SPAN_S / 60.0 * rate / (1.0 + rate / 60.0 * duration_s)
    assert abs(train.started - expected) <= 4.0 * math.sqrt(expected), (train.started, expected)


def test_gusts_blow_along_the_mean_wind_and_leave_the_rest_alone():
    """In the wind field: the gust adds along the mean wind's direction (from SIM_WIND_DIR), and the
    turbulence and everything else draw the same numbers with gusts on as off (their own streams)."""
    base = EnvironmentSettings(wind_speed_mps=5.0, wind_from_rad=math.radians(270.0), wind_turbulence_mps=0.5,
                               wind_profile_alt_m=10.0)
    gusty = dataclasses.replace(base, gust_speed_mps=3.0, gust_length_m=10.0, gust_rate_per_min=30.0)
    calm, windy = Disturbances(Environment(), DT_S), Disturbances(Environment(), DT_S)
    calm.configure(base)
    windy.configure(gusty)
    n = nav(0.0, down_m=-10.0)
    diffs = []
    for k in range(6000):
        a, b = calm.sample(k * DT_S, n).wind, windy.sample(k * DT_S, n).wind
        diffs.append((b.north_mps - a.north_mps, b.east_mps - a.east_mps, b.down_mps - a.down_mps))
    d = np.array(diffs)
    assert np.max(d[:, 1]) == pytest.approx(3.0, abs=0.01)  # from the west: toward the east, peak 3 m/s
    assert np.max(np.abs(d[:, 0])) < 1e-12 and np.max(np.abs(d[:, 2])) < 1e-12
    assert np.min(d[:, 1]) >= 0.0


def test_gusts_off_by_default():
    s = EnvironmentSettings()
    assert s.gust_speed_mps == 0.0 and not s.gusts_active and not s.active
    d = Disturbances(Environment(), DT_S)
    d.configure(dataclasses.replace(s, gust_rate_per_min=5.0))  # a rate alone blows nothing
    assert not d.active

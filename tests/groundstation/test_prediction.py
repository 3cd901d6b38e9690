"""Neighbour prediction through switches (groundstation.coordination.prediction): a neighbour unheard
beyond the horizon is predicted on the schedule plus what its own planned transitions do to its theta.

The reference is the model itself: a vehicle that flies exactly its speed-loop model has theta(c) =
c + E(c) on the schedule clock c, so a state taken anywhere on that trajectory must predict the rest of
it. Tolerances come from the construction: the curves are sampled every 0.05 s and interpolated
linearly (error <= step^2 / 8 x |E''|), and the clock is recovered from theta by bisection to 1e-12 s."""

from __future__ import annotations

import math
import random

import pytest

from groundstation.coordination.prediction import NO_MODEL, ProgressModel, SwitchCurve, predict_theta
from groundstation.coordination.schedule import Schedule
from groundstation.coordination.transitions import SpeedLoop, matched_loop, plan_profile
from groundstation.coordination.trigger import EventTrigger

ASV = SpeedLoop(0.95, 0.6, 1.0, 1.0)  # the ASV's speed-loop model (docs/coordination.md)


def _random_timetable(rng: random.Random):
    n = rng.randint(3, 8)
    lengths = [rng.uniform(3.0, 90.0) for _ in range(n)]
    speeds = [rng.uniform(0.1, 0.9) for _ in range(n)]
    return Schedule({"v": lengths}, {"v": speeds})["v"]


def _naive(model: ProgressModel, clock_s: float) -> float:
    return math.fsum(s.at(clock_s) for s in model.switches)


@pytest.mark.parametrize("seed", range(6))
def test_model_deviation_matches_the_sum_of_its_curves(seed):
    """The prefix-sum evaluation equals the plain sum over every curve at any clock (1e-12 s: sums
    in another order)."""
    rng = random.Random(seed)
    _, model = plan_profile(ASV, _random_timetable(rng))
    assert model.switches
    end = max(s.boundary_s for s in model.switches) + 30.0
    for _ in range(300):
        c = rng.uniform(-5.0, end)
        assert model.deviation(c) == pytest.approx(_naive(model, c), abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_prediction_follows_a_vehicle_that_flies_its_model(seed):
    """From a state anywhere on the model trajectory theta(c) = c + E(c), measured rate 1 + E'(c), the
    prediction for 0.05-20 s (within the horizon, and across one or more switches) is the trajectory
    itself within 2 ms; the form without the model (own rate for the horizon, then 1 s/s) is off by the
    transitions' own rates and errors."""
    rng = random.Random(100 + seed)
    _, model = plan_profile(ASV, _random_timetable(rng))
    boundaries = [s.boundary_s for s in model.switches]
    worst_model = worst_plain = 0.0
    for _ in range(200):
        b = rng.choice(boundaries)
        c0 = b + rng.uniform(-8.0, 2.0)
        age = rng.uniform(0.05, 20.0)
        theta0 = c0 + model.deviation(c0)
        h = 1.0
        # What the vehicle measures: the trajectory's own rate there, 1 + E'(c0).
        rate0 = 1.0 + (model.deviation(c0 + 1e-4) - model.deviation(c0 - 1e-4)) / 2e-4
        truth = c0 + age + model.deviation(c0 + age)
        worst_model = max(worst_model, abs(predict_theta(theta0, rate0, age, h, math.inf, model) - truth))
        worst_plain = max(worst_plain, abs(predict_theta(theta0, rate0, age, h) - truth))
    assert worst_model <= 2e-3
    assert worst_plain >= 5 * worst_model


def test_away_from_switches_the_model_changes_nothing():
    """Where no switch curve reaches (before the first, between them, after the last) the prediction is
    the form without a model, bit for bit, at any age and rate."""
    tt = Schedule({"v": [60.0, 60.0, 60.0]}, {"v": [0.5, 0.25, 0.5]})["v"]
    _, model = plan_profile(ASV, tt)
    quiet = [10.0, 60.0, 80.0, 120.0 + 160.0 + 30.0]  # schedule: boundaries at 120 s and 360 s
    for theta in quiet:
        for age, rate in ((0.05, 1.03), (0.4, 0.97), (1.0, 1.0), (3.0, 1.2)):
            if any(abs(theta + age - b) < 20.0 for b in (120.0, 360.0)):
                continue
            plain = predict_theta(theta, rate, age, 1.0, 1e3)
            assert predict_theta(theta, rate, age, 1.0, 1e3, model) == plain


def test_curve_is_zero_before_and_holds_its_residual_after():
    curve = SwitchCurve(10.0, -2.0, 0.5, (0.0, 0.1, 0.3, 0.2))
    assert curve.at(7.9) == 0.0
    assert curve.at(8.25) == pytest.approx(0.05)
    assert curve.at(50.0) == 0.2
    assert ProgressModel((curve,)).deviation(50.0) == 0.2
    assert NO_MODEL.deviation(12.0) == 0.0


def test_event_trigger_runs_the_receivers_predictor_with_the_senders_model():
    """A sender that flies its model exactly stays silent through a switch it would otherwise have to
    announce: its receivers' prediction already holds its transition (threshold 0.01 s)."""
    tt = Schedule({"v": [20.0, 5.0, 40.0]}, {"v": [0.5, 0.1, 0.5]})["v"]
    loop, _, _ = matched_loop(0.6, 0.95, 1.0, 1.0, None)
    _, model = plan_profile(loop, tt)
    with_model = EventTrigger(0.01, 600.0, 0.0, math.inf, model=model)
    without = EventTrigger(0.01, 600.0, 0.0)
    sends = {"model": 0, "plain": 0}
    for trigger, key in ((with_model, "model"), (without, "plain")):
        for i in range(0, 1200):
            t = i * 0.1
            theta = t + model.deviation(t)
            if trigger.due(t, theta):
                trigger.sent(t, theta, 1.0)
                sends[key] += 1
    assert sends["model"] == 1  # the first state only
    assert sends["plain"] >= 3

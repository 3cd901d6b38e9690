"""The integrators (groundstation.coordination.laws.integral, pi_consensus): PI consensus cannot build a
fleet-wide offset where the report's local integral does, schedule-progress prediction, and the
event trigger (groundstation.coordination.trigger)."""

from __future__ import annotations

import math

import pytest

from groundstation.coordination import (
    CoordinationSettings,
    Coordinator,
    NeighbourState,
    make_coordination_law,
)
from groundstation.coordination.laws.integral import Integral
from groundstation.coordination.prediction import predict_theta
from groundstation.coordination.trigger import EventTrigger


def _fleet_offset(consensus: bool, bias_s: float = 0.1, seconds: float = 200.0) -> list[float]:
    """Three vehicles in perfect agreement whose eps all read ``bias_s`` too high (what stale states under
    loss or asymmetric clamps do): each vehicle's integral share of v_corr after ``seconds``."""
    ints = [Integral(0.01, consensus=consensus) for _ in range(3)]
    dt = 0.1
    out = [0.0] * 3
    for _ in range(int(seconds / dt)):
        zs = [i.z for i in ints]
        for k, integ in enumerate(ints):
            z_mean = (sum(zs) - zs[k]) / 2.0
            out[k] = integ.term(bias_s, 0.0, z_mean, dt, -0.25, 0.75)
    return out


def test_pi_consensus_cannot_build_a_common_mode_offset():
    # The report's local integral turns a common bias into the same slowdown on every vehicle: the whole
    # fleet carries it (0.01 x 0.1 x 200 = 0.2 m/s here, clamped by nothing but the margin).
    local = _fleet_offset(consensus=False)
    assert local == pytest.approx([-0.2] * 3, rel=1e-3)
    # PI consensus applies -K_I (z_i - mean z_j): the common part of z is in the Laplacian's null space.
    # What is left is the neighbours' z being one period old: K_I x bias x dt = 1e-4 m/s, not growing.
    for seconds in (20.0, 200.0):
        assert _fleet_offset(consensus=True, seconds=seconds) == pytest.approx([-1e-4] * 3, rel=1e-6)


def test_integral_is_conditional_and_clamped_to_the_margin():
    integ = Integral(1.0, consensus=False, band=0.5)
    integ.term(2.0, 0.0, 0.0, 0.1, -0.25, 0.75)  # outside the band: no integration
    assert integ.z == 0.0
    for _ in range(100):  # inside it: integrates, and the applied term stops at the margin [-u_ff, ...]
        v = integ.term(0.4, 0.0, 0.0, 0.1, -0.25, 0.75)
    assert v == pytest.approx(-0.25)
    z = integ.z
    integ.term(0.4, -0.25, 0.0, 0.1, -0.25, 0.75)  # output at the limit eps pushes toward: z held
    assert integ.z == z
    leaky = Integral(1.0, consensus=True, leak_s=10.0)
    for _ in range(1000):
        leaky.term(0.1, 0.0, 0.0, 0.1, -1.0, 1.0)
    # z' = eps - z / T_leak settles at eps T_leak = 1; discretely at eps (T_leak - dt) = 0.99 (100 s is 10
    # time constants: 5e-5 left of the transient).
    assert leaky.z == pytest.approx(0.99, rel=1e-3)


def _ns(vid, theta, rate=1.0, t=0.0, z=0.0):
    return NeighbourState(vid, 0, 0.0, 0.0, t, theta, rate, z)


def test_schedule_progress_predicts_neighbours_and_needs_no_same_segment_rule():
    law = make_coordination_law("pi_consensus", {"k_eps_mps": 0.1, "eps_scale_s": 2.0, "k_i": 0.0})
    c = Coordinator("a", law, 0.5, theta_max_s=100.0)
    # b sent theta 40 s at t = 10 s with rate 1.2 s/s; at t = 13.5 s it is predicted at its own rate for
    # the horizon (1 s) and at the schedule's 1 s/s beyond: 40 + 1.2 + 2.5 = 43.7 s.
    v = c.update(3, 0.5, 13.5, [_ns("b", 40.0, 1.2, 10.0)], 0.1, theta_s=44.7)
    assert c.eps == pytest.approx(1.0)
    assert v == pytest.approx(-0.1 * math.tanh(0.5))
    # Another segment does not matter (no same-segment rule): a vehicle alone on its segment coordinates.
    other = NeighbourState("b", 7, 0.9, 0.3, 13.5, 44.7, 1.0, 0.0)
    c.update(3, 0.01, 13.5, [other], 0.1, theta_s=44.7)
    assert c.active and c.eps == pytest.approx(0.0)
    # Never predicted past the schedule's end.
    assert predict_theta(99.0, 1.0, 50.0, 1.0, 100.0) == 100.0
    # With the speed profile the law's m/s are scaled by u_ff / U (0.25 / 0.5 here).
    v_half = c.update(
        3,
        0.5,
        13.5,
        [_ns("b", 43.7, 1.0, 13.5)],
        0.1,
        theta_s=44.7,
        feed_forward_mps=0.25,
        profile_speed_mps=0.25,
    )
    assert v_half == pytest.approx(0.5 * -0.1 * math.tanh(0.5))
    # Without the speed profile (the report's form) the ratio is 1.
    flat = Coordinator(
        "a",
        make_coordination_law("pi_consensus", {"k_eps_mps": 0.1, "eps_scale_s": 2.0, "k_i": 0.0}),
        0.5,
        settings=CoordinationSettings(feed_forward=False),
    )
    assert flat.update(
        0, 0.5, 1.0, [_ns("b", 0.0, 1.0, 1.0)], 0.1, theta_s=1.0, feed_forward_mps=0.25
    ) == pytest.approx(-0.1 * math.tanh(0.5))


def test_event_trigger_sends_on_prediction_error_and_after_the_silence():
    trig = EventTrigger(threshold_s=0.05, max_silence_s=1.0, horizon_s=1.0)
    assert trig.due(0.0, 0.0)  # the first state always
    trig.sent(0.0, 0.0, 1.0)
    assert not trig.due(0.5, 0.5 + 0.04)  # the neighbours predict 0.5: off by 0.04 s, under the threshold
    assert trig.due(0.5, 0.5 + 0.06)  # off by 0.06 s: send
    assert trig.due(1.0, 1.0)  # a second of silence: send anyway
    trig.sent(1.0, 1.0, 0.5)
    # The receivers' own predictor: rate 0.5 for the horizon, 1 s/s beyond.
    assert not trig.due(1.9, 1.0 + 0.45)
    assert trig.due(1.9, 1.0 + 0.9)

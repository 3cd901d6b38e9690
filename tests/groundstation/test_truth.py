"""Truth metrics (groundstation.outputs.metrics): true eps and spread from the actual progress, the summary's
convergence figures, the completion table naming non-finishers, strict JSON; and the speed transitions
at segment boundaries (groundstation.run.transitions) on their model."""

from __future__ import annotations

import json
import math

import pytest

from groundstation.outputs.metrics import (
    CONVERGED_S,
    FrameTruth,
    Sample,
    completion_table,
    coordination_truth,
    strict_json,
    true_progress,
)
from groundstation.run.transitions import SpeedLoop, Transition, _peak_error, plan


def test_true_eps_and_spread_from_the_actual_progress():
    thetas = {"a": 10.0, "b": 9.0, "c": 12.0}
    eps, spread = true_progress(thetas, {"a": ("b", "c"), "b": ("a",), "c": ("a", "b", "gone")})
    assert eps == pytest.approx({"a": 10.0 - 10.5, "b": 1.0 * -1, "c": 12.0 - 9.5})
    assert spread == pytest.approx(3.0)
    # include_self as eq. 73 over N_i and i (the report's code); a vehicle with no live neighbour: 0.
    eps_self, _ = true_progress({"a": 10.0, "b": 9.0}, {"a": ("b",), "b": ()}, include_self=True)
    assert eps_self == pytest.approx({"a": 0.5, "b": 0.0})


def _samples(vcorr):
    return [Sample(0.1 * k, 0, "line", 0.0, v, 0.0) for k, v in enumerate(vcorr)]


def test_convergence_is_measured_once_the_paths_are_captured():
    # Spread 2 s while a vehicle is still capturing its path (dips to 0.1 s there: not convergence), then
    # 0.2 s after capture at t = 0.3 s, then up to 0.4 s, then everybody finished.
    spreads = [2.0, 0.1, 1.5, 0.2, 0.4, 0.3, 0.0]
    captured = [False, False, False, True, True, True, True]
    following = [True] * 6 + [False]
    frames = [
        FrameTruth(0.1 * k, s, f, c)
        for k, (s, f, c) in enumerate(zip(spreads, following, captured, strict=True))
    ]
    t = coordination_truth(frames, {"a": _samples([0.3, 0.3, 0.3, 0.02, -0.01, 0.0, 0.0])}, {"a": 0.5})
    assert t["converged_threshold_s"] == CONVERGED_S
    assert t["time_to_capture_s"] == pytest.approx(0.3) and t["time_to_converge_s"] == pytest.approx(0.3)
    assert t["spread_after_convergence_max_s"] == pytest.approx(0.4)
    assert t["spread_after_convergence_rms_s"] == pytest.approx(math.sqrt((0.04 + 0.16 + 0.09) / 3))
    assert t["max_abs_v_corr_after_convergence_mps"] == pytest.approx(0.02)
    assert t["max_abs_v_corr_after_convergence_pct"] == pytest.approx(4.0)
    never = coordination_truth([FrameTruth(0.0, 1.0, True, True)], {"a": _samples([0.1])}, {"a": 0.5})
    assert never["time_to_converge_s"] is None and never["spread_after_convergence_max_s"] is None


def test_completion_over_every_segment_names_who_did_not_finish():
    table = completion_table(
        {"a": [10.0, 20.0, 30.0], "b": [10.5, 21.0], "c": [9.0]},
        {"a": 3, "b": 3, "c": 2},
        ["line", "arc", "line"],
    )
    assert [row["spread_s"] for row in table] == pytest.approx([1.5, 1.0, 0.0])
    assert table[1]["not_finished"] == ["c"] and table[2]["not_finished"] == ["b"]  # c has no segment 2
    assert table[0]["kind"] == "line" and table[1]["kind"] == "arc"


def test_summary_json_is_strict():
    value = strict_json({"x": math.nan, "y": [1.0, math.inf, {"z": -math.inf}], "n": 3})
    assert value == {"x": None, "y": [1.0, None, {"z": None}], "n": 3}
    json.dumps(value, allow_nan=False)  # raises on NaN / Infinity


def test_switch_transitions_keep_theta_on_schedule():
    """On the ASV's speed-loop model (bench/speed_step.py: first order 0.95 s + 0.6 s dead time, reference
    rate-limited at 1 m/s^2), the planned transition keeps theta within a few hundredths of a second of the
    schedule for ordinary steps and well under the step-one-lag-early rule's error for the steep ones."""
    asv = SpeedLoop(0.95, 0.6, 1.0, 1.0)
    for u_k, u_n, bound in ((0.25, 0.2, 0.03), (0.2, 0.25, 0.03), (0.25, 0.169, 0.03), (0.5, 0.09, 0.4)):
        t = plan(asv, u_k, u_n)
        naive = _peak_error(asv, u_k, u_n, Transition(1.55, 0.0, u_n))
        assert _peak_error(asv, u_k, u_n, t) <= min(bound, naive), (u_k, u_n)
    assert plan(asv, 0.3, 0.3) == Transition(0.0, 0.0, 0.3)

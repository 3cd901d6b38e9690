"""Truth metrics (groundstation.outputs.metrics): true eps and spread from the actual progress, the summary's
convergence figures, the completion table naming non-finishers, strict JSON; and the speed transitions
at segment boundaries (groundstation.coordination.transitions) on their model."""

from __future__ import annotations

import json
import math

import pytest

from groundstation.coordination.transitions import SpeedLoop, Transition, _peak_error, plan
from groundstation.outputs.metrics import (
    CONVERGED_HOLD_S,
    CONVERGED_S,
    FrameTruth,
    Sample,
    completion_table,
    coordination_truth,
    strict_json,
    true_progress,
)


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


def test_convergence_is_settling_once_the_paths_are_captured():
    # 0.1 s frames. The spread dips to 0.1 s while a vehicle is still capturing its path (frame 1: not
    # convergence), is 0.2 s at capture (frame 3) but passes through on its way to 0.6 s (not settled),
    # then stays <= 0.25 s for the hold (here 0.2 s) from frame 5: converged at 0.5 s. After that it
    # counts whatever it does (up to 0.4 s) until everybody has finished (frame 10).
    spreads = [2.0, 0.1, 1.5, 0.2, 0.6, 0.1, 0.2, 0.2, 0.3, 0.4, 0.0]
    captured = [False, False, False] + [True] * 8
    following = [True] * 10 + [False]
    frames = [
        FrameTruth(0.1 * k, s, f, c)
        for k, (s, f, c) in enumerate(zip(spreads, following, captured, strict=True))
    ]
    v_corr = [0.3, 0.3, 0.3, 0.02, 0.2, 0.02, -0.01, 0.0, 0.01, 0.0, 0.0]
    t = coordination_truth(frames, {"a": _samples(v_corr)}, {"a": 0.5}, hold_s=0.2)
    assert t["converged_threshold_s"] == CONVERGED_S and t["converged_hold_s"] == 0.2
    assert t["time_to_capture_s"] == pytest.approx(0.3) and t["time_to_converge_s"] == pytest.approx(0.5)
    assert t["spread_after_convergence_max_s"] == pytest.approx(0.4)
    assert t["spread_after_convergence_rms_s"] == pytest.approx(
        math.sqrt((0.01 + 0.04 * 2 + 0.09 + 0.16) / 5)
    )
    assert t["max_abs_v_corr_after_convergence_mps"] == pytest.approx(0.02)
    assert t["max_abs_v_corr_after_convergence_pct"] == pytest.approx(4.0)
    # Never settled: nothing measured after (None, not 0: the run failed the target).
    never = coordination_truth(frames[:5], {"a": _samples(v_corr[:5])}, {"a": 0.5}, hold_s=0.2)
    assert never["time_to_converge_s"] is None and never["spread_after_convergence_max_s"] is None
    assert CONVERGED_HOLD_S == 10.0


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

"""The paced clock's deadline statistics stay bounded over long runs, and the SITL's --stats file
is strict JSON (sitl/clock.py, sitl/runner.py)."""

from __future__ import annotations

import json
import math

from sitl.clock import LATE_PER_SIM_S_SPAN_S, DeadlineStats
from sitl.runner import _strict


def test_late_steps_per_second_are_kept_for_the_first_hour_only():
    d = DeadlineStats(threshold_s=0.01)
    for second in range(3 * LATE_PER_SIM_S_SPAN_S):  # three sim hours, a late step in every second
        d.record(1.0, second + 0.5)
    assert d.late_steps == 3 * LATE_PER_SIM_S_SPAN_S  # every late step is still counted
    assert len(d.late_per_sim_s) == LATE_PER_SIM_S_SPAN_S
    assert max(d.late_per_sim_s) == LATE_PER_SIM_S_SPAN_S - 1


def test_stats_are_strict_json():
    text = json.dumps(_strict({"a": math.nan, "b": [math.inf, 1.5], "c": {"d": -math.inf}}), allow_nan=False)
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": {"d": None}}

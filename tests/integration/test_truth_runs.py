"""The simulator's truth at the ground station (groundstation.vehicles.truth): SIM_STATE asked for when a
vehicle navigates on its EKF, recorded in truth.csv beside the estimate in timeseries.csv, and used by the
truth metrics.

Two short lockstep runs of one ASV and one quadcopter on straight lanes:

1. ``ideal`` with the truth asked for anyway: the estimate IS the SITL's true state there (AHRS_EKF_TYPE
   10), so truth.csv must reproduce timeseries.csv's position to SIM_STATE's resolution; this checks the
   conversion to the mission frame and that the SIM_STATE taken is the frame's own (one frame late would
   be 0.1 s x speed = 2.5 cm off at 0.25 m/s, and much more for the climbing quadcopter);
2. ``moderate`` (standard GNSS, EKF on): the estimate is measurably off the truth, the summary's
   cross-track figures are the truth's, and the truth is self-consistent (its velocity integrates to its
   position change) where the estimate is not held to that.
"""

from __future__ import annotations

import csv
import math

import pytest

import groundstation.run.bringup as bringup
from groundstation.mission.reader import parse_mission
from groundstation.run.mission_run import MissionRun
from groundstation.run.options import RunOptions
from groundstation.vehicles.truth import DEG7_M

DURATION_S = 30.0
SPEED_MPS = 0.25


def _mission(preset: str) -> dict:
    lane = lambda east: {"segments": [{"type": "line", "start": [0.0, east], "end": [60.0, east]}]}  # noqa: E731
    return {
        "schema": 1,
        "name": f"truth-{preset}",
        "duration_s": DURATION_S,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "vehicles": [
            {"id": "asv1", "class": "asv", "nominal_speed_mps": SPEED_MPS, "path": lane(0.0)},
            {"id": "quad1", "class": "quad", "nominal_speed_mps": SPEED_MPS, "altitude_m": 5.0,
             "path": lane(8.0)},
        ],
        "environment": {"preset": preset},
    }


def _run(preset: str, out) -> dict:
    opts = RunOptions(clock="lockstep", port_base=None, out_dir=out, quiet=True, record=False)
    return MissionRun(parse_mission(_mission(preset), source="test"), opts).run()


def _rows(path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_ideal_truth_matches_the_reported_true_state(tmp_path, monkeypatch):
    # Ask for the truth although the vehicles navigate on it: the two must then agree.
    monkeypatch.setattr(bringup, "wants_truth", lambda _defaults: True)
    _run("ideal", tmp_path)
    truth = {(r["t_s"], r["vehicle"]): r for r in _rows(tmp_path / "truth.csv")}
    series = _rows(tmp_path / "timeseries.csv")
    assert len(truth) == len(series) == 2 * (int(DURATION_S * 10) + 1)  # every frame of both vehicles
    # SIM_STATE's 1e-7 degree integers round each axis by at most half a step (0.56 cm north, 0.43 cm
    # east at 38.7 deg); LOCAL_POSITION_NED's float32 adds < 1e-5 m here; alt is float32 (< 1e-4 m).
    half_step_m = 0.5 * DEG7_M
    worst_n = worst_e = worst_d = 0.0
    for r in series:
        t = truth[(r["t_s"], r["vehicle"])]
        worst_n = max(worst_n, abs(float(r["north_m"]) - float(t["north_m"])))
        worst_e = max(worst_e, abs(float(r["east_m"]) - float(t["east_m"])))
        worst_d = max(worst_d, abs(float(r["down_m"]) - float(t["down_m"])))
        assert float(t["error_horizontal_m"]) < 1.5 * half_step_m
    assert worst_n <= half_step_m + 1e-4 and worst_e <= half_step_m * math.cos(math.radians(38.7)) + 1e-4
    assert worst_d <= 1e-3


@pytest.fixture(scope="module")
def moderate(tmp_path_factory):
    out = tmp_path_factory.mktemp("truth-moderate")
    return out, _run("moderate", out)


def test_moderate_estimate_differs_from_truth(moderate):
    out, summary = moderate
    truth = _rows(out / "truth.csv")
    assert {r["vehicle"] for r in truth} == {"asv1", "quad1"}
    for vid in ("asv1", "quad1"):
        errors = [float(r["error_horizontal_m"]) for r in truth if r["vehicle"] == vid]
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        # Standard GNSS (0.3 m white noise, a 2.1 m bias random walk): the EKF's position error is tens of
        # centimetres at least, 10x SIM_STATE's resolution, and no more than a few metres.
        assert 0.1 < rms < 6.0, (vid, rms)
        extra = summary["vehicles"][vid]["extra"]
        assert extra["rms_estimate_error_m"] == pytest.approx(rms, rel=1e-3)
        assert extra["truth_frames"] == len(errors)


def test_moderate_truth_metrics_use_the_truth(moderate):
    out, summary = moderate
    truth = _rows(out / "truth.csv")
    series = {(r["t_s"], r["vehicle"]): r for r in _rows(out / "timeseries.csv")}
    for vid in ("asv1", "quad1"):
        # The line frames of the run (the vehicle on its one segment, not yet at its end).
        rows = [r for r in truth if r["vehicle"] == vid and float(series[(r["t_s"], vid)]["gamma"]) < 1.0]
        true_rms = math.sqrt(sum(float(r["cross_track_m"]) ** 2 for r in rows) / len(rows))
        est_rms = math.sqrt(
            sum(float(series[(r["t_s"], vid)]["cross_track_m"]) ** 2 for r in rows) / len(rows)
        )
        v = summary["vehicles"][vid]
        # csv rounding to 1e-6 m only
        assert v["rms_cross_track_line_m"] == pytest.approx(true_rms, abs=1e-5)
        assert v["extra"]["rms_cross_track_estimate_line_m"] == pytest.approx(est_rms, abs=1e-5)


def test_moderate_truth_is_self_consistent(moderate):
    """The truth's velocity integrates (trapezoid, 0.1 s) to its position change within what the
    physics' accelerations allow between samples; the position the vehicle reports is not held to it."""
    out, _ = moderate
    truth = _rows(out / "truth.csv")
    for vid in ("asv1", "quad1"):
        rows = [r for r in truth if r["vehicle"] == vid]
        worst = 0.0
        for a, b in zip(rows, rows[1:], strict=False):
            dt = float(b["t_s"]) - float(a["t_s"])
            for p, v in (("north_m", "vn_mps"), ("east_m", "ve_mps")):
                predicted = 0.5 * (float(a[v]) + float(b[v])) * dt
                worst = max(worst, abs(float(b[p]) - float(a[p]) - predicted))
        # Trapezoid error |a'| dt^3 / 12 is < 1 mm for the jerks here; the 1e-7 degree quantisation of
        # both ends adds up to one step (1.1 cm).
        assert worst < DEG7_M + 0.005, (vid, worst)

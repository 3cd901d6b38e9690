"""Path-following acceptance through the full stack: SITL processes + ground-station runner in lockstep,
the shipped default guidance gains (the classes' profiles in groundstation.profiles, docs/path-following.md).

Report figures (RMS / max cross-track on the arc, 0.5 m/s): Table 10 quadcopter on a 3 m half circle
0.0460 / 0.116 m; Table 9 ASV on a 16 m half circle 0.1037 / 0.156 m. Budget: < 60 s for the module.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from groundstation.mission import load_mission, parse_mission
from groundstation.profiles import vehicle_profile
from groundstation.run.mission_run import MissionRun, RunOptions

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _arc_mission(name: str, vclass: str, diameter_m: float, duration_s: float) -> dict:
    vehicle = {
        "id": f"{vclass}1",
        "class": vclass,
        "params": vehicle_profile(vclass).params,
        "nominal_speed_mps": 0.5,
        # The report's "CW" arc from (0, 0) to (d, 0) (report X = north), as in missions/table9/table10.
        "path": {"segments": [{"type": "arc", "start": [0.0, 0.0], "end": [diameter_m, 0.0],
                               "direction": "ccw"}]},
    }
    if vehicle_profile(vclass).flies:
        vehicle["altitude_m"] = 10.0
    return {
        "schema": 1,
        "name": name,
        "duration_s": duration_s,
        "end_behaviour": "hold",
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "vehicles": [vehicle],
    }


def _fly(tmp_path: Path, doc: dict):
    mission = parse_mission(doc, source=f"<{doc['name']}>")
    run = MissionRun(mission, RunOptions(clock="lockstep", port_base=None, out_dir=tmp_path, quiet=True,
                                         record=False))
    summary = run.run()
    (vid,) = mission.ids
    samples = run.vehicles[vid].samples
    return summary["vehicles"][vid], samples


def _check_arc(metrics: dict, samples, diameter_m: float, rms_max_m: float, e_max_m: float) -> None:
    arc = [s for s in samples if s.segment_kind == "arc"]
    # The whole half circle was flown at about U_ref: pi d / 2 at 0.5 m/s, plus the start from rest.
    assert len(arc) * 0.1 >= 0.9 * math.pi * diameter_m / 2 / 0.5
    assert samples[-1].segment_kind == "end", "the vehicle did not reach the end of the arc"
    assert metrics["lost_at_s"] is None
    assert metrics["rms_cross_track_arc_m"] <= rms_max_m
    assert metrics["max_cross_track_arc_m"] <= e_max_m


@pytest.mark.timeout(120)
def test_quad_on_3m_arc_meets_table10(tmp_path: Path) -> None:
    # 4.7 m of arc at 0.5 m/s (9.4 s) + the speed ramp from hover; end hold after that.
    metrics, samples = _fly(tmp_path, _arc_mission("accept_quad_arc3", "quad", 3.0, 12.0))
    _check_arc(metrics, samples, 3.0, rms_max_m=0.046, e_max_m=0.116)


@pytest.mark.timeout(120)
def test_asv_on_16m_arc_meets_table9(tmp_path: Path) -> None:
    # 25.1 m of arc at 0.5 m/s (50 s) + the start from rest (speed filter 1.5 s).
    metrics, samples = _fly(tmp_path, _arc_mission("accept_asv_arc16", "asv", 16.0, 56.0))
    _check_arc(metrics, samples, 16.0, rms_max_m=0.104, e_max_m=0.156)


def test_table_missions_fly_the_default_gains() -> None:
    """The figures in docs/path-following.md are for these gains: the Table 9/10 and lawnmower missions
    must carry the defaults the acceptance runs above use."""
    for name, vclass in (("table9_asv_arcs", "asv"), ("asv_lawnmower", "asv"),
                         ("table10_quad_arcs", "quad"), ("quad_lawnmower", "quad")):
        spec = load_mission(MISSIONS / f"{name}.toml").guidance[vclass]
        profile = vehicle_profile(vclass)
        assert spec.law == profile.guidance_law and spec.gains == profile.guidance_gains, name

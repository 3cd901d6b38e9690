"""Guidance laws close the loop: a unicycle with first-order heading lag converges onto lines and arcs
from either side with every law, and the sign conventions agree with the path module."""

from __future__ import annotations

import math

import pytest

from groundstation.angles import wrap_pi
from groundstation.guidance import (
    Cole2018Gains,
    GuidanceError,
    IlosGains,
    LosGains,
    VehicleKinematics,
    make_guidance,
)
from groundstation.mission.builders import lawnmower
from groundstation.mission.path import Arc, Line, Path, PathTracker

DT_S = 0.1  # guidance at 10 Hz (the mission default)
SUBSTEPS = 10


def simulate(
    law, gains, path, start, yaw_rad, *, speed_mps=0.5, tau_s=1.0, t_end_s=150.0, current=(0.0, 0.0)
):
    """Unicycle: speed through the water/air ``speed_mps`` along the yaw, yaw' = (ref - yaw) / tau, plus a
    constant current. Returns [(t, cross-track error, segment)] and the tracker."""
    guidance = make_guidance(law, gains)
    tracker = PathTracker(path)
    north, east, yaw = start[0], start[1], yaw_rad
    h = DT_S / SUBSTEPS
    log = []
    steps = round(t_end_s / DT_S)
    for k in range(steps):
        st = tracker.update(north, east)
        out = guidance.update(st, VehicleKinematics(north, east, yaw, speed_mps), speed_mps, DT_S)
        log.append((k * DT_S, st.cross_track_error_m, st.segment_index))
        for _ in range(SUBSTEPS):
            yaw += h * wrap_pi(out.heading_ref_rad - yaw) / tau_s
            north += h * (out.speed_ref_mps * math.cos(yaw) + current[0])
            east += h * (out.speed_ref_mps * math.sin(yaw) + current[1])
    return log, tracker


LAWS = [
    # (law, gains, heading lag tau [s]); cole2018 with the report's ASV and quadcopter gains
    ("cole2018", Cole2018Gains(k_p_e=5.0, k_i_e=0.2), 1.0),
    ("cole2018", Cole2018Gains(k_p_e=10.0, k_i_e=1.0), 0.3),
    ("los", LosGains(lookahead_m=3.0, curvature_ff_time_s=1.0), 1.0),
    ("ilos", IlosGains(lookahead_m=3.0, kappa=0.5, curvature_ff_time_s=1.0), 1.0),
]


@pytest.mark.parametrize("law,gains,tau", LAWS)
@pytest.mark.parametrize("offset_m", [5.0, -5.0])
def test_converges_onto_a_line(law, gains, tau, offset_m):
    # A line heading north-east at 30 deg, vehicle starting 5 m off to either side, heading north.
    heading = math.radians(30.0)
    line = Line((0.0, 0.0), (400.0 * math.cos(heading), 400.0 * math.sin(heading)))
    start = (-offset_m * math.sin(heading), offset_m * math.cos(heading))  # +offset = starboard
    log, _ = simulate(law, gains, Path([line]), start, 0.0, tau_s=tau)
    assert log[0][1] == pytest.approx(offset_m)
    tail = [abs(e) for t, e, _ in log if t > 100.0]
    assert max(tail) < 0.01  # [m]; measured: 2e-5 (cole2018 ASV), 3e-3 (ilos), < 1e-7 (others)


@pytest.mark.parametrize("law,gains,tau", LAWS)
@pytest.mark.parametrize("offset_m", [2.0, -2.0])
def test_converges_onto_arcs_of_both_directions(law, gains, tau, offset_m):
    # Circles of 25 m diameter made of half arcs, both turning directions; 2 m outside or inside.
    for direction in (-1, 1):
        halves = [
            Arc.from_endpoints((0.0, 0.0), (25.0, 0.0), direction),
            Arc.from_endpoints((25.0, 0.0), (0.0, 0.0), direction),
        ]
        path = Path(halves * 3)
        log, tracker = simulate(
            law, gains, path, (-offset_m, 0.0), halves[0].start_heading_rad, tau_s=tau, t_end_s=300.0
        )
        tail = [abs(e) for t, e, _ in log if t > 150.0]
        assert max(tail) < 0.02  # [m]; measured <= 6.4e-3 (cole2018, ASV gains)
        assert [s for _t, _e, s in log][-1] == 3  # 300 s at 0.5 m/s = 3.8 half circles of 39.3 m


def test_curvature_feed_forward_reduces_arc_error():
    halves = [Arc.from_endpoints((0.0, 0.0), (25.0, 0.0), 1), Arc.from_endpoints((25.0, 0.0), (0.0, 0.0), 1)]
    path = Path(halves * 2)
    errors = {}
    for ff in (0.0, 1.0):
        log, _ = simulate(
            "los", LosGains(3.0, ff), path, (0.0, 0.0), halves[0].start_heading_rad, t_end_s=150
        )
        errors[ff] = max(abs(e) for t, e, _ in log if t > 60.0)
    # Without feed-forward LOS settles ~ Delta * tau * kappa * U = 3 * 1 * 0.08 * 0.5 = 0.12 m off the arc.
    assert errors[0.0] == pytest.approx(0.12, rel=0.15)
    assert errors[1.0] < errors[0.0] / 10


def test_los_offset_in_cross_current_and_integral_laws_remove_it():
    # 0.1 m/s current across a line, U = 0.5 m/s: LOS settles at Delta tan(asin(Vc/U)) = 0.612 m
    # (docs/reference/literature.md §4); ILOS and the report's integral law go to zero.
    line = Path([Line((0.0, 0.0), (400.0, 0.0))])
    expected = 3.0 * math.tan(math.asin(0.1 / 0.5))
    log, _ = simulate("los", LosGains(3.0, 0.0), line, (0.0, 0.0), 0.0, t_end_s=300.0, current=(0.0, 0.1))
    assert abs(log[-1][1]) == pytest.approx(expected, rel=0.01)
    for law, gains in [("ilos", IlosGains(3.0, 0.5, 0.0)), ("cole2018", Cole2018Gains(5.0, 0.2))]:
        log, _ = simulate(law, gains, line, (0.0, 0.0), 0.0, t_end_s=300.0, current=(0.0, 0.1))
        assert abs(log[-1][1]) < 0.01


@pytest.mark.parametrize("law", ["cole2018", "los", "ilos"])
def test_starboard_error_turns_to_port(law):
    g = make_guidance(law)
    track = lawnmower(25.0, 25.0, 1)[0].project(-1.0, 10.0)  # heading east, 1 m south = starboard
    assert track.cross_track_error_m == pytest.approx(1.0)
    out = g.update(_as_track(track), VehicleKinematics(-1.0, 10.0, math.pi / 2, 0.5), 0.5, DT_S)
    assert out.heading_ref_rad < math.pi / 2  # lower heading = toward north = back to the line
    assert out.speed_ref_mps == 0.5


def _as_track(proj):
    class T:
        segment_index = 0
        cross_track_error_m = proj.cross_track_error_m
        path_heading_rad = proj.path_heading_rad
        curvature_1pm = proj.curvature_1pm

    return T()


def test_cole2018_saturates_at_90_degrees_and_integral_is_bounded():
    g = make_guidance("cole2018", Cole2018Gains(k_p_e=5.0, k_i_e=0.2))
    far = _as_track(Line((0.0, 0.0), (10.0, 0.0)).project(0.0, 50.0))  # 50 m to starboard
    for _ in range(10000):
        out = g.update(far, VehicleKinematics(0.0, 50.0, 0.0, 0.5), 0.5, DT_S)
    assert out.heading_ref_rad == pytest.approx(-math.pi / 2)  # |psi_c| <= 1: asin(-1), straight at the line
    assert abs(g.integral) <= 0.5 / 0.2 + 1e-12  # K_Ie |int e| / U <= 1
    # Conditional integration: saturated the whole time, so it never grew.
    assert g.integral == 0.0
    # Negative speed references are clipped; a stopped vehicle does not divide by zero.
    out = g.update(far, VehicleKinematics(0.0, 50.0, 0.0, 0.0), -0.2, DT_S)
    assert out.speed_ref_mps == 0.0 and math.isfinite(out.heading_ref_rad)


def test_laws_by_name_and_bad_gains():
    assert make_guidance("los", {"lookahead_m": 4.0}).gains == LosGains(lookahead_m=4.0)
    with pytest.raises(GuidanceError, match="unknown; use one of cole2018, ilos, los"):
        make_guidance("pure_pursuit")
    with pytest.raises(GuidanceError, match=r"LosGains.lookahead_m = 0.0: must be a finite number > 0"):
        make_guidance("los", LosGains(lookahead_m=0.0))
    with pytest.raises(GuidanceError, match="unknown gain for law 'ilos'"):
        make_guidance("ilos", {"k_p_e": 1.0})
    with pytest.raises(GuidanceError, match="expected a finite number"):
        make_guidance("cole2018", {"k_p_e": "5"})


def test_eq63_divides_by_the_larger_of_the_reference_and_the_measured_speed():
    """Issue 10: a reference that drops below the vehicle's actual speed must not raise eq. 63's gain
    (psi_c = -K e / U): the law divides by max(U_ref, measured speed), so the commanded heading offset is
    that of the speed the vehicle really has."""
    g = make_guidance("cole2018", Cole2018Gains(k_p_e=0.5, k_i_e=0.0))
    track = PathTracker(Path([Line((0.0, 0.0), (100.0, 0.0))])).update(10.0, 0.2)  # 0.2 m to starboard
    fast = VehicleKinematics(10.0, 0.2, 0.0, 0.5)
    chattered = g.update(track, fast, 0.05, DT_S).heading_ref_rad  # reference dragged down to 0.05 m/s
    steady = g.update(track, fast, 0.5, DT_S).heading_ref_rad
    assert chattered == pytest.approx(steady, abs=1e-12)
    assert steady == pytest.approx(-math.asin(0.5 * 0.2 / 0.5))
    # A vehicle really slowing down is divided by its reference (the larger): the gain is K_Pe there.
    slow = VehicleKinematics(10.0, 0.2, 0.0, 0.02)
    assert g.update(track, slow, 0.2, DT_S).heading_ref_rad == pytest.approx(-math.asin(0.5 * 0.2 / 0.2))


def test_the_speed_reference_is_rate_limited_both_ways():
    from groundstation.coordination import Coordinator, make_coordination_law
    from groundstation.profiles import vehicle_profile
    from groundstation.run.agent import Observation, VehicleAgent

    profile = vehicle_profile("quad")  # 0.5 m/s^2 both ways
    path = Path([Line((0.0, 0.0), (0.0, 100.0))])
    law = make_coordination_law("none")
    agent = VehicleAgent("q", profile, path, make_guidance("los", None), Coordinator("q", law, 1.0), 1.0)
    refs = []
    for k in range(40):
        agent.observe(Observation(0.1 * k, 0.0, 1.0 + 0.1 * k, -10.0, 0.0, 1.0, 0.0))
        if k == 20:
            agent.nominal_speed_mps = 0.2  # a sudden drop of the reference, as a chattering v_corr makes
        refs.append(agent.command([], 0.1).speed_ref_mps)
    steps = [b - a for a, b in zip(refs, refs[1:], strict=False)]
    assert max(abs(d) for d in steps) <= 0.5 * 0.1 + 1e-12  # never more than ramp x period
    assert min(steps) == pytest.approx(-0.05) and refs[-1] == pytest.approx(0.2)

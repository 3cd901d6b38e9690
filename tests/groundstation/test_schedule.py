"""The fleet's schedule and the progress theta on it (groundstation.coordination.schedule), the gamma rate of
the segment a state is sent for, and the agent's progress across a segment switch."""

from __future__ import annotations

import math

import pytest

from groundstation.coordination import Coordinator, make_coordination_law
from groundstation.coordination.schedule import Schedule
from groundstation.guidance import make_guidance
from groundstation.mission.path import Arc, Line, Path
from groundstation.profiles import vehicle_profile
from groundstation.run.agent import Observation, VehicleAgent


def test_aligned_schedule_shares_segment_durations_and_scales_speeds_with_length():
    # Two lanes: a common 20 m line, then an arc of 39.3 m (inner) or 58.1 m (outer), both at most 0.25 m/s.
    s = Schedule({"in": [20.0, 39.3], "out": [20.0, 58.1]}, {"in": [0.25, 0.25], "out": [0.25, 0.25]})
    assert s.aligned
    assert s["in"].durations_s == pytest.approx((80.0, 58.1 / 0.25))  # T_k = max_i L_ik / u_ik,max
    assert s["in"].durations_s == s["out"].durations_s
    # u_ik = L_ik / T_k: proportional to the lane's length, nobody above its nominal speed.
    assert s["out"].speeds_mps == pytest.approx((0.25, 0.25))
    assert s["in"].speeds_mps == pytest.approx((0.25, 0.25 * 39.3 / 58.1))
    assert s.total_s == pytest.approx(80.0 + 232.4)


def test_per_segment_speeds_and_the_whole_path_fallback():
    # A per-segment speed caps that segment: the slower vehicle sets T_1 = 30 / 0.1 = 300 s.
    s = Schedule({"a": [10.0, 30.0], "b": [10.0, 30.0]}, {"a": [0.5, 0.1], "b": [0.5, 0.5]})
    assert s["b"].durations_s == pytest.approx((20.0, 300.0)) and s["b"].speeds_mps[1] == pytest.approx(0.1)
    # Paths of different segment counts: one timetable over the whole path, T = max_i T_i, each vehicle's
    # own durations stretched by T / T_i.
    w = Schedule({"a": [10.0, 10.0], "b": [30.0]}, {"a": [0.5, 0.5], "b": [0.5]})
    assert not w.aligned
    assert w["a"].total_s == pytest.approx(60.0) and w["b"].total_s == pytest.approx(60.0)
    assert w["a"].speeds_mps == pytest.approx((1.0 / 3.0, 1.0 / 3.0)) and w["b"].speeds_mps == pytest.approx(
        (0.5,)
    )


def test_theta_is_continuous_across_switches_unclamped_before_the_start_clamped_at_the_end():
    t = Schedule({"a": [10.0, 20.0]}, {"a": [0.5, 0.5]})["a"]
    assert t.theta(0, 1.0, False) == pytest.approx(t.theta(1, 0.0, False)) == pytest.approx(20.0)
    # 8 m behind a 10 m first segment at 0.5 m/s: 16 s behind the schedule's start, not at theta = 0.
    assert t.theta(0, -0.8, False) == pytest.approx(-16.0)
    assert t.theta(1, 1.3, False) == pytest.approx(60.0)  # past the end of the last segment: clamped
    assert t.theta(1, 0.4, True) == pytest.approx(60.0)
    assert t.segment_at(-5.0) == 0 and t.segment_at(25.0) == 1 and t.segment_at(99.0) == 1
    assert t.theta_rate(1, 0.025) == pytest.approx(1.0)  # on schedule: 1 s/s


def test_arc_gamma_rate_is_the_angular_rate_at_the_vehicle_s_radius():
    arc = Arc.from_endpoints((0.0, 0.0), (20.0, 0.0), -1)  # half circle, R = 10 m
    for offset in (-1.0, 0.0, 1.5):
        p = arc.point_at(0.3)
        c = arc.centre
        r = math.hypot(p[0] - c[0], p[1] - c[1])
        q = (c[0] + (p[0] - c[0]) * (r + offset) / r, c[1] + (p[1] - c[1]) * (r + offset) / r)
        proj = arc.project(*q)
        h = proj.path_heading_rad
        vn, ve = 0.5 * math.cos(h), 0.5 * math.sin(h)
        dt = 1e-3
        fd = (arc.project(q[0] + vn * dt, q[1] + ve * dt).gamma - proj.gamma) / dt
        # Finite difference of the projection, to 1e-5 (its truncation error at dt = 1 ms).
        assert arc.gamma_rate(h, proj.cross_track_error_m, vn, ve) == pytest.approx(fd, rel=1e-5)
    line = Line((0.0, 0.0), (0.0, 10.0))
    assert line.gamma_rate(line.heading_rad, 0.3, 0.0, 0.5) == pytest.approx(0.05)


def test_the_state_sent_on_a_switch_frame_carries_the_new_segment_s_rate():
    """The issue's switch-frame bug: the old agent sent the previous segment's gamma rate on the frame of
    a switch. Now the rate is the new segment's, from the along-track speed, and theta is continuous."""
    path = Path([Line((0.0, 0.0), (0.0, 10.0)), Line((0.0, 10.0), (0.0, 50.0))])
    profile = vehicle_profile("quad")
    law = make_coordination_law("none")
    agent = VehicleAgent("q", profile, path, make_guidance("los", None), Coordinator("q", law, 0.5), 0.5)
    thetas = []
    for k in range(30):
        east = 9.0 + 0.05 * k  # 0.5 m/s east: the switch at 10 m, frame 20
        agent.observe(Observation(0.1 * k, 0.0, east, -10.0, 0.0, 0.5, 0.0))
        s = agent.neighbour_state()
        thetas.append(s.theta_s)
        assert s.gamma_rate == pytest.approx(0.5 / path[s.segment].length_m)
        assert s.theta_rate == pytest.approx(1.0)
    assert agent.track.segment_index == 1
    steps = [b - a for a, b in zip(thetas, thetas[1:], strict=False)]
    assert max(steps) == pytest.approx(0.1, abs=1e-9) and min(steps) == pytest.approx(0.1, abs=1e-9)

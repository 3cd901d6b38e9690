"""Overtaking on a shared lane (groundstation.safety.passing, groundstation.guidance.offset; docs/safety.md
S9): which neighbours start a pass, the lane's clearance against the barrier it must keep slack, the
offset's rate, and a kinematic pass (both vehicles as points, the overtaker on its offset lane exactly)
over random geometries, asserted on the true distance and on the filter's own constraints.

Tolerances: the constraint slack is the solver's TOL_MPS (1e-6); the kinematic pass steps at 0.1 s,
the guidance period, so the distances it measures are those of the frames the agents see."""

from __future__ import annotations

import math
import random

import pytest

from groundstation.guidance.offset import LaneOffset, offset_track
from groundstation.mission.path import TrackState
from groundstation.profiles import vehicle_profile
from groundstation.safety.filter import TOL_MPS, Limits, Neighbour, constraints
from groundstation.safety.pairs import pair_rule
from groundstation.safety.passing import Passing, clearance_m, distance_m, filter_reach_m
from groundstation.safety.settings import SafetySettings

SETTINGS = SafetySettings()
SHARE_ALPHA = SETTINGS.share * SETTINGS.alpha_1ps


def _passing(cls: str) -> Passing:
    return Passing(
        Limits.of(vehicle_profile(cls)), SETTINGS.pass_margin_m, SETTINGS.pass_angle_deg, SHARE_ALPHA
    )


def _nb(n, e, vn, ve, cls="asv", vid="b"):
    p = vehicle_profile(cls)
    return Neighbour(
        vid,
        n,
        e,
        -8.0 if cls == "quad" else 0.0,
        vn,
        ve,
        0.0,
        pair_rule(cls, cls),
        p.max_accel_mps2,
        p.max_speed_mps,
    )


def _request(passing: Passing, heading: float, own, nb: Neighbour, u: float, offset: float = 0.0):
    down = -8.0 if nb.rule.three_d else 0.0
    return passing.request((own[0], own[1], down), 0.0, heading, u, u, offset, [nb])


def _along(heading: float, s: float, across: float = 0.0) -> tuple[float, float]:
    return (
        s * math.cos(heading) - across * math.sin(heading),
        s * math.sin(heading) + across * math.cos(heading),
    )


@pytest.mark.parametrize("seed", range(20))
def test_a_slower_vehicle_ahead_on_the_lane_starts_a_pass_others_do_not(seed):
    rng = random.Random(seed)
    cls = rng.choice(["asv", "quad"])
    heading = rng.uniform(-math.pi, math.pi)
    u = rng.uniform(0.5, 1.0)
    v_ahead = rng.uniform(0.0, 0.6) * u
    rule = pair_rule(cls, cls)
    dist = distance_m(rule.min_separation_m, u - v_ahead, 0.0, Limits.of(vehicle_profile(cls)))
    s = rng.uniform(dist + 0.1, filter_reach_m(dist, u, SHARE_ALPHA))
    p = _along(heading, s)
    go = (v_ahead * math.cos(heading), v_ahead * math.sin(heading))
    target, rate = _request(_passing(cls), heading, (0.0, 0.0), _nb(*p, *go, cls=cls), u)
    o_c = clearance_m(dist, u, SHARE_ALPHA, SETTINGS.pass_margin_m)
    assert target == pytest.approx(o_c)  # to starboard, by the clearance
    assert rate == pytest.approx(u * math.sin(math.radians(SETTINGS.pass_angle_deg)))
    # Not a pass: coming the other way (head-on), crossing, faster than the vehicle, abeam, off the lane.
    back = (-0.5 * math.cos(heading), -0.5 * math.sin(heading))
    across = (u * math.cos(heading + 1.2), u * math.sin(heading + 1.2))
    faster = (1.2 * u * math.cos(heading), 1.2 * u * math.sin(heading))
    for q, v in [
        (p, back),
        (p, across),
        (p, faster),
        (_along(heading, 0.5 * dist), go),
        (_along(heading, s, dist + 0.2), go),
    ]:
        assert _request(_passing(cls), heading, (0.0, 0.0), _nb(*q, *v, cls=cls), u)[0] == 0.0, (q, v)


def test_a_neighbour_already_to_starboard_is_passed_to_port():
    target, _ = _request(_passing("asv"), 0.0, (0.0, 0.0), _nb(6.0, 0.8, 0.1, 0.0), 0.6)
    assert target < 0.0


@pytest.mark.parametrize("seed", range(20))
def test_on_the_clearance_lane_the_barrier_never_binds(seed):
    """(S9a): o_c makes the own constraint (S3) slack at every gap, behind, abeam and ahead."""
    rng = random.Random(seed)
    cls = rng.choice(["asv", "quad"])
    limits = Limits.of(vehicle_profile(cls))
    u, v_j = rng.uniform(0.4, 1.0), rng.uniform(0.0, 0.4)
    rule = pair_rule(cls, cls)
    o_c = clearance_m(distance_m(rule.min_separation_m, u - v_j, 0.0, limits), u, SHARE_ALPHA, 0.0)
    for s in [x * 0.25 for x in range(-80, 81)]:
        nb = _nb(s, -o_c, v_j, 0.0, cls=cls)  # the neighbour o_c to port, s ahead (own going north)
        down = -8.0 if cls == "quad" else 0.0
        for c in constraints((0.0, 0.0, down), (u, 0.0), 0.0, [nb], limits, SETTINGS):
            assert c.a_n * u - c.b >= -TOL_MPS, (s, c)


@pytest.mark.parametrize("seed", range(10))
def test_a_kinematic_pass_keeps_the_distance_and_returns_to_the_lane(seed):
    """Both vehicles as points on one lane, the one behind faster and on its offset lane exactly (the
    LaneOffset's output), starting beyond the pass's reach: the offset is in place before the gap
    closes to the pair's distance, so the true distance never falls below it; the pass ends with the
    one passed behind, and the offset returns to 0."""
    rng = random.Random(seed)
    cls = rng.choice(["asv", "quad"])
    u = rng.uniform(0.5, 1.0)
    v_j = rng.uniform(0.2, 0.7) * u
    passing, lane = _passing(cls), LaneOffset()
    rule = pair_rule(cls, cls)
    dist = distance_m(rule.min_separation_m, u - v_j, 0.0, passing.limits)
    o_c = clearance_m(dist, u, SHARE_ALPHA, SETTINGS.pass_margin_m)
    w = u * passing.sin_angle
    gap = filter_reach_m(dist, u, SHARE_ALPHA) + (u - v_j) * o_c / w + rng.uniform(0.5, 3.0)  # (S9b)
    dt = 0.1
    own_s, nb_s = 0.0, gap
    closest = math.inf
    passed = False
    for _ in range(int(3 * gap / ((u - v_j) * dt)) + 600):
        nb = _nb(nb_s, 0.0, v_j, 0.0, cls=cls)
        target, rate = passing.request(
            (own_s, lane.offset_m, nb.down_m), lane.offset_m, 0.0, u, u, lane.offset_m, [nb]
        )
        lane.step(target, rate, dt)
        closest = min(closest, math.hypot(nb_s - own_s, lane.offset_m))
        passed = passed or own_s > nb_s + rule.min_separation_m + SETTINGS.pass_margin_m
        own_s += u * dt
        nb_s += v_j * dt
    assert passed and lane.offset_m == 0.0 and not passing.passes
    assert closest >= dist, (closest, dist)


def test_offset_track_moves_the_lane_and_the_offset_is_rate_limited():
    t = TrackState(0, 0.3, 0.3, 1.0, 0.0, 0.0, 0.0, 0.0, False, False)
    assert offset_track(t, 0.0) is t
    assert offset_track(t, 3.0).cross_track_error_m == pytest.approx(-2.0)  # 2 m to port of the lane
    lane = LaneOffset()
    for _ in range(10):
        lane.step(3.0, 0.2, 0.1)
    assert lane.offset_m == pytest.approx(0.2)
    for _ in range(100):
        lane.step(0.0, 0.2, 0.1)
    assert lane.offset_m == 0.0


def test_pass_keys_are_validated():
    from groundstation.mission import MissionError, parse_mission
    from tests.generators.conflicts import conflict

    m = conflict("overtaking", "asv", 1, safety={"pass_angle_deg": 0.0, "pass_margin_m": 2.0})
    s = parse_mission(m, source="m.toml").safety
    assert (s.pass_angle_deg, s.pass_margin_m) == (0.0, 2.0)
    with pytest.raises(MissionError) as info:
        parse_mission(conflict("overtaking", "asv", 1, safety={"pass_angle_deg": 75.0}), source="m.toml")
    assert "safety.pass_angle_deg" in str(info.value) and "75" in str(info.value)


def test_a_pass_ends_when_the_one_passed_leaves_the_lane():
    """A vehicle stopped ahead on the lane starts a pass; once it heads off the lane (more than 30 deg
    off the path: a vehicle started on another's lane going to its own) the pass ends, so the one
    behind does not follow it there."""
    passing = _passing("asv")
    assert _request(passing, 0.0, (0.0, 0.0), _nb(3.5, 0.0, 0.0, 0.0), 0.5)[0] > 0.0
    leaving = _nb(3.6, 0.2, 0.2, 0.3)  # 56 deg to starboard of the path
    assert _request(passing, 0.0, (0.0, 0.0), leaving, 0.5)[0] == 0.0 and not passing.passes

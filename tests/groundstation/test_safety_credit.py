"""The safety filter's use of what neighbours report (docs/safety.md): the credit for a neighbour's motion
that opens the pair (S3c), the navigation margin from the vehicles' position uncertainty (S4g), and the
mission's plan checked against both before anything moves (groundstation.safety.plan).

The closed-loop checks fly generated encounters of two or three agents in a point-mass model of the
vehicles the filter itself assumes (velocity lag T of the class, acceleration limited to its a_max,
neighbours' states one guidance period old), every agent running its own filter: the TRUE distance must
stay at or above the pair's minimum less 0.05 m (a vehicle at the class's top closing speed moves ~0.05 m
between two of the filter's looks at 10 Hz once its constraint is active: the discretisation's share)."""

from __future__ import annotations

import math
import random

import pytest

from groundstation.coordination.state import CoordState, CoordStateError, decode, encode
from groundstation.mission import MissionError, parse_mission
from groundstation.profiles import vehicle_profile
from groundstation.safety.filter import Neighbour, SafetyFilter, constraints
from groundstation.safety.pairs import pair_rule
from groundstation.safety.plan import planned_pairs
from groundstation.safety.settings import SafetySettings
from groundstation.safety.spacing import spread
from tests.generators.missions import generate

DT_S = 0.1
TOL_M = 0.05


def _nb(vid, n, e, vn, ve, *, age=0.0, cls="quad", own="quad", down=-5.0, sigma_v=None, margin=0.0):
    p = vehicle_profile(cls)
    return Neighbour(
        vid,
        n,
        e,
        down,
        vn,
        ve,
        age,
        pair_rule(own, cls),
        p.max_accel_mps2,
        p.max_speed_mps,
        None,
        sigma_v,
        margin,
    )


# ------------------------------------------------------------------------------------- S3c, static
@pytest.mark.parametrize("seed", range(12))
def test_a_follower_is_not_held_back_by_a_neighbour_moving_away(seed):
    """A quad behind another on a random bearing, both at the same velocity: the pair does not close, so
    the follower's own command passes untouched; with the neighbour standing still (same geometry) the
    same command closes the pair and the filter acts. Generated: gap 1.5-3 m beyond the minimum, speed
    0.3-1.5 m/s, the follower's command along the line to the other within +-40 deg."""
    rng = random.Random(seed)
    rule = pair_rule("quad", "quad")
    gap = rule.min_separation_m + rng.uniform(0.2, 1.0)
    bearing = rng.uniform(-math.pi, math.pi)
    speed = rng.uniform(0.3, 1.5)
    heading = bearing + math.radians(rng.uniform(-40.0, 40.0))
    v = (speed * math.cos(heading), speed * math.sin(heading))
    other = (gap * math.cos(bearing), gap * math.sin(bearing))
    f = SafetyFilter("q1", {"q1": "quad", "q2": "quad"})
    moving = f.filter((0.0, 0.0, -5.0), v, 0.0, v, 0.0, [_nb("q2", *other, *v)])
    assert not moving.active, moving
    f2 = SafetyFilter("q1", {"q1": "quad", "q2": "quad"})
    still = f2.filter((0.0, 0.0, -5.0), v, 0.0, v, 0.0, [_nb("q2", *other, 0.0, 0.0)])
    assert still.active and still.deviation_mps > 0.01, still


def test_credit_is_only_for_motion_that_opens_the_pair_and_shrinks_with_age():
    s = SafetySettings()
    lim = SafetyFilter("q1", {"q1": "quad", "q2": "quad"}).limits
    own = (0.0, 0.0, -5.0)

    def b(vn, age=0.0, sigma_v=None):
        (c,) = constraints(
            own, (0.0, 0.0), 0.0, [_nb("q2", 2.0, 0.0, vn, 0.0, age=age, sigma_v=sigma_v)], lim, s
        )
        return c.b

    still = b(0.0)
    # Coming at us: no credit (its own filter takes its share), only the closing pair's larger distance.
    assert b(-0.5) > still
    assert b(0.5) < still  # moving away: the follower may close by what it opens
    # Credit 2 d (v_away - sigma_v): gone once the velocity's uncertainty reaches the speed away.
    assert b(0.5, sigma_v=0.5) == pytest.approx(still)
    assert b(0.5, age=0.2) > b(0.5, age=0.0)  # a_max x age of doubt in its velocity


def _simulate(seed: int, n_agents: int, *, brake: bool) -> tuple[float, float]:
    """Point-mass quads with the filter's model (lag T, |a| <= a_max), each agent flying at its goal at
    its nominal speed through the others and filtering on one-period-old states; with ``brake`` the one
    ahead stops dead (nominal 0) at a random time. Returns (smallest true distance, the minimum)."""
    rng = random.Random(seed)
    prof = vehicle_profile("quad")
    ids = [f"q{i}" for i in range(n_agents)]
    classes = {v: "quad" for v in ids}
    filters = {v: SafetyFilter(v, classes, dt_s=DT_S) for v in ids}
    rule = pair_rule("quad", "quad")
    lag, a_max = prof.speed_lag_s, prof.max_accel_mps2
    pos, vel, goal, speed = {}, {}, {}, {}
    centre_bearing = rng.uniform(-math.pi, math.pi)
    for i, v in enumerate(ids):
        if brake and i == 1:  # ahead of q0 on its line, going the same way more slowly
            b = centre_bearing
            pos[v] = [pos["q0"][0] + 4.0 * math.cos(b), pos["q0"][1] + 4.0 * math.sin(b)]
            goal[v] = (pos[v][0] + 30.0 * math.cos(b), pos[v][1] + 30.0 * math.sin(b))
            speed[v] = rng.uniform(0.3, 0.8)
        else:
            b = centre_bearing + (math.pi if i == 0 else rng.uniform(-math.pi, math.pi))
            r = rng.uniform(6.0, 10.0)
            pos[v] = [r * math.cos(b), r * math.sin(b)]
            goal[v] = (-pos[v][0] + rng.uniform(-1, 1), -pos[v][1] + rng.uniform(-1, 1))
            if brake and i == 0:
                goal[v] = (
                    pos[v][0] + 40.0 * math.cos(centre_bearing),
                    pos[v][1] + 40.0 * math.sin(centre_bearing),
                )
            speed[v] = rng.uniform(0.5, 1.5)
        vel[v] = [0.0, 0.0]
    starts = list(pos.values())
    if any(
        math.dist(p, q) < rule.min_separation_m + 1.0 for i, p in enumerate(starts) for q in starts[i + 1 :]
    ):
        return _simulate(seed + 1000, n_agents, brake=brake)  # started inside a minimum: draw again
    brake_at = rng.uniform(3.0, 10.0)
    states: dict[str, CoordState] = {}
    worst = math.inf
    for k in range(int(40.0 / DT_S)):
        t = k * DT_S
        new_states = {
            v: CoordState(
                v,
                0,
                0.0,
                0.0,
                t,
                k,
                north_m=pos[v][0],
                east_m=pos[v][1],
                vn_mps=vel[v][0],
                ve_mps=vel[v][1],
                down_m=-5.0,
            )
            for v in ids
        }
        cmds = {}
        for v in ids:
            dn, de = goal[v][0] - pos[v][0], goal[v][1] - pos[v][1]
            dist = math.hypot(dn, de)
            u = speed[v] if dist > 0.5 else 0.0
            if brake and v == "q1" and t >= brake_at:
                u = 0.0
            nominal = (u * dn / dist, u * de / dist) if dist > 1e-9 else (0.0, 0.0)
            f = filters[v]
            nbs = f.neighbours([s for w, s in states.items() if w != v], t, (pos[v][0], pos[v][1], -5.0))
            res = f.filter((pos[v][0], pos[v][1], -5.0), tuple(vel[v]), 0.0, nominal, 0.0, nbs, DT_S)
            cmds[v] = (res.vn_mps, res.ve_mps)
        states = new_states  # what the others hear next period (one period old)
        for _ in range(10):  # 100 Hz physics
            for v in ids:
                an = (cmds[v][0] - vel[v][0]) / lag
                ae = (cmds[v][1] - vel[v][1]) / lag
                a = math.hypot(an, ae)
                if a > a_max:
                    an, ae = an * a_max / a, ae * a_max / a
                vel[v][0] += an * DT_S / 10
                vel[v][1] += ae * DT_S / 10
                pos[v][0] += vel[v][0] * DT_S / 10
                pos[v][1] += vel[v][1] * DT_S / 10
            for i, a_ in enumerate(ids):
                for b_ in ids[i + 1 :]:
                    worst = min(worst, math.dist(pos[a_], pos[b_]))
    return worst, rule.min_separation_m


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("n_agents", [2, 3])
def test_generated_encounters_keep_the_true_minimum(seed, n_agents):
    worst, minimum = _simulate(seed, n_agents, brake=False)
    assert worst >= minimum - TOL_M, (worst, minimum)


@pytest.mark.parametrize("seed", range(10))
def test_a_neighbour_that_stops_dead_ahead_is_not_hit(seed):
    """The case the credit could get wrong: the one ahead moves away (credited), then stops at once."""
    worst, minimum = _simulate(seed, 2, brake=True)
    assert worst >= minimum - TOL_M, (worst, minimum)


# ------------------------------------------------------------------------------------------- S4g
def test_the_wire_carries_the_position_uncertainty():
    s = CoordState("a", 0, 0.1, 0.0, 1.0, 3, north_m=1.0, east_m=2.0, nav_std_m=2.5)
    assert decode(encode(s)).nav_std_m == 2.5
    assert decode(encode(CoordState("a", 0, 0.1, 0.0, 1.0, 3))).nav_std_m is None
    with pytest.raises(CoordStateError, match="nav_std_m"):
        CoordState("a", 0, 0.1, 0.0, 1.0, 3, nav_std_m=-1.0)


def test_the_navigation_margin_keeps_estimates_apart_by_k_sigmas():
    classes = {"q1": "quad", "q2": "quad"}
    f = SafetyFilter("q1", classes)
    state = CoordState(
        "q2", 0, 0.0, 0.0, 0.0, 0, north_m=3.0, east_m=0.0, vn_mps=0.0, ve_mps=0.0, down_m=-5.0, nav_std_m=1.0
    )
    (nb,) = f.neighbours([state], 0.0, (0.0, 0.0, -5.0), 1.0)
    assert nb.nav_margin_m == pytest.approx(2.0 * math.sqrt(2.0))  # k = 2, sqrt(1 + 1)
    closing = f.filter((0.0, 0.0, -5.0), (0.0, 0.0), 0.0, (0.3, 0.0), 0.0, [nb])
    # 3 m apart, inside 1.21 + 2.83 m: the estimates must keep the margin too, so it is pushed apart.
    assert closing.active and closing.vn_mps < 0.0
    assert SafetyFilter("q1", classes, SafetySettings(nav_error_sigmas=0.0)).filter(
        (0.0, 0.0, -5.0), (0.0, 0.0), 0.0, (0.3, 0.0), 0.0, [_nb("q2", 3.0, 0.0, 0.0, 0.0)]
    ).vn_mps == pytest.approx(0.3)  # without the margin 3 m leaves room: the command passes
    inside = SafetyFilter("q1", classes).filter(
        (0.0, 0.0, -5.0), (0.0, 0.0), 0.0, (0.0, 0.0), 0.0, [_nb("q2", 1.0, 0.0, 0.0, 0.0, margin=2.83)]
    )
    assert inside.vn_mps < -0.01  # inside the minimum itself: pushed out (at the S8 ramp, 0.05 m/s a period)
    (exact,) = f.neighbours([state], 0.0, (0.0, 0.0, -5.0), None)
    assert exact.nav_margin_m == pytest.approx(2.0)  # only the neighbour's own uncertainty
    none = SafetyFilter("q1", classes, SafetySettings(nav_error_sigmas=0.0))
    (nb0,) = none.neighbours([state], 0.0, (0.0, 0.0, -5.0), 1.0)
    assert nb0.nav_margin_m == 0.0


def test_nav_error_sigmas_is_validated():
    data = generate(3)
    data["safety"] = {"nav_error_sigmas": -1.0}
    with pytest.raises(MissionError, match="nav_error_sigmas"):
        parse_mission(data)


# ------------------------------------------------------------------------------------------- plan
def _lanes(spacing_m: float, preset: str, cls: str = "asv") -> dict:
    vehicles = []
    for i in range(2):
        east = i * spacing_m
        v = {
            "id": f"v{i + 1}",
            "class": cls,
            "nominal_speed_mps": 0.5,
            "start": {"north_m": -1.0, "east_m": east, "yaw_deg": 0.0},
            "path": {"segments": [{"type": "line", "start": [0.0, east], "end": [30.0, east]}]},
        }
        if cls == "quad":
            v["altitude_m"] = 5.0
        vehicles.append(v)
    return {
        "schema": 1,
        "name": "lanes",
        "duration_s": 90.0,
        "home": {"lat_deg": 38.7, "lon_deg": -9.2},
        "environment": {"preset": preset},
        "vehicles": vehicles,
    }


@pytest.mark.parametrize("cls", ["asv", "quad"])
def test_the_plan_warns_when_gnss_error_needs_more_room_than_the_lanes_give(cls):
    rule = pair_rule(cls, cls)
    tight = parse_mission(_lanes(rule.min_separation_m + 1.0, "moderate", cls))
    (p,) = planned_pairs(tight)
    assert (p.a, p.b) == ("v1", "v2") and p.planned_m == pytest.approx(rule.min_separation_m + 1.0)
    assert p.nav_margin_m > 1.0  # two standard receivers: k x sqrt(2) x h_acc
    text = p.text()
    for needle in ("v1", "v2", f"{p.required_m:.2f} m", "RTK"):
        assert needle in text, text
    # Exact navigation (ideal) or lanes wide enough: nothing to say.
    assert planned_pairs(parse_mission(_lanes(rule.min_separation_m + 1.0, "ideal", cls))) == []
    assert planned_pairs(parse_mission(_lanes(p.required_m + 0.5, "moderate", cls))) == []


def test_the_plan_names_paths_timed_to_meet():
    data = _lanes(0.0, "ideal")
    data["vehicles"][1]["path"]["segments"] = [{"type": "line", "start": [15.0, -15.0], "end": [15.0, 15.0]}]
    data["vehicles"][1]["start"] = {"north_m": 15.0, "east_m": -16.0, "yaw_deg": 90.0}
    (p,) = planned_pairs(parse_mission(data))
    assert p.planned_m < 0.5 and "inside their" in p.text()
    data["safety"] = {"enabled": False}
    assert planned_pairs(parse_mission(data)) == []


# ------------------------------------------------------------------------------------------- S11
@pytest.mark.parametrize("seed", range(20))
def test_spread_is_the_least_squares_spacing(seed):
    """(S11) against scipy's SLSQP on the same problem (random lanes, gaps and weights: a still neighbour
    weighs 1e3 here, enough to be all but fixed while SLSQP stays well conditioned): feasible to 1e-9 and
    no worse than the reference optimum (to 1e-6 of its cost, the reference's own tolerance)."""
    from scipy.optimize import minimize

    rng = random.Random(seed)
    n = rng.randint(2, 6)
    x = sorted(rng.uniform(-6.0, 6.0) for _ in range(n))
    gaps = [rng.uniform(1.0, 9.0) for _ in range(n - 1)]
    w = [rng.choice([1.0, 1.0, 1e3]) for _ in range(n)]
    y = spread(x, gaps, w)
    assert all(y[i + 1] - y[i] >= gaps[i] - 1e-9 for i in range(n - 1))
    cost = sum(wi * (a - b) ** 2 for wi, a, b in zip(w, y, x, strict=True))
    cons = [{"type": "ineq", "fun": (lambda v, i=i: v[i + 1] - v[i] - gaps[i])} for i in range(n - 1)]
    ref = minimize(lambda v: sum(w[i] * (v[i] - x[i]) ** 2 for i in range(n)), x, constraints=cons, tol=1e-12)
    assert cost <= ref.fun * (1 + 1e-6) + 1e-9, (cost, ref.fun)


def _spacing_for(own: str, lanes_east: dict[str, float], nav_std: dict[str, float | None]):
    from groundstation.mission.path import Line, Path

    lanes = {v: Path([Line((0.0, e), (60.0, e))]) for v, e in lanes_east.items()}
    classes = {v: "asv" for v in lanes}
    f = SafetyFilter(own, classes, lanes=lanes)
    states = [
        CoordState(
            v,
            0,
            0.0,
            0.0,
            0.0,
            0,
            north_m=20.0,
            east_m=e,
            vn_mps=0.5,
            ve_mps=0.0,
            down_m=0.0,
            nav_std_m=nav_std[v],
        )
        for v, e in lanes_east.items()
        if v != own
    ]
    own_ned = (20.0, lanes_east[own], 0.0)
    nbs = f.neighbours(states, 0.0, own_ned, nav_std[own])
    return f.spacing.request(own_ned, 0.0, 0.0, nav_std[own], nbs)


def test_lanes_too_close_for_the_navigation_margin_are_spread_symmetrically():
    lanes = {"a": 0.0, "b": 2.0, "c": 4.0}
    std = {v: 2.5 for v in lanes}
    offs = {v: _spacing_for(v, lanes, std) for v in lanes}
    r = pair_rule("asv", "asv").min_separation_m + 2.0 * math.hypot(2.5, 2.5) + 1.0  # + pass_margin_m
    assert offs["b"] == pytest.approx(0.0, abs=1e-9)  # the middle lane stays
    assert offs["a"] == pytest.approx(-(r - 2.0), rel=1e-9) and offs["c"] == pytest.approx(r - 2.0, rel=1e-9)
    # Exact navigation: 2 m lanes leave room for the 1.65 m minimum; nothing moves.
    exact = {v: None for v in lanes}
    assert all(_spacing_for(v, lanes, exact) == 0.0 for v in lanes)


def test_the_margin_counts_only_the_error_not_common_to_the_receivers():
    """(S4g) Receivers under one sky share most of their bias: the margin is k sqrt(1 - share) hypot."""
    from groundstation.safety.plan import gnss_common_share, resolved_settings

    data = _lanes(3.0, "ideal")
    data["environment"]["params"] = {"AHRS_EKF_TYPE": 3}
    assert gnss_common_share(parse_mission(data)) == 0.0  # the SITL's default: independent receivers
    data["environment"]["preset"] = "moderate"
    m = parse_mission(data)
    assert gnss_common_share(m) == 0.9  # the preset's GNSS model (SIM_GPS1_BCOM), the GS launching them
    f = SafetyFilter("v1", {"v1": "asv", "v2": "asv"}, resolved_settings(m))
    state = CoordState(
        "v2", 0, 0.0, 0.0, 0.0, 0, north_m=0.0, east_m=3.0, vn_mps=0.0, ve_mps=0.0, down_m=0.0, nav_std_m=2.5
    )
    (nb,) = f.neighbours([state], 0.0, (0.0, 0.0, 0.0), 2.5)
    assert nb.nav_margin_m == pytest.approx(2.0 * math.sqrt(0.1) * math.hypot(2.5, 2.5))
    data["safety"] = {"nav_common_share": 0.0}  # the mission says otherwise: its word counts
    assert gnss_common_share(parse_mission(data)) == 0.0
    data["vehicles"][0]["connection"] = "udpin:127.0.0.1:14550"  # a vehicle it did not start
    del data["safety"]
    assert gnss_common_share(parse_mission(data)) == 0.0
    data["safety"] = {"nav_common_share": 1.0}
    with pytest.raises(MissionError, match="nav_common_share"):
        parse_mission(data)

"""A vehicle class registered in-process, through the ground station's maths alone.

The toy class ("toy", a toy boat) is declared here with ``register_profile``; no module of the ground
station is edited. Its missions are read by the mission reader, tracked, guided (by the profile's own
default law, LOS, not the shipped classes' cole2018), coordinated (eq. 75) and commanded by the agent,
and the commands drive a tiny kinematic model defined in this file: a unicycle whose speed and heading
follow the velocity setpoint with first-order lags. No SITL, no MAVLink, no bus: neighbour states go
from agent to agent directly, as a lossless bus would deliver them.
"""

from __future__ import annotations

import math

import pytest

from groundstation.angles import wrap_pi
from groundstation.guidance import LosGains, LosGuidance
from groundstation.mission import MissionError, parse_mission
from groundstation.profiles import (
    VEHICLE_CLASSES,
    VehicleProfile,
    register_profile,
    unregister_profile,
    vehicle_profile,
)
from groundstation.run.agent import HoldCommand, Observation, VehicleAgent, VelocityCommand

DT_S = 0.1  # guidance period (the mission's default 10 Hz)
SUBSTEPS = 10  # model steps per guidance period
SPEED_LAG_S = 0.5  # first-order speed response of the toy
HEADING_LAG_S = 0.4  # first-order heading response
MAX_TURN_RATE_RADPS = 0.8

TOY = VehicleProfile(
    name="toy",
    noun="toy boat",
    noun_plural="toy boats",
    max_speed_mps=1.5,
    min_turn_diameter_m=6.0,
    guidance_law="los",
    # Curvature feed-forward over the heading lag: the heading the path turns by while the toy catches up.
    guidance_gains=LosGains(lookahead_m=2.0, curvature_ff_time_s=HEADING_LAG_S),
    params="toy",
    flight=None,
    latches_yaw=False,
    speed_ramp_mps2=1.0,
    hull_half_sizes_m=(0.3, 0.15, 0.1),
    speed_time_constant_s=SPEED_LAG_S,  # the toy's speed loop is a pure first-order lag
)


@pytest.fixture
def toy_class():
    register_profile(TOY)
    try:
        yield TOY
    finally:
        unregister_profile(TOY.name)


def _mission(law: str = "pi_consensus") -> dict:
    """Two toys on concentric lanes: 10 m line, half circle (12 m and 8 m across), 10 m line back; the
    coordination table is the demo mission's (the defaults: schedule progress, the speed profile, PI
    consensus with gains derived from the mission)."""
    coordination = {"law": law}
    return {
        "schema": 1,
        "name": "toy_pair",
        "duration_s": 60.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "path": {
            "builder": "multi_lawnmower",
            "swath_m": 10.0,
            "min_arc_diameter_m": 8.0,
            "lateral_offset_m": 2.0,
            "segments": 3,
        },
        "vehicles": [
            {"id": "toy1", "class": "toy", "nominal_speed_mps": 1.0},
            {"id": "toy2", "class": "toy", "nominal_speed_mps": 1.0},
        ],
        "coordination": coordination,
    }


class ToyModel:
    """Unicycle in the mission's NED frame: speed and heading lag their setpoints, turn rate limited."""

    def __init__(self, north_m: float, east_m: float, heading_rad: float) -> None:
        self.north_m, self.east_m, self.heading_rad = north_m, east_m, heading_rad
        self.speed_mps = 0.0

    def observation(self, t_s: float) -> Observation:
        vn = self.speed_mps * math.cos(self.heading_rad)
        ve = self.speed_mps * math.sin(self.heading_rad)
        return Observation(t_s, self.north_m, self.east_m, 0.0, vn, ve, self.heading_rad)

    def step(self, cmd: VelocityCommand | HoldCommand, dt_s: float) -> None:
        if isinstance(cmd, VelocityCommand):
            speed_ref = math.hypot(cmd.vn_mps, cmd.ve_mps)
            heading_ref = math.atan2(cmd.ve_mps, cmd.vn_mps) if speed_ref > 0.0 else self.heading_rad
        else:  # hold: stop where it is (a toy has no station keeping)
            speed_ref, heading_ref = 0.0, self.heading_rad
        h = dt_s / SUBSTEPS
        for _ in range(SUBSTEPS):
            rate = wrap_pi(heading_ref - self.heading_rad) / HEADING_LAG_S
            self.heading_rad = wrap_pi(
                self.heading_rad + max(-MAX_TURN_RATE_RADPS, min(MAX_TURN_RATE_RADPS, rate)) * h
            )
            self.speed_mps += (speed_ref - self.speed_mps) / SPEED_LAG_S * h
            self.north_m += self.speed_mps * math.cos(self.heading_rad) * h
            self.east_m += self.speed_mps * math.sin(self.heading_rad) * h


def _fly(law: str, n_frames: int = 500):
    """The mission through the agents and the toy models, as the run loop does it (without I/O)."""
    mission = parse_mission(_mission(law), source="<toy>")
    paths = mission.paths()
    agents, models = {}, {}
    for spec in mission.vehicles:
        profile = spec.profile
        agents[spec.id] = VehicleAgent(
            spec.id,
            profile,
            paths[spec.id],
            mission.make_guidance(spec.id),
            mission.make_coordinator(
                spec.id, max_speed_up_mps=profile.max_speed_mps - spec.nominal_speed_mps
            ),
            spec.nominal_speed_mps,
            altitude_m=spec.altitude_m,
            **mission.agent_options(spec.id),
        )
        models[spec.id] = ToyModel(spec.start.north_m, spec.start.east_m, spec.start.yaw_rad)
    log = {vid: [] for vid in agents}
    for k in range(n_frames):
        t = k * DT_S
        states = []
        for vid, agent in agents.items():
            agent.observe(models[vid].observation(t))
            states.append(agent.neighbour_state())
        for vid, agent in agents.items():
            cmd = agent.command(states, DT_S)
            log[vid].append((t, agent.track, cmd))
            models[vid].step(cmd, DT_S)
    return mission, agents, log


def test_toy_class_is_a_class_everywhere(toy_class):
    assert "toy" in VEHICLE_CLASSES and vehicle_profile("toy") is TOY
    mission = parse_mission(_mission(), source="<toy>")
    assert [v.vehicle_class for v in mission.vehicles] == ["toy", "toy"]
    assert all(v.params == "toy" and v.altitude_m is None for v in mission.vehicles)
    # The class's own default guidance law and gains, and its minimum turn diameter.
    assert (
        mission.guidance_for("toy1").law == "los" and mission.guidance_for("toy1").gains == TOY.guidance_gains
    )
    assert isinstance(mission.make_guidance("toy1"), LosGuidance)
    assert mission.min_turn_diameter_m["toy"] == 6.0
    doc = _mission()
    doc["path"]["min_arc_diameter_m"] = 4.0  # toy2's arc: 4 m < 6 m
    with pytest.raises(MissionError, match="below the toy minimum turn diameter 6 m"):
        parse_mission(doc, source="<toy>")
    doc = _mission()
    doc["vehicles"][0]["altitude_m"] = 2.0
    with pytest.raises(MissionError, match="a toy boat stays on the surface; remove altitude_m"):
        parse_mission(doc, source="<toy>")


def test_unregistered_class_is_refused():
    assert "toy" not in VEHICLE_CLASSES
    with pytest.raises(MissionError, match="'toy' is not one of asv, quad"):
        parse_mission(_mission(), source="<toy>")


def test_toy_follows_its_path_in_coordination(toy_class):
    """~37 s of path (370 frames) and the end hold after it, 500 frames in all."""
    mission, agents, log = _fly("pi_consensus")
    left_arc_at = {}
    for vid, rows in log.items():
        # Tolerance 0.1 m from 5 s on (the toys start at rest; ramp and lags settle in ~2 s). The LOS law
        # with the profile's curvature feed-forward against the toy's 0.4 s heading lag leaves ~2 cm on
        # the 8-12 m arcs (measured 0.018 m); without the feed-forward it is 0.17 m, and a wrong sign or a
        # missed segment switch puts the toy metres off, so the bound tells working from broken.
        following = [tr for t, tr, _cmd in rows if t >= 5.0 and not tr.finished]
        worst = max(abs(tr.cross_track_error_m) for tr in following)
        assert worst < 0.1, f"{vid}: |e| up to {worst:.3f} m"
        assert [tr.segment_index for _t, tr, _cmd in rows][-1] == 2 and rows[-1][1].finished, vid
        # Past the end: the agent holds at the path's end point, in the mission frame.
        assert isinstance(rows[-1][2], HoldCommand)
        assert (rows[-1][2].north_m, rows[-1][2].east_m) == mission.paths()[vid].end
        assert all(0.0 <= cmd.speed_ref_mps <= TOY.max_speed_mps for _t, _tr, cmd in rows)
        left_arc_at[vid] = next(t for t, tr, _cmd in rows if tr.segment_index == 2)
    # Coordination: toy1's arc is 6.3 m longer than toy2's, so uncoordinated toy2 leaves it ~6 s earlier;
    # with the default coordination (the speed profile slows toy2 on the arc) both leave it within 0.5 s
    # (the spread target, 5 guidance periods).
    _, _, free_log = _fly("none")
    free_at = {vid: next(t for t, tr, _ in rows if tr.segment_index == 2) for vid, rows in free_log.items()}
    assert abs(free_at["toy1"] - free_at["toy2"]) > 4.0
    assert abs(left_arc_at["toy1"] - left_arc_at["toy2"]) < 0.5

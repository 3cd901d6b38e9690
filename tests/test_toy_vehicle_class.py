"""Adding a vehicle class end to end: one registration per layer, nothing in the packages edited.

The toy point mass of tests/toy_vehicle.py is registered with the simulation and the firmware, and a
ground-station profile for it here; then two toys fly a coordinated mission the way the run loop
does it, in-process: each frame the ground station's agent observes the firmware's navigation state,
coordinates with the other agent and sends its velocity setpoint to the toy's firmware in GUIDED
(SET_POSITION_TARGET_LOCAL_NED, decoded by the firmware's own setpoint path), and the toy's
physics runs ten 10 ms steps. No processes or sockets: the MAVLink and Zenoh paths are exercised by
the integration tests; this one is about the seams a new class plugs into.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.firmware import make_firmware
from groundstation.guidance import LosGains
from groundstation.mission import parse_mission
from groundstation.profiles import VehicleProfile, register_profile, unregister_profile
from groundstation.run.agent import HoldCommand, Observation, VehicleAgent
from sitl.vehicles import make_vehicle
from tests.toy_vehicle import SPEED_MAX_MPS, TAU_S, ToyMode, registered

PHYSICS_DT_S = 0.01
FRAME_S = 0.1
STEPS_PER_FRAME = 10
MASK_VELOCITY_YAW = 0x09C7  # what the ground station's link sends (vx, vy, vz and yaw)

GS_TOY = VehicleProfile(
    name="toy",
    noun="toy",
    noun_plural="toys",
    max_speed_mps=SPEED_MAX_MPS,
    min_turn_diameter_m=4.0,
    guidance_law="los",
    # The point mass turns its velocity with the actuator lag TAU_S: feed the path's curvature over it.
    guidance_gains=LosGains(lookahead_m=1.5, curvature_ff_time_s=TAU_S),
    params="toy-default",
    flight=None,
    latches_yaw=True,  # a point mass has no heading to steer: it goes where its velocity points
    speed_ramp_mps2=2.0,
    hull_half_sizes_m=(0.2, 0.2, 0.1),
)


@pytest.fixture
def toy_everywhere() -> Iterator[None]:
    with registered():
        register_profile(GS_TOY)
        try:
            yield
        finally:
            unregister_profile("toy")


def _mission() -> dict:
    return {
        "schema": 1,
        "name": "toy_fleet",
        "duration_s": 60.0,
        "home": {"lat_deg": 38.6936, "lon_deg": -9.2232},
        "path": {
            "builder": "multi_lawnmower",
            "swath_m": 8.0,
            "min_arc_diameter_m": 6.0,
            "lateral_offset_m": 2.0,
            "segments": 3,
        },
        "vehicles": [
            {"id": "toy1", "class": "toy", "nominal_speed_mps": 0.8},
            {"id": "toy2", "class": "toy", "nominal_speed_mps": 0.8},
        ],
        "coordination": {"law": "pi_consensus"},  # the defaults (docs/coordination.md)
    }


def test_a_registered_toy_class_flies_a_coordinated_mission_through_firmware_and_ground_station(
    toy_everywhere,
):
    mission = parse_mission(_mission(), source="<toy>")
    paths = mission.paths()
    fleet = {}
    for spec in mission.vehicles:
        sim = make_vehicle("toy", physics_dt_s=PHYSICS_DT_S)
        fw = make_firmware("toy")
        agent = VehicleAgent(
            spec.id,
            spec.profile,
            paths[spec.id],
            mission.make_guidance(spec.id),
            mission.make_coordinator(spec.id, max_speed_up_mps=SPEED_MAX_MPS - spec.nominal_speed_mps),
            spec.nominal_speed_mps,
            altitude_m=spec.altitude_m,
            **mission.agent_options(spec.id),
        )
        fleet[spec.id] = (spec, sim, fw, agent)

    def physics(n: int) -> None:
        for _spec, sim, fw, _agent in fleet.values():
            for _ in range(n):
                sim.step(fw.update(sim.nav(), PHYSICS_DT_S))
            fw.observe(sim.nav())

    physics(200)  # 2 s: the firmware's position estimate is ready
    for _spec, _sim, fw, _agent in fleet.values():
        assert fw.set_mode(ToyMode.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
        assert fw.arm() == mavlink.MAV_RESULT_ACCEPTED

    log: dict[str, list] = {vid: [] for vid in fleet}
    for k in range(int(55.0 / FRAME_S)):
        t = k * FRAME_S
        states = []
        for spec, _sim, fw, agent in fleet.values():
            n = fw.nav
            # The vehicle's local origin is where it started (as a SITL's home): the mission frame adds it.
            obs = Observation(t, n.north_m + spec.start.north_m, n.east_m + spec.start.east_m, n.down_m,
                              n.vn_mps, n.ve_mps, n.yaw_rad)
            agent.observe(obs)
            states.append(agent.neighbour_state())
        for vid, (spec, _sim, fw, agent) in fleet.items():
            cmd = agent.command(states, FRAME_S)
            log[vid].append((t, agent.track, cmd))
            if isinstance(cmd, HoldCommand):
                pos = (cmd.north_m - spec.start.north_m, cmd.east_m - spec.start.east_m, cmd.down_m)
                assert fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, 0x09F8, pos, (0.0, 0.0, 0.0),
                                         cmd.yaw_rad, 0.0)
            else:
                assert fw.setpoint_local(mavlink.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW, (0.0, 0.0, 0.0),
                                         (cmd.vn_mps, cmd.ve_mps, cmd.vd_mps), cmd.yaw_rad, 0.0)
        physics(STEPS_PER_FRAME)

    segment_ends: dict[str, list[float]] = {}
    for vid, rows in log.items():
        # Path following, from 5 s on (the toys start at rest, on their path's start): LOS with a 1.5 m
        # lookahead and the lag feed-forward keeps a 0.2 s-lag point mass within a few centimetres of
        # 6-10 m arcs; 0.15 m allows for the corners where a line meets an arc (the curvature steps) and
        # still fails a wrong sign, a missed switch or unscaled outputs (metres off).
        following = [tr for t, tr, _cmd in rows if t >= 5.0 and not tr.finished]
        worst = max(abs(tr.cross_track_error_m) for tr in following)
        assert worst < 0.15, f"{vid}: |e| up to {worst:.3f} m"
        assert rows[-1][1].finished, f"{vid} did not finish its path"
        ends, last = [], rows[0][1].segment_index
        for t, tr, _cmd in rows:
            if tr.segment_index != last or (tr.finished and len(ends) < len(paths[vid])):
                ends.append(t)
                last = tr.segment_index
        segment_ends[vid] = ends
    # Coordination: the inner lane is shorter, yet both toys leave each segment within 0.5 s of each
    # other (the default coordination; uncoordinated, the lanes end their arcs 7.8 s apart).
    spreads = [abs(a - b) for a, b in zip(segment_ends["toy1"], segment_ends["toy2"], strict=False)]
    assert len(spreads) >= 2 and max(spreads) < 0.5, spreads
    assert all(0.0 <= cmd.speed_ref_mps <= SPEED_MAX_MPS for rows in log.values() for _t, _tr, cmd in rows)
    assert math.isfinite(sum(fw.nav.north_m for _s, _sim, fw, _a in fleet.values()))

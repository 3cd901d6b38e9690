"""In-process path-following harness: SITL physics + the real firmware + the ground station's agent.

The same loop as ``groundstation.run.mission_run`` in lockstep, without processes or MAVLink: every guidance
period (1 / guidance_rate_hz) the agent reads the vehicle's state, its velocity + yaw setpoint goes into
the firmware exactly as SET_POSITION_TARGET_LOCAL_NED would put it there, and physics + firmware then
advance one frame. Use it to iterate on gains quickly; confirm figures with the real runner
(``python -m groundstation.cli run <mission> --lockstep``). Not a test.

    .venv/bin/python -m bench.pathfollow_harness missions/table10_quad_arcs.toml
    .venv/bin/python -m bench.pathfollow_harness missions/table9_asv_arcs.toml --set asv.k_p_e=0.4
    .venv/bin/python -m bench.pathfollow_harness missions/quad_lawnmower.toml --law quad=ilos \
        --set quad.lookahead_m=1.0
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from autopilot.geodetic import Home
from groundstation.coordination import Coordinator, make_coordination_law
from groundstation.guidance import gains_from_mapping, make_guidance
from groundstation.mission import Mission, load_mission
from groundstation.mission.path import Arc
from groundstation.outputs import metrics
from groundstation.profiles import vehicle_profile
from groundstation.run.agent import HoldCommand, Observation, VehicleAgent
from sitl.rig import Rig

PHYSICS_DT_S = 0.01


def _guidance(mission: Mission, vclass: str, law: str | None, overrides: dict[str, float]):
    spec = mission.guidance[vclass]
    if law is None or law == spec.law:
        gains = dataclasses.replace(spec.gains, **overrides) if overrides else spec.gains
        return make_guidance(spec.law, gains)
    profile = vehicle_profile(vclass)
    if law == profile.guidance_law:  # the class's default gains, not the dataclass's report values
        return make_guidance(law, dataclasses.replace(profile.guidance_gains, **overrides))
    return make_guidance(law, gains_from_mapping(law, overrides))


def run_vehicle(
    mission: Mission,
    vehicle_id: str,
    *,
    law: str | None = None,
    overrides: dict[str, float] | None = None,
    duration_s: float | None = None,
) -> tuple[metrics.VehicleMetrics, list[tuple[float, float, float, float, str]]]:
    """Fly one vehicle of ``mission`` alone; returns its metrics and (t, north, east, e, kind) rows."""
    spec = mission.vehicle(vehicle_id)
    vclass = spec.vehicle_class
    h = mission.home
    home = Home(h.lat_deg, h.lon_deg, h.alt_m)
    dt = 1.0 / mission.guidance_rate_hz
    rig = Rig(vclass, spec.params, home=home, physics_dt_s=PHYSICS_DT_S, frame_s=dt,
              yaw_rad=spec.start.yaw_rad)
    frame = rig.frame
    profile = vehicle_profile(vclass)
    # Bring-up as the run does it: wait for the EKF, GUIDED, arm, take off (flying classes).
    if profile.flight is not None:
        rig.bring_up(spec.altitude_m or profile.flight.default_altitude_m, profile.flight.takeoff_tolerance_m)
    else:
        rig.bring_up(None)
        frame()
    n0, e0 = spec.start.north_m, spec.start.east_m
    path = mission.paths()[vehicle_id]
    c = mission.coordination
    coordinator = Coordinator(vehicle_id, make_coordination_law(c.law, c.gains), spec.nominal_speed_mps, (),
                              mission.progress_tables(),
                              max_speed_up_mps=profile.max_speed_mps - spec.nominal_speed_mps,
                              settings=c.settings)
    agent = VehicleAgent(vehicle_id, profile, path, _guidance(mission, vclass, law, overrides or {}),
                         coordinator, spec.nominal_speed_mps, altitude_m=spec.altitude_m)
    samples: list[metrics.Sample] = []
    rows = []
    n_frames = int(round((duration_s or mission.duration_s) / dt))
    for k in range(n_frames + 1):
        t = k * dt
        nav = rig.nav
        obs = Observation(t, nav.north_m + n0, nav.east_m + e0, nav.down_m, nav.vn_mps, nav.ve_mps,
                          nav.yaw_rad)
        track = agent.observe(obs)
        cmd = agent.command((), dt)
        seg = path[track.segment_index]
        kind = "end" if track.finished else ("arc" if isinstance(seg, Arc) else "line")
        samples.append(metrics.Sample(t, track.segment_index, kind, track.cross_track_error_m, 0.0, 0.0))
        rows.append((t, obs.north_m, obs.east_m, track.cross_track_error_m, kind))
        if k == n_frames:
            break
        if isinstance(cmd, HoldCommand):
            hold_at = (cmd.north_m - n0, cmd.east_m - e0, cmd.down_m)
            rig.position(*hold_at, yaw_rad=cmd.yaw_rad)
        else:
            rig.velocity(cmd.vn_mps, cmd.ve_mps, cmd.vd_mps, cmd.yaw_rad)
        frame()
    return metrics.vehicle_metrics(samples), rows


def _parse_sets(items: list[str]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for item in items:
        key, _, value = item.partition("=")
        vclass, _, name = key.partition(".")
        if not name or not value:
            raise SystemExit(f"--set {item!r}: use CLASS.GAIN=VALUE, e.g. quad.k_p_e=1.0")
        out.setdefault(vclass, {})[name] = value.lower() == "true" if value.lower() in ("true", "false") \
            else float(value)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission")
    ap.add_argument("--only", nargs="*", help="vehicle ids (default: all, each flown alone)")
    ap.add_argument("--law", action="append", default=[], help="CLASS=LAW, e.g. quad=ilos")
    ap.add_argument("--set", action="append", default=[], help="CLASS.GAIN=VALUE, e.g. asv.k_p_e=0.4")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--csv", default=None, help="write t,north,east,e,kind rows here")
    args = ap.parse_args(argv)
    mission = load_mission(args.mission)
    laws = dict(item.split("=", 1) for item in args.law)
    sets = _parse_sets(args.set)
    print(f"{'vehicle':>8} {'rms arc':>9} {'max arc':>9} {'rms line':>9} {'max line':>9} {'segs':>5}")
    all_rows = []
    for vid in args.only or mission.ids:
        vclass = mission.vehicle(vid).vehicle_class
        m, rows = run_vehicle(mission, vid, law=laws.get(vclass), overrides=sets.get(vclass),
                              duration_s=args.duration)
        all_rows += [(vid, *r) for r in rows]
        print(f"{vid:>8} {m.rms_cross_track_arc_m:9.4f} {m.max_cross_track_arc_m:9.4f} "
              f"{m.rms_cross_track_line_m:9.4f} {m.max_cross_track_line_m:9.4f} {m.completed_segments:5d}")
    if args.csv:
        with open(args.csv, "w", encoding="utf-8") as f:
            f.write("vehicle,t_s,north_m,east_m,cross_track_m,kind\n")
            for r in all_rows:
                f.write(",".join(str(x) for x in r) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

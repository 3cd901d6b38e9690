"""Run a mission: bring up (or attach to) the vehicles, follow the paths in coordination, write results.

The loop, one guidance period ("frame", 1/guidance_rate_hz) at a time:

1. read every live vehicle's telemetry of this frame (lockstep: wait for its LOCAL_POSITION_NED stamped
   with the frame's sim time);
2. each agent tracks its path and publishes its coordination state (seq = frame number) on the bus;
3. lockstep: wait until every neighbour state of this frame that the network model delivers has arrived;
4. each agent computes v_corr, guidance, and sends its velocity + yaw setpoint (in lockstep, that setpoint
   advances its SITL one frame).

Lockstep is deterministic: the SITLs advance only on setpoints, the bus decides drops from (seed, link,
seq) alone and the loop waits for what it delivers, so the same mission and seed give the same numbers.
In real-time and speed-up modes the same loop is paced by the wall clock instead.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from groundstation.coordination.bus import BusConfig, CoordinationBus
from groundstation.coordination.netmodel import LinkModel, parse_loss
from groundstation.coordination.state import CoordState
from groundstation.guidance import make_guidance
from groundstation.mission import Mission, MissionError, VehicleSpec, load_mission
from groundstation.mission.path import Arc
from groundstation.outputs import metrics
from groundstation.outputs.report import EVENTS_FIELDS, TIMESERIES_FIELDS
from groundstation.profiles import nouns
from groundstation.run.agent import Command, Observation, VehicleAgent
from groundstation.vehicles.fleet import Fleet, LaunchError, SitlSpec, free_tcp_port, home_of
from groundstation.vehicles.link import LinkError, VehicleLink, ground_station_streams

TELEMETRY_TIMEOUT_S = 5.0  # wall seconds without the frame's telemetry before a vehicle counts as lost
BUS_WAIT_S = 5.0
BRING_UP_WAIT_S = 60.0


class RunError(RuntimeError):
    """The run cannot go on; the message says why and what to do."""


@dataclass
class RunOptions:
    clock: str = "lockstep"  # "lockstep" | "speedup" | "realtime"
    speedup: float = 1.0
    seed: int | None = None
    out_dir: Path | None = None
    attach: bool = False
    viewer: str | None = None
    port_base: int | None = 5760  # None: free ports
    kills: dict[str, float] = field(default_factory=dict)  # vehicle id -> sim time [s]
    quiet: bool = False
    duration_s: float | None = None
    only: tuple[str, ...] | None = None  # agent mode: the vehicles this process runs
    connect: dict[str, str] = field(default_factory=dict)  # vehicle id -> connection override
    bus_listen: tuple[str, ...] = ()
    bus_connect: tuple[str, ...] = ()
    record: bool = True


@dataclass
class _Vehicle:
    spec: VehicleSpec
    agent: VehicleAgent
    link: VehicleLink | None = None
    samples: list[metrics.Sample] = field(default_factory=list)
    lost_at_s: float | None = None
    sent_at_ms: int = -1  # time_boot_ms of the frame the last setpoint was sent in

    @property
    def id(self) -> str:
        return self.spec.id

    @property
    def mav(self) -> VehicleLink:
        """The vehicle's link (set by bring-up before anything uses it)."""
        assert self.link is not None, "not connected yet"
        return self.link

    @property
    def live(self) -> bool:
        return self.lost_at_s is None and self.link is not None


class MissionRun:
    def __init__(self, mission: Mission, options: RunOptions) -> None:
        self.mission = mission
        self.opt = options
        self.dt_s = 1.0 / mission.guidance_rate_hz
        self.frame_ms = int(round(1000.0 * self.dt_s))
        self.duration_s = options.duration_s or mission.duration_s
        self.seed = mission.network.seed if options.seed is None else options.seed
        self.out_dir = options.out_dir or Path("runs") / mission.name
        self.fleet = Fleet(self.out_dir / "logs")
        self.events: list[tuple[float, str, str, str]] = []
        self.rows: list[dict] = []
        self.recorder = None
        self.t_s = 0.0
        self._progress_shown = False
        paths = mission.paths()
        neighbours = mission.neighbours()
        ids = options.only or mission.ids
        self.vehicles: dict[str, _Vehicle] = {}
        for vid in ids:
            spec = mission.vehicle(vid)
            g = mission.guidance_for(vid)
            profile = spec.profile
            coordinator = mission.make_coordinator(
                vid, max_speed_up_mps=profile.max_speed_mps - spec.nominal_speed_mps
            )
            agent = VehicleAgent(
                vid,
                profile,
                paths[vid],
                make_guidance(g.law, g.gains),
                coordinator,
                spec.nominal_speed_mps,
                altitude_m=spec.altitude_m,
            )
            self.vehicles[vid] = _Vehicle(spec, agent)
        self.neighbours = neighbours
        self.polylines = self._paths_polylines()  # for the recording and paths.json

    # ----------------------------------------------------------------- events
    def event(self, vehicle: str | None, kind: str, text: str) -> None:
        self.events.append((self.t_s, vehicle or "", kind, text))
        if self.recorder is not None:
            self.recorder.log_event(self.t_s, vehicle, kind, text)
        if not self.opt.quiet:
            who = f"[{vehicle}] " if vehicle else ""
            self._clear_progress()
            print(f"  t={self.t_s:7.1f} s  {who}{text}", flush=True)

    def _clear_progress(self) -> None:
        if self._progress_shown:
            print("\r" + " " * 100 + "\r", end="")
            self._progress_shown = False

    def progress(self, text: str) -> None:
        if self.opt.quiet:
            return
        if sys.stdout.isatty():
            print("\r" + text.ljust(100), end="", flush=True)
            self._progress_shown = True
        else:
            print(text, flush=True)

    # ----------------------------------------------------------------- bring-up
    def _clock_args(self) -> list[str]:
        if self.opt.clock == "lockstep":
            return ["--lockstep", "--frame-ms", str(self.frame_ms)]
        if self.opt.clock == "speedup":
            return ["--speedup", f"{self.opt.speedup:g}"]
        return []

    def _connection_for(self, v: _Vehicle) -> str:
        if v.id in self.opt.connect:
            return self.opt.connect[v.id]
        if not self.opt.attach and v.spec.connection == "launch":
            h = self.mission.home
            lat, lon = home_of(h.lat_deg, h.lon_deg, v.spec.start.north_m, v.spec.start.east_m)
            port = (
                free_tcp_port() if self.opt.port_base is None else self.opt.port_base + 10 * v.spec.instance
            )
            spec = SitlSpec(
                v.id,
                v.spec.vehicle_class,
                v.spec.params,
                v.spec.instance,
                (lat, lon, h.alt_m, v.spec.start.yaw_deg),
                port,
                self._clock_args(),
            )
            conn = self.fleet.launch(spec)
            self.event(v.id, "launch", f"SITL started (pid {self.fleet.pid(v.id)}) on {conn}")
            return conn
        if v.spec.connection == "launch":
            raise RunError(
                f"vehicle {v.id!r}: --attach needs a connection string in the mission "
                '(connection = "tcp:HOST:PORT"), or pass --connect'
            )
        return v.spec.connection

    def _offset(self, v: _Vehicle) -> tuple[float, float]:
        """Mission-frame NED position of the vehicle's local origin (its own home)."""
        return v.spec.start.north_m, v.spec.start.east_m

    def _observation(self, v: _Vehicle) -> Observation:
        tel = v.mav.telemetry
        n0, e0 = self._offset(v)
        return Observation(
            self.t_s, tel.north_m + n0, tel.east_m + e0, tel.down_m, tel.vn_mps, tel.ve_mps, tel.yaw_rad
        )

    def _hold_setpoint(self, v: _Vehicle) -> None:
        tel = v.mav.telemetry
        v.mav.send_position_yaw(tel.north_m, tel.east_m, tel.down_m, tel.yaw_rad)

    def _frame(self, senders: dict[str, Callable[[], None]]) -> None:
        """Send each vehicle its setpoint for this frame, then wait for (lockstep) or pace to the next."""
        lockstep = self.opt.clock == "lockstep"
        for vid, send in senders.items():
            v = self.vehicles[vid]
            if not v.live:
                continue
            v.sent_at_ms = v.mav.telemetry.time_boot_ms
            send()
        if lockstep:
            for vid in senders:
                v = self.vehicles[vid]
                if not v.live:
                    continue
                try:
                    v.mav.wait_position_after(v.sent_at_ms + self.frame_ms, TELEMETRY_TIMEOUT_S)
                except LinkError as exc:
                    self._lose(v, str(exc))
        else:
            target = self._wall0 + (self._frames + 1) * self.dt_s / self._rate
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for v in self.vehicles.values():
                if v.live:
                    try:
                        v.mav.pump()
                    except LinkError as exc:
                        self._lose(v, str(exc))
                        continue
                    if not self.opt.attach and v.spec.connection == "launch" and not self.fleet.alive(v.id):
                        self._lose(v, "SITL process exited")
        self._frames += 1

    def _lose(self, v: _Vehicle, why: str) -> None:
        if v.lost_at_s is None:
            v.lost_at_s = self.t_s
            self.event(v.id, "lost", f"vehicle lost at t = {self.t_s:.1f} s: {why}")

    def bring_up(self) -> None:
        self._wall0 = time.monotonic()
        self._frames = 0
        self._rate = self.opt.speedup if self.opt.clock == "speedup" else 1.0
        for v in self.vehicles.values():
            conn = self._connection_for(v)
            v.link = VehicleLink(conn)
        for v in self.vehicles.values():
            v.mav.wait_heartbeat(20.0)
            # Only the streams the loop reads (position, attitude, landed state): less to encode,
            # send and parse every frame; the numbers are unchanged.
            v.mav.use_streams(ground_station_streams(self.dt_s))
            self.event(v.id, "connect", f"connected (sysid {v.mav.target_system})")
        # GUIDED, then armed, retried once a second of sim time while the vehicles' position
        # estimate and pre-arm checks are not ready (as ArduPilot's are not at boot).
        pending = set(self.vehicles)
        last = ""
        for frame in range(int(60.0 / self.dt_s)):
            if frame % int(1.0 / self.dt_s) == 1:
                for vid in sorted(pending):
                    link = self.vehicles[vid].mav
                    try:
                        if link.mode_name() != "GUIDED":
                            link.set_mode("GUIDED")
                            self.event(vid, "mode", "GUIDED")
                        link.arm()
                        pending.discard(vid)
                        self.event(vid, "arm", "armed")
                    except LinkError as exc:
                        last = str(exc)
            if not pending:
                break
            self._frame({vid: v.mav.send_tick for vid, v in self.vehicles.items()})
        if pending:
            raise RunError(f"vehicles {sorted(pending)} did not arm within 60 s of sim time: {last}")
        flying = [(v, v.spec.profile.flight) for v in self.vehicles.values() if v.spec.profile.flies]
        for v, flight in flying:
            altitude_m = v.spec.altitude_m or flight.default_altitude_m
            v.mav.takeoff(altitude_m)
            self.event(v.id, "takeoff", f"taking off to {altitude_m:.1f} m")
        for _ in range(int(120.0 / self.dt_s)):
            climbing = [
                v
                for v, flight in flying
                if abs(-v.mav.telemetry.down_m - (v.spec.altitude_m or flight.default_altitude_m))
                > flight.takeoff_tolerance_m
            ]
            if not climbing:
                break
            senders = {}
            for vid, v in self.vehicles.items():
                # Surface vehicles are held where they are while the others climb.
                senders[vid] = (
                    v.mav.send_tick if v.spec.profile.flies else (lambda v=v: self._hold_setpoint(v))
                )
            self._frame(senders)
        else:
            kinds = nouns((v.spec.vehicle_class for v, _ in flying), plural=True)
            raise RunError(f"{kinds} did not reach their altitude within 120 s of sim time")
        self._t0_ms = {vid: v.mav.telemetry.time_boot_ms for vid, v in self.vehicles.items()}

    # ----------------------------------------------------------------- mission loop
    def _command_sender(self, v: _Vehicle, cmd: Command):
        link = v.mav
        n0, e0 = self._offset(v)
        if cmd.hold:
            return lambda: link.send_position_yaw(cmd.vn_mps - n0, cmd.ve_mps - e0, cmd.vd_mps, cmd.yaw_rad)
        return lambda: link.send_velocity_yaw(cmd.vn_mps, cmd.ve_mps, cmd.vd_mps, cmd.yaw_rad)

    def _record(self, v: _Vehicle, obs: Observation, cmd: Command) -> None:
        track = v.agent.track
        assert track is not None
        seg = v.agent.path[track.segment_index]
        kind = "end" if track.finished else ("arc" if isinstance(seg, Arc) else "line")
        v.samples.append(
            metrics.Sample(
                self.t_s, track.segment_index, kind, track.cross_track_error_m, cmd.v_corr_mps, cmd.eps
            )
        )
        tel = v.mav.telemetry
        row = {
            "t_s": round(self.t_s, 6),
            "vehicle": v.id,
            "vclass": v.spec.vehicle_class,
            "north_m": obs.north_m,
            "east_m": obs.east_m,
            "down_m": obs.down_m,
            "yaw_rad": obs.yaw_rad,
            "roll_rad": tel.roll_rad,
            "pitch_rad": tel.pitch_rad,
            "segment": track.segment_index,
            "gamma": track.gamma,
            "cross_track_m": track.cross_track_error_m,
            "eps": cmd.eps,
            "v_corr_mps": cmd.v_corr_mps,
            "speed_ref_mps": cmd.speed_ref_mps,
            "speed_mps": obs.speed_mps,
            "heading_ref_rad": cmd.heading_ref_rad,
        }
        self.rows.append(row)
        if self.recorder is not None:
            self.recorder.log_sample(self.t_s, v.id, row)
        if track.switched:
            self.event(v.id, "segment", f"segment {track.segment_index} ({kind})")

    def fly(self) -> None:
        n_frames = int(round(self.duration_s / self.dt_s))
        lockstep = self.opt.clock == "lockstep"
        last_progress = -1.0
        for k in range(n_frames + 1):
            self.t_s = k * self.dt_s
            for vid, at in list(self.opt.kills.items()):
                if self.t_s >= at and self.fleet.alive(vid):
                    os.kill(self.fleet.pid(vid), signal.SIGKILL)
                    self.event(vid, "kill", f"SITL killed (test hook --kill {vid}@{at:g})")
                    del self.opt.kills[vid]
            live = [v for v in self.vehicles.values() if v.live]
            if not live:
                raise RunError("every vehicle was lost")
            observations: dict[str, Observation] = {}
            for v in live:
                obs = self._observation(v)
                observations[v.id] = obs
                track = v.agent.observe(obs)
                self.bus_agents[v.id].publish(
                    CoordState(v.id, track.segment_index, track.gamma, v.agent.gamma_rate, self.t_s, k)
                )
            if lockstep:
                for v in live:
                    others = [n for n in self.neighbours[v.id] if self._peer_alive(n)]
                    # Frame 0 also waits for agents in other processes to finish their bring-up.
                    bound = BUS_WAIT_S if k else BRING_UP_WAIT_S
                    if not self.bus_agents[v.id].wait_for(others, seq=k, timeout_s=bound):
                        late = self.bus_agents[v.id].missing(others, seq=k)
                        for n in late:
                            if n in self.vehicles:
                                continue
                            self.event(n, "lost", f"no coordination state for {BUS_WAIT_S:.0f} s")
                            self._remote_lost.add(n)
            senders = {}
            for v in live:
                heard = self.bus_agents[v.id].neighbour_states(self.t_s)
                # A lost neighbour's last state stays on the bus; coordinating with it would make the
                # others wait for a vehicle that is not coming.
                states = [s for vid, (s, _vis) in heard.items() if self._peer_alive(vid)]
                cmd = v.agent.command(states, self.dt_s)
                self._record(v, observations[v.id], cmd)
                senders[v.id] = self._command_sender(v, cmd)
            if k == n_frames:
                break
            self._frame(senders)
            every = 5.0 if sys.stdout.isatty() else 60.0
            if self.t_s - last_progress >= every:
                last_progress = self.t_s
                segs = " ".join(
                    f"{v.id}:{v.agent.track.segment_index + 1}/{len(v.agent.path)}"
                    for v in live
                    if v.agent.track is not None
                )
                self.progress(f"  t={self.t_s:7.1f}/{self.duration_s:.0f} s  segment {segs}")
        self._clear_progress()

    def _peer_alive(self, vehicle_id: str) -> bool:
        local = self.vehicles.get(vehicle_id)
        if local is not None:
            return local.live
        return vehicle_id not in self._remote_lost and vehicle_id in self.bus.alive()

    def finish(self) -> None:
        """Hold every live vehicle at the end (flying ones land when the mission says so)."""
        for v in self.vehicles.values():
            if not v.live:
                continue
            try:
                if v.spec.profile.flies and self.mission.end_behaviour == "land":
                    v.mav.command(21)  # type: ignore[union-attr]  # MAV_CMD_NAV_LAND
                    self.event(v.id, "land", "landing")
            except LinkError as exc:
                self.event(v.id, "error", str(exc))

    # ----------------------------------------------------------------- results
    def summary(self) -> dict:
        per_vehicle = {}
        completions: dict[str, list[float]] = {}
        link_counters = self.bus.counters().links
        for v in self.vehicles.values():
            m = metrics.vehicle_metrics(v.samples)
            m.lost_at_s = v.lost_at_s
            for (src, dst), c in link_counters.items():
                if src == v.id:
                    m.messages_sent += c.sent
                if dst == v.id:
                    m.messages_delivered += c.delivered
                    m.messages_dropped += c.dropped
            d = m.to_dict()
            d["class"] = v.spec.vehicle_class
            per_vehicle[v.id] = d
            if v.lost_at_s is None:  # spreads are between the vehicles that carried on
                completions[v.id] = m.segment_completion_s
        spread = metrics.completion_spread(completions)
        any_path = next(iter(self.vehicles.values())).agent.path
        arc_spread = [s for k, s in enumerate(spread) if k < len(any_path) and isinstance(any_path[k], Arc)]
        line_spread = [
            s for k, s in enumerate(spread) if k < len(any_path) and not isinstance(any_path[k], Arc)
        ]
        return {
            "schema": 1,
            "mission": self.mission.name,
            "seed": self.seed,
            "clock": self.opt.clock,
            "duration_s": self.duration_s,
            "coordination_law": self.mission.coordination.law,
            "loss": self.mission.network.loss_table(),
            "vehicles": per_vehicle,
            "completion_spread_s": spread,
            "max_arc_completion_spread_s": metrics.max_spread(arc_spread),
            "max_line_completion_spread_s": metrics.max_spread(line_spread),
            "lost": {v.id: v.lost_at_s for v in self.vehicles.values() if v.lost_at_s is not None},
            "links": {
                f"{s}->{r}": {"sent": c.sent, "delivered": c.delivered, "dropped": c.dropped}
                for (s, r), c in sorted(link_counters.items())
            },
        }

    def write_results(self, summary: dict) -> None:
        out = self.out_dir
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "timeseries.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=TIMESERIES_FIELDS)
            w.writeheader()
            for row in self.rows:
                w.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
        with open(out / "events.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(EVENTS_FIELDS)
            for t, vid, kind, text in self.events:
                w.writerow((f"{t:.3f}", vid, kind, text))
        (out / "summary.json").write_text(
            json.dumps(summary, indent=2, sort_keys=True, default=_json_default)
        )
        (out / "paths.json").write_text(json.dumps(self.polylines, indent=1))

    def _paths_polylines(self) -> dict[str, list[list[float]]]:
        out = {}
        for v in self.vehicles.values():
            pts = []
            for seg in v.agent.path.segments:
                n = max(2, int(seg.length_m / 0.5))
                for i in range(n + (1 if seg is v.agent.path.segments[-1] else 0)):
                    p = seg.point_at(i / n)
                    pts.append([round(p[0], 4), round(p[1], 4), v.agent.down_ref_m])
            out[v.id] = pts
        return out

    # ----------------------------------------------------------------- whole run
    def run(self) -> dict:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._remote_lost: set[str] = set()
        link = LinkModel(
            parse_loss(self.mission.network.loss_table()),
            self.mission.network.delay_ms / 1000.0,
            self.mission.network.jitter_ms / 1000.0,
        )
        config = BusConfig(
            mission=self.mission.name,
            seed=self.seed,
            link=link,
            listen=self.opt.bus_listen,
            connect=self.opt.bus_connect,
        )
        if self.opt.record:
            from groundstation.outputs.recorder import RunRecorder

            self.recorder = RunRecorder(
                self.out_dir,
                self.mission.name,
                {vid: v.spec.vehicle_class for vid, v in self.vehicles.items()},
                viewer=self.opt.viewer,
            )
            self.recorder.log_paths({vid: [tuple(p) for p in pts] for vid, pts in self.polylines.items()})
        wall0 = time.monotonic()
        try:
            with CoordinationBus(config, agents=()) as bus:
                self.bus = bus
                self.bus_agents = {vid: bus.agent(vid, self.neighbours[vid]) for vid in self.vehicles}
                if self.opt.only is not None:
                    others = [vid for vid in self.mission.ids if vid not in self.vehicles]
                    if not bus.wait_alive(others, timeout_s=30.0):
                        raise RunError(f"agents for {others} did not appear on the bus within 30 s")
                try:
                    self.bring_up()
                    self.fly()
                    self.finish()
                except KeyboardInterrupt:
                    self.event(None, "interrupt", "Ctrl-C: holding vehicles and stopping")
                    self._safe_hold()
                    raise
                summary = self.summary()
                self.write_results(summary)
        finally:
            for v in self.vehicles.values():
                if v.link is not None:
                    v.link.close()
            self.fleet.stop()
            if self.recorder is not None:
                self.recorder.close()
        (self.out_dir / "runinfo.json").write_text(
            json.dumps({"wall_time_s": time.monotonic() - wall0, "sim_time_s": self.duration_s}, indent=1)
        )
        return summary

    def _safe_hold(self) -> None:
        for v in self.vehicles.values():
            if v.live:
                try:
                    v.mav.set_mode("LOITER")
                except LinkError:
                    pass


def _json_default(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o).__name__)


def print_summary(summary: dict, out_dir: Path) -> None:
    cols = [
        ("vehicle", "{}"),
        ("class", "{}"),
        ("rms e line", "{:.3f}"),
        ("max e line", "{:.3f}"),
        ("rms e arc", "{:.3f}"),
        ("max e arc", "{:.3f}"),
        ("segments", "{}"),
        ("max|v_corr|", "{:.4f}"),
        ("sent", "{}"),
        ("dropped", "{}"),
        ("lost at", "{}"),
    ]
    print(
        f"\nMission {summary['mission']} ({summary['clock']}, seed {summary['seed']}, "
        f"coordination {summary['coordination_law']})"
    )
    print("  " + "  ".join(f"{name:>11}" for name, _ in cols))
    for vid, m in summary["vehicles"].items():
        values = [
            vid,
            m["class"],
            m["rms_cross_track_line_m"],
            m["max_cross_track_line_m"],
            m["rms_cross_track_arc_m"],
            m["max_cross_track_arc_m"],
            m["completed_segments"],
            m["max_abs_v_corr_mps"],
            m["messages_sent"],
            m["messages_dropped"],
            "-" if m["lost_at_s"] is None else f"{m['lost_at_s']:.1f} s",
        ]
        cells = []
        for (_name, fmt), value in zip(cols, values, strict=True):
            try:
                cells.append(f"{fmt.format(value):>11}")
            except (TypeError, ValueError):
                cells.append(f"{value!s:>11}")
        print("  " + "  ".join(cells))
    spreads = summary["completion_spread_s"]
    if spreads:
        print("  segment completion spread [s]: " + ", ".join(f"{s:.2f}" for s in spreads))
        print(f"  max arc completion spread: {summary['max_arc_completion_spread_s']:.3f} s")
    if summary["lost"]:
        for vid, t in summary["lost"].items():
            print(f"  LOST: {vid} at t = {t:.1f} s")
    print(f"\nResults in {out_dir}/ (summary.json, timeseries.csv, events.csv, run.rrd)")
    print(f"Open the recording with:  rerun {out_dir}/run.rrd")


def _options_from_args(args: argparse.Namespace, mission: Mission) -> RunOptions:
    clock = mission.clock.mode
    speedup = mission.clock.speedup
    if getattr(args, "lockstep", False):
        clock = "lockstep"
    elif getattr(args, "speedup", None):
        clock, speedup = "speedup", args.speedup
    elif getattr(args, "realtime", False):
        clock, speedup = "realtime", 1.0
    kills = {}
    for item in getattr(args, "kill", []) or []:
        vid, _, at = item.partition("@")
        try:
            kills[vid] = float(at)
        except ValueError:
            raise RunError(f"--kill {item!r}: use ID@SECONDS, e.g. --kill quad2@120") from None
    port_base = getattr(args, "port_base", "5760")
    return RunOptions(
        clock=clock,
        speedup=speedup,
        seed=args.seed,
        out_dir=args.out,
        attach=getattr(args, "attach", False),
        viewer=getattr(args, "viewer", None),
        port_base=None if port_base == "auto" else int(port_base),
        kills=kills,
        quiet=args.quiet,
        duration_s=args.duration,
        record=not getattr(args, "no_record", False),
    )


def _run_and_report(args: argparse.Namespace, agent: str | None = None) -> int:
    """Load, run and summarise; every expected failure is one line naming the cause, exit code 2."""
    try:
        mission = load_mission(args.mission)
        opts = _options_from_args(args, mission)
        for vid in opts.kills:
            mission.vehicle(vid)
        if agent is not None:
            mission.vehicle(agent)
            opts.only = (agent,)
            if args.connect:
                opts.connect = {agent: args.connect}
            opts.bus_listen = tuple(args.bus_listen or ())
            opts.bus_connect = tuple(args.bus_connect or ())
            opts.out_dir = args.out or Path("runs") / f"{mission.name}-{agent}"
        run = MissionRun(mission, opts)
        summary = run.run()
    except (MissionError, RunError, LinkError, LaunchError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_summary(summary, run.out_dir)
    return 0


def run_from_args(args: argparse.Namespace) -> int:
    return _run_and_report(args)


def agent_from_args(args: argparse.Namespace) -> int:
    """One agent alone: its own vehicle link and bus session; the others run in other processes."""
    return _run_and_report(args, agent=args.vehicle)

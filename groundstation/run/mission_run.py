"""Run a mission: bring up (or attach to) the vehicles, follow the paths in coordination, write results.

The mission loop, one guidance period ("frame", 1/guidance_rate_hz) at a time:

1. read every live vehicle's telemetry of this frame (lockstep: wait for its LOCAL_POSITION_NED stamped
   with the frame's sim time);
2. each agent tracks its path and publishes its coordination state (seq = frame number) on the bus
   (event-triggered broadcasting: only when its neighbours' prediction of it would be off, plus a frame
   marker); the ground station takes every vehicle's true progress from the same telemetry;
3. lockstep: wait until every neighbour state of this frame that the network model delivers has arrived;
4. each agent computes v_corr, guidance, and sends its setpoint (in lockstep, that setpoint advances its
   SITL one frame); the frame's rows record belief and truth side by side.

Lockstep is deterministic: the SITLs advance only on setpoints, the bus decides drops from (seed, link,
seq) alone and the loop waits for what it delivers, so the same mission and seed give the same numbers.
In real-time and speed-up modes the same loop is paced by the wall clock instead.

The parts: bring-up in :mod:`groundstation.run.bringup`, the frame clock (lockstep barrier or pacing,
lost vehicles) in :mod:`groundstation.run.frames`, rows, events, summary and files in
:mod:`groundstation.outputs.writer`; :class:`MissionRun` runs them in order.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

from groundstation.coordination.bus import Agent, BusConfig, CoordinationBus
from groundstation.coordination.netmodel import LinkModel, parse_loss
from groundstation.coordination.security import GROUNDSTATION_USER, BusSecurity, SecurityError
from groundstation.coordination.state import CoordState
from groundstation.coordination.trigger import EventTrigger
from groundstation.guidance import make_guidance
from groundstation.mission import Mission
from groundstation.outputs import metrics
from groundstation.outputs.contract import LOGS_DIR, Summary
from groundstation.outputs.writer import ResultsWriter, path_polylines
from groundstation.run.agent import Command, HoldCommand, Observation, VehicleAgent
from groundstation.run.bringup import BringUp
from groundstation.run.frames import FrameClock, RunVehicle
from groundstation.run.interrupts import Interrupts, RunInterrupted
from groundstation.run.options import RunError, RunOptions
from groundstation.safety.filter import SafetyFilter
from groundstation.safety.monitor import SeparationMonitor
from groundstation.safety.pairs import partners
from groundstation.safety.plan import planned_pairs, resolved_settings
from groundstation.vehicles.fleet import Fleet
from groundstation.vehicles.link import LinkError, mavlink

BUS_WAIT_S = 5.0  # wall seconds a frame waits for a neighbour's coordination state
BRING_UP_WAIT_S = 60.0  # the same at frame 0, when agents in other processes may still be bringing up
AGENTS_APPEAR_S = 30.0  # agent mode: wall seconds for the other processes' agents to join the bus
PRESENCE_SLICE_S = 0.1  # wall seconds between looks at who is still on the bus while a frame waits


class MissionRun:
    def __init__(self, mission: Mission, options: RunOptions) -> None:
        self.mission = mission
        self.opt = options
        self.dt_s = 1.0 / mission.guidance_rate_hz
        self.frame_ms = int(round(1000.0 * self.dt_s))
        self.duration_s = options.duration_s or mission.duration_s
        self.seed = mission.network.seed if options.seed is None else options.seed
        self.out_dir = options.out_dir or Path("runs") / mission.name
        self.fleet = Fleet(self.out_dir / LOGS_DIR)
        self.t_s = 0.0
        self._fault_changes = mission.fault_changes()  # (t_s, vehicle, parameter, value), by time
        self._progress_shown = False
        paths = mission.paths()
        # Every vehicle a vehicle coordinates with at some time: its bus agent hears and waits for all of
        # them every frame (so which states arrived never depends on timing when the topology changes).
        self.neighbours = mission.heard()
        classes = mission.classes
        safety = resolved_settings(mission)  # (S4g) the common GNSS share resolved from the mission
        if safety.enabled:  # the safety filter hears every vehicle it could collide with, too
            for vid, others in partners(classes).items():
                self.neighbours[vid] = tuple(dict.fromkeys(self.neighbours[vid] + others))
        self.windows = mission.window_neighbours()
        self.static_neighbours = mission.neighbours()
        settings = mission.coordination.settings
        self.event_triggered = settings.event_triggered
        self.triggers: dict[str, EventTrigger] = {}
        self.last_sent: dict[str, int | None] = {}
        self.vehicles: dict[str, RunVehicle] = {}
        for vid in options.only or mission.ids:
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
                safety=SafetyFilter(
                    vid,
                    classes,
                    safety,
                    event_max_silence_s=settings.event_max_silence_s if self.event_triggered else None,
                    dt_s=self.dt_s,
                    lanes=paths,
                )
                if safety.enabled
                else None,
                **mission.agent_options(vid),
            )
            self.vehicles[vid] = RunVehicle(spec, agent)
            if self.event_triggered:
                self.triggers[vid] = EventTrigger(
                    settings.event_threshold_s,
                    settings.event_max_silence_s,
                    settings.prediction_horizon_s,
                    mission.schedule.total_s,
                    model=agent.progress_model,
                    # With the safety filter on, the state also goes out when the neighbours' prediction
                    # of the position would be off (docs/safety.md, S4e).
                    position_m=safety.event_position_m if safety.enabled else None,
                    velocity_mps=safety.event_velocity_mps if safety.enabled else None,
                )
            self.last_sent[vid] = None
        self.polylines = path_polylines(self.vehicles.values())  # for the recording and paths.json
        self.writer = ResultsWriter(self.out_dir)
        self.interrupts = Interrupts()
        self.interrupted_by: str | None = None  # the signal's name once one has stopped the run
        # The truth of separation, from the telemetry of the vehicles this process flies.
        self.separation = SeparationMonitor({vid: classes[vid] for vid in self.vehicles}, safety)
        self.writer.separation = self.separation
        self.clock = FrameClock(
            self.vehicles,
            dt_s=self.dt_s,
            frame_ms=self.frame_ms,
            clock=options.clock,
            speedup=options.speedup,
            fleet=self.fleet,
            attach=options.attach,
            lose=self._lose,
            interrupts=self.interrupts,
        )
        self.bring_up = BringUp(mission, options, self.vehicles, self.fleet, self.clock, self.event,
                                params_dir=self.out_dir)
        # Set when run() opens them.
        self.recorder = None
        self.bus: CoordinationBus | None = None
        self.bus_agents: dict[str, Agent] = {}
        self._remote_lost: set[str] = set()  # vehicles of other processes that stopped publishing
        self._rejections_seen: set[tuple[str, str]] = set()
        self._unknown_seen: set[str] = set()
        self._presence: dict[str, bool] = {}  # agent mode: remote vehicles' liveliness seen last frame
        self._finished: set[str] = set()  # agent mode: remote vehicles whose run ended (their event)
        self.bus_outages: list[dict] = []  # agent mode: a remote neighbour off the bus, from and to [s]

    # ----------------------------------------------------------------- events
    def event(self, vehicle: str | None, kind: str, text: str) -> None:
        self.writer.event(self.t_s, vehicle, kind, text)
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

    def _lose(self, v: RunVehicle, why: str) -> None:
        if v.lost_at_s is None:
            v.lost_at_s = self.t_s
            self.event(v.id, "lost", f"vehicle lost at t = {self.t_s:.1f} s: {why}")

    # ----------------------------------------------------------------- mission loop
    def _observation(self, v: RunVehicle) -> Observation:
        tel = v.mav.telemetry
        return Observation(
            self.t_s,
            tel.north_m + v.origin_north_m,
            tel.east_m + v.origin_east_m,
            tel.down_m,
            tel.vn_mps,
            tel.ve_mps,
            tel.yaw_rad,
            v.nav_std_m(),
        )

    def _true_frame(self, v: RunVehicle, obs: Observation) -> metrics.TrueFrame | None:
        """The vehicle's true state this frame in the mission frame (None without the simulator's truth)
        and the truth metrics on the segment its agent follows (after ``observe``)."""
        t = v.truth()
        track = v.agent.track
        if t is None or track is None:
            return None
        north, east = t.north_m + v.origin_north_m, t.east_m + v.origin_east_m
        k = track.segment_index
        proj = v.agent.path[k].project(north, east)
        return metrics.TrueFrame(
            dataclasses.replace(t, north_m=north, east_m=east),
            proj.cross_track_error_m,
            proj.gamma,
            v.agent.timetable.theta(k, proj.gamma_raw, track.finished),
        )

    def _command_sender(self, v: RunVehicle, cmd: Command) -> Callable[[], None]:
        link = v.mav
        if isinstance(cmd, HoldCommand):  # the hold point is in the mission frame, the vehicle's is local
            n0, e0 = v.origin_north_m, v.origin_east_m
            return lambda: link.send_position_yaw(cmd.north_m - n0, cmd.east_m - e0, cmd.down_m, cmd.yaw_rad)
        return lambda: link.send_velocity_yaw(cmd.vn_mps, cmd.ve_mps, cmd.vd_mps, cmd.yaw_rad)

    def _kill_due(self) -> None:
        """Test hook (--kill ID@T): SIGKILL a launched SITL once the sim time reaches T."""
        for vid, at in list(self.opt.kills.items()):
            if self.t_s >= at and self.fleet.alive(vid):
                os.kill(self.fleet.pid(vid), signal.SIGKILL)
                self.event(vid, "kill", f"SITL killed (test hook --kill {vid}@{at:g})")
                del self.opt.kills[vid]

    def _faults_due(self) -> None:
        """[[environment.faults]]: send the parameter changes due by this frame (mission time) to their
        vehicles; in lockstep each acts from the next frame's first physics step, on every run alike."""
        changes = self._fault_changes
        while changes and changes[0][0] <= self.t_s + 1e-9:
            t_s, vid, name, value = changes.pop(0)
            v = self.vehicles.get(vid)
            if v is None or not v.live:
                continue
            v.mav.send_param(name, value)
            self.event(vid, "fault", f"{name} = {value:g} (fault due at {t_s:g} s)")

    def _faults_now(self) -> bool:
        """Whether a fault's parameter change is due by this frame (``_faults_due`` sends it)."""
        return bool(self._fault_changes) and self._fault_changes[0][0] <= self.t_s + 1e-9

    def _publish(self, v: RunVehicle, obs: Observation, k: int) -> None:
        """This frame's coordination state of ``v`` (if due: event-triggered sending) and frame marker."""
        agent = v.agent
        ns = agent.neighbour_state()
        trigger = self.triggers.get(v.id)
        ned: tuple[float, float, float] | None = (obs.north_m, obs.east_m, obs.down_m)
        vel = (obs.vn_mps, obs.ve_mps)
        safety = agent.safety
        if safety is not None and not safety.in_range:
            ned = None  # nobody's filter uses this vehicle's position: progress alone triggers (S4n)
        near = safety is not None and safety.near  # near a partner: every period (S4n)
        if trigger is None or near or trigger.due(self.t_s, ns.theta_s, ned, vel):
            state = CoordState(
                v.id,
                ns.segment,
                ns.gamma,
                ns.gamma_rate,
                self.t_s,
                k,
                north_m=obs.north_m,
                east_m=obs.east_m,
                speed_mps=obs.speed_mps,
                theta_s=ns.theta_s,
                theta_rate=ns.theta_rate,
                z=ns.z,
                vn_mps=obs.vn_mps,
                ve_mps=obs.ve_mps,
                down_m=obs.down_m,
                nav_std_m=obs.nav_std_m,
            )
            self.bus_agents[v.id].publish(state)
            self.last_sent[v.id] = k
            if trigger is not None:
                trigger.sent(self.t_s, ns.theta_s, ns.theta_rate, (obs.north_m, obs.east_m, obs.down_m), vel)
        if self.event_triggered:
            self.bus_agents[v.id].publish_frame(k, self.last_sent[v.id])

    def _report_rejections(self) -> None:
        """What the bus refused since the last look, once per sender and reason, as events: a forged or
        stray publisher is seen, never believed."""
        assert self.bus is not None
        rejected, unknown = self.bus.rejections()
        for (sender, reason), count in sorted(rejected.items()):
            if (sender, reason) not in self._rejections_seen:
                self._rejections_seen.add((sender, reason))
                who = sender if sender in self.vehicles else None
                self.event(
                    who,
                    "rejected",
                    f"coordination state from {sender!r} rejected ({count}x so far): {reason}",
                )
        for vid in unknown:
            if vid not in self._unknown_seen:
                self._unknown_seen.add(vid)
                self.event(
                    None,
                    "unknown",
                    f"a liveliness token for {vid!r}, which is not a vehicle of mission "
                    f"{self.mission.name!r}: ignored (another mission or a stray process on the same bus?)",
                )

    def _neighbours_now(self) -> dict[str, tuple[str, ...]]:
        for start, end, table in self.windows:
            if start <= self.t_s < end:
                return table
        return self.static_neighbours

    def _record_truth(
        self, live: list[RunVehicle], truths: dict[str, metrics.TrueFrame | None]
    ) -> tuple[dict[str, float], float]:
        """Every live vehicle's true eps [s] and the fleet's true spread, from their own telemetry (the
        simulator's truth where there is one)."""
        thetas = {
            v.id: v.agent.theta_s if truths.get(v.id) is None else truths[v.id].theta_s for v in live
        }
        eps, spread = metrics.true_progress(
            thetas, self._neighbours_now(), self.mission.coordination.settings.include_self
        )
        following = any(not v.agent.finished for v in live)
        captured = all(v.agent.finished or self._captured(v, truths.get(v.id)) for v in live)
        self.writer.record_frame(self.t_s, spread, following, captured)
        return eps, spread

    @staticmethod
    def _captured(v: RunVehicle, truth: metrics.TrueFrame | None) -> bool:
        if truth is not None:
            return abs(truth.cross_track_m) <= metrics.CAPTURE_M
        return v.agent.track is not None and abs(v.agent.track.cross_track_error_m) <= metrics.CAPTURE_M

    def _record_separation(
        self, observations: dict[str, Observation], truths: dict[str, metrics.TrueFrame | None]
    ) -> None:
        """Every pair's true separation this frame (from telemetry: the simulator's truth where there is
        one); collisions and separation losses go to the event log (and Rerun)."""
        positions = {}
        for vid, o in observations.items():
            t = truths.get(vid)
            p = o if t is None else t.state
            positions[vid] = (p.north_m, p.east_m, p.down_m)
        for ev in self.separation.update(self.t_s, positions):
            self.event(ev.a, ev.kind, ev.text)
        if self.recorder is not None:
            self.recorder.log_separation(self.t_s, self.separation.latest)

    def fly(self) -> None:
        n_frames = int(round(self.duration_s / self.dt_s))
        lockstep = self.opt.clock == "lockstep"
        last_progress = -1.0
        bus_agents = self.bus_agents
        frames = self.event_triggered
        self.event(None, "start", "path following")
        for k in range(n_frames + 1):
            self.t_s = k * self.dt_s
            self._kill_due()
            live = [v for v in self.vehicles.values() if v.live]
            if not live:
                raise RunError("every vehicle was lost")
            observations: dict[str, Observation] = {}
            truths: dict[str, metrics.TrueFrame | None] = {}
            for v in live:
                obs = self._observation(v)
                observations[v.id] = obs
                v.agent.observe(obs)
                truths[v.id] = self._true_frame(v, obs)
                self._publish(v, obs, k)
            eps_true, spread = self._record_truth(live, truths)
            if self.opt.only is not None:
                self._watch_presence()
            self._record_separation(observations, truths)
            if lockstep:
                for v in live:
                    # Frame 0 also waits for agents in other processes to finish their bring-up.
                    bound = BUS_WAIT_S if k else BRING_UP_WAIT_S
                    others = self._wait_neighbours(bus_agents[v.id], v.id, k, bound, frames)
                    if others is not None:
                        late = bus_agents[v.id].missing(others, seq=k, frames=frames)
                        for n in late:
                            if n in self.vehicles:
                                continue
                            why = f"no coordination state for {bound:.0f} s"
                            if k == 0:
                                why += (
                                    " since the start, though its liveliness token is up: an agent that"
                                    " never started (a stale or phantom token?); going on without it"
                                )
                            self.event(n, "lost", why)
                            self._remote_lost.add(n)
            senders = {}
            # Each setpoint goes out as soon as it is computed (lockstep), unless a fault's parameter
            # change must reach a vehicle before this frame's setpoints do (_faults_due, below).
            early = k < n_frames and self.clock.may_send_early() and not self._faults_now()
            for v in live:
                heard = bus_agents[v.id].neighbour_states(self.t_s)
                # A lost neighbour's last state stays on the bus; coordinating with it would make the
                # others wait for a vehicle that is not coming.
                states = [s for vid, (s, _vis) in heard.items() if self._peer_alive(vid)]
                cmd = v.agent.command(states, self.dt_s)
                kind = self.writer.record(
                    self.t_s, v, observations[v.id], cmd, eps_true[v.id], spread, truths[v.id]
                )
                if v.agent.track is not None and v.agent.track.switched:
                    self.event(v.id, "segment", f"segment {v.agent.track.segment_index} ({kind})")
                senders[v.id] = self._command_sender(v, cmd)
                if early:
                    self.clock.send_early(v.id, senders[v.id])
            if k == n_frames:
                break
            if k % 10 == 0:
                self._report_rejections()
            if self._fault_changes:
                self._faults_due()
            self.clock.frame(senders)
            last_progress = self.show_progress(live, last_progress)
        self._clear_progress()
        if self.opt.only is not None and self.bus is not None:
            # Leaving the bus at the end of the run is no outage: say so before the tokens go.
            for vid in self.vehicles:
                self.bus.publish_event({"kind": "finished", "vehicle": vid, "t_s": self.t_s})

    def _wait_neighbours(
        self, agent: Agent, vid: str, k: int, bound_s: float, frames: bool
    ) -> list[str] | None:
        """Wait for the neighbour states of frame ``k``; None when all came, else the neighbours waited for.

        In short slices, so a neighbour that leaves the bus meanwhile (its process, or the router between
        us, went down) stops being waited for at once instead of after ``bound_s``."""
        deadline = time.monotonic() + bound_s
        while True:
            others = [n for n in self.neighbours[vid] if self._peer_alive(n)]
            remaining = deadline - time.monotonic()
            if agent.wait_for(
                others, seq=k, timeout_s=max(0.0, min(PRESENCE_SLICE_S, remaining)), frames=frames
            ):
                return None
            if remaining <= PRESENCE_SLICE_S:
                return others

    def _watch_presence(self) -> None:
        """Agent mode: a remote neighbour whose liveliness token went (its process, or a router between,
        is down) and came back is an outage: an event each way, and a row of the summary's bus_outages."""
        assert self.bus is not None
        for ev in self.bus.events():
            if ev.get("kind") == "finished" and isinstance(ev.get("vehicle"), str):
                self._finished.add(ev["vehicle"])
        alive = self.bus.alive()
        for vid in self.mission.ids:
            if vid in self.vehicles or vid in self._remote_lost or vid in self._finished:
                continue
            here = vid in alive
            was = self._presence.get(vid)
            if was is None:
                self._presence[vid] = here
                continue
            if was and not here:
                self.bus_outages.append({"vehicle": vid, "left_s": self.t_s, "back_s": None})
                self.event(vid, "bus", f"left the bus at t = {self.t_s:.1f} s (its agent or a router down)")
            elif here and not was:
                for row in reversed(self.bus_outages):
                    if row["vehicle"] == vid and row["back_s"] is None:
                        row["back_s"] = self.t_s
                        break
                self.event(vid, "bus", f"back on the bus at t = {self.t_s:.1f} s")
            self._presence[vid] = here

    def show_progress(self, live: list[RunVehicle], last_s: float, label: str = "") -> float:
        """The progress line (every 5 s of sim time on a terminal, 60 s in a log); returns when it was
        last shown."""
        every = 5.0 if sys.stdout.isatty() else 60.0
        if self.t_s - last_s < every:
            return last_s
        segs = " ".join(
            f"{v.id}:{v.agent.track.segment_index + 1}/{len(v.agent.path)}"
            for v in live
            if v.agent.track is not None
        )
        self.progress(f"  t={self.t_s:7.1f}/{self.duration_s:.0f} s  {label}segment {segs}")
        return self.t_s

    def _peer_alive(self, vehicle_id: str) -> bool:
        local = self.vehicles.get(vehicle_id)
        if local is not None:
            return local.live
        assert self.bus is not None
        return vehicle_id not in self._remote_lost and vehicle_id in self.bus.alive()

    def finish(self) -> None:
        """Hold every live vehicle at the end (flying ones land when the mission says so)."""
        for v in self.vehicles.values():
            if not v.live:
                continue
            try:
                if v.spec.profile.flies and self.mission.end_behaviour == "land":
                    v.mav.command(mavlink.MAV_CMD_NAV_LAND)
                    self.event(v.id, "land", "landing")
            except LinkError as exc:
                self.event(v.id, "error", str(exc))

    # ----------------------------------------------------------------- whole run
    def _bus_config(self) -> BusConfig:
        net = self.mission.network
        spec = net.bus
        link = LinkModel(parse_loss(net.loss_table()), net.delay_ms / 1000.0, net.jitter_ms / 1000.0)
        links = {
            (ls.sender, ls.receiver): LinkModel(
                parse_loss(dict(ls.loss)), ls.delay_ms / 1000.0, ls.jitter_ms / 1000.0
            )
            for ls in net.links
        }
        # Outage windows in sim time -> the frames (seq) whose states are lost.
        rate = self.mission.guidance_rate_hz
        outages: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for o in net.outages:
            first = max(0, math.ceil(o.start_s * rate - 1e-6))
            last = min(2**31, math.ceil(o.end_s * rate - 1e-6) - 1) if math.isfinite(o.end_s) else 2**31
            for pair in o.pairs:
                outages.setdefault(pair, []).append((first, last))
        return BusConfig(
            mission=self.mission.name,
            seed=self.seed,
            link=link,
            links=links,
            outages={pair: tuple(r) for pair, r in outages.items()},
            listen=self.opt.bus_listen or spec.listen,
            connect=self.opt.bus_connect or spec.connect,
            mode=self.opt.bus_mode or spec.mode,
            security=self.opt.bus_security or self._mission_security(),
            vehicles=tuple(self.mission.ids),
        )

    def _mission_security(self) -> BusSecurity | None:
        """The ``[network.bus]`` security files, relative to the mission file, ``{vehicle}`` the vehicle
        this process runs (``groundstation`` for several)."""
        spec = self.mission.network.bus
        names = ("credentials_file", "tls_ca_file", "tls_cert_file", "tls_key_file")
        if all(getattr(spec, n) is None for n in names):
            return None
        source = Path(self.mission.source)
        base = source.parent if source.is_file() else Path.cwd()
        who = self.opt.only[0] if self.opt.only and len(self.opt.only) == 1 else GROUNDSTATION_USER

        def path(name: str) -> Path | None:
            value = getattr(spec, name)
            return None if value is None else base / value.replace("{vehicle}", who)

        try:
            return BusSecurity(
                credentials=path("credentials_file"),
                tls_ca=path("tls_ca_file"),
                tls_cert=path("tls_cert_file"),
                tls_key=path("tls_key_file"),
            )
        except SecurityError as exc:
            raise RunError(f"{self.mission.source}: network.bus: {exc}") from None

    def run(self) -> Summary:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        config = self._bus_config()
        if self.opt.record:
            from groundstation.outputs.recorder import RunRecorder  # loads Rerun: only when recording

            self.recorder = RunRecorder(
                self.out_dir,
                self.mission.name,
                {vid: v.spec.vehicle_class for vid, v in self.vehicles.items()},
                viewer=self.opt.viewer,
            )
            self.recorder.log_paths({vid: [tuple(p) for p in pts] for vid, pts in self.polylines.items()})
            self.writer.recorder = self.recorder
        wall0 = time.monotonic()
        try:
            with self.interrupts, CoordinationBus(config, agents=()) as bus:
                self.bus = bus
                self.bus_agents = {vid: bus.agent(vid, self.neighbours[vid]) for vid in self.vehicles}
                try:
                    if self.opt.only is not None:
                        others = [vid for vid in self.mission.ids if vid not in self.vehicles]
                        if not bus.wait_alive(others, timeout_s=AGENTS_APPEAR_S):
                            raise RunError(
                                f"agents for {others} did not appear on the bus within "
                                f"{AGENTS_APPEAR_S:.0f} s"
                            )
                        self.interrupts.check()
                    for planned in planned_pairs(self.mission):  # before anything moves
                        self.event(None, "plan", planned.text())
                    self.bring_up.run()
                    self.fly()
                    self.finish()
                except (RunInterrupted, KeyboardInterrupt) as exc:
                    # KeyboardInterrupt: a second signal, or a run outside the main thread.
                    name = exc.args[0] if isinstance(exc, RunInterrupted) else "SIGINT"
                    self.interrupted_by = name
                    self.event(
                        None, "interrupt", f"{name} at t = {self.t_s:.1f} s: vehicles to their safe mode"
                    )
                    self._safe_hold()
                summary = self.writer.summary(
                    self.mission,
                    seed=self.seed,
                    clock=self.opt.clock,
                    duration_s=self.duration_s,
                    vehicles=self.vehicles.values(),
                    link_counters=bus.counters().links,
                    published={vid: a.published for vid, a in self.bus_agents.items()},
                    interrupted_by=self.interrupted_by,
                    bus_counters=bus.counters(),
                    sim_time_reached_s=self.t_s if self.interrupted_by else None,
                )
                if self.opt.only is not None:
                    summary["bus_outages"] = self.bus_outages
                    end_s = self.t_s
                    summary["truth"]["neighbour_off_bus_s"] = sum(
                        (end_s if r["back_s"] is None else r["back_s"]) - r["left_s"]
                        for r in self.bus_outages
                    )
                self.writer.write(summary, self.polylines)
        finally:
            for v in self.vehicles.values():
                if v.link is not None:
                    v.link.close()
            self.fleet.stop()
            if self.recorder is not None:
                self.recorder.close()
        reached_s = self.t_s if self.interrupted_by else self.duration_s
        self.writer.write_runinfo(time.monotonic() - wall0, reached_s)
        return summary

    def _safe_hold(self) -> None:
        """Every live vehicle to its class's safe mode (groundstation.profiles), or LAND for a flying one
        when the mission ends by landing."""
        for v in self.vehicles.values():
            if not v.live:
                continue
            mode = v.spec.profile.safe_mode
            if v.spec.profile.flies and self.mission.end_behaviour == "land":
                mode = "LAND"
            try:
                v.mav.set_mode(mode)
                self.event(v.id, "mode", f"{mode} (interrupted)")
            except LinkError as exc:
                self.event(v.id, "error", f"could not switch to {mode}: {exc}")

"""One vehicle's agent: path tracker + guidance + coordinator -> a setpoint (a velocity, or a position
hold once past the end of the path).

Pure (no I/O): the run loop feeds it telemetry and neighbour states and sends what it returns, so the
same agent runs inside the ground station or alone on a companion computer. What differs between
vehicle classes comes from the class's profile (groundstation.profiles).

Progress. Every observation gives the vehicle's gamma on its segment (eq. 71-72), the gamma rate OF THAT
SEGMENT from the along-track speed (on a switch frame the new segment's, never the old one's), and its
place on the fleet's schedule, theta [s] and its rate (groundstation.coordination.schedule).

Speed. The reference is the feed-forward speed u_ff plus v_corr: u_ff is the vehicle's speed on the
schedule (the speed profile), changed at each boundary by a transition planned on the speed loop's
model (groundstation.coordination.transitions), so the loop's lag does not show up as a progress error at each
switch, and shaped to the fleet's slowest speed loop, so that every vehicle follows the profile alike;
with ``feed_forward = false`` it is the nominal speed (the report's form). The reference is rate
limited both ways (the profile's ``speed_ramp_mps2``).

Safety. With a safety filter (groundstation.safety.filter) the velocity of eq. 59 is the filter's
nominal command: it returns the nearest command that keeps every neighbour heard on the bus at its
distance, within the class's limits. Guidance and coordination run on untouched (the filter is after
them), so when the conflict is over the nominal command is simply let through again: the vehicle
rejoins its path by guidance and the schedule by the coordination law, which sees the delay as a
progress error.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from groundstation.angles import wrap_pi
from groundstation.coordination import Coordinator, NeighbourState
from groundstation.coordination.prediction import NO_MODEL, ProgressModel
from groundstation.coordination.schedule import Timetable
from groundstation.coordination.transitions import Transition, matched_loop, plan_profile
from groundstation.guidance import Guidance, VehicleKinematics
from groundstation.guidance.offset import LaneOffset, offset_track
from groundstation.mission.path import Path, PathTracker, TrackState
from groundstation.profiles import VehicleProfile
from groundstation.safety.filter import SafetyFilter


@dataclass(frozen=True, slots=True)
class Observation:
    """What the agent needs of one telemetry frame, in the mission's NED frame."""

    t_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    yaw_rad: float
    # Horizontal position uncertainty [m, 1 sigma] (the safety layer's S4g); None: the position is exact.
    nav_std_m: float | None = None

    @property
    def speed_mps(self) -> float:
        return math.hypot(self.vn_mps, self.ve_mps)


@dataclass(frozen=True, slots=True)
class Command:
    """What the agent decided for one guidance period: the setpoint (a subclass) with its yaw, and the
    quantities behind it (logged)."""

    yaw_rad: float
    heading_ref_rad: float
    speed_ref_mps: float
    v_corr_mps: float
    eps: float
    feed_forward_mps: float  # u_ff: the speed v_corr is added to


@dataclass(frozen=True, slots=True)
class VelocityCommand(Command):
    """Following the path: the speed reference along the heading reference, as NED velocity (eq. 59)."""

    vn_mps: float
    ve_mps: float
    vd_mps: float
    safety_dev_mps: float = 0.0  # how far the safety filter moved the velocity from guidance's [m/s]


@dataclass(frozen=True, slots=True)
class HoldCommand(Command):
    """Past the end of the path: hold at its end point (mission-frame NED position)."""

    north_m: float
    east_m: float
    down_m: float


class VehicleAgent:
    def __init__(
        self,
        vehicle_id: str,
        profile: VehicleProfile,
        path: Path,
        guidance: Guidance,
        coordinator: Coordinator,
        nominal_speed_mps: float,
        *,
        altitude_m: float | None = None,
        timetable: Timetable | None = None,
        feed_forward: bool = False,
        segment_speeds_mps: tuple[float, ...] | None = None,
        match_speed_loop: tuple[float, float] | None = None,
        speed_plan: tuple[list[Transition], ProgressModel] | None = None,
        safety: SafetyFilter | None = None,
    ) -> None:
        """``timetable``: the vehicle's part of the fleet's schedule (None: one built from its own path at
        its nominal speed); ``feed_forward``: fly the schedule's speed profile; ``segment_speeds_mps``:
        the nominal speed per segment without the profile (default: ``nominal_speed_mps`` everywhere);
        ``match_speed_loop``: (dead time, time constant) [s] of the fleet's slowest speed loop; the
        feed-forward is delayed and lagged by what this vehicle's own loop lacks of it, so every vehicle
        follows a change of the speed profile (and the start from rest) alike; ``speed_plan``: the
        profile's transitions and progress model as the mission planned them (default: planned here);
        ``safety``: the safety filter between guidance and the setpoint (None: none)."""
        self.vehicle_id = vehicle_id
        self.profile = profile
        self.path = path
        self.tracker = PathTracker(path)
        self.guidance = guidance
        self.coordinator = coordinator
        self.nominal_speed_mps = nominal_speed_mps
        self.max_speed_mps = profile.max_speed_mps
        self.down_ref_m = -(altitude_m or 0.0)
        self.track: TrackState | None = None
        self.obs: Observation | None = None
        self.gamma_rate = 0.0  # d(gamma)/dt on the current segment [1/s]
        if timetable is None:
            lengths = tuple(seg.length_m for seg in path.segments)
            taus = tuple(length / nominal_speed_mps for length in lengths)
            starts = tuple(sum(taus[:k]) for k in range(len(taus)))
            timetable = Timetable(starts, taus, lengths)
        self.timetable = timetable
        self.theta_s = 0.0  # progress on the schedule [s]
        self.theta_rate = 0.0  # [s/s]
        self.feed_forward = feed_forward
        self._segment_speeds = segment_speeds_mps
        loop, self._extra_dead_s, self._extra_tau_s = matched_loop(
            profile.speed_dead_time_s,
            profile.speed_time_constant_s,
            profile.speed_ramp_mps2,
            profile.max_speed_mps,
            match_speed_loop,
        )
        self._ff_queue: list[float] = []  # the extra dead time, one entry per frame
        self._ff_mps = 0.0  # the extra lag's state (the vehicle starts at rest)
        # Each segment boundary's speed transition, planned on the (matched) speed loop's model.
        if not feed_forward:
            speed_plan = ([], NO_MODEL)
        elif speed_plan is None:
            speed_plan = plan_profile(loop, timetable)
        self._transitions, self.progress_model = speed_plan
        speeds = timetable.speeds_mps
        self._next_boundary = 1  # the first boundary whose transition has not started
        self._base_mps = speeds[0]  # the profile's speed the vehicle is going to
        self._pulse_until_s = -math.inf
        self._pulse_mps = 0.0
        # The profile's per-frame numbers, read once (command() runs every frame for every vehicle).
        self._ramp_mps2 = profile.speed_ramp_mps2
        self._flight = profile.flight
        self._latches_yaw = profile.latches_yaw
        self._latched_yaw_rad: float | None = None  # the yaw held for the whole mission (latches_yaw)
        self._speed_cmd_mps: float | None = None  # the ramped speed reference of the last period
        self.safety = safety
        self.lane_offset = LaneOffset()  # the lane held while passing a vehicle ahead (S9)

    @property
    def finished(self) -> bool:
        return self.track is not None and self.track.finished

    def observe(self, obs: Observation) -> TrackState:
        track = self.tracker.update(obs.north_m, obs.east_m)
        k = track.segment_index
        if track.finished:
            self.gamma_rate = 0.0
        else:
            # The rate of THIS segment from the along-track speed: right on a switch frame too.
            self.gamma_rate = self.path[k].gamma_rate(
                track.path_heading_rad, track.cross_track_error_m, obs.vn_mps, obs.ve_mps
            )
        self.theta_s = self.timetable.theta(k, track.gamma_raw, track.finished)
        self.theta_rate = self.timetable.theta_rate(k, self.gamma_rate)
        self.track, self.obs = track, obs
        if self._latched_yaw_rad is None:
            self._latched_yaw_rad = obs.yaw_rad  # latched once, at the first observation
        return track

    @property
    def eps_belief_s(self) -> float:
        """The coordinator's eps in seconds of schedule (segment progress: a segment fraction x the own
        segment's duration; whole-path: x the schedule's length)."""
        c = self.coordinator
        if c.settings.progress == "schedule":
            return c.eps
        if c.settings.whole_path != "off":
            return c.eps * self.timetable.total_s
        k = self.track.segment_index if self.track is not None else 0
        return c.eps * self.timetable.durations_s[k]

    def neighbour_state(self) -> NeighbourState:
        """This vehicle's coordination state after the last observation (what goes on the wire)."""
        assert self.track is not None and self.obs is not None, "observe() first"
        return NeighbourState(
            self.vehicle_id,
            self.track.segment_index,
            self.track.gamma,
            self.gamma_rate,
            self.obs.t_s,
            self.theta_s,
            self.theta_rate,
            self.coordinator.law.z,
        )

    def _profile_command(self) -> float:
        """The speed profile's command now: each boundary's transition
        (groundstation.coordination.transitions) starts when the vehicle's own theta is its lead short
        of the boundary."""
        tt = self.timetable
        t = self.obs.t_s if self.obs is not None else 0.0
        while self._next_boundary < len(tt.starts_s):
            b = self._next_boundary
            tr = self._transitions[b - 1]
            if self.theta_s < tt.starts_s[b] - tr.lead_s:
                break
            self._base_mps = tt.speeds_mps[b]
            self._pulse_until_s = t + tr.pulse_s
            self._pulse_mps = tr.pulse_mps
            self._next_boundary += 1
        return self._pulse_mps if t < self._pulse_until_s else self._base_mps

    def feed_forward_mps(self, dt_s: float = 0.0) -> float:
        """u_ff: the speed profile's command (shaped to the fleet's slowest speed loop, advanced by
        ``dt_s``), or the nominal speed."""
        if self.feed_forward:
            target = self._profile_command()
            if self._extra_dead_s <= 0.0 and self._extra_tau_s <= 0.0:
                return target
            if dt_s > 0.0:
                self._ff_queue.append(target)
                frames = int(round(self._extra_dead_s / dt_s))
                delayed = self._ff_queue.pop(0) if len(self._ff_queue) > frames else 0.0
                self._ff_mps += dt_s / (self._extra_tau_s + dt_s) * (delayed - self._ff_mps)
            return self._ff_mps
        if self._segment_speeds is not None and self.track is not None:
            return self._segment_speeds[self.track.segment_index]
        return self.nominal_speed_mps

    @property
    def profile_speed_mps(self) -> float:
        """The speed profile's speed the vehicle is on (or going to): what v_corr is scaled by."""
        return self._base_mps if self.feed_forward else self.nominal_speed_mps

    def command(self, neighbour_states: Iterable[NeighbourState], dt_s: float) -> Command:
        assert self.track is not None and self.obs is not None, "observe() first"
        track, obs = self.track, self.obs
        neighbour_states = list(neighbour_states)  # the coordinator's and the safety filter's
        u_ff = self.feed_forward_mps(dt_s)
        v_corr = self.coordinator.update(
            track.segment_index,
            track.gamma,
            obs.t_s,
            neighbour_states,
            dt_s,
            theta_s=self.theta_s,
            feed_forward_mps=u_ff,
            profile_speed_mps=self.profile_speed_mps,
        )
        eps = self.coordinator.eps
        if track.finished:
            return self._hold(track, obs, neighbour_states, v_corr, eps, u_ff, dt_s)
        course = math.atan2(obs.ve_mps, obs.vn_mps) if obs.speed_mps > 0.05 else None
        speed_ref = min(max(u_ff + v_corr, 0.0), self.max_speed_mps)
        prev = obs.speed_mps if self._speed_cmd_mps is None else self._speed_cmd_mps
        step = self._ramp_mps2 * dt_s  # symmetric: the reference never moves faster than this either way
        speed_ref = min(max(speed_ref, prev - step), prev + step)
        self._speed_cmd_mps = speed_ref
        kin = VehicleKinematics(obs.north_m, obs.east_m, obs.yaw_rad, obs.speed_mps, course)
        own_ned = (obs.north_m, obs.east_m, obs.down_m)
        neighbours = []
        guided = track
        if self.safety is not None:
            neighbours = self.safety.neighbours(neighbour_states, obs.t_s, own_ned, obs.nav_std_m)
            # (S9) A vehicle ahead on the own lane is passed on a lane offset to one side.
            target, rate = self.safety.passing.request(
                own_ned,
                track.cross_track_error_m,
                track.path_heading_rad,
                speed_ref,
                self.profile_speed_mps,
                self.lane_offset.offset_m,
                neighbours,
            )
            if not self.safety.passing.passes:
                # (S11) No pass: partners abeam on lanes too close for the filter's distance spread out.
                target = self.safety.spacing.request(
                    own_ned, track.cross_track_error_m, track.path_heading_rad, obs.nav_std_m, neighbours
                )
            before = self.lane_offset.offset_m
            guided = offset_track(track, self.lane_offset.step(target, rate, dt_s))
            # (S9c) While the offset moves at w the vehicle crosses at w too: sqrt(U^2 + w^2) keeps its
            # along-track speed U, so the pass costs the schedule nothing (within the top speed).
            w = (self.lane_offset.offset_m - before) / dt_s
            if w != 0.0:
                speed_ref = min(math.hypot(speed_ref, w), self.max_speed_mps)
        out = self.guidance.update(guided, kin, speed_ref, dt_s)
        heading = out.heading_ref_rad
        # eq. 59: the speed reference along the heading reference, as NED velocity.
        vn = speed_ref * math.cos(heading)
        ve = speed_ref * math.sin(heading)
        vd = self._altitude_rate(obs)
        dev = 0.0
        if self.safety is not None:
            res = self.safety.filter(
                own_ned, (obs.vn_mps, obs.ve_mps), obs.yaw_rad, (vn, ve), vd, neighbours, dt_s
            )
            if res.active:
                vn, ve, dev = res.vn_mps, res.ve_mps, res.deviation_mps
                if res.heading_rad is not None:
                    heading = res.heading_rad
                elif math.hypot(vn, ve) > 0.05:
                    heading = math.atan2(ve, vn)
        return VelocityCommand(self._yaw(heading), heading, speed_ref, v_corr, eps, u_ff, vn, ve, vd, dev)

    def _altitude_rate(self, obs: Observation) -> float:
        """Altitude hold: climb rate = gain x altitude error, limited (0 for a surface vehicle)."""
        flight = self._flight
        if flight is None:
            return 0.0
        limit = flight.altitude_rate_limit_mps
        return max(-limit, min(limit, flight.altitude_gain_1ps * (self.down_ref_m - obs.down_m)))

    def _hold(
        self,
        track: TrackState,
        obs: Observation,
        neighbour_states: list[NeighbourState],
        v_corr: float,
        eps: float,
        u_ff: float,
        dt_s: float,
    ) -> Command:
        """Past the end of the path: hold at its end point. With safety on the hold goes through the
        filter too (S10), as the velocity toward the end point a position loop would fly (gain 1 / the
        speed loop's lag) within the vehicle's nominal speed: at its point that is 0, which meets every
        neighbour's constraint while the pair is outside its minimum, so a holder stands on and the
        others give way to it; one flying back to its point (it overshot, or ended a pass off its
        path) is kept from others as on its path. While a constraint binds the filter's velocity is
        sent instead of the position, and the hold resumes once nothing binds."""
        end_n, end_e = self.path.end
        heading = track.path_heading_rad
        # Positional, in field order (yaw, heading ref, speed ref, v_corr, eps, u_ff, then the setpoint):
        # this runs every frame for every vehicle.
        hold = HoldCommand(self._yaw(heading), heading, 0.0, v_corr, eps, u_ff, end_n, end_e, self.down_ref_m)
        if self.safety is None:
            return hold
        own_ned = (obs.north_m, obs.east_m, obs.down_m)
        gain = 1.0 / max(self.profile.speed_lag_s, dt_s)
        vn, ve = gain * (end_n - obs.north_m), gain * (end_e - obs.east_m)
        size, top = math.hypot(vn, ve), self.nominal_speed_mps
        if size > top:
            vn, ve = vn * top / size, ve * top / size
        vd = self._altitude_rate(obs)
        neighbours = self.safety.neighbours(neighbour_states, obs.t_s, own_ned, obs.nav_std_m)
        res = self.safety.filter(
            own_ned, (obs.vn_mps, obs.ve_mps), obs.yaw_rad, (vn, ve), vd, neighbours, dt_s
        )
        if res.binding is None:
            return hold
        if res.heading_rad is not None:
            heading = res.heading_rad
        elif math.hypot(res.vn_mps, res.ve_mps) > 0.05:
            heading = math.atan2(res.ve_mps, res.vn_mps)
        return VelocityCommand(
            self._yaw(heading), heading, 0.0, v_corr, eps, u_ff, res.vn_mps, res.ve_mps, vd, res.deviation_mps
        )

    def _yaw(self, heading_rad: float) -> float:
        if self._latches_yaw and self._latched_yaw_rad is not None:
            return self._latched_yaw_rad
        return wrap_pi(heading_rad)

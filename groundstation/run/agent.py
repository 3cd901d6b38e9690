"""One vehicle's agent: path tracker + guidance + coordinator -> a setpoint (a velocity, or a position
hold once past the end of the path).

Pure (no I/O): the run loop feeds it telemetry and neighbour states and sends what it returns, so the
same agent runs inside the ground station or alone on a companion computer. What differs between
vehicle classes comes from the class's profile (groundstation.profiles).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from groundstation.angles import wrap_pi
from groundstation.coordination import Coordinator, NeighbourState
from groundstation.guidance import Guidance, VehicleKinematics
from groundstation.mission.path import Path, PathTracker, TrackState
from groundstation.profiles import VehicleProfile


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


@dataclass(frozen=True, slots=True)
class VelocityCommand(Command):
    """Following the path: the speed reference along the heading reference, as NED velocity (eq. 59)."""

    vn_mps: float
    ve_mps: float
    vd_mps: float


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
    ) -> None:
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
        self._prev: tuple[float, int, float] | None = None  # (t, segment, gamma) for gamma_rate
        self.gamma_rate = 0.0
        # The profile's per-frame numbers, read once (command() runs every frame for every vehicle).
        self._ramp_mps2 = profile.speed_ramp_mps2
        self._flight = profile.flight
        self._latches_yaw = profile.latches_yaw
        self._latched_yaw_rad: float | None = None  # the yaw held for the whole mission (latches_yaw)
        self._speed_cmd_mps: float | None = None  # the ramped speed reference of the last period

    @property
    def finished(self) -> bool:
        return self.track is not None and self.track.finished

    def observe(self, obs: Observation) -> TrackState:
        track = self.tracker.update(obs.north_m, obs.east_m)
        if self._prev is not None and obs.t_s > self._prev[0]:
            t0, seg0, g0 = self._prev
            if seg0 == track.segment_index:
                self.gamma_rate = (track.gamma - g0) / (obs.t_s - t0)
        self._prev = (obs.t_s, track.segment_index, track.gamma)
        self.track, self.obs = track, obs
        if self._latched_yaw_rad is None:
            self._latched_yaw_rad = obs.yaw_rad  # latched once, at the first observation
        return track

    def command(self, neighbour_states: Iterable[NeighbourState], dt_s: float) -> Command:
        assert self.track is not None and self.obs is not None, "observe() first"
        track, obs = self.track, self.obs
        v_corr = self.coordinator.update(track.segment_index, track.gamma, obs.t_s, neighbour_states, dt_s)
        eps = self.coordinator.eps
        if track.finished:
            end_n, end_e = self.path.end
            # Positional, in field order (yaw, heading ref, speed ref, v_corr, eps, then the setpoint):
            # this runs every frame for every vehicle.
            return HoldCommand(
                self._yaw(track.path_heading_rad),
                track.path_heading_rad,
                0.0,
                v_corr,
                eps,
                end_n,
                end_e,
                self.down_ref_m,
            )
        speed_ref = min(max(self.nominal_speed_mps + v_corr, 0.0), self.max_speed_mps)
        prev = obs.speed_mps if self._speed_cmd_mps is None else self._speed_cmd_mps
        speed_ref = min(speed_ref, prev + self._ramp_mps2 * dt_s)
        self._speed_cmd_mps = speed_ref
        course = math.atan2(obs.ve_mps, obs.vn_mps) if obs.speed_mps > 0.05 else None
        kin = VehicleKinematics(obs.north_m, obs.east_m, obs.yaw_rad, obs.speed_mps, course)
        out = self.guidance.update(track, kin, speed_ref, dt_s)
        heading = out.heading_ref_rad
        # eq. 59: the speed reference along the heading reference, as NED velocity.
        vn = speed_ref * math.cos(heading)
        ve = speed_ref * math.sin(heading)
        vd = 0.0
        flight = self._flight
        if flight is not None:  # altitude hold: climb rate = gain x altitude error, limited
            err = self.down_ref_m - obs.down_m
            limit = flight.altitude_rate_limit_mps
            vd = max(-limit, min(limit, flight.altitude_gain_1ps * err))
        return VelocityCommand(self._yaw(heading), heading, speed_ref, v_corr, eps, vn, ve, vd)

    def _yaw(self, heading_rad: float) -> float:
        if self._latches_yaw and self._latched_yaw_rad is not None:
            return self._latched_yaw_rad
        return wrap_pi(heading_rad)

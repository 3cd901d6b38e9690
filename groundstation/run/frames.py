"""The frame clock: one guidance period ("frame") at a time, every live vehicle gets its setpoint, then
the clock waits for the frame to end.

Lockstep: a SITL advances one frame per setpoint, so the end of the frame is the vehicle's
LOCAL_POSITION_NED stamped one frame after the telemetry the setpoint was computed from; a vehicle
that sends none within TELEMETRY_TIMEOUT_S of wall time is lost. Real-time and speed-up: the frame ends
on the wall clock (1 / rate of a frame), and a launched SITL whose process has exited is lost.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from groundstation.mission import VehicleSpec
from groundstation.outputs import metrics
from groundstation.run.agent import VehicleAgent
from groundstation.run.interrupts import Interrupts
from groundstation.vehicles.fleet import Fleet
from groundstation.vehicles.link import LinkError, VehicleLink
from groundstation.vehicles.truth import TruthState, geodetic_to_local

TELEMETRY_TIMEOUT_S = 5.0  # wall seconds without the frame's telemetry before a vehicle counts as lost


@dataclass
class RunVehicle:
    """One vehicle of the run: its mission entry, its agent, its link and what the run learnt of it."""

    spec: VehicleSpec
    agent: VehicleAgent
    link: VehicleLink | None = None
    samples: list[metrics.Sample] = field(default_factory=list)
    lost_at_s: float | None = None
    sent_at_ms: int = -1  # time_boot_ms of the frame the last setpoint was sent in
    # The simulator's truth (SIM_STATE, groundstation.vehicles.truth): asked for when the vehicle
    # navigates on an estimate; ``home`` = (lat_deg, lon_deg, alt_m) of its local origin, as its SITL got it.
    truth_wanted: bool = False
    home: tuple[float, float, float] | None = None
    # Mission-frame NED position of the vehicle's local origin (its own home, where it starts).
    origin_north_m: float = field(init=False)
    origin_east_m: float = field(init=False)
    _last_h_acc_m: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self.origin_north_m = self.spec.start.north_m
        self.origin_east_m = self.spec.start.east_m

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

    def truth(self) -> TruthState | None:
        """The true state of the frame the last LOCAL_POSITION_NED belongs to, in the vehicle's local
        NED frame; None when not asked for, or when no SIM_STATE came with that frame."""
        if not self.truth_wanted or self.home is None or self.link is None:
            return None
        tel = self.link.telemetry
        if tel.truth_time_boot_ms != tel.time_boot_ms or tel.time_boot_ms < 0:
            return None
        north, east, down = geodetic_to_local(
            self.home, tel.truth_lat_deg, tel.truth_lon_deg, tel.truth_alt_m
        )
        return TruthState(
            north,
            east,
            down,
            tel.truth_vn_mps,
            tel.truth_ve_mps,
            tel.truth_vd_mps,
            tel.truth_roll_rad,
            tel.truth_pitch_rad,
            tel.truth_yaw_rad,
        )

    def nav_std_m(self) -> float | None:
        """The vehicle's horizontal position uncertainty [m, 1 sigma] for the safety layer (S4g): its
        GNSS's reported accuracy while it navigates on an estimate (the last one reported, through a
        fix loss), None on the simulator's truth (exact) or before any GPS_RAW_INT."""
        if not self.truth_wanted or self.link is None:
            return None
        h_acc = self.link.telemetry.gnss_h_acc_m
        if h_acc == h_acc:  # not NaN
            self._last_h_acc_m = h_acc
        return self._last_h_acc_m


class FrameClock:
    """Runs frames over ``vehicles``; ``lose(vehicle, why)`` is called when a vehicle stops answering."""

    def __init__(
        self,
        vehicles: dict[str, RunVehicle],
        *,
        dt_s: float,
        frame_ms: int,
        clock: str,
        speedup: float,
        fleet: Fleet,
        attach: bool,
        lose: Callable[[RunVehicle, str], None],
        interrupts: Interrupts | None = None,
    ) -> None:
        self.vehicles = vehicles
        self.dt_s = dt_s
        self.frame_ms = frame_ms
        self.lockstep = clock == "lockstep"
        self.rate = speedup if clock == "speedup" else 1.0
        self.fleet = fleet
        self.attach = attach
        self.lose = lose
        self.interrupts = interrupts
        self.wall0_s = time.monotonic()
        self.frames = 0
        self._sent_early: set[str] = set()

    def start(self) -> None:
        """Frame 0 starts now (pacing counts from here)."""
        self.wall0_s = time.monotonic()
        self.frames = 0

    def may_send_early(self) -> bool:
        """Whether this frame's setpoints may go out one by one as they are computed (``send_early``):
        in lockstep, where a SITL computes its frame while the ground station computes the next
        vehicle's setpoint (the same numbers: a setpoint depends only on this frame's telemetry and
        states), and only when no signal is pending, so that the frame boundary still comes first."""
        return self.lockstep and not (self.interrupts is not None and self.interrupts.requested)

    def send_early(self, vid: str, send: Callable[[], None]) -> None:
        """Send ``vid``'s setpoint of this frame now (if ``may_send_early``); ``frame`` waits for it."""
        v = self.vehicles[vid]
        if v.live:
            v.sent_at_ms = v.mav.telemetry.time_boot_ms
            send()
        self._sent_early.add(vid)

    def frame(self, senders: dict[str, Callable[[], None]]) -> None:
        """Send each vehicle its setpoint for this frame (those not sent early), then wait for
        (lockstep) or pace to the next.

        A signal that came since the last frame raises RunInterrupted here, before anything is sent:
        frames are never cut half-way (groundstation.run.interrupts). A frame whose setpoints began to go
        out early is completed first; the next frame's boundary then raises."""
        early, self._sent_early = self._sent_early, set()
        if self.interrupts is not None and not early:
            self.interrupts.check()
        for vid, send in senders.items():
            v = self.vehicles[vid]
            if not v.live or vid in early:
                continue
            v.sent_at_ms = v.mav.telemetry.time_boot_ms
            send()
        if self.lockstep:
            for vid in senders:
                v = self.vehicles[vid]
                if not v.live:
                    continue
                try:
                    v.mav.wait_position_after(v.sent_at_ms + self.frame_ms, TELEMETRY_TIMEOUT_S)
                except LinkError as exc:
                    self.lose(v, str(exc))
        else:
            target = self.wall0_s + (self.frames + 1) * self.dt_s / self.rate
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for v in self.vehicles.values():
                if v.live:
                    try:
                        v.mav.pump()
                    except LinkError as exc:
                        self.lose(v, str(exc))
                        continue
                    if not self.attach and v.spec.connection == "launch" and not self.fleet.alive(v.id):
                        self.lose(v, "SITL process exited")
        self.frames += 1

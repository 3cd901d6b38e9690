"""Quadcopter inner loops (report section 4.3): the cascade from a setpoint to four rotor speeds.

    horizontal velocity (Table 4) or position (Table 5), in the yaw frame -> roll/pitch refs
    altitude (eq. 60, Table 6) or climb rate                              -> u1
    attitude (Table 7) -> Euler-rate refs -> body-rate refs (inverse of eq. 39)
    body rates (Table 8)                                                  -> u2, u3, u4
    yaw headroom, then mixer (eq. 61, each w^2 clamped to [0, w_max^2])  -> w1..w4

Signs (NED, body x forward, y right, z down): a forward velocity needs a nose-down (negative)
pitch, a rightward one a positive roll, so the x-axis loops feed minus their output into the
pitch reference (the report writes the same thing with negative gains in Tables 4 and 5).
Departures from the report, each for a reason:

- the attitude loop's outputs are Euler-angle rates, turned into body rates with the inverse of
  eq. 39, rather than fed to the body-rate loop as they are: identical near level, and it keeps a
  yaw step decoupled when roll and pitch are held at pi/4 (the report's Fig. 13 scenario);
- the yaw torque is limited to the rotors' headroom left by u1..u3 before the mixer
  (``yaw_headroom``): with eq. 61's per-rotor clamp alone, a saturated yaw command during the
  Fig. 13 yaw step drove rotors to 0 and cost roll/pitch control;
- the position error is clipped (``QuadGains.position_error_max_m``) so far targets are approached
  at a bounded tilt;
- the position loop's damping acts on the yaw-frame velocity (the report: body velocity);
- gains live in ``autopilot/params/<name>.toml``, in SI/radians; see that file for retuned values.

Only what the firmware knows of the airframe (``QuadAirframe``) is used; never the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from autopilot import PARAMS_DIR, paramfile
from autopilot.nav import NavState
from autopilot.pid import Pid, PidGains

HORIZONTAL_MODES = ("velocity", "position", "attitude")
VERTICAL_MODES = ("altitude", "climb_rate", "thrust")
YAW_MODES = ("angle", "rate")


@dataclass(frozen=True)
class QuadAirframe:
    """The firmware's knowledge of the airframe: mass, rotor constants, arm, limits."""

    mass_kg: float
    gravity_mps2: float
    arm_m: float
    thrust_coeff: float  # K_T [N s^2]
    drag_torque_coeff: float  # K_d [N m s^2]
    rotor_speed_max_radps: float
    u1_min_n: float
    u1_max_n: float
    u2_max_nm: float  # roll torque limit (symmetric)
    u3_max_nm: float  # pitch torque limit
    u4_max_nm: float  # yaw torque limit
    tilt_max_rad: float  # roll/pitch reference limit
    rate_max_radps: float  # body-rate reference limit

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name != "u1_min_n" and value <= 0.0:
                raise ValueError(f"QuadAirframe.{f.name} must be > 0, got {value!r}")
        if not 0.0 <= self.u1_min_n < self.u1_max_n:
            raise ValueError(f"QuadAirframe.u1_min_n must be in [0, u1_max_n), got {self.u1_min_n!r}")

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_mps2


@dataclass(frozen=True)
class QuadGains:
    """One PID per loop (``PidGains.kd`` multiplies minus the measurement's rate)."""

    velocity_x: PidGains  # yaw-frame forward speed error -> -pitch ref (Table 4)
    velocity_y: PidGains  # yaw-frame rightward speed error -> roll ref
    position_x: PidGains  # yaw-frame forward position error -> -pitch ref (Table 5)
    position_y: PidGains
    altitude: PidGains  # down error -> vertical force term of eq. 60 (Table 6); limits set from airframe
    climb_rate: PidGains  # vd error -> vertical force term [N]
    roll: PidGains  # -> roll-rate ref (Table 7)
    pitch: PidGains
    yaw: PidGains
    rate_p: PidGains  # -> u2 (Table 8); limits set from airframe
    rate_q: PidGains  # -> u3
    rate_r: PidGains  # -> u4
    # The position error fed to Table 5 is clipped to this length [m], so a far target gives a
    # bounded tilt and the velocity damping sets a cruise speed, instead of a saturated-tilt dash
    # that the PD cannot brake (a 4 m step oscillated and diverged without it).
    position_error_max_m: float = 1.0


@dataclass(frozen=True)
class QuadConfig:
    """One parameter file: ``[airframe]`` and ``[gains]`` tables."""

    airframe: QuadAirframe
    gains: QuadGains


def load_config(name: str = "quad") -> QuadConfig:
    """Load ``autopilot/params/<name>.toml``."""
    return paramfile.load(QuadConfig, PARAMS_DIR, name)


@dataclass(frozen=True)
class QuadSetpoint:
    """What the inner loops track. NED, SI units, radians.

    horizontal: "position" (north_m, east_m), "velocity" (vn_mps, ve_mps) or "attitude"
    (roll_rad, pitch_rad, for attitude tests and manual flight); vertical: "altitude" (down_m,
    negative above home), "climb_rate" (vd_mps, negative = up) or "thrust" (thrust_n, the total
    thrust before tilt compensation: a pilot's throttle in STABILIZE); yaw_mode: "angle" (yaw_rad) or
    "rate" (yaw_rate_radps).
    """

    horizontal: str = "position"
    north_m: float = 0.0
    east_m: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    vertical: str = "altitude"
    down_m: float = 0.0
    vd_mps: float = 0.0
    thrust_n: float = 0.0
    yaw_mode: str = "angle"
    yaw_rad: float = 0.0
    yaw_rate_radps: float = 0.0

    def __post_init__(self) -> None:
        for name, allowed in (("horizontal", HORIZONTAL_MODES), ("vertical", VERTICAL_MODES),
                              ("yaw_mode", YAW_MODES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"QuadSetpoint.{name} = {getattr(self, name)!r}; use one of {allowed}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float | int) and not math.isfinite(value):
                raise ValueError(f"QuadSetpoint.{f.name} must be finite, got {value!r}")


class SetpointCache:
    """Builds the ``QuadSetpoint`` for what the firmware asks: a position, a velocity or an attitude,
    an altitude, a climb rate or a thrust, a yaw angle or a yaw rate (None = not asked). Holding, the same
    setpoint
    repeats step after step, so the last one is reused: its validation is not free."""

    def __init__(self) -> None:
        self._last_fields: dict[str, object] | None = None
        self._last: QuadSetpoint | None = None

    def make(
        self,
        *,
        north_m: float | None = None,
        east_m: float | None = None,
        vn_mps: float | None = None,
        ve_mps: float | None = None,
        down_m: float | None = None,
        vd_mps: float | None = None,
        yaw_rad: float | None = None,
        yaw_rate_radps: float | None = None,
        roll_rad: float | None = None,
        pitch_rad: float | None = None,
        thrust_n: float | None = None,
    ) -> QuadSetpoint:
        kw: dict[str, object] = {}
        if north_m is not None:
            kw.update(horizontal="position", north_m=north_m, east_m=east_m)
        elif roll_rad is not None:
            kw.update(horizontal="attitude", roll_rad=roll_rad, pitch_rad=pitch_rad or 0.0)
        else:
            kw.update(horizontal="velocity", vn_mps=vn_mps or 0.0, ve_mps=ve_mps or 0.0)
        if down_m is not None:
            kw.update(vertical="altitude", down_m=down_m)
        elif thrust_n is not None:
            kw.update(vertical="thrust", thrust_n=thrust_n)
        else:
            kw.update(vertical="climb_rate", vd_mps=vd_mps or 0.0)
        if yaw_rate_radps is not None:
            kw.update(yaw_mode="rate", yaw_rate_radps=yaw_rate_radps)
        else:
            kw.update(yaw_mode="angle", yaw_rad=yaw_rad or 0.0)
        if kw != self._last_fields:
            self._last_fields, self._last = kw, QuadSetpoint(**kw)  # type: ignore[arg-type]
        return self._last  # type: ignore[return-value]


def mix(
    airframe: QuadAirframe, u1: float, u2: float, u3: float, u4: float
) -> tuple[float, float, float, float]:
    """Eq. 61 (inverse of eq. 56): control inputs -> rotor speeds [w1..w4] rad/s, each w^2 clamped
    to [0, w_max^2]."""
    kt, kd, arm = airframe.thrust_coeff, airframe.drag_torque_coeff, airframe.arm_m
    base = u1 / (4.0 * kt)
    roll = u2 / (2.0 * kt * arm)
    pitch = u3 / (2.0 * kt * arm)
    yaw = u4 / (4.0 * kd)
    w2_max = airframe.rotor_speed_max_radps * airframe.rotor_speed_max_radps
    squares = (base + pitch + yaw, base - roll - yaw, base - pitch + yaw, base + roll - yaw)
    w1, w2, w3, w4 = (math.sqrt(min(max(s, 0.0), w2_max)) for s in squares)
    return w1, w2, w3, w4


def yaw_headroom(airframe: QuadAirframe, u1: float, u2: float, u3: float, u4: float) -> float:
    """Limit the yaw torque u4 to what the rotors can add on top of u1..u3 without any w^2 leaving
    [0, w_max^2], so that a saturated yaw command cannot cost roll/pitch authority (yaw gets the
    last priority, as in most multirotor mixers). Returns the admissible u4."""
    kt, kd, arm = airframe.thrust_coeff, airframe.drag_torque_coeff, airframe.arm_m
    w2_max = airframe.rotor_speed_max_radps * airframe.rotor_speed_max_radps
    base = u1 / (4.0 * kt)
    roll = u2 / (2.0 * kt * arm)
    pitch = u3 / (2.0 * kt * arm)
    # Rotors 1 and 3 take +y, rotors 2 and 4 take -y (eq. 61).
    y_lo = max(-(base + pitch), -(base - pitch), base - roll - w2_max, base + roll - w2_max)
    y_hi = min(w2_max - base - pitch, w2_max - base + pitch, base - roll, base + roll)
    y = u4 / (4.0 * kd)
    y = min(max(y, min(y_lo, 0.0)), max(y_hi, 0.0))
    return 4.0 * kd * y


class QuadController:
    """The quadcopter inner-loop cascade; call ``update`` once per control period."""

    def __init__(self, gains: QuadGains, vehicle: QuadAirframe) -> None:
        self.gains = gains
        self.airframe = vehicle
        a = vehicle
        tilt = a.tilt_max_rad
        rate = a.rate_max_radps

        def limited(g: PidGains, lo: float, hi: float) -> PidGains:
            return dataclasses.replace(g, out_min=max(g.out_min, lo), out_max=min(g.out_max, hi))

        self._vx = Pid(limited(gains.velocity_x, -tilt, tilt))
        self._vy = Pid(limited(gains.velocity_y, -tilt, tilt))
        self._px = Pid(limited(gains.position_x, -tilt, tilt))
        self._py = Pid(limited(gains.position_y, -tilt, tilt))
        # Eq. 60: u1 = (W - out)/(c_theta c_phi) in [u1_min, u1_max] bounds out to [W - u1_max, W - u1_min].
        w = a.weight_n
        self._z = Pid(limited(gains.altitude, w - a.u1_max_n, w - a.u1_min_n))
        self._vz = Pid(limited(gains.climb_rate, w - a.u1_max_n, w - a.u1_min_n))
        self._roll = Pid(limited(gains.roll, -rate, rate))
        self._pitch = Pid(limited(gains.pitch, -rate, rate))
        self._yaw = Pid(limited(gains.yaw, -rate, rate), wrap=True)
        self._p = Pid(limited(gains.rate_p, -a.u2_max_nm, a.u2_max_nm))
        self._q = Pid(limited(gains.rate_q, -a.u3_max_nm, a.u3_max_nm))
        self._r = Pid(limited(gains.rate_r, -a.u4_max_nm, a.u4_max_nm))
        self._modes: tuple[str, str, str] | None = None
        self.last_u: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.last_rotor_speeds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def with_gains(self, gains: QuadGains) -> QuadController:
        """A fresh controller with ``gains`` on the same airframe (a parameter changed)."""
        return QuadController(gains, self.airframe)

    def reset(self) -> None:
        """Forget integrators and derivative history (on arming, mode changes by the caller)."""
        for pid in self._all():
            pid.reset()
        self._modes = None
        self.last_rotor_speeds = (0.0, 0.0, 0.0, 0.0)

    def _all(self) -> tuple[Pid, ...]:
        return (self._vx, self._vy, self._px, self._py, self._z, self._vz, self._roll, self._pitch,
                self._yaw, self._p, self._q, self._r)

    def update(self, nav: NavState, sp: QuadSetpoint, dt_s: float) -> tuple[float, float, float, float]:
        """One control step: rotor speed commands [w1..w4] rad/s (1 front, 2 right, 3 rear, 4 left)."""
        a = self.airframe
        modes = (sp.horizontal, sp.vertical, sp.yaw_mode)
        if modes != self._modes:
            # A loop that was not running has a stale integral and derivative history.
            if self._modes is not None:
                if modes[0] != self._modes[0]:
                    for pid in (self._vx, self._vy, self._px, self._py):
                        pid.reset()
                if modes[1] != self._modes[1]:
                    self._z.reset()
                    self._vz.reset()
                if modes[2] != self._modes[2]:
                    self._yaw.reset()
            self._modes = modes

        yaw = nav.yaw_rad
        cy, sy = math.cos(yaw), math.sin(yaw)
        # Velocity in the yaw frame (x forward, y right, level).
        vx = cy * nav.vn_mps + sy * nav.ve_mps
        vy = -sy * nav.vn_mps + cy * nav.ve_mps
        tilt = a.tilt_max_rad
        if sp.horizontal == "velocity":
            vx_ref = cy * sp.vn_mps + sy * sp.ve_mps
            vy_ref = -sy * sp.vn_mps + cy * sp.ve_mps
            # Table 4: D acts on the measured (yaw-frame) acceleration.
            pitch_ref = -self._vx.update(vx_ref, vx, dt_s)
            roll_ref = self._vy.update(vy_ref, vy, dt_s)
        elif sp.horizontal == "position":
            en = sp.north_m - nav.north_m
            ee = sp.east_m - nav.east_m
            dist = math.hypot(en, ee)
            if dist > self.gains.position_error_max_m:
                scale = self.gains.position_error_max_m / dist
                en *= scale
                ee *= scale
            ex = cy * en + sy * ee
            ey = -sy * en + cy * ee
            # Table 5: error in the yaw frame, damping on the yaw-frame velocity.
            pitch_ref = -self._px.update(ex, 0.0, dt_s, measurement_rate=vx)
            roll_ref = self._py.update(ey, 0.0, dt_s, measurement_rate=vy)
        else:
            pitch_ref = min(max(sp.pitch_rad, -tilt), tilt)
            roll_ref = min(max(sp.roll_rad, -tilt), tilt)

        roll, pitch = nav.roll_rad, nav.pitch_rad
        cf, sf = math.cos(roll), math.sin(roll)
        ct, st = math.cos(pitch), math.sin(pitch)
        # Eq. 60; the tilt compensation is bounded so a large tilt cannot ask for infinite thrust.
        tilt_gain = 1.0 / max(ct * cf, 0.25)
        if sp.vertical == "altitude":
            f_z = self._z.update(sp.down_m, nav.down_m, dt_s, measurement_rate=nav.vd_mps)
        elif sp.vertical == "climb_rate":
            f_z = self._vz.update(sp.vd_mps, nav.vd_mps, dt_s)
        else:  # the pilot's thrust, with the tilt compensation ArduPilot calls angle boost
            f_z = a.weight_n - sp.thrust_n
        u1 = min(max((a.weight_n - f_z) * tilt_gain, a.u1_min_n), a.u1_max_n)

        # Table 7 -> Euler-angle rate refs -> body rates (inverse of eq. 39).
        rate_max = a.rate_max_radps
        roll_dot = self._roll.update(roll_ref, roll, dt_s)
        pitch_dot = self._pitch.update(pitch_ref, pitch, dt_s)
        if sp.yaw_mode == "angle":
            yaw_dot = self._yaw.update(sp.yaw_rad, yaw, dt_s)
        else:
            yaw_dot = min(max(sp.yaw_rate_radps, -rate_max), rate_max)
        p_ref = roll_dot - st * yaw_dot
        q_ref = cf * pitch_dot + sf * ct * yaw_dot
        r_ref = -sf * pitch_dot + cf * ct * yaw_dot
        p_ref = min(max(p_ref, -rate_max), rate_max)
        q_ref = min(max(q_ref, -rate_max), rate_max)
        r_ref = min(max(r_ref, -rate_max), rate_max)

        # Table 8: D on the measured angular acceleration.
        u2 = self._p.update(p_ref, nav.p_radps, dt_s)
        u3 = self._q.update(q_ref, nav.q_radps, dt_s)
        u4 = yaw_headroom(a, u1, u2, u3, self._r.update(r_ref, nav.r_radps, dt_s))
        self.last_u = (u1, u2, u3, u4)
        self.last_rotor_speeds = mix(a, u1, u2, u3, u4)
        return self.last_rotor_speeds

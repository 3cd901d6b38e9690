"""ASV inner loops (report section 4.1): heading PID -> u1, speed PI -> u2, thruster mixer.

Retuned in SI and radians, with physical units on the two control inputs:
  u1 = yaw moment [N m] from a PID on the wrapped heading error, derivative on the measured yaw
       rate (report Table 2 form, K_D acting on r);
  u2 = surge force [N] from a PI on the ground speed (eq. 54) tracking a first-order-filtered
       reference, plus feed-forwards of the hull's surge drag at that reference and of m_u times
       its rate of change, limited to |u2| <= u2_max (eq. 55).
The mixer solves eq. 19 for the two thrusts and inverts the quadratic thrust curve (eq. 22), which
is what the report's signed-square-root mixer does in percent^2 units. When a thruster would
saturate, the common mode (speed) gives way before the differential (heading).

The thrusters take integer percent and ignore |x| < 8.6 %. Rounding each command alone leaves a
dead band in which a heading error of up to ~1 deg at cruise produces no differential thrust at
all, and the boat wanders inside it. The controller therefore rounds itself with error feedback
(first-order sigma-delta in thrust): the thrust residual is carried into the next command, so the
delivered thrust averages to the wanted one, and the thruster's lag (7.2 rad/s) filters the
toggling between neighbouring commands away.

The ground speed is signed by the direction of travel along the heading: eq. 54's magnitude
alone cannot tell forward from astern, and a PI on it would drive a reversing vehicle ever faster
astern (the report's Fig. 8 shows the reversal at the end of its speed test).

What the speed loop measures (``speed_measurement``, CS_SPD_MEAS): eq. 54's signed magnitude |V| (0, the
report's, the default), or ArduPilot Rover's forward speed, the ground velocity's component along the
heading (1, AR_AttitudeControl::get_forward_speed). The magnitude is biased by any zero-mean part of the
velocity, E|V| > |E V|: first-order wave motion (orbital velocities of 0.1-0.2 m/s RMS in sea state 2) or
estimator noise make |V| read high and the loop slow the boat down, by 15-40 % of a 0.25 m/s cruise. The
forward speed is linear in the velocity, so those average out of it; only the mean drift is tracked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from autopilot.nav import NavState
from autopilot.paramfile import ParamError
from autopilot.pid import Pid, PidGains


class SpeedMeasurement(IntEnum):
    """What the speed loop measures (CS_SPD_MEAS)."""

    SIGNED_MAGNITUDE = 0  # eq. 54: |V| signed by the direction of travel along the heading (the report)
    FORWARD = 1  # ArduPilot Rover: the ground velocity along the heading


@dataclass(frozen=True)
class AsvGains:
    heading: PidGains  # yaw error [rad] -> u1 yaw moment [N m]; kd multiplies the yaw rate [rad/s]
    speed: PidGains  # ground-speed error [m/s] -> u2 surge force [N]; out_min/out_max = the |u2| limit
    speed_max_mps: float  # top speed: the speed reference is clipped to [0, speed_max_mps]
    arm_m: float  # thruster moment arm the mixer assumes [m]
    thrust_max_n: float  # thrust of one thruster at 100 % [N]
    drag_lin_kgps: float  # feed-forward surge drag, linear part (-X_u) [N s/m]
    drag_quad_kgpm: float  # feed-forward surge drag, quadratic part (-X_uu) [N s^2/m^2]
    # Thruster command resolution [%]: commands are rounded to it with error feedback; 0 = send floats.
    command_quantum_pct: float = 0.0
    # Commands below this magnitude give no thrust [%]; the rounding above respects it.
    command_dead_zone_pct: float = 0.0
    # Time constant of a first-order filter on the speed reference [s]; 0 = none. Steps in the
    # reference then do not wind the integrator up, which the integrator needs to fight currents.
    speed_ref_filter_s: float = 0.0
    # Surge mass incl. added mass (m_u) for the acceleration feed-forward m_u * d(ref)/dt [kg];
    # used only with the reference filter (an unfiltered step has no finite derivative).
    ff_mass_kg: float = 0.0
    # What the speed loop measures: a SpeedMeasurement (module docstring).
    speed_measurement: int = SpeedMeasurement.SIGNED_MAGNITUDE.value

    def __post_init__(self) -> None:
        if self.speed_measurement not in tuple(SpeedMeasurement):
            choices = ", ".join(f"{m.value} ({m.name.lower()})" for m in SpeedMeasurement)
            raise ParamError(f"speed_measurement: must be one of {choices}, got {self.speed_measurement!r}")
        for name in ("speed_max_mps", "arm_m", "thrust_max_n"):
            if getattr(self, name) <= 0.0:
                raise ParamError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in (
            "drag_lin_kgps",
            "drag_quad_kgpm",
            "command_quantum_pct",
            "command_dead_zone_pct",
            "speed_ref_filter_s",
            "ff_mass_kg",
        ):
            if getattr(self, name) < 0.0:
                raise ParamError(f"{name}: must be >= 0 (a drag magnitude), got {getattr(self, name)!r}")


def pct_to_thrust(pct: float, thrust_max_n: float) -> float:
    """Thrust [N] the command ``pct`` asks for: F = F_max (x/100)|x/100| (eq. 22)."""
    x = pct / 100.0
    return thrust_max_n * x * abs(x)


def thrust_to_pct(thrust_n: float, thrust_max_n: float) -> float:
    """Command [%] that gives ``thrust_n`` on a thruster with F = F_max (x/100)|x/100| (eq. 22)."""
    return math.copysign(100.0 * math.sqrt(min(abs(thrust_n) / thrust_max_n, 1.0)), thrust_n)


def mix(u1_nm: float, u2_n: float, *, arm_m: float, thrust_max_n: float) -> tuple[float, float]:
    """Yaw moment ``u1_nm`` and surge force ``u2_n`` -> (port_pct, stbd_pct), heading first.

    Eq. 19 solved: F_port = (u2 + u1/l)/2, F_stbd = (u2 - u1/l)/2; positive u1 -> more port thrust
    -> positive yaw rate.
    """
    half_diff_n = min(max(0.5 * u1_nm / arm_m, -thrust_max_n), thrust_max_n)
    room_n = thrust_max_n - abs(half_diff_n)
    common_n = min(max(0.5 * u2_n, -room_n), room_n)
    return (
        thrust_to_pct(common_n + half_diff_n, thrust_max_n),
        thrust_to_pct(common_n - half_diff_n, thrust_max_n),
    )


def signed_ground_speed_mps(nav: NavState) -> float:
    """Eq. 54's |V| with the sign of the velocity's component along the heading."""
    return math.copysign(nav.ground_speed_mps, forward_speed_mps(nav))


def forward_speed_mps(nav: NavState) -> float:
    """The ground velocity's component along the heading [m/s] (ArduPilot Rover's forward speed)."""
    return nav.vn_mps * math.cos(nav.yaw_rad) + nav.ve_mps * math.sin(nav.yaw_rad)


class AsvController:
    """Heading and speed loops of one ASV; ``update`` -> (port_pct, stbd_pct)."""

    def __init__(self, gains: AsvGains) -> None:
        self.gains = gains
        self.heading_pid = Pid(gains.heading, wrap=True)
        self.speed_pid = Pid(gains.speed)
        self.u1_nm = 0.0
        self.u2_n = 0.0
        self._quantisers: list[CommandQuantiser] | None = None
        if gains.command_quantum_pct > 0.0:
            self._quantisers = [
                CommandQuantiser(gains.command_quantum_pct, gains.command_dead_zone_pct, gains.thrust_max_n)
                for _ in range(2)
            ]
        self._speed_ref_mps: float | None = None
    @classmethod
    def from_params(cls, name: str = "medusa") -> AsvController:
        from autopilot import PARAMS_DIR, paramfile

        return cls(paramfile.load(AsvGains, PARAMS_DIR, name))

    def with_gains(self, gains: AsvGains) -> AsvController:
        """A fresh controller with ``gains`` (a parameter changed); raises ValueError if refused."""
        return AsvController(gains)

    @property
    def speed_ref_filtered_mps(self) -> float | None:
        """The filtered speed reference the loop tracks now (None before the first update)."""
        return self._speed_ref_mps

    def reset(self) -> None:
        self.heading_pid.reset()
        self.speed_pid.reset()
        self.u1_nm = self.u2_n = 0.0
        if self._quantisers is not None:
            for qz in self._quantisers:
                qz.reset()
        self._speed_ref_mps = None

    def update(
        self, nav: NavState, heading_ref_rad: float, speed_ref_mps: float, dt_s: float
    ) -> tuple[float, float]:
        """One control step. A non-finite heading reference holds the current heading; a non-finite
        speed reference counts as 0."""
        g = self.gains
        if not math.isfinite(heading_ref_rad):
            heading_ref_rad = nav.yaw_rad
        if not math.isfinite(speed_ref_mps):
            speed_ref_mps = 0.0
        speed_ref_mps = min(max(speed_ref_mps, 0.0), g.speed_max_mps)
        if g.speed_measurement == SpeedMeasurement.FORWARD:
            speed_mps = forward_speed_mps(nav)
        else:
            speed_mps = signed_ground_speed_mps(nav)
        accel_ff_n = 0.0
        if g.speed_ref_filter_s > 0.0 and dt_s > 0.0:
            if self._speed_ref_mps is None:  # start the filter from where the vehicle is
                self._speed_ref_mps = min(max(speed_mps, 0.0), g.speed_max_mps)
            a = 1.0 - math.exp(-dt_s / g.speed_ref_filter_s)
            step_mps = a * (speed_ref_mps - self._speed_ref_mps)
            self._speed_ref_mps += step_mps
            speed_ref_mps = self._speed_ref_mps
            accel_ff_n = g.ff_mass_kg * step_mps / dt_s
        self.u1_nm = self.heading_pid.update(heading_ref_rad, nav.yaw_rad, dt_s, measurement_rate=nav.r_radps)
        drag_ff_n = (g.drag_lin_kgps + g.drag_quad_kgpm * speed_ref_mps) * speed_ref_mps
        self.u2_n = self.speed_pid.update(speed_ref_mps, speed_mps, dt_s, feedforward=drag_ff_n + accel_ff_n)
        port, stbd = mix(self.u1_nm, self.u2_n, arm_m=g.arm_m, thrust_max_n=g.thrust_max_n)
        if self._quantisers is not None:
            port = self._quantisers[0](port)
            stbd = self._quantisers[1](stbd)
        return port, stbd


class CommandQuantiser:
    """Rounds one thruster's commands to what it can deliver (whole ``quantum_pct`` steps, nothing
    below ``dead_zone_pct``) with the thrust error carried into the next command (first-order
    sigma-delta), so the mean delivered thrust is the wanted one."""

    def __init__(self, quantum_pct: float, dead_zone_pct: float, thrust_max_n: float) -> None:
        if not quantum_pct > 0.0:
            raise ValueError(f"quantum_pct must be > 0, got {quantum_pct!r}")
        self.quantum_pct = quantum_pct
        self.thrust_max_n = thrust_max_n
        # Smallest non-zero command the thruster answers to, on the quantum grid.
        self.smallest_pct = 0.0
        if dead_zone_pct > 0.0:
            self.smallest_pct = math.ceil(dead_zone_pct / quantum_pct - 1e-9) * quantum_pct
        self.residual_n = 0.0

    def reset(self) -> None:
        self.residual_n = 0.0

    def __call__(self, pct: float) -> float:
        q, f_max, smallest = self.quantum_pct, self.thrust_max_n, self.smallest_pct
        wanted_n = pct_to_thrust(pct, f_max) + self.residual_n
        cont = thrust_to_pct(wanted_n, f_max)
        level = math.floor(abs(cont) / q + 0.5) * q
        if 0.0 < level < smallest:
            level = 0.0
        if level == 0.0 and smallest > 0.0 and abs(wanted_n) > 0.5 * pct_to_thrust(smallest, f_max):
            level = smallest  # nearer in thrust than zero
        level = min(level, 100.0)
        sent = math.copysign(level, cont)
        # Bounded by one thrust step around the level sent, so a saturated thruster cannot wind it up.
        bound_n = max(
            pct_to_thrust(max(smallest, q), f_max),
            pct_to_thrust(min(level + q, 100.0), f_max) - pct_to_thrust(level, f_max),
        )
        self.residual_n = min(max(wanted_n - pct_to_thrust(sent, f_max), -bound_n), bound_n)
        return sent

"""Simulated MEDUSA ASV for the SITL runner: 3-DOF hull, two thruster chains, constant current.

The firmware commands [port_pct, stbd_pct]; each physics step runs both thruster chains, holds
their thrusts over the step (zero-order hold) and advances the hull with RK4.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot import paramfile
from autopilot.nav import NavState
from autopilot.pid import wrap_pi
from sitl import PARAMS_DIR
from sitl.environment import Current, Environment
from sitl.integrator import rk4_step
from sitl.kernels import check_kernels, warm
from sitl.models.asv import AsvParams, allocate, derivatives
from sitl.models.thruster import Thruster
from sitl.vehicles import SimProfile, register


class SimAsv:
    """Implements ``sitl.vehicles.SimVehicle`` for the ASV.

    ``x`` = [north_m, east_m, yaw_rad, u_mps, v_mps, r_radps] with u, v relative to the water
    (see ``sitl.models.asv``). The vehicle starts at rest relative to the water, so in a current it
    drifts with the current from the first step.
    """

    kind = "asv"
    # The hull's length [m] (MEDUSA: 1.04 m): the waves' orbital velocity is averaged over it.
    length_m = 1.04

    def __init__(
        self,
        params: AsvParams,
        *,
        physics_dt_s: float = 0.01,
        current: Current | None = None,
        north_m: float = 0.0,
        east_m: float = 0.0,
        yaw_rad: float = 0.0,
        name: str = "custom",
        kernels: str = "python",
    ) -> None:
        if not (isinstance(physics_dt_s, int | float) and math.isfinite(physics_dt_s) and physics_dt_s > 0.0):
            raise ValueError(f"physics_dt_s must be a finite time > 0 s, got {physics_dt_s!r}")
        for label, value in (("north_m", north_m), ("east_m", east_m), ("yaw_rad", yaw_rad)):
            if not math.isfinite(value):
                raise ValueError(f"{label} must be finite, got {value!r}")
        self.params = params
        self.name = name
        self.physics_dt_s = float(physics_dt_s)
        self.current = current if current is not None else Current()
        self._steps = 0
        self.time_s = 0.0
        self.x: list[float] = [float(north_m), float(east_m), wrap_pi(yaw_rad), 0.0, 0.0, 0.0]
        self.port = Thruster(params.thruster, self.physics_dt_s)
        self.stbd = Thruster(params.thruster, self.physics_dt_s)
        self._tau_x_n = 0.0
        self._tau_psi_nm = 0.0
        self._thrust_factors: tuple[float, ...] | None = None  # sitl.faults; None = healthy thrusters
        self.kernels = check_kernels(kernels)
        self._kernel_step = None  # the compiled step (sitl.kernels.asv.step); None = the Python reference
        if kernels == "compiled":
            from sitl.kernels import asv as asv_kernels

            self._kernel_step = asv_kernels.step  # the thruster chains, allocation and hull in one call
            self._packed = asv_kernels.pack_params(params)
            self._thruster = asv_kernels.pack_thruster(self.port)
            self._whole = self.port._whole
            # The two thrusters' state lives here (self.port / self.stbd stay at rest, unused).
            self._lines, self._rows = asv_kernels.thruster_state(self.port)
            # Compile (or load from the cache) now, at start-up, not in the first frame.
            lines, rows = asv_kernels.thruster_state(self.port)
            warm(self._kernel_step, self._packed, self._thruster, self._whole, lines, rows, tuple(self.x),
                 0.0, 0.0, False, 1.0, 1.0, params.arm_m, 0.0, 0.0, self.physics_dt_s)

    @classmethod
    def from_params(
        cls,
        name: str = "medusa",
        *,
        physics_dt_s: float = 0.01,
        current: Current | None = None,
        north_m: float = 0.0,
        east_m: float = 0.0,
        yaw_rad: float = 0.0,
        kernels: str = "python",
    ) -> SimAsv:
        """Build from parameter set ``sitl/params/<name>.toml`` (``medusa`` or ``medusa-cole2018``)."""
        params = paramfile.load(AsvParams, PARAMS_DIR, name)
        return cls(
            params,
            physics_dt_s=physics_dt_s,
            current=current,
            north_m=north_m,
            east_m=east_m,
            yaw_rad=yaw_rad,
            name=name,
            kernels=kernels,
        )

    def _f(self, x: Sequence[float]) -> list[float]:
        return derivatives(self.params, x, self._tau_x_n, self._tau_psi_nm, self.current)

    def feel(self, env: Environment) -> None:
        """The water's velocity over the next step (sitl.environment.model): the current plus the waves'
        orbital velocity, both carrying the hull in eq. 18 (the relative-velocity form, module
        docstring of sitl.models.asv; docs/environment.md, "Waves")."""
        self.current = env.current

    def set_thrust_factors(self, factors: tuple[float, ...] | None) -> None:
        """[port, stbd] thrust factors of a degraded thruster (sitl.faults); None = healthy."""
        self._thrust_factors = factors

    def step(self, actuators: Sequence[float]) -> None:
        """Advance ``physics_dt_s`` with [port_pct, stbd_pct] held; non-finite commands count as 0."""
        if len(actuators) != 2:
            raise ValueError(f"ASV actuators are [port_pct, stbd_pct]; got {len(actuators)} values")
        if self._kernel_step is not None:
            c, f = self.current, self._thrust_factors
            fp, fs = (1.0, 1.0) if f is None else f
            *x, self._tau_x_n, self._tau_psi_nm = self._kernel_step(
                self._packed, self._thruster, self._whole, self._lines, self._rows, tuple(self.x),
                float(actuators[0]), float(actuators[1]), f is not None, float(fp), float(fs),
                self.params.arm_m, float(c.north_mps), float(c.east_mps), self.physics_dt_s)
        else:
            port_n = self.port.step(float(actuators[0]))
            stbd_n = self.stbd.step(float(actuators[1]))
            if self._thrust_factors is not None:
                port_n *= self._thrust_factors[0]
                stbd_n *= self._thrust_factors[1]
            self._tau_x_n, self._tau_psi_nm = allocate(self.params.arm_m, port_n, stbd_n)
            x = rk4_step(self._f, self.x, self.physics_dt_s)
        x[2] = wrap_pi(x[2])
        self.x = x
        self._steps += 1
        # Counted, not summed, so long runs keep exact step times.
        self.time_s = self._steps * self.physics_dt_s

    def set_body_velocity(self, u_mps: float, v_mps: float, r_radps: float) -> None:
        """Set the water-relative body velocities (test and scenario set-up)."""
        self.x[3], self.x[4], self.x[5] = float(u_mps), float(v_mps), float(r_radps)

    def velocity_ned_mps(self) -> tuple[float, float]:
        """Velocity over ground, North and East [m/s]: water-relative velocity plus current."""
        _, _, yaw, u, v, _ = self.x
        c, s = math.cos(yaw), math.sin(yaw)
        return c * u - s * v + self.current.north_mps, s * u + c * v + self.current.east_mps

    def nav(self) -> NavState:
        vn, ve = self.velocity_ned_mps()
        return NavState(
            time_s=self.time_s,
            north_m=self.x[0],
            east_m=self.x[1],
            down_m=0.0,
            vn_mps=vn,
            ve_mps=ve,
            vd_mps=0.0,
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=self.x[2],
            p_radps=0.0,
            q_radps=0.0,
            r_radps=self.x[5],
        )

    def actuator_outputs(self) -> tuple[float, ...]:
        """Delivered thruster percentages now (lag output), [port, stbd]."""
        if self._kernel_step is not None:
            return (float(self._rows[0, 1]), float(self._rows[1, 1]))
        return (self.port.output_pct, self.stbd.output_pct)

    @property
    def thrusts_n(self) -> tuple[float, float]:
        """True thrusts [N] held over the last step, [port, stbd]."""
        if self._kernel_step is not None:
            return (float(self._rows[0, 4]), float(self._rows[1, 4]))
        return (self.port.thrust_n, self.stbd.thrust_n)

    @property
    def tau(self) -> tuple[float, float]:
        """Surge force [N] and yaw moment [N m] applied over the last step."""
        return (self._tau_x_n, self._tau_psi_nm)


def _environment(env: Environment) -> dict[str, object]:
    return {"current": env.current}


register(
    SimProfile(
        vehicle_class="asv",
        default_params="medusa",
        factory=SimAsv.from_params,
        actuator_count=2,  # [port_pct, stbd_pct]
        idle_command=0.0,
        environment=_environment,
    )
)

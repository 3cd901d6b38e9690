"""Simulated quadcopter: the 6-DOF model of ``sitl.models.quad`` + rotors + ground, behind ``SimVehicle``."""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot import paramfile
from autopilot.nav import NavState
from sitl import PARAMS_DIR
from sitl.environment import Environment, Wind
from sitl.integrator import rk4_step
from sitl.kernels import check_kernels, warm
from sitl.models.quad import QuadParams, derivatives
from sitl.models.rotor import Rotors
from sitl.vehicles import SimProfile, register

# Heights within this of the ground count as touching it [m].
_GROUND_EPS_M = 1e-9


class SimQuad:
    """A quadcopter over flat ground (or sea surface) at down = 0 (home altitude).

    Ground contact: when a step ends at or below the ground while moving down (the rotors do not
    carry the weight), the ground holds the vehicle: down = 0, velocity and body rates zero,
    level (friction and the landing gear stop it sliding or tipping); ``landed`` is then true.
    It lifts off as soon as the thrust exceeds the weight.
    """

    kind = "quad"

    def __init__(
        self,
        params: QuadParams,
        *,
        physics_dt_s: float = 0.01,
        wind: Wind | None = None,
        north_m: float = 0.0,
        east_m: float = 0.0,
        down_m: float = 0.0,
        yaw_rad: float = 0.0,
        motor_lag: bool | None = None,
        kernels: str = "python",
    ) -> None:
        if not (math.isfinite(physics_dt_s) and physics_dt_s > 0.0):
            raise ValueError(f"physics_dt_s must be a positive number of seconds, got {physics_dt_s!r}")
        start = (("north_m", north_m), ("east_m", east_m), ("down_m", down_m), ("yaw_rad", yaw_rad))
        for name, value in start:
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if down_m > 0.0:
            raise ValueError(f"down_m = {down_m!r} is below the ground (down = 0); start at down_m <= 0")
        self.params = params
        self.physics_dt_s = float(physics_dt_s)
        self.wind = wind if wind is not None else Wind()
        lag = params.motor_lag if motor_lag is None else motor_lag
        self.rotors = Rotors(
            params.rotor_speed_min_radps,
            params.rotor_speed_max_radps,
            lag=lag,
            time_constant_s=params.motor_time_constant_s if lag else 1.0,
            dt_s=self.physics_dt_s,
        )
        self.time_s = 0.0
        self._steps = 0
        self._x = [float(north_m), float(east_m), float(down_m), 0.0, 0.0, 0.0, 0.0, 0.0, float(yaw_rad),
                   0.0, 0.0, 0.0]
        self._landed = down_m >= -_GROUND_EPS_M
        self._held = self.rotors.speeds_radps[:]
        self._gyro_rate_per_radps = abs(params.gyroscopic_scale * params.rotor_inertia_kgm2) / min(
            params.jx_kgm2, params.jy_kgm2)
        self.last_substeps = 1
        self._thrust_factors: tuple[float, ...] | None = None  # sitl.faults; None = healthy rotors
        self._f = lambda x: derivatives(self.params, x, self._held, self.wind)
        self.kernels = check_kernels(kernels)
        self._rk4_steps = None  # the compiled step (sitl.kernels.quad); None = the Python reference
        if kernels == "compiled":
            from sitl.kernels import quad as quad_kernels

            self._rk4_steps = quad_kernels.rk4_steps
            self._packed = quad_kernels.pack_params(params)
            # Compile (or load from the cache) now, at start-up, not in the first frame.
            warm(self._rk4_steps, self._packed, tuple(self._x), (0.0,) * 4, (0.0,) * 3, 1, self.physics_dt_s)

    @classmethod
    def from_params(
        cls,
        name: str = "quad-cole2018",
        *,
        physics_dt_s: float = 0.01,
        wind: Wind | None = None,
        north_m: float = 0.0,
        east_m: float = 0.0,
        down_m: float = 0.0,
        yaw_rad: float = 0.0,
        motor_lag: bool | None = None,
        kernels: str = "python",
    ) -> SimQuad:
        """Build from parameter set ``sitl/params/<name>.toml``; ``motor_lag`` None = as the file says."""
        params = paramfile.load(QuadParams, PARAMS_DIR, name)
        return cls(params, physics_dt_s=physics_dt_s, wind=wind, north_m=north_m, east_m=east_m,
                   down_m=down_m, yaw_rad=yaw_rad, motor_lag=motor_lag, kernels=kernels)

    @property
    def landed(self) -> bool:
        """True while the ground holds the vehicle."""
        return self._landed

    @property
    def state(self) -> tuple[float, ...]:
        """[n, e, d, vn, ve, vd, roll, pitch, yaw, p, q, r] (see ``sitl.models.quad``)."""
        return tuple(self._x)

    def set_state(self, x: Sequence[float], rotor_speeds_radps: Sequence[float] | None = None) -> None:
        """Place the vehicle in a given state (tests, scenario set-up)."""
        if len(x) != 12:
            raise ValueError(f"state must have 12 elements [n, e, d, vn, ve, vd, roll, pitch, yaw, p, q, r], "
                             f"got {len(x)}")
        self._x = [float(v) for v in x]
        self._landed = False
        if rotor_speeds_radps is not None:
            self.rotors.reset(rotor_speeds_radps)

    def nav(self) -> NavState:
        n, e, d, vn, ve, vd, roll, pitch, yaw, p, q, r = self._x
        yaw_wrapped = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        return NavState(self.time_s, n, e, d, vn, ve, vd, roll, pitch, yaw_wrapped, p, q, r)

    def step(self, actuators: Sequence[float]) -> None:
        """Advance ``physics_dt_s`` with commanded rotor speeds [w1..w4] rad/s held (1 front, 2 right,
        3 rear, 4 left); commands are limited to the rotor speed range, non-finite ones stop the rotor."""
        if len(actuators) != 4:
            raise ValueError(
                f"quad actuators: expected 4 rotor speeds [w1, w2, w3, w4] rad/s, got {len(actuators)}"
            )
        held = self.rotors.advance(actuators)
        self._held[:] = held
        if self._thrust_factors is not None:
            # Thrust and drag torque go with the square of the speed: a rotor of thrust factor f acts
            # as one turning sqrt(f) times as fast (its gyroscopic term with it).
            self._held[:] = [w * math.sqrt(f) for w, f in zip(held, self._thrust_factors, strict=True)]
            held = self._held
        # The gyroscopic coupling makes (p, q) turn at J_r*|Omega|/J_xy rad/s (over 1600 rad/s with the
        # report's J_r and opposite rotor pairs saturated): far outside RK4's stability region at
        # 0.01 s. Sub-step so that this rate times the sub-step stays <= 1 rad (RK4 then keeps the
        # oscillation's amplitude to 0.6 % per sub-step); near hover Omega ~ 0 and one step suffices.
        omega_sum = held[0] - held[1] + held[2] - held[3]
        stiff = self._gyro_rate_per_radps * abs(omega_sum) * self.physics_dt_s
        n_sub = 1 if stiff <= 1.0 else math.ceil(stiff)
        h = self.physics_dt_s / n_sub
        x = self._x
        if self._rk4_steps is not None:
            w = self.wind
            wind = (float(w.north_mps), float(w.east_mps), float(w.down_mps))
            x = list(self._rk4_steps(self._packed, tuple(x), tuple(held), wind, n_sub, h))
        else:
            for _ in range(n_sub):
                x = rk4_step(self._f, x, h)
        self.last_substeps = n_sub
        if x[2] >= -_GROUND_EPS_M and x[5] >= 0.0:
            # The ground holds it (see class docstring); resting, it does not creep either.
            if self._landed:
                x[0], x[1], x[8] = self._x[0], self._x[1], self._x[8]
            x[2] = 0.0
            x[3] = x[4] = x[5] = 0.0
            x[6] = x[7] = 0.0
            x[9] = x[10] = x[11] = 0.0
            self._landed = True
        else:
            self._landed = False
        self._x = x
        self._steps += 1
        self.time_s = self._steps * self.physics_dt_s

    def feel(self, env: Environment) -> None:
        """The environment over the next step (sitl.environment.model): the wind."""
        self.wind = env.wind

    def set_thrust_factors(self, factors: tuple[float, ...] | None) -> None:
        """[f1..f4] thrust factors of degraded rotors (sitl.faults); None = healthy."""
        self._thrust_factors = factors

    def actuator_outputs(self) -> tuple[float, ...]:
        """Actual rotor speeds [w1..w4] rad/s (after limits and lag)."""
        return tuple(self.rotors.speeds_radps)


def _environment(env: Environment) -> dict[str, object]:
    return {"wind": env.wind}


register(
    SimProfile(
        vehicle_class="quad",
        default_params="quad",
        factory=SimQuad.from_params,
        actuator_count=4,  # rotor speeds [w1..w4] rad/s
        idle_command=0.0,
        environment=_environment,
        has_baro=True,
    )
)

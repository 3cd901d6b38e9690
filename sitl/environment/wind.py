"""Wind: the mean wind by height (ArduPilot's SIM_WIND_T profiles) and Dryden turbulence at low altitude.

Dryden model, MIL-F-8785C / MIL-HDBK-1797 low-altitude form (height h in feet, 10 ft <= h <= 1000 ft):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2                       (length scales, ft)
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,  sigma_w = 0.1 W20 (intensities)

with one-sided power spectral densities in the temporal frequency w [rad/s], for a frozen field carried
past the vehicle at speed V (Taylor's hypothesis):

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)                                  (D1)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2              (D2)

and Phi_w as Phi_v with L_w, sigma_w. Shaping filters driven by white noise (T = L/V):

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)                                            (D3)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2                        (D4)

discretised exactly: (D3) is the first-order Gauss-Markov recursion x+ = a x + sigma sqrt(1 - a^2) n,
a = exp(-dt / T); (D4) as a state-space model with Van Loan's discrete noise covariance, started from
its stationary covariance (no start-up transient). u is along the mean wind, v across it (horizontal),
w down. V is the mean wind speed (at least MIN_TURBULENCE_SPEED_MPS): the vehicles here fly slowly
next to the wind, so the field is carried past them by the wind rather than by their own motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_lyapunov

from sitl.environment.gusts import GustTrain
from sitl.environment.params import EnvironmentSettings, WindProfile

FT_PER_M = 1.0 / 0.3048
MIN_HEIGHT_FT = 10.0  # below, MIL-HDBK-1797 gives no low-altitude model: the scales stop shrinking
MAX_HEIGHT_FT = 1000.0  # above, the medium/high-altitude model applies; we hold the 1000 ft values
MIN_TURBULENCE_SPEED_MPS = 1.0  # the frozen field still moves past a vehicle in a (near) calm
HEIGHT_STEP_M = 1.0  # the filters are rebuilt when the height moves by this much (cheap, deterministic)


def mean_wind_speed_mps(settings: EnvironmentSettings, height_m: float) -> float:
    """SIM_WIND_SPD at height ``height_m`` above home through the SIM_WIND_T profile (ArduPilot's)."""
    speed = settings.wind_speed_mps
    alt = settings.wind_profile_alt_m
    h = max(height_m, 0.0)
    if settings.wind_profile == WindProfile.SQUARE_LAW:
        if h < alt:
            speed *= math.sqrt(h / alt)
    elif settings.wind_profile == WindProfile.LINEAR:
        speed += (h - alt) * settings.wind_profile_coef
    return max(speed, 0.0)


@dataclass(frozen=True, slots=True)
class DrydenScales:
    """Length scales [m] and intensities [m/s] of the three components at one height."""

    length_u_m: float
    length_v_m: float
    length_w_m: float
    sigma_u_mps: float
    sigma_v_mps: float
    sigma_w_mps: float


def dryden_low_altitude(height_m: float, sigma_w_mps: float) -> DrydenScales:
    """MIL-F-8785C low-altitude scales and intensities (module docstring) at ``height_m``."""
    h_ft = min(max(height_m * FT_PER_M, MIN_HEIGHT_FT), MAX_HEIGHT_FT)
    base = 0.177 + 0.000823 * h_ft
    l_w = h_ft / FT_PER_M
    l_uv = h_ft / base**1.2 / FT_PER_M
    sigma_uv = sigma_w_mps / base**0.4
    return DrydenScales(l_uv, l_uv, l_w, sigma_uv, sigma_uv, sigma_w_mps)


def dryden_psd_first(omega: np.ndarray, sigma: float, length_m: float, speed_mps: float) -> np.ndarray:
    """(D1), one-sided [(m/s)^2 / (rad/s)]."""
    x = length_m * omega / speed_mps
    return sigma**2 * (2.0 * length_m / (math.pi * speed_mps)) / (1.0 + x * x)


def dryden_psd_second(omega: np.ndarray, sigma: float, length_m: float, speed_mps: float) -> np.ndarray:
    """(D2), one-sided [(m/s)^2 / (rad/s)]."""
    x = length_m * omega / speed_mps
    return sigma**2 * (length_m / (math.pi * speed_mps)) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


class FirstOrderGust:
    """(D3) sampled exactly: a stationary Gauss-Markov process of std ``sigma`` and time constant T."""

    __slots__ = ("a", "b", "x")

    def __init__(self, sigma: float, time_constant_s: float, dt_s: float, first_normal: float) -> None:
        self.a = math.exp(-dt_s / time_constant_s)
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)
        self.x = sigma * first_normal  # drawn from the stationary distribution

    def retune(self, sigma: float, time_constant_s: float, dt_s: float) -> None:
        # The state carries on: the new intensity and scale take over within one time constant.
        self.a = math.exp(-dt_s / time_constant_s)
        self.b = sigma * math.sqrt(1.0 - self.a * self.a)

    def step(self, normal: float) -> float:
        self.x = self.a * self.x + self.b * normal
        return self.x


class SecondOrderGust:
    """(D4) sampled exactly: x+ = Phi x + chol(Qd) n, y = C x (module docstring)."""

    __slots__ = ("phi", "chol", "c", "x", "_stationary")

    def __init__(self, sigma: float, length_m: float, speed_mps: float, dt_s: float,
                 first_normals: tuple[float, float]) -> None:
        self.x = (0.0, 0.0)
        self._build(sigma, length_m, speed_mps, dt_s)
        # Start in the stationary distribution: x = chol(P) n.
        p = np.asarray(self._stationary)
        lp = np.linalg.cholesky(p + 1e-30 * np.eye(2))
        n1, n2 = first_normals
        self.x = (float(lp[0, 0] * n1), float(lp[1, 0] * n1 + lp[1, 1] * n2))

    def _build(self, sigma: float, length_m: float, speed_mps: float, dt_s: float) -> None:
        t = length_m / speed_mps
        k = sigma * math.sqrt(length_m / (math.pi * speed_mps))
        a = np.array([[0.0, 1.0], [-1.0 / (t * t), -2.0 / t]])
        # (D1)/(D2) are one-sided in rad/s and integrate to sigma^2 over w in [0, inf): white noise of
        # intensity pi (E[n(t) n(t')] = pi delta(t - t')) through H gives exactly them.
        bqb = np.array([[0.0, 0.0], [0.0, math.pi]])
        m = np.zeros((4, 4))
        m[:2, :2] = -a
        m[:2, 2:] = bqb
        m[2:, 2:] = a.T
        g = expm(m * dt_s)  # Van Loan: Phi = G22^T, Qd = Phi G12
        phi = g[2:, 2:].T
        qd = phi @ g[:2, 2:]
        qd = 0.5 * (qd + qd.T)
        chol = np.linalg.cholesky(qd + 1e-30 * np.eye(2))
        self._stationary = solve_discrete_lyapunov(phi, qd)
        self.phi = tuple(float(v) for v in phi.ravel())
        self.chol = (float(chol[0, 0]), float(chol[1, 0]), float(chol[1, 1]))
        self.c = (k / (t * t), k * math.sqrt(3.0) / t)

    def retune(self, sigma: float, length_m: float, speed_mps: float, dt_s: float) -> None:
        self._build(sigma, length_m, speed_mps, dt_s)

    def step(self, n1: float, n2: float) -> float:
        p00, p01, p10, p11 = self.phi
        l00, l10, l11 = self.chol
        x0, x1 = self.x
        x0, x1 = p00 * x0 + p01 * x1 + l00 * n1, p10 * x0 + p11 * x1 + l10 * n1 + l11 * n2
        self.x = (x0, x1)
        return self.c[0] * x0 + self.c[1] * x1


class DrydenTurbulence:
    """The three turbulence components (u along the wind, v across it, w down) of one vehicle."""

    NORMALS_PER_STEP = 5

    def __init__(self, scales: DrydenScales, speed_mps: float, dt_s: float, rng: np.random.Generator) -> None:
        self.dt_s = dt_s
        self._rng = rng
        self._buf: list[float] = []
        self._k = 0
        first = [self._normal() for _ in range(5)]
        v = max(speed_mps, MIN_TURBULENCE_SPEED_MPS)
        self.u = FirstOrderGust(scales.sigma_u_mps, scales.length_u_m / v, dt_s, first[0])
        self.v = SecondOrderGust(scales.sigma_v_mps, scales.length_v_m, v, dt_s, (first[1], first[2]))
        self.w = SecondOrderGust(scales.sigma_w_mps, scales.length_w_m, v, dt_s, (first[3], first[4]))

    def _normal(self) -> float:
        if self._k >= len(self._buf):
            self._buf = self._rng.standard_normal(4096).tolist()  # drawn in blocks: cheap per step
            self._k = 0
        value = self._buf[self._k]
        self._k += 1
        return value

    def retune(self, scales: DrydenScales, speed_mps: float) -> None:
        v = max(speed_mps, MIN_TURBULENCE_SPEED_MPS)
        self.u.retune(scales.sigma_u_mps, scales.length_u_m / v, self.dt_s)
        self.v.retune(scales.sigma_v_mps, scales.length_v_m, v, self.dt_s)
        self.w.retune(scales.sigma_w_mps, scales.length_w_m, v, self.dt_s)

    def step(self) -> tuple[float, float, float]:
        """(u, v, w) [m/s] of the next step."""
        n = self._normal
        return self.u.step(n()), self.v.step(n(), n()), self.w.step(n(), n())


class WindField:
    """Mean wind (SIM_WIND_SPD/DIR/DIR_Z through the SIM_WIND_T profile, following changes with
    SIM_WIND_TC) plus Dryden turbulence of intensity SIM_WIND_TURB, in NED [m/s]."""

    def __init__(self, settings: EnvironmentSettings, dt_s: float, rng: np.random.Generator,
                 gust_rng: np.random.Generator | None = None) -> None:
        self.dt_s = dt_s
        self._rng = rng
        self.settings = settings
        self._gust_rng = gust_rng if gust_rng is not None else np.random.default_rng(0)
        self.gusts: GustTrain | None = None  # built the first time gusts are switched on
        self._speed_mps: float | None = None  # the lagged mean speed at the profile height (None: not yet)
        self._from_rad = settings.wind_from_rad
        self._dir_z_rad = settings.wind_dir_z_rad
        self._turb: DrydenTurbulence | None = None
        self._turb_key: tuple[float, float, float] | None = None

    def configure(self, settings: EnvironmentSettings) -> None:
        self.settings = settings
        if self.gusts is not None:
            self.gusts.configure(settings.gust_speed_mps, settings.gust_length_m, settings.gust_rate_per_min)

    def _turbulence(self, height_m: float, speed_mps: float) -> DrydenTurbulence | None:
        s = self.settings
        if s.wind_turbulence_mps <= 0.0:
            return None
        bucket = round(max(height_m, 0.0) / HEIGHT_STEP_M) * HEIGHT_STEP_M
        key = (bucket, round(max(speed_mps, MIN_TURBULENCE_SPEED_MPS), 1), s.wind_turbulence_mps)
        if key != self._turb_key:  # the filters change with height, carrying speed and intensity only
            scales = dryden_low_altitude(bucket, s.wind_turbulence_mps)
            if self._turb is None:
                self._turb = DrydenTurbulence(scales, key[1], self.dt_s, self._rng)
            else:
                self._turb.retune(scales, key[1])
            self._turb_key = key
        return self._turb

    def step(self, height_m: float) -> tuple[float, float, float]:
        """The wind [m/s] NED at ``height_m`` above home over the next step."""
        s = self.settings
        target = mean_wind_speed_mps(s, height_m)
        if self._speed_mps is None:
            self._speed_mps = target  # at boot the wind is already blowing
            self._from_rad, self._dir_z_rad = s.wind_from_rad, s.wind_dir_z_rad
        elif (self._speed_mps, self._from_rad, self._dir_z_rad) != (
            target, s.wind_from_rad, s.wind_dir_z_rad
        ):
            # First-order lag toward the parameters (ArduPilot low-passes them too, for its EKF); within
            # 1e-9 it has arrived (and costs nothing more).
            k = 1.0 if s.wind_tc_s <= 0.0 else 1.0 - math.exp(-self.dt_s / s.wind_tc_s)
            self._speed_mps += k * (target - self._speed_mps)
            d = math.remainder(s.wind_from_rad - self._from_rad, 2.0 * math.pi)
            self._from_rad += k * d
            self._dir_z_rad += k * (s.wind_dir_z_rad - self._dir_z_rad)
            if abs(target - self._speed_mps) < 1e-9 and abs(d) < 1e-9:
                self._speed_mps, self._from_rad = target, s.wind_from_rad
                self._dir_z_rad = s.wind_dir_z_rad
        speed = self._speed_mps
        # Blowing toward from + pi; DIR_Z tilts it up (90 deg = pure updraft, negative down component).
        to = self._from_rad + math.pi
        horizontal = speed * math.cos(self._dir_z_rad)
        cn, ce = math.cos(to), math.sin(to)
        wn, we, wd = horizontal * cn, horizontal * ce, -speed * math.sin(self._dir_z_rad)
        s_g = self.settings
        if self.gusts is None and s_g.gusts_active:
            self.gusts = GustTrain(s_g.gust_speed_mps, s_g.gust_length_m, s_g.gust_rate_per_min, self.dt_s,
                                   self._gust_rng)
        if self.gusts is not None:  # along the mean wind (G1), horizontal
            g = self.gusts.step(speed)
            wn, we = wn + g * cn, we + g * ce
        turb = self._turbulence(height_m, speed)
        if turb is not None:
            u, v, w = turb.step()
            # u along the mean wind, v to its right, w down.
            wn += u * cn - v * ce
            we += u * ce + v * cn
            wd += w
        return wn, we, wd

"""First-order wave motion of the ASV: a sum of linear deep-water wave components, seeded.

Elevation at the point (n, e), with the waves travelling toward beta = SIM_WAVE_DIR + pi:

    zeta(t) = sum_i a_i cos(theta_i),  theta_i = w_i t - k_i (n cos beta + e sin beta) + phi_i     (W1)

Irregular sea (SIM_WAVE_ENABLE = 3): the Pierson-Moskowitz spectrum of significant height H_s (the sea
state SIM_WAVE_SS, params.SEA_STATE_HS_M), in its one-parameter form

    S(w) = (5/16) H_s^2 w_p^4 w^-5 exp(-5/4 (w_p / w)^4),   w_p = 0.4 sqrt(g / H_s)               (W2)

(m0 = int S dw = H_s^2 / 16), cut into N_COMPONENTS bands over [0.6, 3.5] w_p (99 % of m0); each
component has a frequency drawn inside its band (the sum does not repeat) and a random phase, with
a_i = sqrt(2 S(w_i) dw). Deep water: k_i = w_i^2 / g. A regular wave (SIM_WAVE_ENABLE = 1 or 2) is
one component: a = SIM_WAVE_AMP, k = 2 pi / SIM_WAVE_LENGTH, w = k SIM_WAVE_SPEED, as ArduPilot gives it.

What the hull feels. Its first-order wave force in the long-wave limit (Froude-Krylov plus diffraction)
is the displaced mass plus the added mass times the water's acceleration, (m + m_A) a_w: in the
hull's equations relative to the water it cancels the water's own acceleration exactly, so the motion
relative to the water is untouched and the hull is carried by the water's orbital velocity,

    v_w = sum_i c_i w_i a_i cos(theta_i) (cos beta, sin beta),   c_i = sinc(k_i L / 2)               (W3)

which enters the kinematics (eq. 18) as a current does. c_i averages the velocity over the hull's
length L (a wave shorter than the hull moves it little; the slender-body Froude-Krylov factor). The
force itself, tau_wave = (m + m_A) dv_w/dt, is ``accel_ne_mps2``. Not modelled: second-order drift, the
yaw moment, directional spreading (docs/environment.md).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.environment.params import EnvironmentSettings, WaveMode

GRAVITY_MPS2 = 9.80665
N_COMPONENTS = 40
BAND = (0.6, 3.5)  # in units of the peak frequency


def pierson_moskowitz(omega: np.ndarray, hs_m: float) -> np.ndarray:
    """(W2) one-sided [m^2 s / rad]."""
    wp = peak_frequency_radps(hs_m)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = (5.0 / 16.0) * hs_m**2 * wp**4 * omega**-5.0 * np.exp(-1.25 * (wp / omega) ** 4)
    return np.where(omega > 0.0, s, 0.0)


def peak_frequency_radps(hs_m: float) -> float:
    return 0.4 * math.sqrt(GRAVITY_MPS2 / hs_m)


class WaveField:
    """The components of (W1) and the water's horizontal acceleration (W3) at a point."""

    def __init__(
        self, settings: EnvironmentSettings, rng: np.random.Generator, body_length_m: float = 0.0
    ) -> None:
        self._rng = rng
        self.body_length_m = body_length_m
        self.configure(settings)

    def configure(self, settings: EnvironmentSettings) -> None:
        self.settings = settings
        beta = settings.wave_from_rad + math.pi
        self._cb, self._sb = math.cos(beta), math.sin(beta)
        if settings.wave_mode == WaveMode.IRREGULAR:
            hs = settings.significant_wave_height_m
            if hs <= 0.0:
                self._set(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
                return
            wp = peak_frequency_radps(hs)
            edges = np.linspace(BAND[0] * wp, BAND[1] * wp, N_COMPONENTS + 1)
            dw = edges[1] - edges[0]
            omega = edges[:-1] + dw * self._rng.random(N_COMPONENTS)
            amp = np.sqrt(2.0 * pierson_moskowitz(omega, hs) * dw)
            phase = self._rng.uniform(0.0, 2.0 * math.pi, N_COMPONENTS)
            self._set(omega, omega**2 / GRAVITY_MPS2, amp, phase)
        elif settings.wave_mode in (WaveMode.REGULAR, WaveMode.REGULAR_HEAVE):
            k = 2.0 * math.pi / settings.wave_length_m
            self._set(np.array([k * settings.wave_speed_mps]), np.array([k]), np.array([settings.wave_amp_m]),
                      np.zeros(1))
        else:
            self._set(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))

    def _set(self, omega: np.ndarray, k: np.ndarray, amp: np.ndarray, phase: np.ndarray) -> None:
        self.omega, self.k, self.amp, self.phase = omega, k, amp, phase
        self.hull_factor = np.sinc(k * self.body_length_m / (2.0 * math.pi))  # np.sinc(x) = sin(pi x)/(pi x)
        self._vel_amp = self.hull_factor * omega * amp
        self._accel_amp = self.hull_factor * omega**2 * amp

    def _theta(self, t_s: float, north_m: float, east_m: float) -> np.ndarray:
        x = north_m * self._cb + east_m * self._sb
        return self.omega * t_s + (self.phase - self.k * x)

    def elevation_m(self, t_s: float, north_m: float = 0.0, east_m: float = 0.0) -> float:
        """(W1)."""
        return float(np.dot(self.amp, np.cos(self._theta(t_s, north_m, east_m))))

    def velocity_ne_mps(self, t_s: float, north_m: float, east_m: float) -> tuple[float, float]:
        """(W3): the water's orbital velocity at the surface over the hull, north and east [m/s]."""
        if self.amp.size == 0:
            return 0.0, 0.0
        u = float(np.dot(self._vel_amp, np.cos(self._theta(t_s, north_m, east_m))))
        return u * self._cb, u * self._sb

    @property
    def drift_ne_mps(self) -> tuple[float, float]:
        """(W4): the mean drift the horizontal model leaves out, north and east [m/s]."""
        if self.amp.size == 0:
            return 0.0, 0.0
        u = 0.5 * float(np.sum(self.hull_factor**2 * self.omega * self.k * self.amp**2))
        return u * self._cb, u * self._sb

    def accel_ne_mps2(self, t_s: float, north_m: float, east_m: float) -> tuple[float, float]:
        """d/dt of (W3): the water's acceleration, what the first-order force is proportional to [m/s^2]."""
        if self.amp.size == 0:
            return 0.0, 0.0
        a = -float(np.dot(self._accel_amp, np.sin(self._theta(t_s, north_m, east_m))))
        return a * self._cb, a * self._sb

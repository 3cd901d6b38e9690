"""Disturbance models (sitl/environment): their spectra and statistics against the models they implement,
with tolerances from the estimates' own sampling spread; the mean wind profile; the per-step driver
leaving the vehicle alone while everything is off."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import welch

from sitl.environment import Current, Environment, Wind
from sitl.environment.current import CurrentField
from sitl.environment.model import Disturbances
from sitl.environment.params import (
    ENVIRONMENT_SPECS,
    SEA_STATE_HS_M,
    EnvironmentSettings,
    WaveMode,
    WindProfile,
)
from sitl.environment.waves import WaveField, peak_frequency_radps, pierson_moskowitz
from sitl.environment.wind import (
    DrydenScales,
    DrydenTurbulence,
    dryden_low_altitude,
    dryden_psd_first,
    dryden_psd_second,
    mean_wind_speed_mps,
)
from tests.autopilot.firmware_helpers import nav

DT_S = 0.01


def _band_ratio(f_hz, psd_est, psd_model, lo_hz, hi_hz):
    band = (f_hz >= lo_hz) & (f_hz < hi_hz)
    return float(np.sum(psd_est[band]) / np.sum(psd_model[band])), int(np.count_nonzero(band))


@pytest.mark.parametrize("seed", [1, 2])
def test_dryden_spectra_match_the_model(seed: int) -> None:
    # T = L/V of 0.8-1.5 s: 2^17 samples are ~100 correlation times per segment set, and the bands
    # below stay far under the 50 Hz Nyquist frequency, where the sampled process equals the model.
    scales = DrydenScales(12.0, 12.0, 8.0, 1.5, 1.5, 0.8)
    speed = 10.0
    turb = DrydenTurbulence(scales, speed, DT_S, np.random.default_rng(seed))
    n = 2**17
    x = np.array([turb.step() for _ in range(n)])
    nperseg = 4096
    f, p = welch(x, fs=1.0 / DT_S, nperseg=nperseg, axis=0)  # one-sided, per Hz
    segments = 2 * n // nperseg - 1  # Hann, 50 % overlap
    omega = 2.0 * math.pi * f
    models = (
        dryden_psd_first(omega, scales.sigma_u_mps, scales.length_u_m, speed),
        dryden_psd_second(omega, scales.sigma_v_mps, scales.length_v_m, speed),
        dryden_psd_second(omega, scales.sigma_w_mps, scales.length_w_m, speed),
    )
    for axis, (model, sigma) in enumerate(zip(models, (1.5, 1.5, 0.8), strict=True)):
        model_hz = model * 2.0 * math.pi  # per rad/s -> per Hz
        for lo, hi in ((0.02, 0.1), (0.1, 0.5), (0.5, 2.0)):
            ratio, bins = _band_ratio(f, p[:, axis], model_hz, lo, hi)
            # Each Welch bin is chi-square with ~2 x 0.7 x segments d.o.f. (Hann overlap): relative std
            # 1/sqrt(0.7 segments); a band of `bins` bins averages them; 5 sigma, plus 5 % for the
            # Hann window's leakage on the steep low-frequency slope.
            tol = 5.0 / math.sqrt(0.7 * segments * bins) + 0.05
            assert abs(ratio - 1.0) < tol, (axis, lo, hi, ratio, tol)
        # Variance: n samples of a process with correlation time T carry ~n dt / (2 T) independent ones.
        t_corr = (scales.length_u_m, scales.length_v_m, scales.length_w_m)[axis] / speed
        rel = math.sqrt(2.0 * 2.0 * t_corr / (n * DT_S))
        assert abs(np.var(x[:, axis]) / sigma**2 - 1.0) < 4.0 * rel + 0.02


def test_dryden_low_altitude_scales() -> None:
    # MIL-F-8785C at 100 ft: L_w = 100 ft, L_u = 100 / (0.177 + 0.0823)^1.2 ft, sigma_u / sigma_w =
    # 1 / (0.2593)^0.4.
    s = dryden_low_altitude(100.0 * 0.3048, 1.0)
    assert s.length_w_m == pytest.approx(30.48, rel=1e-9)
    assert s.length_u_m == pytest.approx(100.0 / 0.2593**1.2 * 0.3048, rel=1e-9)
    assert s.sigma_u_mps == pytest.approx(1.0 / 0.2593**0.4, rel=1e-9)
    # Below 10 ft the scales stop shrinking (the model's floor).
    assert dryden_low_altitude(0.0, 1.0) == dryden_low_altitude(10.0 * 0.3048, 1.0)


def test_mean_wind_profiles_follow_ardupilot() -> None:
    s = EnvironmentSettings(wind_speed_mps=8.0, wind_profile_alt_m=60.0)
    assert mean_wind_speed_mps(s, 15.0) == pytest.approx(8.0 * math.sqrt(15.0 / 60.0))
    assert mean_wind_speed_mps(s, 100.0) == 8.0
    assert mean_wind_speed_mps(s, -1.0) == 0.0
    lin = EnvironmentSettings(wind_speed_mps=8.0, wind_profile=WindProfile.LINEAR, wind_profile_alt_m=60.0,
                              wind_profile_coef=0.1)
    assert mean_wind_speed_mps(lin, 50.0) == pytest.approx(7.0)
    assert mean_wind_speed_mps(lin, 0.0) == pytest.approx(2.0)
    none = EnvironmentSettings(wind_speed_mps=8.0, wind_profile=WindProfile.NONE)
    assert mean_wind_speed_mps(none, 1.0) == 8.0


def test_current_variation_is_gauss_markov() -> None:
    sigma, tc = 0.05, 20.0
    s = EnvironmentSettings(tide_speed_mps=0.2, tide_from_rad=0.0, current_var_mps=sigma, current_tc_s=tc)
    field = CurrentField(s, 0.1, np.random.default_rng(3))
    n = 200_000  # 20 000 s = 1000 correlation times
    x = np.array([field.step() for _ in range(n)])
    # The tide comes from the north: it flows south.
    assert np.mean(x[:, 0]) == pytest.approx(-0.2, abs=4 * sigma * math.sqrt(2 * tc / (n * 0.1)))
    rel = math.sqrt(2.0 * 2.0 * tc / (n * 0.1))  # ~n dt / (2 T) independent samples
    for axis in (0, 1):
        v = x[:, axis] - np.mean(x[:, axis])
        assert abs(np.var(v) / sigma**2 - 1.0) < 4 * rel
        lag = int(tc / 0.1)
        rho = float(np.mean(v[:-lag] * v[lag:]) / np.var(v))
        assert abs(rho - math.exp(-1.0)) < 4 * rel


@pytest.mark.parametrize("sea_state", range(1, len(SEA_STATE_HS_M)))
def test_wave_components_carry_the_significant_height(sea_state: int) -> None:
    hs = SEA_STATE_HS_M[sea_state]
    waves = WaveField(EnvironmentSettings(wave_mode=WaveMode.IRREGULAR, sea_state=sea_state),
                      np.random.default_rng(sea_state))
    # H_s = 4 sqrt(m0): the components keep 99 % of m0 (band [0.6, 3.5] w_p), so H_s within 1.5 %
    # (the frequencies drawn inside their bins move m0 by a few tenths of a percent).
    m0 = float(np.sum(waves.amp**2) / 2.0)
    assert 4.0 * math.sqrt(m0) == pytest.approx(hs, rel=0.015)


@pytest.mark.parametrize("seed", [2, 5])
def test_wave_elevation_and_force_spectra(seed: int) -> None:
    sea_state = 2
    hs = SEA_STATE_HS_M[sea_state]
    s = EnvironmentSettings(wave_mode=WaveMode.IRREGULAR, sea_state=sea_state)
    waves = WaveField(s, np.random.default_rng(seed))
    # A long record at one point: band energies of elevation and of the water acceleration (W3)
    # against the spectrum (W2) and w^4 S(w).
    dt = 0.1  # the peak period is 2.7 s: 5 Hz Nyquist is far above the band
    t = np.arange(2**15) * dt
    zeta = np.array([waves.elevation_m(ti) for ti in t])
    vel = np.array([waves.velocity_ne_mps(ti, 0.0, 0.0) for ti in t])
    accel = np.array([waves.accel_ne_mps2(ti, 0.0, 0.0) for ti in t])
    wp = peak_frequency_radps(hs)
    f, p_zeta = welch(zeta, fs=1.0 / dt, nperseg=2048)
    # The waves come from the north (SIM_WAVE_DIR 0): the water accelerates along north only.
    assert np.max(np.abs(accel[:, 1])) < 1e-12
    _, p_acc = welch(accel[:, 0], fs=1.0 / dt, nperseg=2048)
    _, p_vel = welch(vel[:, 0], fs=1.0 / dt, nperseg=2048)
    omega = 2.0 * math.pi * f
    model = pierson_moskowitz(omega, hs) * 2.0 * math.pi
    for lo, hi in ((0.7, 1.3), (1.3, 2.2), (2.2, 3.3)):  # bands in units of the peak frequency
        lo_hz, hi_hz = lo * wp / (2 * math.pi), hi * wp / (2 * math.pi)
        r_zeta, _ = _band_ratio(f, p_zeta, model, lo_hz, hi_hz)
        r_vel, _ = _band_ratio(f, p_vel, model * omega**2, lo_hz, hi_hz)
        r_acc, _ = _band_ratio(f, p_acc, model * omega**4, lo_hz, hi_hz)
        # 40 discrete components: a band holds 8-15 of them, each drawn inside its bin, so its energy
        # is the spectrum's integral to the bin discretisation (~15 %), not to sampling noise; the
        # force (W3's derivative) weighs the band's top more, so 30 %.
        assert abs(r_zeta - 1.0) < 0.2, (lo, hi, r_zeta)
        assert abs(r_vel - 1.0) < 0.2, (lo, hi, r_vel)
        assert abs(r_acc - 1.0) < 0.3, (lo, hi, r_acc)


def test_the_hull_averages_waves_shorter_than_itself() -> None:
    # (W3): c = sinc(k L / 2). A 1 m hull in a 2 m wave (k L / 2 = pi / 2): c = 2 / pi; in a wave as
    # long as the hull (k L / 2 = pi): nothing; in a 100 m swell: all of it (within 0.1 %).
    for length, factor in ((2.0, 2.0 / math.pi), (1.0, 0.0), (100.0, 1.0)):
        s = EnvironmentSettings(wave_mode=WaveMode.REGULAR, wave_amp_m=0.1, wave_length_m=length,
                                wave_speed_mps=1.0)
        w = WaveField(s, np.random.default_rng(0), body_length_m=1.0)
        assert w.hull_factor[0] == pytest.approx(factor, abs=1e-3)
        k = 2 * math.pi / length
        expected = w.hull_factor[0] * k * 0.1
        assert abs(w.velocity_ne_mps(0.0, 0.0, 0.0)[0]) == pytest.approx(expected, abs=1e-12)


def test_regular_wave_is_ardupilots() -> None:
    s = EnvironmentSettings(wave_mode=WaveMode.REGULAR, wave_amp_m=0.3, wave_length_m=8.0, wave_speed_mps=2.0,
                            wave_from_rad=math.radians(90.0))
    w = WaveField(s, np.random.default_rng(0))
    k = 2 * math.pi / 8.0
    assert w.omega[0] == pytest.approx(k * 2.0)
    # From the east: travelling west; the crest at t = 0 is at the origin and moves west.
    assert w.elevation_m(0.0) == pytest.approx(0.3)
    assert w.elevation_m(1.0, 0.0, -2.0) == pytest.approx(0.3)
    an, ae = w.accel_ne_mps2(0.25 * 8.0 / 2.0, 0.0, 0.0)  # a quarter period later
    assert an == pytest.approx(0.0, abs=1e-12) and abs(ae) == pytest.approx((k * 2.0) ** 2 * 0.3)
    # The orbital velocity at the crest: w a toward the travel direction (west).
    vn, ve = w.velocity_ne_mps(0.0, 0.0, 0.0)
    assert vn == pytest.approx(0.0, abs=1e-12) and ve == pytest.approx(-(k * 2.0) * 0.3)


def test_everything_off_by_default() -> None:
    table = {s.name: s.to_si(s.default) for s in ENVIRONMENT_SPECS}
    defaults = EnvironmentSettings.from_params(table.__getitem__)
    assert defaults == EnvironmentSettings()
    assert not defaults.active
    d = Disturbances(Environment(Current(0.1, 0.0), Wind()), DT_S)
    d.configure(defaults)
    assert not d.active  # the runner never calls the vehicle's feel()


def test_disturbances_are_one_field_per_run_and_repeatable() -> None:
    """Every vehicle of a run feels the same wind series (its correlation length, 67 m at 10 m, is long
    beside a fleet's metres) and the same sea at its own position; the seed alone changes them."""
    s = EnvironmentSettings(wind_speed_mps=5.0, wind_turbulence_mps=1.0, seed=7)

    def run(settings: EnvironmentSettings) -> list[tuple[float, float, float]]:
        d = Disturbances(Environment(), DT_S)
        d.configure(settings)
        state = nav(0.0, down_m=-10.0)
        return [(e.wind.north_mps, e.wind.east_mps, e.wind.down_mps) for e in (d.sample(0.0, state)
                                                                            for _ in range(200))]

    assert run(s) == run(s)
    assert run(s) != run(dataclasses.replace(s, seed=8))
    # The sea: two boats 2 m apart across waves from the west (crests run north-south) are carried alike;
    # the same boat 2 m further east (a fifth of the peak wavelength in sea state 2) is not.
    sea = EnvironmentSettings(wave_mode=WaveMode.IRREGULAR, sea_state=2, wave_from_rad=1.5 * math.pi, seed=3)

    def carried(origin_ne_m: tuple[float, float]) -> list[float]:
        d = Disturbances(Environment(), DT_S, body_length_m=1.0, origin_ne_m=origin_ne_m)
        d.configure(sea)
        return [d.sample(k * DT_S, nav(0.0)).current.east_mps for k in range(300)]

    assert carried((0.0, 0.0)) == carried((0.0, 0.0))
    assert carried((2.0, 0.0)) == pytest.approx(carried((0.0, 0.0)), abs=1e-12)
    assert max(abs(a - b) for a, b in zip(carried((0.0, 2.0)), carried((0.0, 0.0)), strict=True)) > 0.01
    # No turbulence: the mean alone, from 180 deg (the south) toward the north, at 10 m under the square
    # law up to 60 m (ArduPilot's defaults).
    d = Disturbances(Environment(), DT_S)
    d.configure(EnvironmentSettings(wind_speed_mps=5.0))
    e = d.sample(0.0, nav(0.0, down_m=-10.0))
    expected = (5.0 * math.sqrt(10.0 / 60.0), 0.0)
    assert (e.wind.north_mps, e.wind.east_mps) == pytest.approx(expected, abs=1e-12)

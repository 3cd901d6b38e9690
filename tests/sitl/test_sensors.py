"""The simulated sensors' statistics from long runs match their parameters (sitl/sensors).

Every tolerance is a multiple (4, so a correct model fails about once in 15 000 runs per check) of
the estimator's own standard deviation for the sample size: the sample standard deviation of N
Gaussian draws has a relative error of 1/sqrt(2N); a variance from N independent increments one of
sqrt(2/N); a lag-1 autocorrelation one of sqrt((1 - phi^2)/N).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.nav import NavState
from sitl.runner import SitlConfig, SitlRunner
from sitl.sensors.params import M_PER_DEG_LAT, GnssParams, ImuParams, MagParams
from sitl.sensors.suite import SensorSuite

DT_S = 0.01
K = 4.0  # tolerance in standard deviations of the estimate


def _still(t: float, yaw: float = 0.4) -> NavState:
    return NavState(t, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)


def _suite(seed: int, **kw) -> SensorSuite:
    return SensorSuite(instance=0, seed=seed, **kw)


@pytest.mark.parametrize("seed", range(3))
def test_imu_white_noise_and_bias_match_their_parameters(seed):
    rng = np.random.default_rng(seed)
    imu = ImuParams(accel_noise_mps2=float(rng.uniform(0.02, 0.5)),
                    gyro_noise_radps=float(rng.uniform(1e-3, 1e-2)),
                    accel_bias_mps2=tuple(rng.uniform(-0.2, 0.2, 3).tolist()),
                    gyro_bias_radps=tuple(rng.uniform(-0.01, 0.01, 3).tolist()), accel_brw=0.0, gyro_brw=0.0)
    s = _suite(seed)
    s.imu.params = imu
    n = 20_000
    samples = [s.imu.sample(_still(k * DT_S), DT_S) for k in range(n)]
    gyro = np.array([x.gyro_radps for x in samples])
    accel = np.array([x.accel_mps2 for x in samples[1:]])
    f_true = np.array((0.0, 0.0, -9.80665))  # level and still: the specific force is -g on z
    for data, truth, sigma in ((gyro, np.array(imu.gyro_bias_radps), imu.gyro_noise_radps),
                               (accel, f_true + imu.accel_bias_mps2, imu.accel_noise_mps2)):
        m = len(data)
        assert np.all(np.abs(data.mean(axis=0) - truth) < K * sigma / math.sqrt(m))
        assert np.all(np.abs(data.std(axis=0) / sigma - 1.0) < K / math.sqrt(2 * m))


@pytest.mark.parametrize("seed", range(2))
def test_imu_bias_random_walk_increments_have_variance_brw_squared_times_dt(seed):
    """Allan-style: over non-overlapping windows of L steps the bias changes by N(0, brw^2 L dt)."""
    rng = np.random.default_rng(100 + seed)
    imu = ImuParams(accel_noise_mps2=0.0, gyro_noise_radps=0.0, accel_brw=float(rng.uniform(1e-4, 1e-2)),
                    gyro_brw=float(rng.uniform(1e-6, 1e-4)))
    s = _suite(seed)
    s.imu.params = imu
    n, window = 30_000, 50
    samples = [s.imu.sample(_still(k * DT_S), DT_S) for k in range(n)]
    gyro = np.array([x.gyro_radps for x in samples])[::window]
    accel = np.array([x.accel_mps2 for x in samples])[::window]
    for data, brw in ((gyro, imu.gyro_brw), (accel, imu.accel_brw)):
        # from the second sample on (the first has no velocity change)
        inc = np.diff(data[1:], axis=0).ravel()
        ratio = np.mean(inc ** 2) / (brw ** 2 * window * DT_S)
        assert abs(ratio - 1.0) < K * math.sqrt(2.0 / inc.size), ratio


def _run_gnss(s: SensorSuite, seconds: float, truth=_still, start_s: float = 0.0):
    out = []
    for k in range(int(round(seconds / DT_S))):
        t = start_s + k * DT_S
        fix = s.gnss.sample(truth(t))
        if fix is not None:
            out.append((t, fix))
    return out


@pytest.mark.parametrize(("rate_hz", "lag_s"), [(5.0, 0.22), (10.0, 0.1), (20.0, 0.0), (10.0, 0.5)])
def test_gnss_rate_latency_and_white_noise(rate_hz, lag_s):
    s = _suite(7)
    g = GnssParams(rate_hz=rate_hz, lag_s=lag_s, bias_h_m=0.0, bias_v_m=0.0, noise_h_m=0.7, noise_v_m=1.1,
                   vel_noise_mps=(0.05, 0.07, 0.1))
    s.gnss.params = g
    seconds = 300.0
    fixes = _run_gnss(s, seconds)
    expected = (seconds - lag_s) * rate_hz
    assert abs(len(fixes) - expected) <= 1.0
    # each solution arrives its lag after its epoch, to the physics step
    assert all(abs(t - f.time_s - lag_s) <= DT_S / 2 + 1e-9 for t, f in fixes)
    pos = np.array([(f.north_m - 1.0, f.east_m - 2.0, f.down_m + 3.0) for _, f in fixes])
    vel = np.array([(f.vn_mps, f.ve_mps, f.vd_mps) for _, f in fixes])
    n = len(fixes)
    tol = K / math.sqrt(2 * n)
    assert np.all(np.abs(pos.std(axis=0) / (0.7, 0.7, 1.1) - 1.0) < tol)
    assert np.all(np.abs(vel.std(axis=0) / (0.05, 0.07, 0.1) - 1.0) < tol)
    assert all(f.fix_type == 3 and f.satellites == 10 for _, f in fixes)


def test_gnss_bias_is_gauss_markov_with_its_stationary_std_and_correlation_time():
    s = _suite(3)
    tau, sigma_h, sigma_v = 2.0, 1.5, 2.5
    s.gnss.params = GnssParams(noise_h_m=0.0, noise_v_m=0.0, bias_h_m=sigma_h, bias_v_m=sigma_v,
                               bias_tau_s=tau,
                               lag_s=0.0)
    fixes = _run_gnss(s, 2000.0)
    b = np.array([(f.north_m - 1.0, f.east_m - 2.0, f.down_m + 3.0) for _, f in fixes])
    phi = math.exp(-0.1 / tau)
    n = len(b)
    n_eff = n * (1 - phi ** 2) / (1 + phi ** 2)  # independent samples a correlated series is worth
    for axis, sigma in ((0, sigma_h), (1, sigma_h), (2, sigma_v)):
        x = b[:, axis]
        assert abs(x.std() / sigma - 1.0) < K / math.sqrt(2 * n_eff)
        r1 = float(np.corrcoef(x[:-1], x[1:])[0, 1])
        assert abs(r1 - phi) < K * math.sqrt((1 - phi ** 2) / n)


@pytest.mark.parametrize("share", [0.0, 0.9])
def test_gnss_bias_share_common_to_every_receiver_of_the_run(share):
    """SIM_GPS1_BCOM: each receiver's bias keeps its stationary std sigma, and two receivers (instances
    0 and 1, one seed) differ by a bias of variance 2 (1 - share) sigma^2: the common part cancels in
    their difference as in differential GNSS. share 0 gives today's independent receivers."""
    tau, sigma = 2.0, 1.5
    params = GnssParams(noise_h_m=0.0, noise_v_m=0.0, bias_h_m=sigma, bias_v_m=sigma, bias_tau_s=tau,
                        bias_common_share=share, lag_s=0.0)
    biases = []
    for instance in (0, 1):
        s = SensorSuite(instance=instance, seed=5)
        s.gnss.params = params
        fixes = _run_gnss(s, 1000.0)
        biases.append(np.array([(f.north_m - 1.0, f.east_m - 2.0) for _, f in fixes]))
    phi = math.exp(-0.1 / tau)
    n_eff = len(biases[0]) * (1 - phi ** 2) / (1 + phi ** 2)
    tol = K / math.sqrt(2 * n_eff)  # relative error of a std from n_eff independent samples
    for b in biases:
        assert np.all(np.abs(b.std(axis=0) / sigma - 1.0) < tol)
    diff = biases[1] - biases[0]
    expected = sigma * math.sqrt(2.0 * (1.0 - share))
    assert np.all(np.abs(diff.std(axis=0) / expected - 1.0) < tol)


def test_gnss_fix_changes_outage_satellites_lock_time_and_rtk():
    s = _suite(1)
    base = GnssParams(lag_s=0.0)
    s.gnss.params = replace(base, lock_time_s=1.0)
    fixes = _run_gnss(s, 2.0)
    assert all(f.fix_type == 1 for t, f in fixes if f.time_s < 1.0 - 1e-9)
    assert all(f.fix_type == 3 for t, f in fixes if f.time_s >= 1.0)
    cases = ((replace(base, enabled=False), 1, 0), (replace(base, satellites=3), 1, 3),
             (replace(base, fix_type=6, satellites=24), 6, 24))
    for i, (params, fix_type, sats) in enumerate(cases):
        s.gnss.params = params
        _, f = _run_gnss(s, 0.2, start_s=2.0 + i)[-1]
        assert (f.fix_type, f.satellites) == (fix_type, sats)
        assert f.has_fix == (fix_type >= 3) and math.isnan(f.north_m) != f.has_fix


def test_gnss_glitch_moves_the_solution_by_its_offset_in_metres():
    table = SitlRunner(SitlConfig(vehicle="asv", tcp_port=-1, udp_out=(), state_dir="")).firmware.params
    lat = 38.0
    s = _suite(2, home_lat_deg=lat)
    s.attach(table)
    table.set("SIM_GPS1_NOISE", 0.0)
    table.set("SIM_GPS1_NOISE_V", 0.0)
    table.set("SIM_GPS1_BIAS", 0.0)
    table.set("SIM_GPS1_BIAS_V", 0.0)
    table.set("SIM_GPS1_LAG_MS", 0)
    table.set("SIM_GPS1_GLTCH_X", 1e-4)
    table.set("SIM_GPS1_GLTCH_Y", -2e-4)
    table.set("SIM_GPS1_GLTCH_Z", 5.0)
    _, f = _run_gnss(s, 0.2)[-1]
    assert f.north_m - 1.0 == pytest.approx(1e-4 * M_PER_DEG_LAT, abs=1e-6)
    assert f.east_m - 2.0 == pytest.approx(-2e-4 * M_PER_DEG_LAT * math.cos(math.radians(lat)), abs=1e-6)
    assert f.down_m + 3.0 == pytest.approx(-5.0, abs=1e-9)  # an altitude offset: up


def test_baro_noise_and_drift_and_compass_noise():
    s = _suite(5, has_baro=True)
    s.baro.params = replace(s.baro.params, noise_m=0.3, drift_mps=0.01)
    s.compass.params = MagParams(noise_mgauss=4.0)
    n = 20_000
    t = np.arange(n) * DT_S
    alt = np.array([s.baro.sample(_still(x)) for x in t])
    slope, intercept = np.polyfit(t, alt, 1)
    resid = alt - (slope * t + intercept)
    # slope of a regression on N points over T: std = sigma / (T sqrt(N / 12))
    assert abs(slope - 0.01) < K * 0.3 / (t[-1] * math.sqrt(n / 12))
    assert abs(intercept - 3.0) < K * 0.3 * 2 / math.sqrt(n)
    assert abs(resid.std() / 0.3 - 1.0) < K / math.sqrt(2 * n)
    from autopilot.mavlink.sensor_messages import EARTH_FIELD_MGAUSS
    from sitl.sensors.imu import to_body

    mags = np.array([s.compass.sample(_still(x, yaw=1.0)) for x in t])
    truth = np.array(to_body(*EARTH_FIELD_MGAUSS, 0.0, 0.0, 1.0))
    assert np.all(np.abs(mags.mean(axis=0) - truth) < K * 4.0 / math.sqrt(n))
    assert np.all(np.abs(mags.std(axis=0) / 4.0 - 1.0) < K / math.sqrt(2 * n))
    s.baro.params = replace(s.baro.params, enabled=False)
    assert s.baro.sample(_still(0.0)) is None


def _runner(vehicle: str = "quad", **params: float) -> SitlRunner:
    r = SitlRunner(SitlConfig(vehicle=vehicle, lockstep=True, tcp_port=-1, udp_out=(), state_dir=""))
    for name, value in params.items():
        assert r.firmware.params.set(name, value).accepted
    return r


def test_truth_type_draws_nothing_and_hands_the_truth_over():
    r = _runner()
    for _ in range(200):
        r.step()
    assert r.firmware.nav is r.firmware.sim_truth  # the very object the physics returned
    assert r.sensors.normals._block == []  # not one random number drawn


def test_same_seed_same_estimate_other_seed_other_noise():
    def run(seed: int) -> tuple:
        r = _runner(AHRS_EKF_TYPE=3, SIM_SENS_SEED=seed)
        for _ in range(300):
            r.step()
        n = r.firmware.nav
        return (n.north_m, n.east_m, n.down_m, n.roll_rad, n.yaw_rad)

    a, b, c = run(11), run(11), run(12)
    assert a == b  # bit for bit
    assert a != c


def test_sensor_parameters_change_live_in_their_units():
    r = _runner()
    table = r.firmware.params
    assert table.set("SIM_GYR1_RND", 0.5).accepted  # deg/s on the wire
    assert r.sensors.imu.params.gyro_noise_radps == pytest.approx(math.radians(0.5))
    assert table.set("SIM_GPS1_LAG_MS", 250).accepted
    assert r.sensors.gnss.params.lag_s == pytest.approx(0.25)
    assert table.set("SIM_GPS1_ENABLE", 0).accepted
    assert r.sensors.gnss.params.enabled is False


def test_gnss_grades_are_valid_parameter_sets_and_match_their_datasheet_cep():
    from sitl.sensors.grades import gnss_grade, gnss_grades

    table = _runner().firmware.params
    cep_m = {"standard": 2.5, "rtk": 0.011}  # NEO-M8N 2.5 m; ZED-F9P 0.01 m + 1 ppm at 1 km
    for name, values in gnss_grades().items():
        for param, value in values.items():
            result = table.set(param, value)
            assert result.accepted and result.reason == "", (name, param, result)
        sigma = math.hypot(values["SIM_GPS1_NOISE"], values["SIM_GPS1_BIAS"])
        assert 1.1774 * sigma == pytest.approx(cep_m[name], rel=0.05)  # CEP = 1.1774 sigma (Rayleigh median)
    with pytest.raises(ValueError, match="'standard' or 'rtk'"):
        gnss_grade("survey")


def test_two_sitls_of_a_run_share_the_common_bias_and_the_sea():
    """The wiring, SITL to SITL: two runners (instances 0 and 1, homes 2 m apart north, one seed) under the
    standard grade with every bias common (BCOM 1) and no white noise see the very same GNSS bias; and in a
    sea from the west (crests north-south) both hulls are carried alike."""
    from autopilot.geodetic import Home

    fixes = []
    for instance in (0, 1):
        home = Home(38.6936 + instance * 2.0 / M_PER_DEG_LAT, -9.2232, 0.0)
        r = SitlRunner(SitlConfig(vehicle="asv", instance=instance, home=home, lockstep=True, tcp_port=-1,
                                  udp_out=(), state_dir=""))
        for name, value in {"AHRS_EKF_TYPE": 3, "SIM_GPS1_BCOM": 1.0, "SIM_GPS1_NOISE": 0.0,
                            "SIM_GPS1_NOISE_V": 0.0, "SIM_WAVE_ENABLE": 3, "SIM_WAVE_SS": 2,
                            "SIM_WAVE_DIR": 270.0}.items():
            assert r.firmware.params.set(name, value).accepted
        for _ in range(300):
            r.step()
        fixes.append((r.sensors.gnss.bias, r.disturbances.sample(r.sim_time_s, r.vehicle.nav()).current))
    (b0, c0), (b1, c1) = fixes
    assert b0 == b1 and math.hypot(b0[0], b0[1]) > 0.0
    assert (c0.north_mps, c0.east_mps) == pytest.approx((c1.north_mps, c1.east_mps), abs=1e-9)
    assert math.hypot(c0.north_mps, c0.east_mps) > 0.0

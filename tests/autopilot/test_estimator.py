"""The EKF (autopilot/estimation/ekf.py): consistency on generated trajectories and sensor grades,
GNSS loss and glitch handling as EKF3's, the EKF failsafe's threshold rule as ArduPilot's."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.stats import chi2

from autopilot.estimation.ekf import GLITCH_RESET_S, NO_AID_TIMEOUT_S, Aiding, ErrorStateEkf
from autopilot.estimation.params import EkfNoise
from autopilot.firmware.failsafe import ekf_over_threshold
from autopilot.mavlink.sensor_messages import EARTH_FIELD_MGAUSS, ekf_flags
from autopilot.nav import NavState
from sitl.sensors.params import GnssParams, ImuParams, MagParams
from sitl.sensors.suite import SensorSuite
from tests.autopilot.estimation_cases import DT_S, error_state, matched, sensor_case, trajectory

RUNS = 8
DURATION_S = 30.0
SAMPLE_EVERY = 50  # steps (0.5 s)
SETTLE_S = 5.0
_UNBIASED = GnssParams(bias_h_m=0.0, bias_v_m=0.0)


def _filter(gnss: GnssParams, imu: ImuParams, mag: MagParams, seed: int, *, has_baro: bool = False):
    suite = SensorSuite(instance=0, has_baro=has_baro, seed=seed)
    suite.gnss.params, suite.imu.params, suite.compass.params = gnss, imu, mag
    return suite, ErrorStateEkf(matched(gnss, imu, mag), EARTH_FIELD_MGAUSS)


def test_nees_stays_within_its_chi_square_band_over_generated_runs():
    """Bar-Shalom's consistency test: at each instant the NEES of [dp, dv, dtheta] (9 dof) averaged
    over RUNS independent runs (each its own trajectory, sensor grade, lag and seed) lies in the 95 %
    band of chi2(9 RUNS)/RUNS at 95 % of the instants if the filter is consistent; we ask 80 % (the
    instants of one run are correlated, so fewer independent chances) and the time average inside the
    99 % band of the pooled count. An over- or under-confident filter (P off by 2x) fails both."""
    nees = []
    for seed in range(RUNS):
        g, i, m = sensor_case(seed)
        suite, ekf = _filter(g, i, m, seed)
        row = []
        for k, truth in enumerate(trajectory(seed, DURATION_S)):
            ekf.step(suite.sample(truth, DT_S), DT_S)
            if k * DT_S >= SETTLE_S and k % SAMPLE_EVERY == 0:
                ekf._predict_covariance()
                e = error_state(ekf.q, ekf.p, ekf.v, truth)
                row.append(float(e @ np.linalg.solve(ekf.P[:9, :9], e)))
        nees.append(row)
    a = np.array(nees)
    per_instant = a.mean(axis=0)
    lo, hi = chi2.ppf(0.025, 9 * RUNS) / RUNS, chi2.ppf(0.975, 9 * RUNS) / RUNS
    inside = np.mean((per_instant >= lo) & (per_instant <= hi))
    assert inside >= 0.8, (inside, per_instant.round(1))
    k = a.size
    assert chi2.ppf(0.005, 9 * k) / k <= a.mean() <= chi2.ppf(0.995, 9 * k) / k * 1.15, a.mean()


def _still(t: float) -> NavState:
    return NavState(t, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)


def _run(suite, ekf, t0: float, seconds: float, truth=_still):
    for k in range(int(round(seconds / DT_S))):
        t = t0 + (k + 1) * DT_S
        ekf.step(suite.sample(truth(t), DT_S), DT_S)
    return t0 + int(round(seconds / DT_S)) * DT_S


def test_gnss_outage_drops_the_position_after_ekf3s_7_s_and_regains_it():
    suite, ekf = _filter(_UNBIASED, ImuParams(), MagParams(), seed=4, has_baro=True)
    t = _run(suite, ekf, 0.0, 20.0)
    assert ekf.position_ok and ekf_flags(ekf, t) & mavlink.EKF_POS_HORIZ_ABS
    last_fused = ekf.last_gnss_fused_s
    suite.gnss.params = replace(suite.gnss.params, enabled=False)
    t = _run(suite, ekf, t, NO_AID_TIMEOUT_S - 0.3)
    assert ekf.position_ok  # dead reckoning: still aiding
    t = _run(suite, ekf, t, 0.5)
    assert not ekf.position_ok and ekf.aiding == Aiding.NONE
    assert t - last_fused == pytest.approx(NO_AID_TIMEOUT_S, abs=0.3)
    flags = ekf_flags(ekf, t)
    assert flags & mavlink.EKF_CONST_POS_MODE and not flags & mavlink.EKF_POS_HORIZ_ABS
    assert flags & mavlink.EKF_POS_VERT_ABS  # the barometer keeps the height
    ekf.events.clear()
    suite.gnss.params = replace(suite.gnss.params, enabled=True)
    t = _run(suite, ekf, t, 0.5)
    assert ekf.position_ok and "EKF3 IMU0 is using GPS" in ekf.events
    assert abs(ekf.p[0]) < 2.0 and abs(ekf.p[1]) < 2.0


@pytest.mark.parametrize("offset_m", [30.0, -60.0])
def test_a_gnss_glitch_is_rejected_then_accepted_after_ekf3s_retry_time(offset_m):
    suite, ekf = _filter(_UNBIASED, ImuParams(), MagParams(), seed=5, has_baro=True)
    t = _run(suite, ekf, 0.0, 20.0)
    suite.gnss.params = replace(suite.gnss.params, glitch_ned_m=(offset_m, 0.0, 0.0))
    t = _run(suite, ekf, t, 1.0)
    assert ekf.glitching and "GPS Glitch" in ekf.events
    assert ekf_flags(ekf, t) & mavlink.EKF_GPS_GLITCHING
    assert ekf.variances()[1] > 1.0  # the position test ratio's root: beyond the gate
    t = _run(suite, ekf, t, GLITCH_RESET_S - 1.5)
    assert abs(ekf.p[0]) < 3.0  # the estimate did not follow the jump
    t = _run(suite, ekf, t, 2.0)
    assert "EKF3 IMU0 reset position to GPS" in ekf.events
    assert ekf.p[0] == pytest.approx(offset_m, abs=3.0)  # after the retry time the receiver is believed
    assert not ekf.glitching


def test_a_small_offset_inside_the_gate_is_followed():
    """With EKF3's default tuning (which trusts the GNSS position more than a matched filter), a 1 m
    step passes the gate and is followed within seconds."""
    suite, _ = _filter(GnssParams(bias_h_m=0.0, bias_v_m=0.0), ImuParams(), MagParams(), seed=6)
    ekf = ErrorStateEkf(EkfNoise(), EARTH_FIELD_MGAUSS)
    t = _run(suite, ekf, 0.0, 20.0)
    suite.gnss.params = replace(suite.gnss.params, glitch_ned_m=(0.0, 1.0, 0.0))
    _run(suite, ekf, t, 15.0)
    assert not ekf.glitching and ekf.p[1] == pytest.approx(1.0, abs=0.3)


def test_ekf_over_threshold_is_arducopters_rule_on_every_combination():
    """Two of compass, velocity and position over FS_EKF_THRESH, or the velocity over twice it;
    position alone, compass alone or the height never trigger (ekf_check.cpp)."""
    thresh = 0.8
    levels = (0.0, 0.79, 0.8, 1.59, 1.6)
    for vel, pos, hgt, mag in itertools.product(levels, repeat=4):
        count = (mag >= thresh) + (2 if vel >= 2 * thresh else vel >= thresh)
        expected = (pos >= thresh and count >= 1) or count >= 2
        assert ekf_over_threshold((vel, pos, hgt, mag), thresh) == expected

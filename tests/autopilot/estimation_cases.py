"""Seeded cases for the estimator tests: smooth random trajectories (the truth, as NavStates) and
sensor parameters with the EKF tuned to match them (no GNSS bias: a white-noise filter is only
consistent on white noise)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from autopilot.estimation.ekf import quat_euler, quat_exp, quat_mul, quat_normalised, quat_rotate
from autopilot.estimation.params import EkfNoise
from autopilot.nav import NavState
from sitl.sensors.params import GnssParams, ImuParams, MagParams

DT_S = 0.01


def trajectory(seed: int, duration_s: float, dt_s: float = DT_S) -> list[NavState]:
    """A vehicle speeding up, slowing down, turning and rocking: NED accelerations and body rates as
    sums of three sinusoids each (random amplitudes, periods 4..30 s, phases), so both are smooth and
    bounded (|a| < 1 m/s^2 horizontally, turn rates < 0.3 rad/s, tilt a few degrees). Integrated with
    the trapezoidal rule, as the IMU model reports the step's mean acceleration and rate."""
    rng = np.random.default_rng(seed)

    def signal(amplitude: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (rng.uniform(0.2, 1.0, 3) * amplitude / 3.0, 2 * math.pi / rng.uniform(4.0, 30.0, 3),
                rng.uniform(0.0, 2 * math.pi, 3))

    sigs_a = [signal(1.0), signal(1.0), signal(0.1)]
    sigs_w = [signal(0.05), signal(0.05), signal(0.3)]

    def value(sig: tuple[np.ndarray, np.ndarray, np.ndarray], t: float) -> float:
        amp, om, ph = sig
        return float(np.sum(amp * np.sin(om * t + ph)))

    q = quat_exp(0.0, 0.0, rng.uniform(-math.pi, math.pi))
    p = np.zeros(3)
    v = rng.uniform(-1.0, 1.0, 3) * (1.0, 1.0, 0.1)
    out = []
    n = int(round(duration_s / dt_s))
    a = np.array([value(sg, 0.0) for sg in sigs_a])
    w = np.array([value(sg, 0.0) for sg in sigs_w])
    for k in range(n + 1):
        t = k * dt_s
        roll, pitch, yaw = quat_euler(q)
        out.append(NavState(t, *p.tolist(), *v.tolist(), roll, pitch, yaw, *w.tolist()))
        t1 = t + dt_s
        a1 = np.array([value(sg, t1) for sg in sigs_a])
        w1 = np.array([value(sg, t1) for sg in sigs_w])
        am, wm = 0.5 * (a + a1), 0.5 * (w + w1)
        p = p + v * dt_s + 0.5 * am * dt_s ** 2
        v = v + am * dt_s
        q = quat_normalised(quat_mul(q, quat_exp(*(wm * dt_s))))
        a, w = a1, w1
    return out


def matched(gnss: GnssParams, imu: ImuParams, mag: MagParams) -> EkfNoise:
    """The EKF's noise set to what the sensors really do (white parts)."""
    return replace(
        EkfNoise(),
        gyro_radps=imu.gyro_noise_radps,
        accel_mps2=imu.accel_noise_mps2,
        gyro_bias_radps2=max(imu.gyro_brw, 1e-7),
        accel_bias_mps3=max(imu.accel_brw, 1e-6),
        vel_ne_mps=gnss.vel_noise_mps[0],
        vel_d_mps=gnss.vel_noise_mps[2],
        pos_ne_m=gnss.noise_h_m,
        mag_gauss=mag.noise_mgauss / 1000.0,
    )


def sensor_case(seed: int) -> tuple[GnssParams, ImuParams, MagParams]:
    """Random sensor grades within what MEMS IMUs and GNSS receivers give."""
    rng = np.random.default_rng(10_000 + seed)
    noise_h = float(rng.uniform(0.1, 1.0))
    gnss = GnssParams(noise_h_m=noise_h, noise_v_m=noise_h * 1.5, bias_h_m=0.0, bias_v_m=0.0,
                      vel_noise_mps=(0.05, 0.05, 0.1), h_acc_m=0.0, lag_s=float(rng.uniform(0.0, 0.2)))
    imu = ImuParams(accel_noise_mps2=float(rng.uniform(0.05, 0.3)), accel_brw=float(rng.uniform(1e-4, 2e-3)),
                    gyro_noise_radps=math.radians(float(rng.uniform(0.05, 0.3))),
                    gyro_brw=float(rng.uniform(5e-6, 5e-5)),
                    accel_bias_mps2=tuple(rng.uniform(-0.1, 0.1, 3).tolist()),
                    gyro_bias_radps=tuple(rng.uniform(-0.005, 0.005, 3).tolist()))
    mag = MagParams(noise_mgauss=float(rng.uniform(2.0, 10.0)))
    return gnss, imu, mag


def error_state(est_q: tuple, est_p, est_v, truth: NavState) -> np.ndarray:
    """[dp, dv, dtheta] with R_true = Exp(dtheta) R_est (the EKF's error definition)."""
    from autopilot.estimation.ekf import quat_from_euler

    qt = quat_from_euler(truth.roll_rad, truth.pitch_rad, truth.yaw_rad)
    w, x, y, z = est_q
    qe = quat_mul(qt, (w, -x, -y, -z))  # q_true * q_est^-1 = Exp(dtheta)
    if qe[0] < 0:
        qe = tuple(-c for c in qe)
    dtheta = 2.0 * np.array(qe[1:])
    dp = np.array((truth.north_m, truth.east_m, truth.down_m)) - np.array(est_p)
    dv = np.array((truth.vn_mps, truth.ve_mps, truth.vd_mps)) - np.array(est_v)
    return np.concatenate((dp, dv, dtheta))


__all__ = ["DT_S", "trajectory", "matched", "sensor_case", "error_state", "quat_rotate"]

"""Gyro and accelerometer: truth + bias (initial value + random walk) + white noise, per physics step.

Gyro: w_m = w + b_g + n_g, b_g(k+1) = b_g(k) + sigma_brw sqrt(dt) xi; accelerometer likewise on the
specific force f = R^T (a - g) (body frame, at the step's mid attitude; the NED acceleration from
the truth's velocity change over the step). White noise is 1 sigma per sample: its density is
sigma * sqrt(dt) (docs/sensors.md).
"""

from __future__ import annotations

import math

from autopilot.estimation.samples import ImuSample
from autopilot.mavlink.sensor_messages import to_body
from autopilot.nav import NavState
from sitl.sensors.noise import Normals
from sitl.sensors.params import ImuParams

GRAVITY_MPS2 = 9.80665


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Imu:
    def __init__(self, params: ImuParams, normals: Normals) -> None:
        self.normals = normals
        self.gyro_walk = [0.0, 0.0, 0.0]  # the random-walk part of the bias
        self.accel_walk = [0.0, 0.0, 0.0]
        self.params = params
        self._last: NavState | None = None

    def sample(self, truth: NavState, dt_s: float) -> ImuSample:
        """What the IMU measured over the step that ended at ``truth``: the mean acceleration (the
        velocity change) in the body frame at the step's mid attitude, and the mean body rates."""
        p = self.params
        last = self._last
        if last is not None and truth.time_s > last.time_s:
            h = truth.time_s - last.time_s
            a = ((truth.vn_mps - last.vn_mps) / h, (truth.ve_mps - last.ve_mps) / h,
                 (truth.vd_mps - last.vd_mps) / h)
            roll = 0.5 * (truth.roll_rad + last.roll_rad)
            pitch = 0.5 * (truth.pitch_rad + last.pitch_rad)
            yaw = last.yaw_rad + 0.5 * _wrap_pi(truth.yaw_rad - last.yaw_rad)
            w = (0.5 * (truth.p_radps + last.p_radps), 0.5 * (truth.q_radps + last.q_radps),
                 0.5 * (truth.r_radps + last.r_radps))
        else:
            a = (0.0, 0.0, 0.0)
            roll, pitch, yaw = truth.roll_rad, truth.pitch_rad, truth.yaw_rad
            w = (truth.p_radps, truth.q_radps, truth.r_radps)
        self._last = truth
        f = to_body(a[0], a[1], a[2] - GRAVITY_MPS2, roll, pitch, yaw)
        sg = p.gyro_brw * math.sqrt(dt_s)
        sa = p.accel_brw * math.sqrt(dt_s)
        gw, aw = self.gyro_walk, self.accel_walk
        x = self.normals.take(12)
        for i in range(3):
            gw[i] += sg * x[i]
            aw[i] += sa * x[3 + i]
        gb, ab, sgn, san = p.gyro_bias_radps, p.accel_bias_mps2, p.gyro_noise_radps, p.accel_noise_mps2
        gyro = (w[0] + gb[0] + gw[0] + sgn * x[6], w[1] + gb[1] + gw[1] + sgn * x[7],
                w[2] + gb[2] + gw[2] + sgn * x[8])
        accel = (f[0] + ab[0] + aw[0] + san * x[9], f[1] + ab[1] + aw[1] + san * x[10],
                 f[2] + ab[2] + aw[2] + san * x[11])
        return ImuSample(gyro, accel)

"""Gyro and accelerometer: truth + bias (initial value + random walk) + white noise, per physics step.

Gyro: w_m = w + b_g + n_g, b_g(k+1) = b_g(k) + sigma_brw sqrt(dt) xi; accelerometer likewise on the
specific force f = R^T (a - g) (body frame; the NED acceleration from the truth's velocity change
over the step). White noise is 1 sigma per sample: its density is sigma * sqrt(dt) (docs/sensors.md).
"""

from __future__ import annotations

import math

from autopilot.estimation.samples import ImuSample
from autopilot.nav import NavState
from sitl.sensors.noise import Normals
from sitl.sensors.params import ImuParams

GRAVITY_MPS2 = 9.80665


def to_body(
    n: float, e: float, d: float, roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """A NED vector in the body frame (R^T v, ZYX Euler angles)."""
    cr, sr, cp = math.cos(roll), math.sin(roll), math.cos(pitch)
    sp, cy, sy = math.sin(pitch), math.cos(yaw), math.sin(yaw)
    x = cp * cy * n + cp * sy * e - sp * d
    y = (sr * sp * cy - cr * sy) * n + (sr * sp * sy + cr * cy) * e + sr * cp * d
    z = (cr * sp * cy + sr * sy) * n + (cr * sp * sy - sr * cy) * e + cr * cp * d
    return x, y, z


class Imu:
    def __init__(self, params: ImuParams, normals: Normals) -> None:
        self.normals = normals
        self.gyro_walk = [0.0, 0.0, 0.0]  # the random-walk part of the bias
        self.accel_walk = [0.0, 0.0, 0.0]
        self.params = params
        self._last_v: tuple[float, float, float, float] | None = None

    def sample(self, truth: NavState, dt_s: float) -> ImuSample:
        p = self.params
        last = self._last_v
        if last is not None and truth.time_s > last[0]:
            h = truth.time_s - last[0]
            a = ((truth.vn_mps - last[1]) / h, (truth.ve_mps - last[2]) / h, (truth.vd_mps - last[3]) / h)
        else:
            a = (0.0, 0.0, 0.0)
        self._last_v = (truth.time_s, truth.vn_mps, truth.ve_mps, truth.vd_mps)
        f = to_body(a[0], a[1], a[2] - GRAVITY_MPS2, truth.roll_rad, truth.pitch_rad, truth.yaw_rad)
        sg = p.gyro_brw * math.sqrt(dt_s)
        sa = p.accel_brw * math.sqrt(dt_s)
        gw, aw = self.gyro_walk, self.accel_walk
        x = self.normals.take(12)
        for i in range(3):
            gw[i] += sg * x[i]
            aw[i] += sa * x[3 + i]
        gb, ab, sgn, san = p.gyro_bias_radps, p.accel_bias_mps2, p.gyro_noise_radps, p.accel_noise_mps2
        gyro = (truth.p_radps + gb[0] + gw[0] + sgn * x[6], truth.q_radps + gb[1] + gw[1] + sgn * x[7],
                truth.r_radps + gb[2] + gw[2] + sgn * x[8])
        accel = (f[0] + ab[0] + aw[0] + san * x[9], f[1] + ab[1] + aw[1] + san * x[10],
                 f[2] + ab[2] + aw[2] + san * x[11])
        return ImuSample(gyro, accel)

"""An error-state (indirect) extended Kalman filter on IMU, GNSS, compass and barometer.

Formulation (docs/estimation.md): the nominal state (position and velocity in NED, the body-to-NED
attitude quaternion, accelerometer and gyro biases) is propagated with every IMU sample (strapdown
mechanisation); a 15-element error state [dp, dv, dtheta (world frame), dba, dbg] carries the
covariance, is corrected by the measurements and injected back into the nominal state after each
update (Sola 2017, "Quaternion kinematics for the error-state Kalman filter", sections 5 and 7, with
the global angular error). It is loosely coupled: GNSS enters as position and velocity, the compass
as a tilt-compensated yaw, the barometer as height. Why this form: it is EKF3's structure minus the
states we do not simulate (wind, magnetic field, delta-angle scale), its Jacobians are closed form,
the attitude error stays small (no Euler singularity, no quaternion norm constraint in P) and the
filter stays cheap: the nominal state is propagated in plain floats every step, the covariance every
``COV_STEPS`` steps over the accumulated interval (as EKF3 predicts its covariance at a lower rate
than its IMU), and the measurements are fused at 10 Hz.

GNSS latency: a solution describes the past epoch ``fix.time_s``; its innovation is formed against
the nominal state buffered at that epoch and the correction applied now (the delayed-state
approximation: the error is taken as constant over the lag, as EKF3's delayed horizon would fuse it
and its output predictor carry it forward). Innovation gates as EKF3's test ratios:
``r^T r / (gate^2 * sum(S_ii))`` must stay below 1 or the measurement is rejected.
"""

from __future__ import annotations

import math
from collections import deque
from enum import IntEnum

import numpy as np

from autopilot.estimation.params import EkfNoise
from autopilot.estimation.samples import GnssFix, SensorFrame
from autopilot.nav import NavState
from autopilot.pid import wrap_pi

GRAVITY_MPS2 = 9.80665
# EKF3 falls back to no aiding (AID_NONE) and drops its position and velocity flags "within about
# 7 seconds" of losing GPS (ArduPilot PR #20729's description).
NO_AID_TIMEOUT_S = 7.0
# A GNSS position rejected this long is trusted again: the filter resets to it (EKF3's GPS retry time
# for a vehicle without airspeed, gpsRetryTimeNoTAS_ms = 10 s).
GLITCH_RESET_S = 10.0
FUSE_PERIOD_S = 0.1  # compass and barometer fused at 10 Hz
COV_STEPS = 5  # covariance predicted every 5 IMU steps (20 Hz at the default 100 Hz physics)
# Without aiding, a synthetic "no movement" position at this noise (EKF3's constant-position mode).
CONST_POS_NOISE_M = 0.5
LAG_BUFFER_S = 1.5  # past states kept for delayed fusion (SIM_GPS1_LAG_MS is at most 1000 ms)
_I3 = np.eye(3)
_I15 = np.eye(15)


class Aiding(IntEnum):
    NONE = 0  # attitude and height only (EKF3 AID_NONE, "constant position mode")
    ABSOLUTE = 2  # GNSS position and velocity fused (EKF3 AID_ABSOLUTE)


def skew(v) -> np.ndarray:
    x, y, z = v
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


def quat_mul(a: tuple, b: tuple) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def quat_exp(x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """The unit quaternion of the rotation vector (x, y, z)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return (1.0, 0.5 * x, 0.5 * y, 0.5 * z)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * x, s * y, s * z)


def quat_normalised(q: tuple) -> tuple[float, float, float, float]:
    w, x, y, z = q
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def quat_to_rot(q: tuple) -> np.ndarray:
    w, x, y, z = q
    return np.array((
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    ))


def quat_rotate(q: tuple, v: tuple) -> tuple[float, float, float]:
    """R(q) v (body to NED)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz, vz + w * tz + x * ty - y * tx)


def quat_euler(q: tuple) -> tuple[float, float, float]:
    """(roll, pitch, yaw), ZYX."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of ZYX Euler angles (also what ATTITUDE_QUATERNION and SIM_STATE send)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)




class ErrorStateEkf:
    """The filter. ``step(frame, dt_s)`` per physics step returns the NavState the firmware uses."""

    def __init__(self, noise: EkfNoise, earth_field_mgauss: tuple[float, float, float]) -> None:
        self.noise = noise
        self.field_heading_rad = math.atan2(earth_field_mgauss[1], earth_field_mgauss[0])
        self.field_h_mgauss = math.hypot(earth_field_mgauss[0], earth_field_mgauss[1])
        e_n, e_e, e_d = earth_field_mgauss
        self._mag_h = np.zeros(15)  # the compass yaw's Jacobian on the error state (_fuse_mag)
        self._mag_h[6:9] = (-e_n * e_d / self.field_h_mgauss ** 2, -e_e * e_d / self.field_h_mgauss ** 2, 1.0)
        self.initialised = False
        self.p = [0.0, 0.0, 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.ba = [0.0, 0.0, 0.0]
        self.bg = [0.0, 0.0, 0.0]
        self.P = np.zeros((15, 15))
        self.aiding = Aiding.NONE
        self.time_s = 0.0
        self.rates = (0.0, 0.0, 0.0)
        self.last_gnss_fused_s = -math.inf
        self.last_height_fused_s = -math.inf
        self.gnss_rejected_since_s: float | None = None
        self.glitching = False
        self.fix: GnssFix | None = None  # the latest solution received (fused or not)
        self.has_baro = False
        # EKF3's innovation test ratios (EKF_STATUS_REPORT sends their square roots).
        self.vel_ratio = 0.0
        self.pos_ratio = 0.0
        self.hgt_ratio = 0.0
        self.mag_ratio = 0.0
        self.events: list[str] = []  # STATUSTEXTs for the firmware to say
        self._next_fuse_s = 0.0
        self._hold_ne = [0.0, 0.0]
        self._past: deque[tuple[float, tuple[float, ...], tuple[float, ...]]] = deque()
        self._ever_aided = False
        # Every correction since the start, [dp, dv]: the buffer keeps states minus it, so a past state
        # read back carries the corrections made since (the error is one trajectory-wide offset).
        self._corr = [0.0] * 6
        # Covariance prediction pending since the last one: steps, time, sum of (R f) dt.
        self._pending_n = 0
        self._pending_dt = 0.0
        self._pending_step_dt = 0.0
        self._pending_rf = [0.0, 0.0, 0.0]

    # ---------------------------------------------------------------- initialisation
    def _initialise(self, frame: SensorFrame) -> None:
        """Level from the accelerometer (at rest: f = -g in the body), heading from the compass."""
        f = frame.imu.accel_mps2
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        self.q = quat_from_euler(roll, pitch, 0.0)
        if frame.mag_mgauss is not None:
            self.q = quat_from_euler(roll, pitch, self._mag_yaw(frame.mag_mgauss))
        n = self.noise
        self.P = np.diag([
            *([100.0] * 3),  # position unknown until a fix
            *([1.0] * 3),
            *([math.radians(5.0) ** 2] * 2), math.radians(15.0) ** 2,
            *([0.3 ** 2] * 3),
            *([max(n.gyro_bias_radps2 * 10.0, math.radians(0.5)) ** 2] * 3),
        ])
        self.initialised = True

    def _mag_yaw(self, m: tuple[float, float, float]) -> float:
        """The compass's yaw with the estimated tilt: the field's heading in {G} minus its heading
        in the level frame (heading(R m) = yaw + that heading)."""
        mh = quat_rotate(self.q, m)
        yaw_est = quat_euler(self.q)[2]
        return wrap_pi(yaw_est + self.field_heading_rad - math.atan2(mh[1], mh[0]))

    # ---------------------------------------------------------------- the step
    def step(self, frame: SensorFrame, dt_s: float) -> NavState:
        if not self.initialised:
            self._initialise(frame)
        self.time_s = t = frame.time_s
        self._propagate(frame, dt_s)
        past = self._past
        c = self._corr
        p, v = self.p, self.v
        past.append((t, (p[0] - c[0], p[1] - c[1], p[2] - c[2]), (v[0] - c[3], v[1] - c[4], v[2] - c[5])))
        while past[0][0] < t - LAG_BUFFER_S:
            past.popleft()
        if self._pending_n >= COV_STEPS:
            self._predict_covariance()
        if frame.baro_alt_m is not None:
            self.has_baro = True
        if t + 1e-9 >= self._next_fuse_s:
            self._next_fuse_s = t + FUSE_PERIOD_S
            if frame.mag_mgauss is not None:
                self._fuse_mag(frame.mag_mgauss)
            if frame.baro_alt_m is not None:
                self._fuse_height(frame.baro_alt_m, self.noise.alt_m)
            if self.aiding == Aiding.NONE:
                self._fuse_const_position()
        if frame.gnss is not None:
            self.fix = frame.gnss
            if frame.gnss.has_fix:
                self._fuse_gnss(frame.gnss)
        if self.aiding == Aiding.ABSOLUTE and t - self.last_gnss_fused_s > NO_AID_TIMEOUT_S:
            self.aiding = Aiding.NONE
            self._hold_ne = self.p[:2]
            self.events.append("EKF3 IMU0 has stopped aiding")
        roll, pitch, yaw = quat_euler(self.q)
        p, v = self.p, self.v
        return NavState(t, p[0], p[1], p[2], v[0], v[1], v[2], roll, pitch, yaw, *self.rates)

    def _propagate(self, frame: SensorFrame, dt: float) -> None:
        """The nominal state over one IMU step (plain floats: this runs every physics step)."""
        g, a_m = frame.imu.gyro_radps, frame.imu.accel_mps2
        bg, ba = self.bg, self.ba
        wx, wy, wz = g[0] - bg[0], g[1] - bg[1], g[2] - bg[2]
        self.rates = (wx, wy, wz)
        f = (a_m[0] - ba[0], a_m[1] - ba[1], a_m[2] - ba[2])
        q0 = self.q
        self.q = q1 = quat_normalised(quat_mul(q0, quat_exp(wx * dt, wy * dt, wz * dt)))
        # the specific force at the step's mid attitude (the mean of its start and end rotations)
        r0, r1 = quat_rotate(q0, f), quat_rotate(q1, f)
        rf = (0.5 * (r0[0] + r1[0]), 0.5 * (r0[1] + r1[1]), 0.5 * (r0[2] + r1[2]))
        a = (rf[0], rf[1], rf[2] + GRAVITY_MPS2)
        p, v = self.p, self.v
        h = 0.5 * dt * dt
        for i in range(3):
            p[i] += v[i] * dt + h * a[i]
            v[i] += a[i] * dt
        self._pending_n += 1
        self._pending_dt += dt
        self._pending_step_dt = dt
        acc = self._pending_rf
        acc[0] += rf[0] * dt
        acc[1] += rf[1] * dt
        acc[2] += rf[2] * dt

    def _predict_covariance(self) -> None:
        """P over the pending interval T: F = I + A T with the mean specific force; the white noises
        add their per-step variance times the number of steps (docs/estimation.md)."""
        T = self._pending_dt
        if T <= 0.0:
            return
        n = self.noise
        r = quat_to_rot(self.q)
        rf = [x / T for x in self._pending_rf]
        F = _I15.copy()
        F[0:3, 3:6] = _I3 * T
        F[3:6, 6:9] = -skew(rf) * T
        F[3:6, 9:12] = -r * T
        F[6:9, 12:15] = -r * T
        dt = self._pending_step_dt
        q = np.empty(15)
        q[0:3] = 0.0
        q[3:6] = n.accel_mps2 ** 2 * dt * T
        q[6:9] = n.gyro_radps ** 2 * dt * T
        q[9:12] = n.accel_bias_mps3 ** 2 * T
        q[12:15] = n.gyro_bias_radps2 ** 2 * T
        P = F @ self.P @ F.T
        P[np.diag_indices(15)] += q
        self.P = P
        self._pending_n = 0
        self._pending_dt = 0.0
        self._pending_rf = [0.0, 0.0, 0.0]

    # ---------------------------------------------------------------- updates
    def _update(self, H: np.ndarray, r: np.ndarray, R: np.ndarray) -> None:
        if self._pending_n:
            self._predict_covariance()
        P = self.P
        PHt = P @ H.T
        S = H @ PHt + R
        K = np.linalg.solve(S, PHt.T).T
        P = P - K @ PHt.T
        self.P = 0.5 * (P + P.T)
        self._inject(K @ r)

    def _update_scalar(self, h: np.ndarray, innov: float, var: float) -> None:
        """One scalar measurement, H = ``h`` (15,): K = P h / (h P h + var)."""
        P = self.P
        Ph = P @ h
        K = Ph / (float(h @ Ph) + var)
        P = P - np.outer(K, Ph)
        self.P = 0.5 * (P + P.T)
        self._inject(K * innov)

    def _inject(self, dx: np.ndarray) -> None:
        d = dx.tolist()
        p, v, ba, bg = self.p, self.v, self.ba, self.bg
        c = self._corr
        for i in range(3):
            p[i] += d[i]
            v[i] += d[3 + i]
            c[i] += d[i]
            c[3 + i] += d[3 + i]
            ba[i] += d[9 + i]
            bg[i] += d[12 + i]
        # the global angular error: q_true = Exp(dtheta) (x) q
        self.q = quat_normalised(quat_mul(quat_exp(d[6], d[7], d[8]), self.q))

    def _fuse_gnss(self, fix: GnssFix) -> None:
        n = self.noise
        t = self.time_s
        p_then, v_then = self._state_at(fix.time_s)
        if self.aiding == Aiding.NONE:
            self._reset_to(fix, p_then, v_then)
            return
        if self._pending_n:
            self._predict_covariance()
        z = np.array((fix.north_m, fix.east_m, fix.down_m, fix.vn_mps, fix.ve_mps, fix.vd_mps))
        innov = z - np.array(p_then + v_then)
        sig_ne = max(n.pos_ne_m, fix.h_acc_m)
        sig_d = max(n.pos_ne_m, fix.v_acc_m) * 1.5
        rv = np.array((sig_ne ** 2, sig_ne ** 2, sig_d ** 2, n.vel_ne_mps ** 2, n.vel_ne_mps ** 2,
                       n.vel_d_mps ** 2))
        s_diag = np.diag(self.P)[0:6] + rv
        self.vel_ratio = float(innov[3:6] @ innov[3:6] / (n.vel_gate ** 2 * s_diag[3:6].sum()))
        self.pos_ratio = float(innov[0:2] @ innov[0:2] / (n.pos_gate ** 2 * s_diag[0:2].sum()))
        use_height = not self.has_baro
        if use_height:
            self.hgt_ratio = float(innov[2] ** 2 / (n.hgt_gate ** 2 * s_diag[2]))
        rows = []
        if self.vel_ratio < 1.0:
            rows += [3, 4, 5]
        if self.pos_ratio < 1.0:
            rows += [0, 1]
            self.gnss_rejected_since_s = None
            if self.glitching:
                self.glitching = False
                self.events.append("GPS Glitch cleared")
        else:
            if self.gnss_rejected_since_s is None:
                self.gnss_rejected_since_s = t
            if not self.glitching:
                self.glitching = True
                self.events.append("GPS Glitch")
            if t - self.gnss_rejected_since_s > GLITCH_RESET_S:
                self._reset_to(fix, p_then, v_then)
                self.events.append("EKF3 IMU0 reset position to GPS")
                return
        if use_height and self.hgt_ratio < 1.0:
            rows.append(2)
            self.last_height_fused_s = t
        if not rows:
            return
        idx = np.array(rows)
        H = np.zeros((len(rows), 15))
        H[np.arange(len(rows)), idx] = 1.0
        self._update(H, innov[idx], np.diag(rv[idx]))
        self.last_gnss_fused_s = t  # velocity alone keeps the aiding (EKF3 times out on both)

    def _state_at(self, time_s: float) -> tuple[list[float], list[float]]:
        """The nominal position and velocity buffered nearest ``time_s`` (now if it is not held)."""
        best = None
        for entry in reversed(self._past):
            if best is None or abs(entry[0] - time_s) < abs(best[0] - time_s):
                best = entry
            if entry[0] < time_s:
                break
        if best is None:
            return list(self.p), list(self.v)
        c = self._corr
        return [best[1][i] + c[i] for i in range(3)], [best[2][i] + c[3 + i] for i in range(3)]

    def _reset_to(self, fix: GnssFix, p_then: list[float], v_then: list[float]) -> None:
        """Position and velocity to the solution (carried forward over its lag), their covariance to
        its accuracy: the start of aiding, or after a long rejection (EKF3's ResetPosition/Velocity)."""
        if self._pending_n:
            self._predict_covariance()
        z_p = (fix.north_m, fix.east_m, fix.down_m)
        z_v = (fix.vn_mps, fix.ve_mps, fix.vd_mps)
        new_p = [z_p[i] + self.p[i] - p_then[i] for i in range(3)]
        p_dd = self.P[2, 2]
        if self.has_baro:
            new_p[2] = self.p[2]  # the barometer keeps the height
        new_v = [z_v[i] + self.v[i] - v_then[i] for i in range(3)]
        for i in range(3):
            self._corr[i] += new_p[i] - self.p[i]
            self._corr[3 + i] += new_v[i] - self.v[i]
        self.p = new_p
        self.v = new_v
        n = self.noise
        self.P[0:6, :] = 0.0
        self.P[:, 0:6] = 0.0
        sig = max(n.pos_ne_m, fix.h_acc_m)
        self.P[0, 0] = self.P[1, 1] = sig ** 2
        self.P[2, 2] = p_dd if self.has_baro else (max(n.pos_ne_m, fix.v_acc_m) * 1.5) ** 2
        self.P[3, 3] = self.P[4, 4] = n.vel_ne_mps ** 2
        self.P[5, 5] = n.vel_d_mps ** 2
        if self.aiding == Aiding.NONE:
            self.aiding = Aiding.ABSOLUTE
            if self._ever_aided:  # the first time, the firmware says so when it is ready to arm
                self.events.append("EKF3 IMU0 is using GPS")
            self._ever_aided = True
        self.last_gnss_fused_s = self.time_s
        self.gnss_rejected_since_s = None
        self.glitching = False
        self.pos_ratio = self.vel_ratio = 0.0

    def _fuse_height(self, alt_m: float, sigma_m: float) -> None:
        if self._pending_n:
            self._predict_covariance()
        n = self.noise
        innov = alt_m + self.p[2]
        s = self.P[2, 2] + sigma_m ** 2
        self.hgt_ratio = float(innov * innov / (n.hgt_gate ** 2 * s))
        if self.hgt_ratio >= 1.0:
            return
        h = np.zeros(15)
        h[2] = -1.0
        self._update_scalar(h, innov, sigma_m ** 2)
        self.last_height_fused_s = self.time_s

    def _fuse_mag(self, m: tuple[float, float, float]) -> None:
        if self._pending_n:
            self._predict_covariance()
        n = self.noise
        yaw = quat_euler(self.q)[2]
        innov = wrap_pi(self._mag_yaw(m) - yaw)
        # r = heading(E) - heading(R m) with R m = Exp(-dtheta) E: to first order
        # r = dtheta_z - (E_n E_d dtheta_x + E_e E_d dtheta_y) / h^2, whatever the attitude (the tilt
        # error turns the field's vertical part into the horizontal one).
        h = self._mag_h
        sigma = (n.mag_gauss * 1000.0) / self.field_h_mgauss
        s = float(h @ self.P @ h) + sigma ** 2
        self.mag_ratio = innov * innov / (n.mag_gate ** 2 * s)
        if self.mag_ratio >= 1.0:
            return
        self._update_scalar(h, innov, sigma ** 2)

    def _fuse_const_position(self) -> None:
        for i in range(2):
            h = np.zeros(15)
            h[i] = 1.0
            self._update_scalar(h, self._hold_ne[i] - self.p[i], CONST_POS_NOISE_M ** 2)

    # ---------------------------------------------------------------- status
    @property
    def position_ok(self) -> bool:
        """An absolute horizontal position (EKF3's horiz_pos_abs while aiding)."""
        return self.initialised and self.aiding == Aiding.ABSOLUTE

    def variances(self) -> tuple[float, float, float, float]:
        """EKF_STATUS_REPORT's velocity, horizontal position, height and compass "variances": the
        square roots of the innovation test ratios (1 = at the gate), as EKF3's getVariances."""
        return (math.sqrt(self.vel_ratio), math.sqrt(self.pos_ratio), math.sqrt(self.hgt_ratio),
                math.sqrt(self.mag_ratio))

"""The quadcopter inner-loop cascade (``autopilot.control.quad.QuadController.update``) compiled.

``CompiledQuadController`` is a ``QuadController`` whose ``update`` runs the whole cascade (12 PIDs,
tilt compensation, yaw headroom, mixer) in one numba call; its PID states live in one array instead of
the ``Pid`` objects. Same operations in the same order as the reference (autopilot/kernels.py says
why that gives the same numbers), so keep the two in step: a change to one is a change to both
(tests/sitl/test_kernels.py flies both). ``math.hypot`` stays in Python: CPython's is not the C
library's and can differ in the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control import compiled_controller  # the dispatcher (quad or ASV), re-exported
from autopilot.control.pid_kernel import gains_row, pid_c
from autopilot.control.quad import QuadAirframe, QuadController, QuadGains, QuadSetpoint
from autopilot.kernels import njit, py_max, py_min, warm
from autopilot.nav import NavState

# Rows of the gain and state arrays, in QuadController._all()'s order.
VX, VY, PX, PY, Z, VZ, ROLL, PITCH, YAW, P, Q, R = range(12)
_HORIZONTAL = {"velocity": 0, "position": 1, "attitude": 2}
_VERTICAL = {"altitude": 0, "climb_rate": 1, "thrust": 2}
_YAW = {"angle": 0, "rate": 1}

_max = njit(py_max)
_min = njit(py_min)




def _update(gains, state, air, nav, sp, modes, dist, dt_s):
    """One cascade step. air: kt, kd, arm, w_max, weight, u1_min, u1_max, tilt_max, rate_max,
    position_error_max; nav: NavState's fields after time_s; sp: north, east, vn, ve, roll, pitch,
    down, vd, thrust, yaw, yaw_rate; modes: horizontal, vertical, yaw (ints); dist: hypot of the
    position error (position mode). Returns (u1, u2, u3, u4, w1, w2, w3, w4)."""
    kt, kd, arm, w_max, weight, u1_min, u1_max, tilt, rate_max, pos_err_max = air
    north, east, down, vn, ve, vd, roll, pitch, yaw, p, q, r = nav
    sp_n, sp_e, sp_vn, sp_ve, sp_roll, sp_pitch, sp_down, sp_vd, sp_thrust, sp_yaw, sp_yaw_rate = sp
    horizontal, vertical, yaw_mode = modes

    cy, sy = math.cos(yaw), math.sin(yaw)
    vx = cy * vn + sy * ve
    vy = -sy * vn + cy * ve
    if horizontal == 0:
        vx_ref = cy * sp_vn + sy * sp_ve
        vy_ref = -sy * sp_vn + cy * sp_ve
        pitch_ref = -pid_c(gains, state, 0, False, vx_ref, vx, dt_s, False, 0.0, 0.0)
        roll_ref = pid_c(gains, state, 1, False, vy_ref, vy, dt_s, False, 0.0, 0.0)
    elif horizontal == 1:
        en = sp_n - north
        ee = sp_e - east
        if dist > pos_err_max:
            scale = pos_err_max / dist
            en *= scale
            ee *= scale
        ex = cy * en + sy * ee
        ey = -sy * en + cy * ee
        pitch_ref = -pid_c(gains, state, 2, False, ex, 0.0, dt_s, True, vx, 0.0)
        roll_ref = pid_c(gains, state, 3, False, ey, 0.0, dt_s, True, vy, 0.0)
    else:
        pitch_ref = _min(_max(sp_pitch, -tilt), tilt)
        roll_ref = _min(_max(sp_roll, -tilt), tilt)

    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    tilt_gain = 1.0 / _max(ct * cf, 0.25)  # eq. 60
    if vertical == 0:
        f_z = pid_c(gains, state, 4, False, sp_down, down, dt_s, True, vd, 0.0)
    elif vertical == 1:
        f_z = pid_c(gains, state, 5, False, sp_vd, vd, dt_s, False, 0.0, 0.0)
    else:
        f_z = weight - sp_thrust
    u1 = _min(_max((weight - f_z) * tilt_gain, u1_min), u1_max)

    roll_dot = pid_c(gains, state, 6, False, roll_ref, roll, dt_s, False, 0.0, 0.0)  # Table 7
    pitch_dot = pid_c(gains, state, 7, False, pitch_ref, pitch, dt_s, False, 0.0, 0.0)
    if yaw_mode == 0:
        yaw_dot = pid_c(gains, state, 8, True, sp_yaw, yaw, dt_s, False, 0.0, 0.0)
    else:
        yaw_dot = _min(_max(sp_yaw_rate, -rate_max), rate_max)
    p_ref = roll_dot - st * yaw_dot  # inverse of eq. 39
    q_ref = cf * pitch_dot + sf * ct * yaw_dot
    r_ref = -sf * pitch_dot + cf * ct * yaw_dot
    p_ref = _min(_max(p_ref, -rate_max), rate_max)
    q_ref = _min(_max(q_ref, -rate_max), rate_max)
    r_ref = _min(_max(r_ref, -rate_max), rate_max)

    u2 = pid_c(gains, state, 9, False, p_ref, p, dt_s, False, 0.0, 0.0)  # Table 8
    u3 = pid_c(gains, state, 10, False, q_ref, q, dt_s, False, 0.0, 0.0)
    u4_wanted = pid_c(gains, state, 11, False, r_ref, r, dt_s, False, 0.0, 0.0)

    # yaw_headroom, then mix (eq. 61).
    w2_max = w_max * w_max
    base = u1 / (4.0 * kt)
    roll_sq = u2 / (2.0 * kt * arm)
    pitch_sq = u3 / (2.0 * kt * arm)
    y_lo = _max(_max(_max(-(base + pitch_sq), -(base - pitch_sq)), base - roll_sq - w2_max),
                base + roll_sq - w2_max)
    y_hi = _min(_min(_min(w2_max - base - pitch_sq, w2_max - base + pitch_sq), base - roll_sq),
                base + roll_sq)
    y = u4_wanted / (4.0 * kd)
    y = _min(_max(y, _min(y_lo, 0.0)), _max(y_hi, 0.0))
    u4 = 4.0 * kd * y

    yaw_sq = u4 / (4.0 * kd)
    w1 = math.sqrt(_min(_max(base + pitch_sq + yaw_sq, 0.0), w2_max))
    w2 = math.sqrt(_min(_max(base - roll_sq - yaw_sq, 0.0), w2_max))
    w3 = math.sqrt(_min(_max(base - pitch_sq + yaw_sq, 0.0), w2_max))
    w4 = math.sqrt(_min(_max(base + roll_sq - yaw_sq, 0.0), w2_max))
    return (u1, u2, u3, u4, w1, w2, w3, w4)


_update_c = njit(_update)


class CompiledQuadController(QuadController):
    """``QuadController`` with the cascade compiled; the same interface and the same numbers."""

    def __init__(self, gains: QuadGains, vehicle: QuadAirframe) -> None:
        super().__init__(gains, vehicle)
        pids = self._all()
        self._gains = np.array([gains_row(pid.gains) for pid in pids], dtype=np.float64)
        self._state = np.zeros((len(pids), 4))
        a = vehicle
        self._air = (a.thrust_coeff, a.drag_torque_coeff, a.arm_m, a.rotor_speed_max_radps, a.weight_n,
                     a.u1_min_n, a.u1_max_n, a.tilt_max_rad, a.rate_max_radps, gains.position_error_max_m)
        # Compile (or load from the cache) now, at start-up, on a scratch state.
        warm(_update_c, self._gains, self._state.copy(), self._air, (0.0,) * 12, (0.0,) * 11, (0, 0, 0), 0.0,
             0.01)

    def with_gains(self, gains: QuadGains) -> CompiledQuadController:
        return CompiledQuadController(gains, self.airframe)

    def reset(self) -> None:
        super().reset()
        self._state[:] = 0.0

    def update(self, nav: NavState, sp: QuadSetpoint, dt_s: float) -> tuple[float, float, float, float]:
        modes = (sp.horizontal, sp.vertical, sp.yaw_mode)
        if modes != self._modes:
            # As the reference: a loop that was not running forgets its integral and history.
            if self._modes is not None:
                st = self._state
                if modes[0] != self._modes[0]:
                    st[VX:PY + 1] = 0.0
                if modes[1] != self._modes[1]:
                    st[Z:VZ + 1] = 0.0
                if modes[2] != self._modes[2]:
                    st[YAW] = 0.0
            self._modes = modes
        dist = 0.0
        if sp.horizontal == "position":
            dist = math.hypot(sp.north_m - nav.north_m, sp.east_m - nav.east_m)
        out = _update_c(
            self._gains, self._state, self._air,
            (nav.north_m, nav.east_m, nav.down_m, nav.vn_mps, nav.ve_mps, nav.vd_mps, nav.roll_rad,
             nav.pitch_rad, nav.yaw_rad, nav.p_radps, nav.q_radps, nav.r_radps),
            (sp.north_m, sp.east_m, sp.vn_mps, sp.ve_mps, sp.roll_rad, sp.pitch_rad, sp.down_m, sp.vd_mps,
             sp.thrust_n, sp.yaw_rad, sp.yaw_rate_radps),
            (_HORIZONTAL[sp.horizontal], _VERTICAL[sp.vertical], _YAW[sp.yaw_mode]),
            dist, dt_s,
        )
        self.last_u = out[:4]
        self.last_rotor_speeds = out[4:]
        return self.last_rotor_speeds


__all__ = ["CompiledQuadController", "compiled_controller"]

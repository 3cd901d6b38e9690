"""The ASV's physics step compiled: ``sitl.models.asv.derivatives`` under ``sitl.integrator.rk4_step``
(``rk4_step``), and the whole of ``SimAsv.step`` (``step``: both thruster chains of
``sitl.models.thruster``, the fault factors, allocation and the hull) in one call.

Same operations, same order as the reference (see sitl/kernels/__init__.py), so keep the two in step:
a change to either is a change to both (tests/sitl/test_kernels.py compares them).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.kernels import py_max, py_min
from sitl.kernels import njit
from sitl.models.asv import AsvParams


def pack_params(p: AsvParams) -> tuple[float, ...]:
    """The parameters the derivative reads, as the flat tuple the kernel takes."""
    return (p.mass_kg, p.x_udot_kg, p.y_vdot_kg, p.iz_kgm2, p.n_rdot_kgm2, p.x_u_kgps, p.x_uu_kgpm,
            p.y_v_kgps, p.y_vv_kgpm, p.n_r_kgm2ps, p.n_rr_kgm2)


def _derivatives(prm, x, tau_x_n, tau_psi_nm, cur_n, cur_e, out):
    m, x_udot, y_vdot, iz, n_rdot, x_u, x_uu, y_v, y_vv, n_r, n_rr = prm
    yaw, u, v, r = x[2], x[3], x[4], x[5]
    m_u = m - x_udot
    m_v = m - y_vdot
    m_r = iz - n_rdot
    d_u = -x_u - x_uu * abs(u)
    d_v = -y_v - y_vv * abs(v)
    d_r = -n_r - n_rr * abs(r)
    c = math.cos(yaw)
    s = math.sin(yaw)
    out[0] = c * u - s * v + cur_n  # eq. 18 plus current
    out[1] = s * u + c * v + cur_e
    out[2] = r
    out[3] = (tau_x_n + m_v * v * r - d_u * u) / m_u  # eq. 20
    out[4] = (-m_u * u * r - d_v * v) / m_v
    out[5] = (tau_psi_nm + (m_u - m_v) * u * v - d_r * r) / m_r


_derivatives_c = njit(_derivatives)


def _rk4_step(prm, x0, tau_x_n, tau_psi_nm, cur_n, cur_e, h):
    n = 6
    x = np.empty(n)
    for i in range(n):
        x[i] = x0[i]
    xt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    hh = 0.5 * h
    _derivatives_c(prm, x, tau_x_n, tau_psi_nm, cur_n, cur_e, k1)
    for i in range(n):
        xt[i] = x[i] + hh * k1[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k2)
    for i in range(n):
        xt[i] = x[i] + hh * k2[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k3)
    for i in range(n):
        xt[i] = x[i] + h * k3[i]
    _derivatives_c(prm, xt, tau_x_n, tau_psi_nm, cur_n, cur_e, k4)
    s = h / 6.0
    for i in range(n):
        x[i] = x[i] + s * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return (x[0], x[1], x[2], x[3], x[4], x[5])  # a tuple boxes to Python floats faster than an array


rk4_step = njit(_rk4_step)
"""``rk4_step(params, x, tau_x_n, tau_psi_nm, current_n, current_e, h_s)`` -> the hull state after one
RK4 step (a 6-tuple of floats). params from ``pack_params``, x a 6-tuple."""


# ----------------------------------------------------------------------------- thrusters + hull in one call
# sitl.models.thruster.Thruster.step for both thrusters (shaping, delay line, two exact lag segments, the
# thrust curve), the fault factors, allocate (eq. 19) and the hull's RK4 step: one call per physics step.
# Thruster state row (see ``thruster_state``): delay-line position, lag output [%], shaped command [%], mean
# output over the last step [%], thrust over the last step [N].
POS, OUTPUT, COMMAND, MEAN, THRUST = range(5)


def pack_thruster(th) -> tuple[float, ...]:
    """A ``Thruster``'s constants as the flat tuple the kernel takes (its delay in whole steps apart)."""
    p = th.params
    return (p.max_pct, p.dead_zone_pct, p.quantum_pct, p.rpm_per_pct, p.thrust_coeff_n_per_rpm2,
            th._t1, th._t2, th._a1, th._a2, th._g1, th._g2, th.dt_s)


def thruster_state(th) -> tuple[np.ndarray, np.ndarray]:
    """(delay lines, state rows) of two thrusters built like ``th`` (both at rest, as a new Thruster)."""
    return np.zeros((2, len(th._buf))), np.zeros((2, 5))


_max = njit(py_max)
_min = njit(py_min)


def _shape(max_pct, dead_zone_pct, quantum_pct, command_pct):
    if not math.isfinite(command_pct):
        return 0.0
    x = _min(_max(command_pct, -max_pct), max_pct)
    mag = abs(x)
    if mag < dead_zone_pct:
        return 0.0
    if quantum_pct > 0.0:
        mag = _min(math.floor(mag / quantum_pct + 0.5) * quantum_pct, max_pct)
    return math.copysign(mag, x)


_shape_c = njit(_shape)


def _thruster(tp, whole, buf, st, j, command_pct):
    max_pct, dead_zone, quantum, rpm_per_pct, coeff, t1, t2, a1, a2, g1, g2, dt = tp
    shaped = _shape_c(max_pct, dead_zone, quantum, command_pct)
    st[j, COMMAND] = shaped
    n = buf.shape[1]
    pos = int(st[j, POS])
    buf[j, pos] = shaped
    u_new = buf[j, (pos - whole) % n]
    u_old = buf[j, (pos - whole - 1) % n]
    st[j, POS] = (pos + 1) % n
    y0 = st[j, OUTPUT]
    y1 = u_old + (y0 - u_old) * a1
    mean1 = u_old + (y0 - u_old) * g1
    y2 = u_new + (y1 - u_new) * a2
    mean2 = u_new + (y1 - u_new) * g2
    st[j, OUTPUT] = y2
    mean = (t1 * mean1 + t2 * mean2) / dt
    st[j, MEAN] = mean
    rpm = rpm_per_pct * mean  # eq. 22
    thrust = coeff * rpm * abs(rpm)
    st[j, THRUST] = thrust
    return thrust


_thruster_c = njit(_thruster)


def _step(prm, tp, whole, buf, st, x0, port_pct, stbd_pct, faulty, port_factor, stbd_factor, arm_m,
          cur_n, cur_e, h):
    port_n = _thruster_c(tp, whole, buf, st, 0, port_pct)
    stbd_n = _thruster_c(tp, whole, buf, st, 1, stbd_pct)
    if faulty:
        port_n *= port_factor
        stbd_n *= stbd_factor
    tau_x_n = port_n + stbd_n  # eq. 19 (sitl.models.asv.allocate)
    tau_psi_nm = arm_m * (port_n - stbd_n)
    x = rk4_step(prm, x0, tau_x_n, tau_psi_nm, cur_n, cur_e, h)
    return (x[0], x[1], x[2], x[3], x[4], x[5], tau_x_n, tau_psi_nm)


step = njit(_step)
"""``step(params, thruster, whole, lines, rows, x, port_pct, stbd_pct, faulty, port_factor, stbd_factor,
arm_m, current_n, current_e, h_s)`` -> (the hull state after the step, 6 floats; tau_x_n, tau_psi_nm): the
thrusters advanced in ``lines``/``rows`` (``thruster_state``), thruster from ``pack_thruster``, whole its
delay in whole steps."""

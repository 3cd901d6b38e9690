"""The ASV's heading and speed loops, mixer and command rounding (``autopilot.control.asv.AsvController
.update``) compiled.

``CompiledAsvController`` is an ``AsvController`` whose ``update`` runs the whole step (the speed
reference's clip and filter, both PIDs, the feed-forwards, the mixer and both thrusters' sigma-delta
rounding) in one numba call; the two PIDs' states, the filtered reference and the rounding residuals
live in two arrays instead of the ``Pid`` and ``CommandQuantiser`` objects (whose attributes then stay at
their initial values). Same operations in the same order as the reference (autopilot/kernels.py says
why that gives the same numbers), so keep the two in step: a change to one is a change to both
(tests/sitl/test_kernels.py flies both in every mode and fails on any difference). ``math.hypot`` (eq.
54's |V|) stays in Python: CPython's is not the C library's and can differ in the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.asv import AsvController, AsvGains, SpeedMeasurement
from autopilot.control.pid_kernel import gains_row, pid_c
from autopilot.kernels import njit, py_max, py_min, warm
from autopilot.nav import NavState

HEADING, SPEED = 0, 1  # rows of the gain and PID-state arrays
# Every AsvGains field the twin reads (tests/sitl/test_kernels.py: a new field fails until the twin, and
# the test's case generator, follow it).
GAINS_FIELDS = ("heading", "speed", "speed_max_mps", "arm_m", "thrust_max_n", "drag_lin_kgps",
                "drag_quad_kgpm", "command_quantum_pct", "command_dead_zone_pct", "speed_ref_filter_s",
                "ff_mass_kg", "speed_measurement")
# aux: the filtered speed reference, whether it has started (0/1), the port and starboard residuals [N].
REF, REF_SET, RES_PORT, RES_STBD = range(4)

_max = njit(py_max)
_min = njit(py_min)




def _pct_to_thrust(pct, thrust_max_n):
    x = pct / 100.0  # eq. 22
    return thrust_max_n * x * abs(x)


_pct_to_thrust_c = njit(_pct_to_thrust)


def _thrust_to_pct(thrust_n, thrust_max_n):
    return math.copysign(100.0 * math.sqrt(_min(abs(thrust_n) / thrust_max_n, 1.0)), thrust_n)


_thrust_to_pct_c = njit(_thrust_to_pct)


def _quantise(aux, j, pct, q, f_max, smallest):
    """autopilot.control.asv.CommandQuantiser.__call__ with its residual in aux[j]."""
    wanted_n = _pct_to_thrust_c(pct, f_max) + aux[j]
    cont = _thrust_to_pct_c(wanted_n, f_max)
    level = math.floor(abs(cont) / q + 0.5) * q
    if 0.0 < level < smallest:
        level = 0.0
    if level == 0.0 and smallest > 0.0 and abs(wanted_n) > 0.5 * _pct_to_thrust_c(smallest, f_max):
        level = smallest
    level = _min(level, 100.0)
    sent = math.copysign(level, cont)
    bound_n = _max(
        _pct_to_thrust_c(_max(smallest, q), f_max),
        _pct_to_thrust_c(_min(level + q, 100.0), f_max) - _pct_to_thrust_c(level, f_max),
    )
    aux[j] = _min(_max(wanted_n - _pct_to_thrust_c(sent, f_max), -bound_n), bound_n)
    return sent


_quantise_c = njit(_quantise)


def _update(gains, state, aux, prm, yaw, vn, ve, r, ground_speed, heading_ref, speed_ref, dt_s):
    """One control step. prm: speed_max, arm, thrust_max, drag_lin, drag_quad, ref_filter_s, ff_mass,
    forward (1: SpeedMeasurement.FORWARD), quantum (0: no rounding), smallest command; ground_speed: eq.
    54's |V| (math.hypot, in Python). Returns (port_pct, stbd_pct, u1_nm, u2_n)."""
    speed_max, arm, f_max, drag_lin, drag_quad, filter_s, ff_mass, forward, q, smallest = prm
    if not math.isfinite(heading_ref):
        heading_ref = yaw
    if not math.isfinite(speed_ref):
        speed_ref = 0.0
    speed_ref = _min(_max(speed_ref, 0.0), speed_max)
    forward_mps = vn * math.cos(yaw) + ve * math.sin(yaw)
    if forward != 0.0:
        speed = forward_mps
    else:
        speed = math.copysign(ground_speed, forward_mps)
    accel_ff = 0.0
    if filter_s > 0.0 and dt_s > 0.0:
        if aux[REF_SET] == 0.0:  # start the filter from where the vehicle is
            aux[REF] = _min(_max(speed, 0.0), speed_max)
            aux[REF_SET] = 1.0
        a = 1.0 - math.exp(-dt_s / filter_s)
        step = a * (speed_ref - aux[REF])
        aux[REF] += step
        speed_ref = aux[REF]
        accel_ff = ff_mass * step / dt_s
    u1 = pid_c(gains, state, HEADING, True, heading_ref, yaw, dt_s, True, r, 0.0)
    drag_ff = (drag_lin + drag_quad * speed_ref) * speed_ref
    u2 = pid_c(gains, state, SPEED, False, speed_ref, speed, dt_s, False, 0.0, drag_ff + accel_ff)

    # mix (eq. 19, 22): heading first, the common mode gives way.
    half_diff = _min(_max(0.5 * u1 / arm, -f_max), f_max)
    room = f_max - abs(half_diff)
    common = _min(_max(0.5 * u2, -room), room)
    port = _thrust_to_pct_c(common + half_diff, f_max)
    stbd = _thrust_to_pct_c(common - half_diff, f_max)
    if q > 0.0:
        port = _quantise_c(aux, RES_PORT, port, q, f_max, smallest)
        stbd = _quantise_c(aux, RES_STBD, stbd, q, f_max, smallest)
    return (port, stbd, u1, u2)


_update_c = njit(_update)


class CompiledAsvController(AsvController):
    """``AsvController`` with the step compiled; the same interface and the same numbers."""

    def __init__(self, gains: AsvGains) -> None:
        super().__init__(gains)
        self._gains = np.array([gains_row(gains.heading), gains_row(gains.speed)], dtype=np.float64)
        self._pid_state = np.zeros((2, 4))
        self._aux = np.zeros(4)
        quantum = smallest = 0.0
        if self._quantisers is not None:
            quantum, smallest = self._quantisers[0].quantum_pct, self._quantisers[0].smallest_pct
        self._prm = (
            float(gains.speed_max_mps), float(gains.arm_m), float(gains.thrust_max_n),
            float(gains.drag_lin_kgps), float(gains.drag_quad_kgpm), float(gains.speed_ref_filter_s),
            float(gains.ff_mass_kg), 1.0 if gains.speed_measurement == SpeedMeasurement.FORWARD else 0.0,
            float(quantum), float(smallest),
        )
        # Compile (or load from the cache) now, at start-up, on scratch states.
        warm(_update_c, self._gains, self._pid_state.copy(), self._aux.copy(), self._prm,
             0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01)

    def with_gains(self, gains: AsvGains) -> CompiledAsvController:
        return CompiledAsvController(gains)

    @property
    def speed_ref_filtered_mps(self) -> float | None:
        return float(self._aux[REF]) if self._aux[REF_SET] != 0.0 else None

    def reset(self) -> None:
        super().reset()
        self._pid_state[:] = 0.0
        self._aux[:] = 0.0

    def update(
        self, nav: NavState, heading_ref_rad: float, speed_ref_mps: float, dt_s: float
    ) -> tuple[float, float]:
        port, stbd, self.u1_nm, self.u2_n = _update_c(
            self._gains, self._pid_state, self._aux, self._prm, nav.yaw_rad, nav.vn_mps, nav.ve_mps,
            nav.r_radps, nav.ground_speed_mps, float(heading_ref_rad), float(speed_ref_mps), float(dt_s),
        )
        return port, stbd

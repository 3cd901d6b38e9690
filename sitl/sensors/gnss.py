"""GNSS receiver: a solution every 1/SIM_GPS1_HZ, delivered SIM_GPS1_LAG_MS later.

Position = truth + bias + white noise (+ a glitch offset); the bias is a first-order Gauss-Markov
process per axis, b(k+1) = phi b(k) + sigma sqrt(1 - phi^2) xi with phi = exp(-T/tau), stationary
1 sigma SIM_GPS1_BIAS (SIM_GPS1_BIAS_V vertically): over times short against tau a random walk of
sigma sqrt(2/tau) per sqrt(s), bounded over long ones as real receivers' errors are. A share
SIM_GPS1_BCOM of the bias variance is common to every receiver of the run: the ionospheric,
tropospheric, satellite clock and orbit errors, which receivers a few km apart share (what differential
GNSS cancels), drawn from a stream seeded with SIM_SENS_SEED alone; the rest (multipath, the receiver's
own errors) is each receiver's. The common part is the same for receivers that share SIM_SENS_SEED,
SIM_GPS1_HZ and SIM_GPS1_BTAU and boot together (lockstep). Velocity = truth
+ white noise. Fix: none while disabled (SIM_GPS1_ENABLE 0), before SIM_GPS1_LCKTIME, or with fewer
than 4 satellites; else SIM_GPS1_FIXTYPE. Without a fix the receiver still reports (no position).
"""

from __future__ import annotations

import math
from collections import deque

from autopilot.estimation.samples import GnssFix
from autopilot.nav import NavState
from sitl.sensors.noise import Normals
from sitl.sensors.params import GnssParams

MIN_SATELLITES = 4
NO_FIX = 1


def _gauss_markov(x: list[float], started: bool, nx, sig: list[float], phi: float, q: float) -> bool:
    """One step of a first-order Gauss-Markov process per axis (in place); the first starts it in its
    stationary distribution. Returns True (started)."""
    if not started:
        for i in range(3):
            x[i] = sig[i] * nx()
        return True
    for i in range(3):
        x[i] = phi * x[i] + sig[i] * q * nx()
    return True


class Gnss:
    def __init__(self, params: GnssParams, normals: Normals, common: Normals | None = None) -> None:
        self.params = params
        self.normals = normals
        self.common = common  # the stream every receiver of the run shares (the common bias)
        self.bias = [0.0, 0.0, 0.0]
        self._own = [0.0, 0.0, 0.0]
        self._shared = [0.0, 0.0, 0.0]
        self._bias_started = False
        self._shared_started = False
        self._next_s = 0.0
        self._pending: deque[tuple[float, GnssFix]] = deque()  # (deliver at, solution)
        self.latest: GnssFix | None = None  # the last solution delivered (GPS_RAW_INT reports it)

    def _walk_bias(self, period_s: float) -> None:
        p = self.params
        share = p.bias_common_share
        sig = (p.bias_h_m, p.bias_h_m, p.bias_v_m)
        phi = math.exp(-period_s / p.bias_tau_s)
        q = math.sqrt(max(0.0, 1.0 - phi * phi))
        own_scale = math.sqrt(1.0 - share) if share > 0.0 else 1.0  # share 0: today's draws, unscaled
        self._bias_started = _gauss_markov(self._own, self._bias_started, self.normals.next,
                                           [s * own_scale for s in sig], phi, q)
        if share > 0.0 and self.common is not None:
            self._shared_started = _gauss_markov(self._shared, self._shared_started, self.common.next,
                                                 [s * math.sqrt(share) for s in sig], phi, q)
        for i in range(3):
            self.bias[i] = self._own[i] + self._shared[i]

    def sample(self, truth: NavState) -> GnssFix | None:
        """What arrives this step (the oldest solution whose lag has passed), or None."""
        p = self.params
        t = truth.time_s
        if t + 1e-9 >= self._next_s:
            period = 1.0 / p.rate_hz
            self._next_s = t + period
            self._walk_bias(period)
            self._pending.append((t + p.lag_s, self._solution(truth)))
        out = None
        while self._pending and self._pending[0][0] <= t + 1e-9:
            out = self._pending.popleft()[1]
        if out is not None:
            self.latest = out
        return out

    def _solution(self, truth: NavState) -> GnssFix:
        p = self.params
        nx = self.normals.next
        locked = p.enabled and truth.time_s >= p.lock_time_s and p.satellites >= MIN_SATELLITES
        # The draws are taken whatever the fix, so an outage does not shift later noise.
        wn = (p.noise_h_m * nx(), p.noise_h_m * nx(), p.noise_v_m * nx())
        wv = (p.vel_noise_mps[0] * nx(), p.vel_noise_mps[1] * nx(), p.vel_noise_mps[2] * nx())
        g, b = p.glitch_ned_m, self.bias
        if not locked:
            return GnssFix(truth.time_s, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, NO_FIX,
                           p.satellites if p.enabled else 0, math.inf, math.inf, math.inf)
        return GnssFix(
            truth.time_s,
            truth.north_m + b[0] + wn[0] + g[0],
            truth.east_m + b[1] + wn[1] + g[1],
            truth.down_m + b[2] + wn[2] + g[2],
            truth.vn_mps + wv[0],
            truth.ve_mps + wv[1],
            truth.vd_mps + wv[2],
            p.fix_type,
            p.satellites,
            p.h_acc_m,
            p.h_acc_m * 1.5,
            math.hypot(p.vel_noise_mps[0], p.vel_noise_mps[1]),
        )

"""The two integrators a coordination law can carry, and why the default one cannot build a common-mode
offset.

- ``local`` (the report's eq. 75): -K_I int eps_i dt. In a symmetric, loss-free fleet sum_i eps_i = 0, so
  the integrals sum to zero too; but anything that breaks the symmetry (loss, delays, asymmetric clamps,
  conditional integration, the same-segment rule's holds and resets) leaves a fleet-wide part in them
  that consensus cannot see and never removes: every vehicle then carries the same offset on its speed
  (one measured run carried -5.7 % of U for a whole mission, issue 10).
- ``consensus`` (PI consensus): each vehicle integrates z_i' = eps_i and applies -K_I (z_i - mean over
  N_i of z_j), with z_j carried on the wire. The integral enters through the graph Laplacian, and a
  common-mode component of z lies in its null space: whatever builds up in every z alike changes no
  speed. Conditional integration (only while |eps| is inside the law's linear band and the output is
  not saturated in the direction eps pushes it) is then safe to use against wind-up. A slow leak
  (``leak_s``) keeps z bounded when stale z_j under loss let the common mode drift.

The clamp on the applied term is the vehicle's own speed margin (no reverse: >= -u_ff; at most the
class's top speed - u_ff), passed in by the coordinator, unless a fixed ``limit_mps`` is given.
"""

from __future__ import annotations

import math


class Integral:
    """One vehicle's integrator (``consensus`` or ``local``, see the module docstring)."""

    def __init__(
        self,
        k_i: float,
        *,
        consensus: bool,
        limit_mps: float | None = None,
        leak_s: float = math.inf,
        band: float = math.inf,
    ) -> None:
        self.k_i = k_i
        self.consensus = consensus
        self.limit_mps = limit_mps
        self.leak_s = leak_s
        self.band = band
        self.z = 0.0

    def reset(self) -> None:
        self.z = 0.0

    def _applied(self, z_mean: float) -> float:
        return -self.k_i * (self.z - z_mean) if self.consensus else -self.k_i * self.z

    def _clamp(self, v: float, lo: float, hi: float) -> float:
        if self.limit_mps is not None:
            lo, hi = -self.limit_mps, self.limit_mps
        return min(hi, max(lo, v))

    def term(self, eps: float, other_mps: float, z_mean: float, dt_s: float, lo: float, hi: float) -> float:
        """The integral's share of v_corr [m/s] this period; ``other_mps`` is the rest of the law's output
        (for conditional integration), [lo, hi] the vehicle's margin."""
        if self.k_i <= 0.0:
            return 0.0
        out = other_mps + self._clamp(self._applied(z_mean), lo, hi)
        pushing_out = (out <= lo and eps > 0.0) or (out >= hi and eps < 0.0)
        if not pushing_out and abs(eps) <= self.band:
            self.z += eps * dt_s
        if math.isfinite(self.leak_s):
            self.z -= self.z * dt_s / self.leak_s
        if self.limit_mps is not None and not self.consensus:
            # The report's anti-windup: K_I |int eps| <= limit.
            bound = self.limit_mps / self.k_i
            self.z = min(bound, max(-bound, self.z))
        return self._clamp(self._applied(z_mean), lo, hi)

"""Stability limits of the coordination loop, the check a mission must pass at load, and the gains a
mission leaves to be derived (docs/coordination.md, "Stability limits").

The loop, linearised at eps = 0. Each vehicle's progress obeys p_i' = rate + g_i v_i with g_i the
progress gain (schedule progress with the speed profile: 1 / U_nominal,i, since v_corr is scaled by
u_ff / U; segment progress: 1 / L_ik), the speed v_i reaching the vehicle through its speed loop (first
order + dead time, tau_v and theta_v from the class profile, measured from the SITL's step response)
and the law C(s) acting on eps = M p, M the (row-normalised) graph Laplacian of N_i, halved-ish by
``include_self`` (d / (d + 1)). The states travel with a delay: half a guidance period for the
sample-and-hold plus the network's delay and jitter, counted on the whole loop (conservative: the own
progress is fresh). In a mode of M with eigenvalue lambda the loop is

    L(s) = [k_p lambda + k_d lambda s / (1 + s T_f) + k_i lambda^m / (s + 1 / T_leak)]
           g e^{-s (T/2 + d + theta_v)} / (s (1 + s tau_v)),

m = 1 for a local integrator (eq. 75), m = 2 for PI consensus (z_i - mean z_j is M z again). The mission
is accepted when every mode's gain margin is at least MIN_GAIN_MARGIN = 2 (the loop tolerates twice
its gain: model error in the lags, heterogeneity). Every law here is a sector nonlinearity whose
slope is largest at 0 (tanh, asin with |eps| + k_s), so its describing function N(A) <= k_p: a limit
cycle needs L(j w) = -1 / N(A) somewhere on the negative real axis beyond -1 / k_p, which a gain
margin >= 1 rules out; the Popov criterion for the whole sector [0, k_p] (see popov_margin) gives the
same, absolute stability, with a margin -1 / GM >= -0.5 at every accepted gain (the circle criterion,
Popov's q = 0, is too conservative with these lags: it fails at GM 2). The derived gains
(``pi_consensus``) sit at a margin of at least DEFAULT_GAIN_MARGIN = 4.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.coordination.laws import LawGains, Linearisation, PiConsensusCoordGains
from groundstation.coordination.settings import CoordinationError

MIN_GAIN_MARGIN = 2.0
DEFAULT_GAIN_MARGIN = 4.0
# Derived P saturation: half the slowest vehicle's nominal speed (an 8 m start offset is made up at
# +50 % speed while the others slow by up to 50 %, and nobody is brought to a stop by the P term).
DEFAULT_K_EPS_FRACTION = 0.5
# Derived slope: an error of 0.5 s (the spread target) asks for 5 % of the nominal speed, the
# issue's bound on v_corr once converged; the stability bound caps it where delays are long.
DEFAULT_SLOPE_PER_U = 0.1  # [1/s]: (m/s per s of eps) per m/s of U_min
# Derived integral gain: none. Measured (docs/coordination.md): with the speed profile there is no steady
# bias left for it (the inner loops integrate current and wind away, the feed-forward is exact), and on
# slowly converging graphs (a line of six) it wound up during the catch-up and overshot by ~2 % of the
# initial spread (0.43 s after a 24 s start, against 0.25 s without). A mission may still set k_i.
DEFAULT_K_I = 0.0
_W = np.logspace(-4, 3, 7000)  # rad/s


@dataclass(frozen=True)
class LoopModel:
    """What of the mission sets the coordination loop (see the module docstring)."""

    guidance_period_s: float
    network_delay_s: float  # worst link: delay + jitter
    speed_time_constant_s: float  # worst class in the fleet
    speed_dead_time_s: float
    progress_gain: float  # [unit of progress / s per m/s], the largest over vehicles and segments
    eigenvalues: tuple[complex, ...]  # modes of M (non-zero), over every topology in effect
    include_self_factor: float = 1.0  # max d / (d + 1) with include_self, else 1

    @property
    def delay_s(self) -> float:
        return 0.5 * self.guidance_period_s + self.network_delay_s + self.speed_dead_time_s


def laplacian_eigenvalues(neighbour_sets: Iterable[dict[str, tuple[str, ...]]]) -> tuple[complex, ...]:
    """Non-zero eigenvalues of I - D^-1 A for each topology (vehicle -> N_i), all topologies together."""
    out: list[complex] = []
    for table in neighbour_sets:
        ids = list(table)
        index = {v: k for k, v in enumerate(ids)}
        n = len(ids)
        m = np.zeros((n, n))
        for v, nbrs in table.items():
            nbrs = [w for w in nbrs if w in index and w != v]
            if not nbrs:
                continue
            i = index[v]
            m[i, i] = 1.0
            for w in nbrs:
                m[i, index[w]] -= 1.0 / len(nbrs)
        for lam in np.linalg.eigvals(m):
            if abs(lam) > 1e-9:
                out.append(complex(round(lam.real, 12), round(lam.imag, 12)))
    return tuple(sorted(set(out), key=lambda c: (-abs(c), c.imag)))


def include_self_factor(neighbour_sets: Iterable[dict[str, tuple[str, ...]]]) -> float:
    """With include_self, eps_i = d_i / (d_i + 1) (p_i - mean N_i): the largest such factor."""
    degrees = [len(n) for table in neighbour_sets for n in table.values() if n]
    return max((d / (d + 1.0) for d in degrees), default=1.0)


def loop_response(lin: Linearisation, model: LoopModel, lam: complex, w: np.ndarray = _W) -> np.ndarray:
    """L(j w) of the mode with eigenvalue ``lam`` (see the module docstring)."""
    s = 1j * w
    lam_p = lam * model.include_self_factor
    c = lin.k_p * lam_p + 0j * s
    if lin.k_d > 0.0:
        c = c + lin.k_d * lam_p * s / (1.0 + s * lin.derivative_filter_s)
    if lin.k_i > 0.0:
        lam_i = lam * lam_p if lin.consensus_integral else lam_p
        leak = 0.0 if math.isinf(lin.integral_leak_s) else 1.0 / lin.integral_leak_s
        c = c + lin.k_i * lam_i / (s + leak)
    plant = model.progress_gain * np.exp(-s * model.delay_s) / (s * (1.0 + s * model.speed_time_constant_s))
    return c * plant


def _mode_gain_margin(resp: np.ndarray) -> float:
    """1 / the largest |L| where L crosses the negative real axis (inf: it never does)."""
    im = resp.imag
    worst = 0.0
    for k in np.nonzero(np.sign(im[:-1]) != np.sign(im[1:]))[0]:
        a, b = resp[k], resp[k + 1]
        f = a.imag / (a.imag - b.imag)
        cross = a + f * (b - a)
        if cross.real < 0.0:
            worst = max(worst, -cross.real)
    return math.inf if worst == 0.0 else 1.0 / worst


def gain_margin(lin: Linearisation, model: LoopModel) -> float:
    """The smallest gain margin over the loop's modes (inf for no correction or no neighbours)."""
    if lin.k_p <= 0.0 and lin.k_d <= 0.0 and lin.k_i <= 0.0:
        return math.inf
    return min(
        (_mode_gain_margin(loop_response(lin, model, lam)) for lam in model.eigenvalues), default=math.inf
    )


def phase_margin_deg(lin: Linearisation, model: LoopModel) -> float:
    """The smallest phase margin [deg] over the modes (180 + phase where |L| first falls through 1)."""
    worst = 180.0
    for lam in model.eigenvalues:
        resp = loop_response(lin, model, lam)
        mag = np.abs(resp)
        idx = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
        phase = np.unwrap(np.angle(resp))  # from -90 deg (type 1) or -180 deg (type 2) at low frequency
        for k in idx:
            worst = min(worst, 180.0 + math.degrees(phase[k]))
    return worst


def popov_margin(lin: Linearisation, model: LoopModel) -> float:
    """The Popov criterion of the proportional loop for a sector [0, k_p] nonlinearity: the largest, over
    Popov multipliers q >= 0, of the smallest Re((1 + j w q) L(j w)) over w and modes. Above -1, the
    loop with any law of that sector (tanh, asin with |eps| + k_s) is absolutely stable: no limit cycle.
    On these loops it is -1 / (the gain margin): every accepted gain (margin >= 2) gives -0.5 or more."""
    p_only = Linearisation(lin.k_p)
    worst = 0.0
    for lam in model.eigenvalues:
        resp = loop_response(p_only, model, lam)
        best = -math.inf
        for q in np.linspace(0.0, 50.0, 501):
            best = max(best, float(np.min((resp * (1.0 + 1j * _W * q)).real)))
        worst = min(worst, best)
    return worst


def check(law: str, gains: LawGains, model: LoopModel, where: str) -> float:
    """Raise :class:`CoordinationError` naming the bound if the mission's loop has a gain margin below
    MIN_GAIN_MARGIN; returns the margin."""
    lin = gains.linearisation()
    gm = gain_margin(lin, model)
    if gm >= MIN_GAIN_MARGIN:
        return gm
    factor = gm / MIN_GAIN_MARGIN
    if law == "pi_consensus":
        fix = (
            f"raise eps_scale_s to >= {gains.eps_scale_s / factor:.3g} s and lower k_i to <= "
            f"{gains.k_i * factor:.3g}, or leave them out to have them derived"
        )
    elif law == "tanh":
        fix = (
            f"lower k_eps_mps to <= {gains.k_eps_mps * factor:.3g} or raise tanh_eps_scale to >= "
            f"{gains.tanh_eps_scale / factor:.3g}"
        )
    else:
        # eq. 74's slope is k_sync 2/pi / k_s; eq. 75's K_D and K_I scale with it.
        extra = [n for n in ("k_d", "k_i") if getattr(gains, n, 0.0)]
        fix = (
            f"lower k_sync_mps to <= {gains.k_sync_mps * factor:.3g} or raise k_s to >= "
            f"{gains.k_s / factor:.3g}"
        )
        if extra:
            fix += " and scale " + ", ".join(f"{n} to <= {getattr(gains, n) * factor:.3g}" for n in extra)
    raise CoordinationError(
        f"{where}: law {law!r} gives the coordination loop a gain margin of {gm:.2f}, below the stability "
        f"bound {MIN_GAIN_MARGIN:g} (docs/coordination.md: linear slope {lin.k_p:.3g} m/s per unit eps, "
        f"loop delay {model.delay_s:.3f} s = guidance period / 2 + network {model.network_delay_s:.3f} s + "
        f"speed-loop dead time {model.speed_dead_time_s:.2f} s, speed-loop lag "
        f"{model.speed_time_constant_s:.2f} s, topology's largest Laplacian eigenvalue "
        f"{max(abs(x) for x in model.eigenvalues):.3g}); the largest safe gains are {factor:.3g} x these: "
        f"{fix}"
    )


def resolve_gains(
    gains: PiConsensusCoordGains, model: LoopModel, nominal_speeds_mps: Sequence[float]
) -> PiConsensusCoordGains:
    """The mission's pi_consensus gains with the ones it left out derived (docs/coordination.md):

    - k_eps_mps: DEFAULT_K_EPS_FRACTION of the smallest nominal speed U_min;
    - the linear slope k_eps / eps_scale_s: DEFAULT_SLOPE_PER_U x U_min (an error of 0.5 s, the issue's
      spread target, asks for 5 % of the nominal speed), or less where the stability bound asks for it
      (gain margin DEFAULT_GAIN_MARGIN);
    - k_i: DEFAULT_K_I (none; see there).
    """
    if not gains.unresolved:
        return gains
    u_min = min(nominal_speeds_mps)
    k_eps = gains.k_eps_mps if gains.k_eps_mps is not None else DEFAULT_K_EPS_FRACTION * u_min
    if gains.eps_scale_s is not None:
        slope = k_eps / gains.eps_scale_s
    else:
        slope = DEFAULT_SLOPE_PER_U * u_min
        if model.eigenvalues:
            slope = min(slope, gain_margin(Linearisation(1.0), model) / DEFAULT_GAIN_MARGIN)
    k_i = gains.k_i if gains.k_i is not None else DEFAULT_K_I
    if gains.eps_scale_s is None and model.eigenvalues:
        # The integral costs a little margin: scale both back to DEFAULT_GAIN_MARGIN if it went below.
        lin = Linearisation(slope, k_i=k_i, consensus_integral=True, integral_leak_s=gains.integral_leak_s)
        gm = gain_margin(lin, model)
        if gm < DEFAULT_GAIN_MARGIN:
            slope *= gm / DEFAULT_GAIN_MARGIN
            k_i *= gm / DEFAULT_GAIN_MARGIN
    scale = gains.eps_scale_s if gains.eps_scale_s is not None else k_eps / slope
    return gains.with_values(k_eps_mps=float(k_eps), eps_scale_s=float(scale), k_i=float(k_i))

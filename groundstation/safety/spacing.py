"""Lane spacing (docs/safety.md, S11): partners on parallel lanes closer than the distance the filter
must keep between them fly their lanes moved apart, instead of the barrier pushing them off their
paths frame after frame.

The case: under navigation error (S4g) two lanes 2 m apart need 1.65 m + the navigation margin (7 m on
standard GNSS). The barrier alone keeps them apart, but as a constraint fighting guidance every frame
(measured on the demo under `moderate`: an ASV held by its filter for 559 s of 740, the fleet at half its
schedule). A formation that cannot be flown as planned is flown wider: the lanes are spread, each by as
little as the spacing needs.

Every agent sees, within the filter's horizon, the neighbours whose own lanes (the mission's paths, known
to all) run parallel to its own (within ``PARALLEL_DEG``), abeam or not (a pair the barrier pushed into
column, one ahead of the other by the distance, is spaced too: abreast again, the barrier goes slack
and coordination closes the gap), and where those lanes lie across its path: x_j (its own lane at 0,
its frame: > 0 starboard). Sorted, consecutive lanes a, b need R_ab = d_min,ab + nav_margin_ab (the
pair's minimum and S4g) apart; if any gap is short of it, the lanes are moved to the y nearest x that
keeps every gap at R_ab + ``margin_m``:

    minimise sum_i (y_i - x_i)^2   subject to   y_{i+1} - y_i >= R_i + margin   (S11)

With c_i = sum_{k<i} (R_k + margin) and z_i = y_i - c_i this is isotonic regression of x_i - c_i (z
non-decreasing), solved exactly by pooling adjacent violators. A neighbour standing still (holding
at its path's end, stopped: slower than ``STILL_MPS``) will not move aside, so its lane weighs
``FIXED_WEIGHT`` and the others take the whole spacing (measured: a quadcopter whose partner held at
the end of the lane beside its own, 2 m away, never finished while it took only half). Each agent
solves it on the same lanes, so
all agree on the widened formation and each takes its own y as its lane offset (groundstation.guidance
.offset, the offset S9 uses; a pass, when there is one, takes precedence). A pair whose lanes already
leave room asks for nothing: with exact navigation (`ideal`) the shipped missions' lanes, 2 m and more
apart against minimums of 1.21-1.65 m, are flown as planned, bit for bit. A shared lane (x within
``SHARED_M`` of another) is an overtaking (S9), not spacing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from groundstation.angles import wrap_pi
from groundstation.mission.path import Path
from groundstation.safety.filter import Neighbour

PARALLEL_DEG = 30.0  # lanes within this of each other's heading are parallel
SHARED_M = 0.5  # lanes nearer than this across are one lane (S9's case)
STILL_MPS = 0.1  # slower than this a neighbour stands (as S9's)


FIXED_WEIGHT = 1e6  # a neighbour that stands still (holding at its end, stopped) is not moved aside


def isotonic(values: Sequence[float], weights: Sequence[float] | None = None) -> list[float]:
    """The non-decreasing sequence nearest ``values`` in weighted least squares (pool adjacent
    violators)."""
    weights = [1.0] * len(values) if weights is None else weights
    blocks: list[list[float]] = []  # [weighted mean, weight, count]
    for v, w in zip(values, weights, strict=True):
        blocks.append([v, w, 1])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            m2, w2, n2 = blocks.pop()
            m1, w1, n1 = blocks.pop()
            blocks.append([(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2, n1 + n2])
    out: list[float] = []
    for mean, _, count in blocks:
        out.extend([mean] * count)
    return out


def spread(x: Sequence[float], gaps: Sequence[float], weights: Sequence[float] | None = None) -> list[float]:
    """(S11) The y nearest ``x`` (sorted ascending; weighted least squares) with y[i+1] - y[i] >= gaps[i]."""
    c = [0.0]
    for g in gaps:
        c.append(c[-1] + g)
    z = isotonic([xi - ci for xi, ci in zip(x, c, strict=True)], weights)
    return [zi + ci for zi, ci in zip(z, c, strict=True)]


class LaneSpacing:
    """One vehicle's lane spacing (S11)."""

    def __init__(
        self,
        vehicle_id: str,
        lanes: Mapping[str, Path] | None,
        pair_minimum_m,
        nav_factor: float,
        margin_m: float,
        horizon_m: float,
    ) -> None:
        """``pair_minimum_m(id_a, id_b)``: the pair's minimum separation (its rule's, S5's d_min)."""
        self.vehicle_id = vehicle_id
        self.lanes = dict(lanes or {})
        self.pair_minimum_m = pair_minimum_m
        self.k_nav = nav_factor  # k sqrt(1 - common share) (filter.nav_factor)
        self.margin_m = margin_m
        self.horizon_m = horizon_m
        self.active = False  # the last request widened the lanes

    def request(
        self,
        own_ned: tuple[float, float, float],
        cross_track_m: float,
        path_heading_rad: float,
        own_nav_std_m: float | None,
        neighbours: Iterable[Neighbour],
    ) -> float:
        """The lane offset [m, > 0 starboard] that spaces the parallel lanes abeam; 0 when they leave room."""
        self.active = False
        if not self.lanes:
            return 0.0
        tn, te = math.cos(path_heading_rad), math.sin(path_heading_rad)
        lanes = [(0.0, self.vehicle_id, own_nav_std_m, 1.0)]
        for nb in neighbours:
            rule = nb.rule
            if rule.ceiling_m is not None and min(own_ned[2], nb.down_m) < -rule.ceiling_m:
                continue  # out of scope
            lane = self.lanes.get(nb.vehicle_id)
            if lane is None:
                continue
            age = max(nb.age_s, 0.0)
            pn, pe = nb.north_m + nb.vn_mps * age, nb.east_m + nb.ve_mps * age
            d = math.hypot(pn - own_ned[0], pe - own_ned[1])
            if d > rule.min_separation_m + nb.nav_margin_m + self.horizon_m:
                continue
            best = min((seg.project(pn, pe) for seg in lane), key=lambda p: p.distance_m)
            if abs(wrap_pi(best.path_heading_rad - path_heading_rad)) > math.radians(PARALLEL_DEG):
                continue
            rn, re = best.nearest_north_m - own_ned[0], best.nearest_east_m - own_ned[1]
            x = cross_track_m + (-rn * te + re * tn)
            # One that stands still (holding at its end, stopped) will not move aside: the others do.
            still = math.hypot(nb.vn_mps, nb.ve_mps) < STILL_MPS
            lanes.append((x, nb.vehicle_id, nb.nav_std_m, FIXED_WEIGHT if still else 1.0))
        if len(lanes) < 2:
            return 0.0
        lanes.sort()
        xs = [lane[0] for lane in lanes]
        if any(b - a < SHARED_M for a, b in zip(xs, xs[1:], strict=False)):
            return 0.0  # a shared lane: an overtaking (S9), not a spacing
        need = []
        for (_, a, sa, _), (_, b, sb, _) in zip(lanes, lanes[1:], strict=False):
            nav = self.k_nav * math.hypot(sa or 0.0, sb or 0.0) if (sa is not None or sb is not None) else 0.0
            need.append(self.pair_minimum_m(a, b) + nav)
        if all(b - a >= r for (a, b), r in zip(zip(xs, xs[1:], strict=False), need, strict=True)):
            return 0.0
        ys = spread(xs, [r + self.margin_m for r in need], [lane[3] for lane in lanes])
        self.active = True
        own = next(i for i, lane in enumerate(lanes) if lane[1] == self.vehicle_id)
        return ys[own] - xs[own]

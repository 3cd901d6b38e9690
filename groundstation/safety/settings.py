"""The ``[safety]`` table as the run uses it (read and validated in groundstation.mission.safety_table).

On by default: a user expects vehicles not to collide without asking. ``min_separation_m`` holds the
mission's overrides per class pair (key :func:`groundstation.safety.pairs.pair_key`); a pair it leaves
out gets the default sized from the two classes' profiles (groundstation.safety.pairs).
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class SafetySettings:
    enabled: bool = True
    # Barrier gain alpha [1/s] of h' >= -alpha h (docs/safety.md, eq. S2): the largest rate at which the
    # barrier may shrink, relative to its value; 0.5 1/s lets a pair close at most at half the squared
    # slack per second, slow enough for the ASV's 1.5 s speed lag.
    alpha_1ps: float = 0.5
    # The filter takes this share of each pair's barrier (the neighbour, running the same filter, the
    # rest: eq. S3); 0.5 is the reciprocal split.
    share: float = 0.5
    # The deadlock breaker (S6): a nominal command heading within this angle of a conflicting neighbour
    # is solved for as if it pointed this far to starboard of it, so two vehicles met head-on pass port
    # to port (as COLREGs rule 14) instead of stopping nose to nose.
    starboard_bias_deg: float = 50.0
    # A flying vehicle higher than this above a surface vehicle cannot hit it (the pair is out of scope).
    surface_clearance_m: float = 3.0
    # Neighbours farther than (their required distance + this) are left out of the filter's problem.
    horizon_m: float = 15.0
    # Event-triggered broadcasting (docs/safety.md, S4e): a vehicle also sends its state when its
    # neighbours' constant-velocity prediction of its position would be off by more than event_position_m,
    # or of its velocity by more than event_velocity_mps; the filter then counts that bound, not the
    # state's age, until a state is overdue. 0.1 m is under a third of the slack the tightest generated
    # lanes leave (2 m apart, 1.65 m ASV-ASV minimum); 0.1 m/s keeps the growth of a lost state's error
    # from its first second to a tenth of a metre.
    event_position_m: float = 0.1
    event_velocity_mps: float = 0.1
    # Event-triggered broadcasting yields to the guidance rate near a partner (S4n): a vehicle within
    # its minimum + event_near_m of one (by its own filter's view) sends every period, and a receiver
    # counts the age (S4) for a neighbour that near, as with periodic broadcasting. Under heavy loss a
    # neighbour heard once a second at best is not enough (measured at 90 % Bernoulli on the generated
    # family: 5 m still let the margin grow over pairs 6.6 m apart, |v_corr| 7 % of U), so the default
    # is the filter's horizon: within it, every period.
    event_near_m: float = 15.0
    # Overtaking on a shared lane (S9): the lane passed on is the pair's distance (S5) + its uncertainty
    # + pass_margin_m to the side of the one passed (1 m: a hull's width of water between the two
    # distances' edges, so neither barrier acts while side by side); the offset moves at
    # U sin(pass_angle_deg) (20 deg: a heading change the ASV makes in 1 s at its 0.35 rad/s). 0: no
    # passes (the barrier alone holds the overtaker behind).
    pass_margin_m: float = 1.0
    # Navigation error (S4g): a vehicle navigating on an estimate is where its estimate says only to
    # within its position uncertainty sigma (its GNSS's reported h_acc); the filter keeps the two
    # estimates apart by the minimum + nav_error_sigmas x sqrt(sigma_i^2 + sigma_j^2), so the TRUE
    # separation stays above the minimum unless the relative error along the line between them exceeds
    # that many sigmas (2: 2.3 % of the time for a Gaussian error, one-sided). 0: the estimates are
    # trusted as the truth (the minimum holds between estimates only).
    nav_error_sigmas: float = 2.0
    # The share of a receiver's error variance common to the fleet's receivers (the same sky: satellite
    # orbits and clocks, the ionosphere), which cancels between neighbours: the margin counts the
    # relative error, k sqrt((1 - share) (sigma_i^2 + sigma_j^2)). None: from the mission's GNSS model
    # (the SITLs' SIM_GPS1_BCOM) when the ground station launches every vehicle, else 0 (independent).
    nav_common_share: float | None = None
    pass_angle_deg: float = 20.0
    min_separation_m: Mapping[str, float] = field(default_factory=lambda: types.MappingProxyType({}))

"""Coordination: the laws that turn neighbours' progress into a speed correction (``laws``), the settings
they share, the per-vehicle coordinator, topologies, and the bus that carries the coordination states.

The bus (:mod:`groundstation.coordination.bus`, with its wire format in ``state`` and the link model in
``netmodel``) is imported from its own module: it loads Zenoh, which the maths here does not need.
"""

from groundstation.coordination.coordinator import (
    Coordinator,
    NeighbourState,
    coordination_error,
    validate_no_reverse,
)
from groundstation.coordination.laws import (
    COORDINATION_LAWS,
    CoordinationLaw,
    LawGains,
    make_coordination_law,
    v_corr_cole2018,
    v_corr_tanh,
)
from groundstation.coordination.settings import CoordinationError, CoordinationSettings
from groundstation.coordination.topology import TOPOLOGIES, make_topology

__all__ = [
    "COORDINATION_LAWS",
    "TOPOLOGIES",
    "CoordinationError",
    "CoordinationLaw",
    "CoordinationSettings",
    "Coordinator",
    "LawGains",
    "NeighbourState",
    "coordination_error",
    "make_coordination_law",
    "make_topology",
    "v_corr_cole2018",
    "v_corr_tanh",
    "validate_no_reverse",
]

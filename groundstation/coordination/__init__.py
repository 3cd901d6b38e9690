"""Coordination: the laws that turn neighbours' progress into a speed correction, the per-vehicle
coordinator, topologies, and the bus that carries the coordination states.

The bus (:mod:`groundstation.coordination.bus`, with its wire format in ``state`` and the link model in
``netmodel``) is imported from its own module: it loads Zenoh, which the maths here does not need.
"""

from groundstation.coordination.coordinator import (
    LAWS,
    CoordinationError,
    CoordinationGains,
    Coordinator,
    NeighbourState,
    coordination_error,
    v_corr_cole2018,
    v_corr_tanh,
    validate_no_reverse,
)
from groundstation.coordination.topology import TOPOLOGIES, make_topology

__all__ = [
    "LAWS",
    "TOPOLOGIES",
    "CoordinationError",
    "CoordinationGains",
    "Coordinator",
    "NeighbourState",
    "coordination_error",
    "make_topology",
    "v_corr_cole2018",
    "v_corr_tanh",
    "validate_no_reverse",
]

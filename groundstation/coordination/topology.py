"""Coordination topologies: N_i, the neighbours each vehicle coordinates with."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from groundstation.coordination.settings import CoordinationError

TOPOLOGIES = ("all", "ring", "line", "explicit")


def make_topology(
    kind: str, vehicle_ids: Sequence[str], explicit: Mapping[str, Sequence[str]] | None = None
) -> Callable[[str], tuple[str, ...]]:
    """N_i as a function of the vehicle id. ``all``: every other vehicle; ``ring``: the two next to it in
    ``vehicle_ids`` order, wrapping around; ``line``: the same without wrapping; ``explicit``: the mapping."""
    ids = list(vehicle_ids)
    if len(set(ids)) != len(ids):
        raise CoordinationError(f"vehicle ids {ids} contain duplicates; give each vehicle its own id")
    table: dict[str, tuple[str, ...]] = {}
    n = len(ids)
    if kind == "all":
        table = {v: tuple(w for w in ids if w != v) for v in ids}
    elif kind in ("ring", "line"):
        for k, v in enumerate(ids):
            nbrs = []
            for j in (k - 1, k + 1):
                if kind == "ring":
                    j %= n
                if 0 <= j < n and j != k and ids[j] not in nbrs:
                    nbrs.append(ids[j])
            table[v] = tuple(nbrs)
    elif kind == "explicit":
        if explicit is None:
            raise CoordinationError("topology 'explicit' needs the neighbours of every vehicle")
        for v in ids:
            if v not in explicit:
                raise CoordinationError(f"topology.neighbours: vehicle {v!r} is missing; add {v} = [...]")
        for v, nbrs in explicit.items():
            if v not in ids:
                raise CoordinationError(
                    f"topology.neighbours.{v}: no vehicle has id {v!r}; known: {', '.join(ids)}"
                )
            for w in nbrs:
                if w not in ids:
                    raise CoordinationError(
                        f"topology.neighbours.{v}: neighbour {w!r} is not a vehicle id; "
                        f"known: {', '.join(ids)}"
                    )
                if w == v:
                    raise CoordinationError(
                        f"topology.neighbours.{v}: lists itself; remove it (use include_self to count it)"
                    )
            table[v] = tuple(dict.fromkeys(nbrs))
    else:
        raise CoordinationError(f"topology.kind = {kind!r}: unknown; use one of {', '.join(TOPOLOGIES)}")

    def neighbours(vehicle_id: str) -> tuple[str, ...]:
        return table[vehicle_id]

    return neighbours

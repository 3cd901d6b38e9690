"""The ``[coordination]`` table of a mission file: the law and its gains (keys from every law's gains
dataclass, by their rules), the settings every law shares, topologies and their changes in time windows
(docs/missions.md, docs/coordination.md). Part of :mod:`groundstation.mission.reader`."""

from __future__ import annotations

import types
from dataclasses import fields
from typing import Any

from groundstation.coordination import (
    COORDINATION_LAWS,
    TOPOLOGIES,
    CoordinationError,
    CoordinationSettings,
    make_topology,
    validate_no_reverse,
)
from groundstation.coordination.settings import Rule, rules
from groundstation.mission.schema import CoordinationSpec, MissionError, TopologyWindow
from groundstation.mission.table import Table


def _read_rule(t: Table, name: str, rule: Rule) -> Any:
    if rule.kind == "number":
        return t.number(name, min_value=rule.min_value, above=rule.above, allow_inf=rule.allow_inf)
    if rule.kind == "choice":
        return t.string(name, choices=rule.choices)
    return t.boolean(name)


def _coordination_rules() -> list[tuple[str, Rule]]:
    """Every key of a [coordination] table but law, topology and neighbours: each law's gains (in registry
    order) and the shared settings, grouped numbers, choices, booleans (the order they are read in)."""
    seen: dict[str, Rule] = {}
    for cls in [gains_cls for gains_cls, _ in COORDINATION_LAWS.values()] + [CoordinationSettings]:
        for f, rule in rules(cls):
            seen.setdefault(f.name, rule)
    return [
        (name, rule)
        for kind in ("number", "choice", "boolean")
        for name, rule in seen.items()
        if rule.kind == kind
    ]


def _read_neighbours(t: Table, topology: str, ids: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    neighbours: dict[str, tuple[str, ...]] = {}
    nt = t.table("neighbours", required=topology == "explicit")
    if nt is not None:
        if topology != "explicit":
            raise t.error(
                "neighbours", f'only used with topology = "explicit" (topology is {topology!r}); remove it'
            )
        for vid, lst in nt.data.items():
            nt.used.add(vid)
            if not isinstance(lst, list) or not all(isinstance(x, str) for x in lst):
                raise nt.error(
                    vid, f'expected an array of vehicle ids, got {lst!r}; e.g. {vid} = ["{ids[0]}"]'
                )
            neighbours[vid] = tuple(lst)
    return neighbours


def _read_topology_changes(t: Table, ids: tuple[str, ...]) -> tuple[TopologyWindow, ...]:
    windows = []
    for wt in t.tables("topology_changes"):
        start = wt.number("start_s", example="100.0", min_value=0.0)
        end = wt.number("end_s", example="200.0", above=start, allow_inf=True)
        topology = wt.string("topology", choices=TOPOLOGIES)
        neighbours = _read_neighbours(wt, topology, ids)
        wt.finish()
        try:
            make_topology(topology, ids, neighbours if topology == "explicit" else None)
        except CoordinationError as exc:
            raise MissionError(f"{t.source}: {wt.where}: {exc}") from None
        for w in windows:
            if start < w.end_s and w.start_s < end:
                raise wt.error(
                    "start_s",
                    f"the window {start:g}-{end:g} s overlaps the one at {w.start_s:g}-{w.end_s:g} s; "
                    "topology changes must not overlap",
                )
        windows.append(TopologyWindow(start, end, topology, types.MappingProxyType(neighbours)))
    return tuple(windows)


def read_coordination(t: Table | None, ids: tuple[str, ...], nominal: dict[str, float]) -> CoordinationSpec:
    if t is None:
        return CoordinationSpec()
    law = t.string("law", choices=tuple(COORDINATION_LAWS))
    gains_cls = COORDINATION_LAWS[law][0]
    # Every law's keys are read and checked whichever law is chosen (a sweep over laws keeps one table);
    # the law takes its own.
    values = {name: _read_rule(t, name, rule) for name, rule in _coordination_rules() if t.has(name)}
    for f, rule in rules(gains_cls):
        if rule.required and f.name not in values:
            raise t.error(f.name, f"missing; add `{f.name} = {rule.required}`{rule.required_note}")
    topology = t.string("topology", "all", choices=TOPOLOGIES)
    neighbours = _read_neighbours(t, topology, ids)
    windows = _read_topology_changes(t, ids)
    t.finish()
    try:
        gains = gains_cls(**{f.name: values[f.name] for f in fields(gains_cls) if f.name in values})
        shared = {f.name: values[f.name] for f, _ in rules(CoordinationSettings) if f.name in values}
        settings = CoordinationSettings(
            **shared, topology=topology, neighbours=types.MappingProxyType(neighbours)
        )
        make_topology(topology, ids, neighbours if topology == "explicit" else None)
        validate_no_reverse(gains, nominal)
    except CoordinationError as exc:
        raise MissionError(f"{t.source}: {exc}") from None
    if settings.progress == "schedule" and getattr(gains, "denominator", "eps") == "gamma":
        raise t.error(
            "denominator",
            "'gamma' divides by the per-segment gamma (eq. 74), which schedule progress does not have; use "
            'denominator = "eps" or progress = "segment"',
        )
    if settings.event_triggered and settings.progress != "schedule":
        raise t.error(
            "broadcast",
            "'event' predicts theta on the schedule; it needs progress = \"schedule\" (or use broadcast = "
            '"periodic")',
        )
    return CoordinationSpec(law, gains, settings, windows)

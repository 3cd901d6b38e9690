"""The ``[network]`` table of a mission file: the coordination bus's default link model, per-link
overrides and scheduled outages (docs/missions.md). Part of :mod:`groundstation.mission.reader`."""

from __future__ import annotations

import types
from typing import Any

from groundstation.coordination.netmodel import parse_loss
from groundstation.mission.schema import BusSpec, LinkSpec, MissionError, NetworkSpec, OutageSpec
from groundstation.mission.table import REQUIRED, Table

LOSS_MODELS = ("none", "bernoulli", "gilbert_elliott")

# A coordination state older than a minute is no state: the bus would hold every one in flight.
MAX_DELAY_MS = 60_000.0


def _read_loss(lt: Table | None, default: dict[str, Any]) -> dict[str, Any]:
    loss = dict(default)
    if lt is not None:
        kind = lt.string("kind", choices=LOSS_MODELS)
        loss = {"kind": kind}
        if kind == "bernoulli":
            loss = {"kind": kind, "p": lt.number("p", example="0.1", min_value=0.0, max_value=1.0)}
        elif kind == "gilbert_elliott":
            if lt.has("mean_loss_rate") or lt.has("mean_burst_length"):
                loss["mean_loss_rate"] = lt.number(
                    "mean_loss_rate", example="0.2", min_value=0.0, max_value=1.0
                )
                loss["mean_burst_length"] = lt.number("mean_burst_length", example="5.0", min_value=1.0)
            else:
                loss["p_good_to_bad"] = lt.number(
                    "p_good_to_bad", example="0.05", min_value=0.0, max_value=1.0
                )
                loss["p_bad_to_good"] = lt.number("p_bad_to_good", example="0.5", above=0.0, max_value=1.0)
                loss["loss_good"] = lt.number("loss_good", 0.0, min_value=0.0, max_value=1.0)
                loss["loss_bad"] = lt.number("loss_bad", 1.0, min_value=0.0, max_value=1.0)
        lt.finish()
        try:
            parse_loss(loss)
        except ValueError as exc:
            raise MissionError(f"{lt.source}: {lt.where}: {exc}") from None
    return loss


def _vehicle_id(t: Table, key: str, ids: tuple[str, ...], value: Any) -> str:
    if not isinstance(value, str) or value not in ids:
        raise t.error(key, f"{value!r} is not a vehicle id; known: {', '.join(ids)}")
    return value


def _read_links(t: Table, ids: tuple[str, ...], base: NetworkSpec) -> tuple[LinkSpec, ...]:
    links: dict[tuple[str, str], LinkSpec] = {}
    for lt in t.tables("links"):
        sender = _vehicle_id(lt, "from", ids, lt.get("from", REQUIRED, f'"{ids[0]}"'))
        receiver = _vehicle_id(lt, "to", ids, lt.get("to", REQUIRED, f'"{ids[-1]}"'))
        if sender == receiver:
            raise lt.error("to", f"{receiver!r} is the sender too; a link joins two vehicles")
        both = lt.boolean("both_ways", False)
        loss = _read_loss(lt.table("loss"), dict(base.loss))
        delay = lt.number("delay_ms", base.delay_ms, min_value=0.0, max_value=MAX_DELAY_MS)
        jitter = lt.number("jitter_ms", base.jitter_ms, min_value=0.0, max_value=MAX_DELAY_MS)
        lt.finish()
        for pair in [(sender, receiver)] + ([(receiver, sender)] if both else []):
            if pair in links:
                raise lt.error(
                    "from", f"the link {pair[0]} -> {pair[1]} is already given; give each link once"
                )
            links[pair] = LinkSpec(pair[0], pair[1], types.MappingProxyType(loss), delay, jitter)
    return tuple(links.values())


def _read_outages(t: Table, ids: tuple[str, ...]) -> tuple[OutageSpec, ...]:
    outages = []
    for ot in t.tables("outages"):
        start = ot.number("start_s", example="100.0", min_value=0.0)
        end = ot.number("end_s", example="130.0", above=start, allow_inf=True)
        both = ot.boolean("both_ways", True)
        pairs: set[tuple[str, str]] = set()
        raw_links = ot.get("links", [], '[["asv1", "quad1"]]')
        if not isinstance(raw_links, list) or not all(isinstance(x, list) and len(x) == 2 for x in raw_links):
            raise ot.error(
                "links",
                f"expected an array of [sender, receiver] pairs, got {raw_links!r}; "
                'e.g. links = [["asv1", "quad1"]]',
            )
        for a, b in raw_links:
            a, b = _vehicle_id(ot, "links", ids, a), _vehicle_id(ot, "links", ids, b)
            pairs.add((a, b))
            if both:
                pairs.add((b, a))
        raw_vehicles = ot.get("vehicles", [], '["quad1"]')
        if not isinstance(raw_vehicles, list):
            raise ot.error("vehicles", f"expected an array of vehicle ids, got {raw_vehicles!r}")
        for v in raw_vehicles:
            v = _vehicle_id(ot, "vehicles", ids, v)
            pairs.update((v, w) for w in ids if w != v)
            pairs.update((w, v) for w in ids if w != v)
        ot.finish()
        if not pairs:
            raise ot.error("links", 'no link is cut; give links = [["a", "b"]] and/or vehicles = ["a"]')
        outages.append(OutageSpec(start, end, frozenset(pairs)))
    return tuple(outages)


def _endpoints(t: Table, key: str) -> tuple[str, ...]:
    raw = t.get(key, [], '["tcp/10.0.0.1:7447"]')
    if not isinstance(raw, list) or not all(isinstance(e, str) and "/" in e for e in raw):
        raise t.error(key, f'expected a list of Zenoh endpoints like ["tcp/10.0.0.1:7447"], got {raw!r}')
    return tuple(raw)


def _read_bus(t: Table | None) -> BusSpec:
    if t is None:
        return BusSpec()
    mode = t.string("mode", "peer", choices=("peer", "client"))
    connect = _endpoints(t, "connect")
    if mode == "client" and not connect:
        raise t.error("mode", '"client" needs connect = ["tcp/ROUTER:7447"] (the router it goes through)')
    files = {
        k: t.string(k, None, example='"secrets/{vehicle}.cred"')
        for k in ("credentials_file", "tls_ca_file", "tls_cert_file", "tls_key_file")
    }
    if (files["tls_cert_file"] is None) != (files["tls_key_file"] is None):
        raise t.error("tls_cert_file", "tls_cert_file and tls_key_file go together: give both or neither")
    spec = BusSpec(mode=mode, connect=connect, listen=_endpoints(t, "listen"), **files)
    t.finish()
    return spec


def read_network(t: Table | None, ids: tuple[str, ...]) -> NetworkSpec:
    if t is None:
        return NetworkSpec()
    loss = _read_loss(t.table("loss"), {"kind": "none"})
    spec = NetworkSpec(
        loss=types.MappingProxyType(loss),
        delay_ms=t.number("delay_ms", 0.0, min_value=0.0, max_value=MAX_DELAY_MS),
        jitter_ms=t.number("jitter_ms", 0.0, min_value=0.0, max_value=MAX_DELAY_MS),
        seed=t.integer("seed", 0, min_value=0),
    )
    spec = NetworkSpec(
        loss=spec.loss,
        delay_ms=spec.delay_ms,
        jitter_ms=spec.jitter_ms,
        seed=spec.seed,
        links=_read_links(t, ids, spec),
        outages=_read_outages(t, ids),
        bus=_read_bus(t.table("bus")),
    )
    t.finish()
    return spec

"""Many simulated vehicles in one SITL process (``python -m sitl --count N`` / ``--fleet FILE``).

Each hosted vehicle is a whole :class:`SitlRunner` (physics, firmware and its own MAVLink endpoint:
TCP and UDP ports, sysid, parameters, tlog, signing, state file, ready line), exactly as in a process
of its own; the host only replaces the runner's loop by one loop over all of them:

- **lockstep**: every vehicle still advances one frame per setpoint *it* receives (docs/lockstep.md),
  inside one ``select`` over the vehicles' endpoints. A vehicle's numbers depend only on its own inputs,
  so a run gives the same numbers whether its vehicles share a process or not; a ground station that
  sends each vehicle its setpoint back to back wakes the process once for all of them.
- **paced**: one clock; each wake-up runs the steps that fell due for every vehicle in turn (a step of
  each vehicle is timed against the same deadline), then sends their telemetry.

Why not a barrier (advance when every hosted vehicle has its setpoint): it would couple vehicles that
a single-vehicle process keeps apart (one vehicle's missing setpoint would stall the others) for no
gain in determinism.
"""

from __future__ import annotations

import dataclasses
import json
import math
import selectors
import time
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from autopilot.geodetic import Home
from sitl.runner import (
    _BATCH_WALL_S,
    _KEEPALIVE_S,
    _MAX_BATCH_STEPS,
    MAX_ENV_SPEED_MPS,
    SitlConfig,
    SitlRunner,
    _strict,
)

MAX_HOSTED = 251  # instances 0..250, as one process per vehicle allows
_SERVICE_S = 0.1  # every endpoint's timers (mission resends, signing) run at least this often (wall)

# Keys of a fleet file's [[vehicle]] tables and the SitlConfig field each sets.
FLEET_KEYS = {
    "vehicle": "vehicle",
    "params": "params",
    "instance": "instance",
    "home": "home",
    "tcp_port": "tcp_port",
    "sysid": "sysid",
    "out": "udp_out",
    "tlog": "tlog_path",
    "current": "current_ne_mps",
    "wind": "wind_ned_mps",
    "defaults": "defaults_files",
}


class FleetFileError(ValueError):
    """A fleet file that cannot be used; the text names the file, the entry, the key and the fix."""


def count_configs(base: SitlConfig, count: int, *, explicit_out: bool) -> list[SitlConfig]:
    """``--count N``: instances i0..i0+N-1 from one set of flags. An explicit --tcp-port P gives
    P + 10 k (0 stays "any free port"), an explicit --sysid S gives S + k, a --tlog FILE one file per
    vehicle (FILE with -<sysid> before its suffix)."""
    if not 1 <= count <= MAX_HOSTED:
        raise ValueError(f"--count {count}: must be in 1..{MAX_HOSTED}")
    last = base.instance + count - 1
    if last > 250:
        raise ValueError(
            f"--count {count} from --instance {base.instance}: the last instance would be {last} > 250; "
            f"use at most --count {251 - base.instance}"
        )
    if count > 1 and explicit_out:
        raise ValueError(
            f"--out with --count {count}: every vehicle would send to the same UDP ports; drop --out (each "
            "vehicle then gets 14550+10i and 14551+10i), pass --no-udp, or give each its own out in --fleet"
        )
    configs = []
    for k in range(count):
        tcp = base.tcp_port
        if tcp is not None and tcp > 0:
            tcp += 10 * k
        sysid = base.sysid + k if base.sysid is not None else None
        configs.append(
            dataclasses.replace(
                base,
                instance=base.instance + k,
                tcp_port=tcp,
                sysid=sysid,
                tlog_path=_per_vehicle(base.tlog_path, sysid or base.instance + k + 1)
                if count > 1
                else base.tlog_path,
            )
        )
    check_distinct(configs, "--count")
    return configs


def _per_vehicle(path: str | None, sysid: int) -> str | None:
    if path is None:
        return None
    p = Path(path)
    return str(p.with_name(f"{p.stem}-{sysid}{p.suffix}"))


def fleet_configs(base: SitlConfig, path: str) -> list[SitlConfig]:
    """``--fleet FILE``: a TOML file of ``[[vehicle]]`` tables (keys: FLEET_KEYS, docs/sitl.md); every
    other flag (clock, physics step, state directory, lifeline, signing ...) applies to all of them."""
    where = f"--fleet {path}"
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as exc:
        raise FleetFileError(f"{where}: cannot read it ({exc.strerror}); give a readable TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise FleetFileError(f"{where}: not valid TOML ({exc}); see docs/sitl.md for the format") from None
    extra = sorted(set(data) - {"vehicle"})
    if extra:
        raise FleetFileError(
            f"{where}: unknown top-level key {extra[0]!r}; the file holds [[vehicle]] tables only"
        )
    entries = data.get("vehicle")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise FleetFileError(f"{where}: no [[vehicle]] tables; give one per vehicle (docs/sitl.md)")
    if len(entries) > MAX_HOSTED:
        raise FleetFileError(f"{where}: {len(entries)} vehicles; at most {MAX_HOSTED} in one process")
    configs = []
    for k, entry in enumerate(entries):
        at = f"{where}: vehicle[{k}]"
        unknown = sorted(set(entry) - set(FLEET_KEYS))
        if unknown:
            raise FleetFileError(f"{at}: unknown key {unknown[0]!r}; use {', '.join(FLEET_KEYS)}")
        if "vehicle" not in entry:
            raise FleetFileError(f"{at}: no 'vehicle' key; give the class, e.g. vehicle = \"asv\"")
        fields: dict[str, Any] = {"tlog_path": None}
        for key, value in entry.items():
            fields[FLEET_KEYS[key]] = _fleet_value(at, key, value)
        try:
            configs.append(dataclasses.replace(base, **fields))
        except ValueError as exc:
            raise FleetFileError(f"{at}: {exc}") from None
    check_distinct(configs, where)
    return configs


def _fleet_value(at: str, key: str, value: Any) -> Any:
    def bad(expected: str) -> FleetFileError:
        return FleetFileError(f"{at}.{key} = {value!r}: expected {expected}")

    if key in ("vehicle", "params", "tlog"):
        if not isinstance(value, str) or not value:
            raise bad("a non-empty string")
        return value
    if key == "defaults":
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise bad('a list of .parm file paths (ArduPilot SITL\'s --defaults)')
        return tuple(value)
    if key in ("instance", "tcp_port", "sysid"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("a whole number")
        return value
    if key == "home":
        if not isinstance(value, str):
            raise bad('a string "LAT,LON,ALT,HDG"')
        try:
            return Home.parse(value)
        except ValueError as exc:
            raise FleetFileError(f"{at}.home: {exc}") from None
    if key == "out":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad('a list of "udp:HOST:PORT" strings ([] = no UDP)')
        outs = []
        for text in value:
            body = text.removeprefix("udpout:").removeprefix("udp:")
            host, sep, port = body.rpartition(":")
            if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise bad('a list of "udp:HOST:PORT" strings, e.g. ["udp:127.0.0.1:14550"]')
            outs.append((host, int(port)))
        return tuple(outs)
    n = 2 if key == "current" else 3
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) and abs(v) <= MAX_ENV_SPEED_MPS for v in value)
    ):
        raise bad(f"{n} finite speeds in m/s within +-{MAX_ENV_SPEED_MPS:g}")
    return tuple(float(v) for v in value)


def check_distinct(configs: Sequence[SitlConfig], where: str) -> None:
    """Two hosted vehicles may not share a system id, a fixed TCP port or a tlog file."""
    for what, key in (
        ("system id", lambda c: c.resolved_sysid),
        ("TCP port", lambda c: c.resolved_tcp_port or None),
        ("tlog", lambda c: c.tlog_path),
    ):
        seen: dict[Any, int] = {}
        for k, c in enumerate(configs):
            value = key(c)
            if value is None:
                continue
            if value in seen:
                raise ValueError(
                    f"{where}: vehicles {seen[value]} and {k} share {what} {value}; give each its own "
                    "(instance, sysid, tcp_port, tlog)"
                )
            seen[value] = k


class SitlHost:
    """N SitlRunners served by one loop; ``runners[k]`` is hosted vehicle k."""

    def __init__(self, configs: Sequence[SitlConfig]) -> None:
        if not configs:
            raise ValueError("a SITL host needs at least one vehicle")
        c0 = configs[0]
        for c in configs[1:]:
            if (c.lockstep, c.frame_s, c.physics_dt_s, c.speedup) != (
                c0.lockstep,
                c0.frame_s,
                c0.physics_dt_s,
                c0.speedup,
            ):
                raise ValueError(
                    "hosted vehicles must share the clock (--lockstep/--speedup, --frame-ms, --physics-ms)"
                )
        self.runners: list[SitlRunner] = []
        try:
            for c in configs:
                self.runners.append(SitlRunner(c))
        except BaseException:
            self.close()
            raise
        self.config = c0  # the clock and the process-wide flags, as a single runner's
        self.idle_exit_s = c0.idle_exit_s
        self.stop_reason: str | None = None
        self._stop = False
        self._run_wall_s = 0.0

    @property
    def sim_time_s(self) -> float:
        return min(r.sim_time_s for r in self.runners)

    def open(self) -> None:
        try:
            for r in self.runners:
                r.open()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close every endpoint opened so far (a start-up failure part way)."""
        for r in self.runners:
            try:
                r.endpoint.close()
            except (OSError, ValueError, KeyError):
                pass

    def ready_lines(self) -> list[str]:
        return [r.ready_line() for r in self.runners]

    def stop(self, reason: str = "stop requested") -> None:
        if not self._stop:
            self.stop_reason = reason
        self._stop = True
        for r in self.runners:
            r.stop(reason)

    def _poll_stops(self, now: float) -> None:
        # A runner that stopped itself (the lifeline, checked by every endpoint) stops the process.
        for r in self.runners:
            if r.stop_reason is not None and not self._stop:
                self.stop(r.stop_reason)
        if self.idle_exit_s > 0 and not self._stop:
            last = max(r.endpoint.last_rx_wall_s for r in self.runners)
            if now - last >= self.idle_exit_s:
                idle = self.idle_exit_s
                self.stop(
                    f"idle: no MAVLink message to any hosted vehicle for {idle:g} s (--idle-exit-s {idle:g})"
                )

    def run(self) -> None:
        wall0 = time.monotonic()
        selector = selectors.DefaultSelector()
        try:
            for r in self.runners:
                r.endpoint.last_rx_wall_s = wall0
                r._check_lifeline()  # noqa: SLF001 - the launcher may have gone while we started
                r.endpoint.tick(0.0)
                r.endpoint.poll(0.0)
                # An epoll/kqueue selector is itself a readable descriptor: one wait covers all links.
                selector.register(r.endpoint.selector.fileno(), selectors.EVENT_READ, r)
            if self.config.lockstep:
                self._run_lockstep(selector)
            else:
                self._run_paced(selector)
        finally:
            selector.close()
            for r in self.runners:
                r.endpoint.close()
                r._run_wall_s = time.monotonic() - wall0  # noqa: SLF001 - its stats() reports it
            self._run_wall_s = time.monotonic() - wall0

    def _serve(self, selector: selectors.BaseSelector, timeout_s: float, last_service: float) -> float:
        """Wait up to ``timeout_s`` for any hosted link; handle the ready endpoints (their setpoints
        run their frames in lockstep), and every endpoint's timers each _SERVICE_S."""
        try:
            events = selector.select(max(0.0, timeout_s))
        except InterruptedError:
            events = []
        ready = {id(key.data) for key, _ in events}
        for key, _ in events:
            key.data.endpoint.poll(0.0)
        now = time.monotonic()
        if now - last_service >= _SERVICE_S:
            for r in self.runners:
                if id(r) not in ready:
                    r.endpoint.poll(0.0)
            last_service = now
        return last_service

    def _run_lockstep(self, selector: selectors.BaseSelector) -> None:
        last_service = time.monotonic()
        while not self._stop:
            last_service = self._serve(selector, 0.1, last_service)
            now = time.monotonic()
            self._poll_stops(now)
            for r in self.runners:
                if now - r._last_frame_wall >= _KEEPALIVE_S:  # noqa: SLF001
                    r.endpoint.send_heartbeat()  # sim time paused: keep clients' link timers happy
                    r._last_frame_wall = now  # noqa: SLF001

    def _run_paced(self, selector: selectors.BaseSelector) -> None:
        runners = self.runners
        lead = runners[0]
        clock = lead.clock
        assert clock is not None
        for r in runners[1:]:
            r.clock = clock  # one clock for all: every vehicle owes step k at the same instant
        dt = lead.dt_s
        batch = max(1, min(_MAX_BATCH_STEPS, int(_BATCH_WALL_S * clock.speedup / dt)))
        monotonic = time.monotonic
        clock.rebase(lead.sim_time_s, monotonic())
        last_service = monotonic()
        while not self._stop:
            now = monotonic()
            self._poll_stops(now)
            due = clock.sim_due_s(now)
            n = 0
            while (lead.steps + 1) * dt <= due + 1e-12 and n < batch and not self._stop:
                wall_due = clock.wall_at((lead.steps + 1) * dt)
                for r in runners:
                    start = monotonic()
                    r.deadlines.record(start - wall_due, r.sim_time_s)
                    r.step()
                    r.endpoint.tick(r.sim_time_s)
                    r.deadlines.busy_s += monotonic() - start
                n += 1
            if n == batch and clock.sim_due_s(monotonic()) - lead.sim_time_s > 0.25 * clock.speedup:
                clock.rebase(lead.sim_time_s, monotonic())
                for r in runners:
                    r.deadlines.rebased(r.sim_time_s)
            for r in runners:
                r.endpoint.flush()
            wait = clock.wall_at((lead.steps + 1) * dt) - monotonic()
            last_service = self._serve(selector, min(max(wait, 0.0), 0.05), last_service)

    def stats(self) -> dict:
        """One entry per hosted vehicle (cpu_s is the whole process's in each)."""
        return {
            "hosted": len(self.runners),
            "run_wall_s": self._run_wall_s,
            "vehicles": [r.stats() for r in self.runners],
        }

    def write_stats(self, path: str) -> None:
        body = json.dumps(_strict(self.stats()), indent=1, allow_nan=False)
        with open(path, "w", encoding="utf-8") as f:
            f.write(body)

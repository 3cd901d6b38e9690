"""How a mission is run (the command line's choices), and the error that stops a run."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class RunError(RuntimeError):
    """The run cannot go on; the message says why and what to do."""


@dataclass
class RunOptions:
    clock: str = "lockstep"  # "lockstep" | "speedup" | "realtime"
    speedup: float = 1.0
    seed: int | None = None
    out_dir: Path | None = None
    attach: bool = False
    viewer: str | None = None
    port_base: int | None = 5760  # None: free ports
    kills: dict[str, float] = field(default_factory=dict)  # test hook: vehicle id -> sim time [s]
    quiet: bool = False
    duration_s: float | None = None
    only: tuple[str, ...] | None = None  # agent mode: the vehicles this process runs
    connect: dict[str, str] = field(default_factory=dict)  # vehicle id -> connection override
    bus_listen: tuple[str, ...] = ()
    bus_connect: tuple[str, ...] = ()
    # Empty / None: the mission's [network.bus] (peer mode, no endpoints, no security by default).
    bus_mode: str | None = None  # "peer" | "client" (through a router or a listening peer)
    bus_security: Any = None  # a coordination.security.BusSecurity (TLS, credentials)
    record: bool = True
    vehicles_per_sitl: int | None = None  # None: the mission's, else the launcher's default

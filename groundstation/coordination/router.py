"""A Zenoh router for the coordination bus across hosts: ``groundstation router`` (docs/bus.md "Routers").

It is Zenoh's own router (the Python API's ``mode: "router"``, the same routing code as ``zenohd``), not
a relay of ours: agents, ground stations and recorders on other hosts connect to it as clients or peers,
and routers connect to each other (``connect``) to join sites. With ``mission`` given, it enforces the
mission's access control (coordination/security.py): only each vehicle's identity may put on its keys.
"""

from __future__ import annotations

import signal
import threading
from dataclasses import dataclass

import zenoh

from groundstation.coordination.bus import BusError, session_settings, zenoh_config
from groundstation.coordination.security import BusSecurity, access_control


@dataclass(frozen=True)
class RouterConfig:
    """listen/connect: Zenoh endpoints (``tcp/10.0.0.2:7447``, ``tls/...``); connect: other routers.
    mission/vehicles: the mission whose keys are guarded (None: no access control); acl_by: identities
    are named by ``usernames`` (user/password) and/or ``cert_common_names`` (mutual TLS)."""

    listen: tuple[str, ...]
    connect: tuple[str, ...] = ()
    security: BusSecurity | None = None
    mission: str | None = None
    vehicles: tuple[str, ...] = ()
    acl_by: tuple[str, ...] = ("usernames",)
    lease_ms: int = 2000

    def __post_init__(self) -> None:
        for name in ("listen", "connect"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(e, str) and "/" in e for e in value):
                raise BusError(
                    f"router {name} must be Zenoh endpoints like 'tcp/127.0.0.1:7447', got {value!r}"
                )
            object.__setattr__(self, name, tuple(value))
        if not self.listen:
            raise BusError("a router needs at least one --listen endpoint, e.g. tcp/0.0.0.0:7447")
        object.__setattr__(self, "acl_by", tuple(self.acl_by))
        if self.mission is not None:
            sec = self.security or BusSecurity()
            if "usernames" in self.acl_by and sec.users is None:
                raise BusError(
                    "--mission guards the mission's keys by user name: give --users FILE (one "
                    "'user:password' line per vehicle id), or --acl-by cert with mutual TLS"
                )
            if "cert_common_names" in self.acl_by and sec.tls_cert is None:
                raise BusError(
                    "--acl-by cert names identities by certificate: give --bus-tls-ca, --bus-tls-cert and "
                    "--bus-tls-key and tls/ endpoints"
                )
            if self.connect and "cert_common_names" not in self.acl_by:
                raise BusError(
                    "a guarded router linked to another router needs --acl-by cert or user+cert (mutual "
                    "TLS between the routers): user/password names only the side that connects"
                )

    def zenoh_config(self) -> zenoh.Config:
        settings = session_settings("router", False, self.lease_ms, self.listen, self.connect, self.security)
        if self.mission is not None:
            settings.append(("access_control", access_control(self.mission, self.vehicles, by=self.acl_by)))
        return zenoh_config(settings)


class Router:
    """An open router; ``close()`` (or ``with``) stops it."""

    def __init__(self, config: RouterConfig) -> None:
        self.config = config
        try:
            self._session = zenoh.open(config.zenoh_config())
        except zenoh.ZError as exc:
            raise BusError(f"cannot start the router (listen={list(config.listen)}): {exc}") from None

    @property
    def zid(self) -> str:
        return str(self._session.info.zid())

    def close(self) -> None:
        self._session.close()

    def __enter__(self) -> Router:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve(config: RouterConfig) -> int:
    """Run a router until SIGINT or SIGTERM; prints one ready line naming its endpoints."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with Router(config) as router:
        guarded = f", guarding mission {config.mission!r}" if config.mission else ""
        print(f"router {router.zid} listening on {', '.join(config.listen)}{guarded}", flush=True)
        while not stop.wait(0.2):
            pass
    return 0

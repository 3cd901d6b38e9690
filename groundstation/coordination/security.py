"""Securing the coordination bus across hosts: Zenoh's TLS, user/password authentication and the
access-control rules that let only a mission's agents put on its keys (docs/bus.md "Security").

Secrets live in files, never on a command line or in a mission file: a credentials file holds one line
``user:password`` (the user is the vehicle id, or ``groundstation`` for a process that runs every
vehicle); a router's users file is Zenoh's dictionary file, one ``user:password`` line per identity.
With certificates, the identity is the certificate's common name (mutual TLS).

The access-control configuration is built from the mission: by default every message is denied; an
identity ``v`` may put and declare liveliness only under ``coopsim/<mission>/v/**``, every identity may
put events and subscribe to the mission's keys, and the router identity (a linked router) may do
everything on the mission's keys. A router enforces it on the messages entering it (ingress), so a
stranger's or an impostor's put never reaches the agents.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

GROUNDSTATION_USER = "groundstation"  # the identity of a process that runs every vehicle's agent
ROUTER_USER = "router"  # the identity a router uses towards another router


class SecurityError(ValueError):
    """A security setting that cannot work; the message names the file or field and the fix."""


def _readable(path: Path, what: str, flag: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise SecurityError(f"{flag} {path}: no such {what} file; give the path of an existing file")
    try:
        path.read_bytes()
    except OSError as exc:
        raise SecurityError(f"{flag} {path}: cannot read the {what} ({exc.strerror})") from None
    return path.resolve()


def read_credentials(path: Path, flag: str = "--bus-credentials") -> tuple[str, str]:
    """``user:password`` from the first non-empty line of ``path``."""
    path = _readable(path, "credentials", flag)
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    if not lines or ":" not in lines[0] or lines[0].startswith(":") or lines[0].endswith(":"):
        raise SecurityError(
            f"{flag} {path}: expected one line 'user:password' (the user is the vehicle id), got no such line"
        )
    user, password = lines[0].split(":", 1)
    return user, password


@dataclass(frozen=True)
class BusSecurity:
    """One process's security settings. ``tls_ca``: the CA that signed the routers' (and, with mutual
    TLS, the peers') certificates; ``tls_cert``/``tls_key``: this process's certificate and key (its
    common name is its identity); ``credentials``: a ``user:password`` file; ``users``: (routers) the
    dictionary of every identity's password."""

    tls_ca: Path | None = None
    tls_cert: Path | None = None
    tls_key: Path | None = None
    credentials: Path | None = None
    users: Path | None = None

    def __post_init__(self) -> None:
        for name, what, flag in (
            ("tls_ca", "CA certificate", "--bus-tls-ca"),
            ("tls_cert", "certificate", "--bus-tls-cert"),
            ("tls_key", "private key", "--bus-tls-key"),
            ("credentials", "credentials", "--bus-credentials"),
            ("users", "users", "--users"),
        ):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _readable(Path(value), what, flag))
        if (self.tls_cert is None) != (self.tls_key is None):
            raise SecurityError(
                "--bus-tls-cert and --bus-tls-key go together: give both (this process's certificate and "
                "its private key) or neither"
            )
        if self.tls_cert is not None and self.tls_ca is None:
            raise SecurityError("--bus-tls-cert needs --bus-tls-ca (the CA that signed the other side)")
        if self.credentials is not None:
            read_credentials(self.credentials)

    @property
    def enabled(self) -> bool:
        return any(getattr(self, n) is not None for n in ("tls_ca", "tls_cert", "credentials", "users"))

    def zenoh_settings(self) -> list[tuple[str, Any]]:
        """(config key, JSON value) pairs for zenoh.Config.insert_json5."""
        out: list[tuple[str, Any]] = []
        tls = "transport/link/tls"
        if self.tls_ca is not None:
            out.append((f"{tls}/root_ca_certificate", str(self.tls_ca)))
        if self.tls_cert is not None:
            # The same certificate serves both ends: a router listens and connects to other routers.
            out += [
                (f"{tls}/listen_certificate", str(self.tls_cert)),
                (f"{tls}/listen_private_key", str(self.tls_key)),
                (f"{tls}/connect_certificate", str(self.tls_cert)),
                (f"{tls}/connect_private_key", str(self.tls_key)),
                (f"{tls}/enable_mtls", True),
            ]
        if self.credentials is not None:
            user, password = read_credentials(self.credentials)
            out += [("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", password)]
        if self.users is not None:
            out.append(("transport/auth/usrpwd/dictionary_file", str(self.users)))
        return out


ID_KINDS = ("usernames", "cert_common_names")


def access_control(
    mission: str, vehicles: Iterable[str], *, by: Iterable[str] = ("usernames",)
) -> dict[str, Any]:
    """Zenoh 1.x ``access_control`` for one mission: each vehicle's identity puts only on its own keys.

    ``by``: how identities are named, ``"usernames"`` (user/password) and/or ``"cert_common_names"`` (mutual
    TLS). Linked routers need certificates: user/password authenticates only the side that connects, so
    the router that connected sees no name on the link back and would deny what it forwards."""
    kinds = tuple(by)
    if not kinds or any(k not in ID_KINDS for k in kinds):
        raise SecurityError(f"access_control by must be some of {ID_KINDS}, got {kinds!r}")
    ids = list(vehicles)
    root = f"coopsim/{mission}"
    everyone = [*ids, GROUNDSTATION_USER, ROUTER_USER]
    # Receiving and subscribing: what every identity of the mission may do on all of its keys.
    listen_msgs = [
        "declare_subscriber",
        "declare_liveliness_subscriber",
        "liveliness_query",
        "query",
        "reply",
    ]
    own = ["put", "delete", "liveliness_token"]
    rules: list[dict[str, Any]] = [
        {
            "id": "listen",
            "permission": "allow",
            "flows": ["ingress", "egress"],
            "messages": listen_msgs,
            "key_exprs": [f"{root}/**"],
        },
        {
            # What the router hands on to any identity of the mission (egress): every state, token, event.
            "id": "deliver",
            "permission": "allow",
            "flows": ["egress"],
            "messages": own,
            "key_exprs": [f"{root}/**"],
        },
        {"id": "events", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
         "key_exprs": [f"{root}/events"]},
        {"id": "all-vehicles", "permission": "allow", "flows": ["ingress"], "messages": own,
         "key_exprs": [f"{root}/*/**"]},
    ]  # fmt: skip
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []

    def group(name: str, members: list[str], rule_ids: list[str]) -> None:
        # One subject per kind of name: a subject's lists are ANDed, a policy's subjects ORed.
        names = [f"{name}-{kind}" for kind in kinds]
        subjects.extend({"id": n, kind: members} for n, kind in zip(names, kinds, strict=True))
        policies.append({"rules": rule_ids, "subjects": names})

    group("mission", everyone, ["listen", "deliver", "events"])
    for v in ids:
        rules.append(
            {"id": f"own-{v}", "permission": "allow", "flows": ["ingress"], "messages": own,
             "key_exprs": [f"{root}/{v}/**"]}
        )  # fmt: skip
        group(f"vehicle-{v}", [v], [f"own-{v}"])
    group("trusted", [GROUNDSTATION_USER, ROUTER_USER], ["all-vehicles"])
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }

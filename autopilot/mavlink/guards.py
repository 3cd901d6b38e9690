"""Small guards the MAVLink endpoint uses so that nothing a client sends, and nothing the
environment does, raises out of it: an error type for what cannot open, a stderr line that never
raises, and the message-id check of the link-level commands.

(Kept apart from endpoint.py to keep that module near 500 lines while others add handlers to it.)
"""

from __future__ import annotations

import errno
import math
import sys

from autopilot.mavlink.streams import MSG_NAMES

INT32_MAX = 2**31 - 1


class EndpointError(RuntimeError):
    """The endpoint cannot open (a port in use, a tlog it cannot write); the message says which
    and what to do."""


def report(text: str) -> None:
    """A line on stderr that never raises: the launcher reading our stderr may be gone."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def message_name(value: float) -> str | None:
    """The stream a command's message-id parameter names, or None: ids are whole numbers."""
    if not math.isfinite(value) or value != int(value):
        return None
    return MSG_NAMES.get(int(value))


def bind_failure(host: str, port: int, exc: OSError) -> str:
    if exc.errno == errno.EADDRINUSE:
        return (
            f"TCP port {port} on {host} is in use (another SITL or program listens there); pick another "
            "with --instance or --tcp-port (0 = any free port), or stop what holds it"
        )
    if exc.errno == errno.EACCES:
        return f"TCP port {port} on {host}: permission denied; use a port above 1023 (--tcp-port)"
    return f"cannot listen on TCP {host}:{port} ({exc.strerror or exc}); check --tcp-host and --tcp-port"

"""Test helpers used across the suite: free loopback ports and processes stopped by PID.

Import them normally (``from tests.support import free_port, Processes``); ``conftest.py`` only
turns ``Processes`` into the ``processes`` fixture.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from groundstation.vehicles.fleet import free_port  # noqa: F401 - the one free-port helper, re-exported

REPO = Path(__file__).resolve().parent.parent

# Zenoh's shared memory is off in every test process (and in the processes they start).
os.environ.setdefault("ZENOH_SHM", "off")


def free_port_block(size: int = 10, attempts: int = 200) -> int:
    """Base port b such that b..b+size-1 are free for both TCP and UDP on 127.0.0.1."""
    for _ in range(attempts):
        base = free_port()
        if base + size > 65000:
            continue
        ok = True
        for p in range(base, base + size):
            for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
                with socket.socket(socket.AF_INET, kind) as s:
                    try:
                        s.bind(("127.0.0.1", p))
                    except OSError:
                        ok = False
                        break
            if not ok:
                break
        if ok:
            return base
    raise RuntimeError("no free block of ports on 127.0.0.1")


class Processes:
    """Starts subprocesses and stops every one of them by PID at teardown."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, args: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("cwd", str(REPO))
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.STDOUT)
        env = dict(os.environ)
        env.update(kwargs.pop("env", {}) or {})
        proc = subprocess.Popen(args, env=env, start_new_session=True, **kwargs)
        self.procs.append(proc)
        return proc

    def python(self, *args: str, **kwargs) -> subprocess.Popen:
        return self.start([sys.executable, *args], **kwargs)

    def stop(self, proc: subprocess.Popen, timeout_s: float = 5.0) -> int:
        if proc.poll() is None:
            try:
                os.kill(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            deadline = time.monotonic() + timeout_s
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=timeout_s)
        return proc.returncode

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)
            if proc.stdout is not None:
                proc.stdout.close()

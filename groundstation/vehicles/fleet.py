"""Launch and stop the SITL processes a mission asks for (vehicles whose connection is "launch").

The SITL is started as a separate program (``python -m sitl``), exactly as a user would start
ArduPilot SITL, so the ground station never imports it and a real vehicle can stand in its place.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavextra


class LaunchError(RuntimeError):
    """A SITL process did not start or did not become ready in time."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that is free right now (TCP, or UDP with ``socket.SOCK_DGRAM``): the one
    free-port helper of the ground station and its benchmarks."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def home_of(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    """Lat/lon of the point ``north_m``, ``east_m`` from the mission home (local tangent plane)."""
    lat, lon = mavextra.gps_offset(lat_deg, lon_deg, east_m, north_m)
    return float(lat), float(lon)


@dataclass
class SitlSpec:
    vehicle_id: str
    vclass: str  # vehicle class, the SITL's --vehicle
    params: str | None
    instance: int
    home: tuple[float, float, float, float]  # lat_deg, lon_deg, alt_m, heading_deg
    tcp_port: int
    clock_args: list[str]
    tlog: Path | None = None
    extra_args: list[str] = field(default_factory=list)

    def argv(self) -> list[str]:
        lat, lon, alt, hdg = self.home
        args = [
            sys.executable,
            "-m",
            "sitl",
            "--vehicle",
            self.vclass,
            "--instance",
            str(self.instance),
            "--home",
            f"{lat:.9f},{lon:.9f},{alt:.3f},{hdg:.3f}",
            "--tcp-port",
            str(self.tcp_port),
            "--sysid",
            str(self.instance + 1),
            "--no-udp",
            # A launched vehicle starts afresh and leaves no state behind: runs are repeatable.
            "--state-dir",
            "",
            *self.clock_args,
            *self.extra_args,
        ]
        if self.params:
            args += ["--params", self.params]
        if self.tlog is not None:
            args += ["--tlog", str(self.tlog)]
        return args

    @property
    def connection(self) -> str:
        return f"tcp:127.0.0.1:{self.tcp_port}"


class Fleet:
    """The SITL processes of one run; every one is stopped by PID on ``stop()``."""

    def __init__(self, log_dir: Path | None = None) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: list = []

    def launch(self, spec: SitlSpec, *, ready_timeout_s: float = 20.0) -> str:
        """Start one SITL and wait for its TCP port to accept; returns its connection string."""
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"sitl-{spec.vehicle_id}.log", "wb")  # noqa: SIM115 - closed in stop()
            self._logs.append(out)
        else:
            out = subprocess.DEVNULL
        proc = subprocess.Popen(
            spec.argv(),
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            env=dict(os.environ),
        )
        self.procs[spec.vehicle_id] = proc
        deadline = time.monotonic() + ready_timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise LaunchError(
                    f"SITL for vehicle {spec.vehicle_id!r} exited with code {proc.returncode}; "
                    f"command: {' '.join(spec.argv())}"
                )
            try:
                with socket.create_connection(("127.0.0.1", spec.tcp_port), timeout=0.2):
                    return spec.connection
            except OSError:
                time.sleep(0.05)
        raise LaunchError(
            f"SITL for vehicle {spec.vehicle_id!r} not ready on TCP {spec.tcp_port} "
            f"after {ready_timeout_s:.0f} s"
        )

    def alive(self, vehicle_id: str) -> bool:
        proc = self.procs.get(vehicle_id)
        return proc is not None and proc.poll() is None

    def pid(self, vehicle_id: str) -> int:
        return self.procs[vehicle_id].pid

    def stop(self, timeout_s: float = 5.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                try:
                    os.kill(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for proc in self.procs.values():
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=timeout_s)
        for f in self._logs:
            f.close()
        self._logs.clear()

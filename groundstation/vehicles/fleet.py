"""Launch and stop the SITL processes a mission asks for (vehicles whose connection is "launch").

The SITL is started as a separate program (``python -m sitl``), exactly as a user would start
ArduPilot SITL, so the ground station never imports it and a real vehicle can stand in its place.

The launcher's side of the SITL's contract (docs/sitl.md, "Launching"):

- **Lifeline.** One pipe per fleet: every SITL gets its read end as ``--lifeline-fd``; only this
  process holds the write end (``os.pipe`` descriptors are not inheritable, and only the read end is
  passed). However the ground station dies, SIGKILL included, the kernel closes the write end and every
  SITL sees end-of-file and stops within a second. Why a pipe and not ``PR_SET_PDEATHSIG``: sitl/lifeline.py.
- **Readiness** is the child's own ready line (``ready ... pid=<its pid> ...``, its first line on
  stdout), never "the port accepts a connection": a port that accepts may belong to some other process.
- **Ports.** A fixed port (``--port-base``) is checked free before a launch (a bind on 127.0.0.1); a port
  already held is an error naming the port and, where the OS tells (Linux /proc), the holder's PID and
  command. Without one (port 0) the SITL binds any free port itself and its ready line names it: choosing a
  free port here and binding it there would leave a window in which a run beside this one takes it.
- **Start-up failures** report the child's own ``coopsim-sitl: error: ...`` line.
- **Grouped** (``launch_group``): one SITL process hosts several vehicles (``python -m sitl --fleet
  FILE``); it prints one ready line per vehicle, each naming the process's PID and the vehicle's sysid,
  and the launch waits for all of them. Every vehicle keeps its own port, sysid and tlog; a vehicle's
  ``pid`` is its group's, so stopping (or ``--kill``-ing) it stops the whole group.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavextra

from groundstation.profiles import SITL_PHYSICS_STEP_MS

SITL_ERROR_PREFIX = "coopsim-sitl: error: "


class LaunchError(RuntimeError):
    """A SITL process did not start or did not become ready in time."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that is free right now (TCP, or UDP with ``socket.SOCK_DGRAM``): the one
    free-port helper of the ground station and its benchmarks."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def tcp_port_free(port: int, host: str = "127.0.0.1") -> bool:
    """True if a listening socket could be bound to ``host:port`` now (as the SITL will bind it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        # As the SITL's own listener: a port in TIME_WAIT from an earlier run is free to reuse.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
        return True


def _listening_inodes(port: int) -> set[str]:
    """Socket inodes listening on TCP ``port`` (any address), from /proc/net/tcp{,6}."""
    inodes: set[str] = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10:
                continue
            local, state, inode = cols[1], cols[3], cols[9]
            if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:  # 0A: TCP_LISTEN
                inodes.add(inode)
    return inodes


def port_holder(port: int) -> str | None:
    """ "PID n (command)" of the process listening on TCP ``port``, or None where the OS does not tell
    (not Linux, or the holder belongs to another user)."""
    inodes = _listening_inodes(port)
    if not inodes:
        return None
    targets = {f"socket:[{i}]" for i in inodes}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            fds = list((proc / "fd").iterdir())
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(fd) in targets:
                    cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                    return f"PID {proc.name} ({cmd.strip()[:120]})"
            except OSError:
                continue
    return None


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
    tcp_port: int  # 0: the SITL binds any free port and its ready line names it (launch fills it in)
    clock_args: list[str]
    tlog: Path | None = None
    extra_args: list[str] = field(default_factory=list)

    def argv(self, lifeline_fd: int | None = None) -> list[str]:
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
            "--physics-ms",
            str(SITL_PHYSICS_STEP_MS),
            # A launched vehicle starts afresh and leaves no state behind: runs are repeatable.
            "--state-dir",
            "",
            *self.clock_args,
            *self.extra_args,
        ]
        if lifeline_fd is not None:
            args += ["--lifeline-fd", str(lifeline_fd)]
        if self.params:
            args += ["--params", self.params]
        if self.tlog is not None:
            args += ["--tlog", str(self.tlog)]
        return args

    @property
    def connection(self) -> str:
        return f"tcp:127.0.0.1:{self.tcp_port}"

    def fleet_entry(self) -> tuple[str, list[str]]:
        """This vehicle as a ``[[vehicle]]`` table of a SITL fleet file, and the extra arguments it
        cannot say there (they must then be the same for every vehicle of its group)."""
        lat, lon, alt, hdg = self.home
        lines = [
            "[[vehicle]]",
            f"vehicle = {json.dumps(self.vclass)}",
            f"instance = {self.instance}",
            f'home = "{lat:.9f},{lon:.9f},{alt:.3f},{hdg:.3f}"',
            f"tcp_port = {self.tcp_port}",
            f"sysid = {self.instance + 1}",
        ]
        if self.params:
            lines.append(f"params = {json.dumps(self.params)}")
        if self.tlog is not None:
            lines.append(f"tlog = {json.dumps(str(self.tlog))}")
        common = []
        for arg in self.extra_args:
            flag, sep, value = arg.partition("=")
            if sep and flag in ("--current", "--wind"):
                lines.append(f"{flag[2:]} = [{value}]")
            elif sep and flag == "--defaults":
                lines.append(f"defaults = [{', '.join(json.dumps(v) for v in value.split(','))}]")
            else:
                common.append(arg)
        return "\n".join(lines) + "\n", common

    @property
    def sysid(self) -> int:
        return self.instance + 1


def _read_text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def sitl_error_line(log_text: str) -> str | None:
    """The SITL's own ``coopsim-sitl: error: ...`` reason, if its output has one."""
    for line in log_text.splitlines():
        if line.startswith(SITL_ERROR_PREFIX):
            return line[len(SITL_ERROR_PREFIX) :].strip()
    return None


def _ready_tcp_port(line: str, who: str, log: Path) -> int:
    """The TCP port a SITL's ready line names (``tcp=HOST:PORT``)."""
    for word in line.split():
        if word.startswith("tcp="):
            _, _, port = word[4:].rpartition(":")
            if port.isdigit():
                return int(port)
    raise LaunchError(f"{who}: its ready line names no TCP port: {line!r} (log: {log})")


class Fleet:
    """The SITL processes of one run; every one is stopped by PID on ``stop()``, and by the lifeline
    if this process dies first."""

    def __init__(self, log_dir: Path | None = None) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self._files: list = []
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._lifeline_r: int | None = None
        self._lifeline_w: int | None = None

    def _lifeline(self) -> int:
        if self._lifeline_r is None:
            self._lifeline_r, self._lifeline_w = os.pipe()  # both ends close-on-exec
        return self._lifeline_r

    def _log_path(self, vehicle_id: str) -> Path:
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            return self.log_dir / f"sitl-{vehicle_id}.log"
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="coopsim-fleet-")
        return Path(self._tmp.name) / f"sitl-{vehicle_id}.log"

    @staticmethod
    def _check_port(spec: SitlSpec, who: str) -> None:
        if spec.tcp_port and not tcp_port_free(spec.tcp_port):
            holder = port_holder(spec.tcp_port) or "a process the OS does not name"
            raise LaunchError(
                f"{who}: TCP port {spec.tcp_port} (instance {spec.instance}) is already in use by {holder}; "
                "stop that process, or choose other ports (--port-base N, or --port-base auto)"
            )

    def launch(self, spec: SitlSpec, *, ready_timeout_s: float = 20.0) -> str:
        """Start one SITL and wait for its ready line; returns its connection string."""
        return self.launch_group([spec], ready_timeout_s=ready_timeout_s)[0]

    def launch_group(self, specs: list[SitlSpec], *, ready_timeout_s: float = 20.0) -> list[str]:
        """Start one SITL process hosting every vehicle of ``specs`` (``--fleet FILE``; one vehicle: its
        plain command line) and wait for each vehicle's ready line; returns their connection strings in
        order. The specs must share their clock arguments and whatever of their extra arguments a fleet
        file cannot hold."""
        return self.launch_groups([specs], ready_timeout_s=ready_timeout_s)[0]

    def launch_groups(
        self, groups: list[list[SitlSpec]], *, ready_timeout_s: float = 20.0
    ) -> list[list[str]]:
        """Start every group's SITL process at once, then wait for their ready lines in turn, each
        within ``ready_timeout_s`` of the previous one (the interpreters start in parallel instead of one
        after another; a loaded machine still gives each the bound it had alone)."""
        started = [self._spawn(specs) for specs in groups]
        return [
            self._wait_ready(*one, time.monotonic() + ready_timeout_s, ready_timeout_s) for one in started
        ]

    def _spawn(self, specs: list[SitlSpec]) -> tuple[subprocess.Popen, list[SitlSpec], Path, str]:
        if len(specs) == 1:
            spec = specs[0]
            who = f"SITL for vehicle {spec.vehicle_id!r}"
            self._check_port(spec, who)
            log = self._log_path(spec.vehicle_id)
            return self._popen(spec.argv(lifeline_fd=self._lifeline()), specs, log), specs, log, who
        ids = [s.vehicle_id for s in specs]
        who = f"SITL for vehicles {', '.join(repr(i) for i in ids)}"
        for spec in specs:
            self._check_port(spec, who)
        tables, commons = zip(*(s.fleet_entry() for s in specs), strict=True)
        first = specs[0]
        if any(c != commons[0] for c in commons) or any(s.clock_args != first.clock_args for s in specs):
            raise LaunchError(
                f"{who}: their SITL options differ ({', '.join(' '.join(c) or '-' for c in commons)}), so "
                "they cannot share a process; run with --vehicles-per-sitl 1"
            )
        log = self._log_path(f"{ids[0]}+{len(ids) - 1}")
        fleet_file = log.with_suffix(".toml")
        fleet_file.write_text("# written by the ground station: the vehicles of one SITL process\n\n"
                              + "\n".join(tables), encoding="utf-8")
        fd = self._lifeline()
        argv = [
            sys.executable, "-m", "sitl", "--fleet", str(fleet_file), "--no-udp",
            "--physics-ms", str(SITL_PHYSICS_STEP_MS), "--state-dir", "", *first.clock_args,
            *commons[0], "--lifeline-fd", str(fd),
        ]
        return self._popen(argv, specs, log), specs, log, who

    def _popen(self, argv: list[str], specs: list[SitlSpec], log: Path) -> subprocess.Popen:
        out = open(log, "wb")  # noqa: SIM115 - closed in stop()
        self._files.append(out)
        fd = self._lifeline()
        for spec in specs:
            self.logs[spec.vehicle_id] = log
        proc = subprocess.Popen(
            argv,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            # Its own session: a Ctrl-C in the terminal reaches the ground station only, which then
            # brings the vehicles to a safe state before it stops them.
            start_new_session=True,
            pass_fds=(fd,),
            env=dict(os.environ),
        )
        for spec in specs:
            self.procs[spec.vehicle_id] = proc
        return proc

    @staticmethod
    def _wait_ready(
        proc: subprocess.Popen, specs: list[SitlSpec], log: Path, who: str, deadline: float, timeout_s: float
    ) -> list[str]:
        expect = f" pid={proc.pid} "
        while time.monotonic() < deadline:
            # Its ready lines, complete (end in a newline), naming the PID this process started and
            # each vehicle's sysid; a warning on stderr may come before them in the shared log.
            lines = _read_text(log).split("\n")[:-1]
            ready = {line + " " for line in lines if line.startswith("ready ") and expect in line + " "}
            mine = {s.vehicle_id: [line for line in ready if f" sysid={s.sysid} " in line] for s in specs}
            if all(mine.values()):
                for s in specs:
                    if not s.tcp_port:
                        s.tcp_port = _ready_tcp_port(mine[s.vehicle_id][0], who, log)
                return [s.connection for s in specs]
            if proc.poll() is not None:
                reason = sitl_error_line(_read_text(log)) or f"exited with code {proc.returncode}"
                raise LaunchError(f"{who} did not start: {reason} (log: {log})")
            time.sleep(0.02)
        raise LaunchError(
            f"{who} printed no ready line within {timeout_s:.0f} s (log: {log}); "
            "the machine may be overloaded: retry, or run fewer vehicles"
        )

    def alive(self, vehicle_id: str) -> bool:
        proc = self.procs.get(vehicle_id)
        return proc is not None and proc.poll() is None

    def pid(self, vehicle_id: str) -> int:
        return self.procs[vehicle_id].pid

    def exit_reason(self, vehicle_id: str) -> str | None:
        """The SITL's own error line, if it wrote one before exiting."""
        log = self.logs.get(vehicle_id)
        return sitl_error_line(_read_text(log)) if log is not None else None

    def stop(self, timeout_s: float = 5.0) -> None:
        procs = list({id(p): p for p in self.procs.values()}.values())  # a group's process once
        for proc in procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for proc in procs:
            while proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=timeout_s)
        for f in self._files:
            f.close()
        self._files.clear()
        for end in ("_lifeline_r", "_lifeline_w"):
            fd = getattr(self, end)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
                setattr(self, end, None)
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

"""How a SITL process starts and ends, as a launcher sees it (docs/sitl.md#starting-and-stopping):
the ready line names its PID; --lifeline-fd stops it within a second of its launcher dying by
SIGKILL (paced, lockstep waiting for a client, lockstep with a client); --idle-exit-s stops a silent
lockstep vehicle; every start-up problem is one error line and exit code 2.

Real processes: the launcher is a small Python process that starts the SITL with the read end of a
pipe, as the ground station does; the test kills it with SIGKILL and polls the SITL's PID. To see the
SITL's own exit status after its parent is gone, this process becomes the child subreaper (Linux
prctl) for the test, so the orphan is reparented to it and reaped here (elsewhere the PID is polled).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from tests.integration import sitl_helpers as h

mavlink = h.mavlink

# The interface's promise (docs/sitl.md, the lead's design for issue 11): a SITL whose launcher has
# died stops within 1 s of wall time. The bound is the requirement itself.
LIFELINE_BOUND_S = 1.0
PR_SET_CHILD_SUBREAPER = 36  # linux/prctl.h

# The launcher stand-in: starts the SITL with a lifeline (the read end of a pipe only this process
# holds the write end of; os.pipe is non-inheritable, pass_fds hands over the read end) and sleeps.
LAUNCHER = r"""
import os, subprocess, sys, time
r, w = os.pipe()
subprocess.Popen([sys.executable, "-m", "sitl", *sys.argv[1:], "--lifeline-fd", str(r)], pass_fds=(r,))
os.close(r)
time.sleep(600)
"""


@contextlib.contextmanager
def _subreaper() -> Iterator[bool]:
    """Make this process the reaper of orphaned descendants while inside (False where unsupported)."""
    prctl = None
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        prctl = libc.prctl
        if prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
            prctl = None
    try:
        yield prctl is not None
    finally:
        if prctl is not None:
            prctl(PR_SET_CHILD_SUBREAPER, 0, 0, 0, 0)


def _exited(pid: int) -> tuple[bool, int | None]:
    """(gone, exit status if we reaped it): a zombie counts as gone (it has exited)."""
    try:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done == pid:
            return True, os.waitstatus_to_exitcode(status)
        return False, None
    except ChildProcessError:
        pass  # not our child: look at the process table
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z", None
    except FileNotFoundError:
        return True, None
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True, None
        return False, None


def _kill_quietly(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError, ChildProcessError):
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def _ready_pid(proc: subprocess.Popen, timeout_s: float = 20.0) -> tuple[str, int]:
    line = h.read_line(proc, timeout_s)
    while not line.startswith("ready"):
        line = h.read_line(proc, timeout_s)
    m = re.search(r"\bpid=(\d+)\b", line)
    assert m, line
    return line, int(m.group(1))


@pytest.mark.parametrize("mode", ["paced", "lockstep-waiting", "lockstep-with-client"])
def test_sigkill_of_the_launcher_stops_the_sitl_within_a_second(processes, mode):
    clock = ["--speedup", "1"] if mode == "paced" else ["--lockstep"]
    args = ["--vehicle", "quad", *clock, "--no-udp", "--tcp-port", "0", "--state-dir", ""]
    with _subreaper() as reaping:
        launcher = processes.python("-c", LAUNCHER, *args)
        ready, pid = _ready_pid(launcher)
        try:
            assert pid != launcher.pid
            conn = None
            if mode == "lockstep-with-client":
                port = re.search(r"tcp=[\d.]+:(\d+)", ready).group(1)
                conn = h.connect(f"tcp:127.0.0.1:{port}")
                for k in range(1, 6):
                    assert h.tick(conn).time_boot_ms == 100 * k  # frames run: a client is driving it
            os.kill(launcher.pid, signal.SIGKILL)
            launcher.wait(timeout=10)
            killed = time.monotonic()
            gone, status = _exited(pid)
            while not gone and time.monotonic() < killed + LIFELINE_BOUND_S:
                time.sleep(0.01)
                gone, status = _exited(pid)
            took = time.monotonic() - killed
            assert gone, f"SITL {pid} ({mode}) still running {took:.2f} s after its launcher died"
            tail = launcher.stdout.read().decode("utf-8", "replace")  # the SITL shared its stdout
            if reaping:
                assert status == 0, f"SITL exited with {status} after {took:.2f} s: {tail}"
            assert "stopping: lifeline closed" in tail and "Traceback" not in tail, tail
            if conn is not None:
                conn.close()
        finally:
            _kill_quietly(pid)


def test_idle_lockstep_vehicle_exits_after_the_silence_it_was_given(processes):
    idle_s = 2.0  # long enough that a busy machine never leaves 2 s between two of our ticks
    sitl = h.start_sitl(processes, "asv", "--lockstep", "--idle-exit-s", f"{idle_s:g}")
    conn = h.connect(sitl.url)
    # Traffic keeps it alive: frames for more than twice the idle time (wall), ticking all along.
    end = time.monotonic() + 2.5 * idle_s
    while time.monotonic() < end:
        h.tick(conn)
    assert sitl.proc.poll() is None, "exited while a client was ticking"
    # Silence (the connection stays open): it stops by itself, exit 0, saying why.
    rc = sitl.proc.wait(timeout=30)
    out = sitl.proc.stdout.read().decode("utf-8", "replace")
    assert rc == 0, out
    assert f"stopping: idle: no MAVLink message for {idle_s:g} s (--idle-exit-s {idle_s:g})" in out, out
    conn.close()


def test_ready_line_names_the_process(processes):
    sitl = h.start_sitl(processes, "asv", "--lockstep")
    assert re.search(rf"\bpid={sitl.proc.pid}\b", sitl.ready), sitl.ready


def _bad_state_dir(tmp_path) -> str:
    d = tmp_path / "state"
    d.mkdir()
    (d / "vehicle-1.json").write_text("not json")
    return str(d)


# (extra argv, what the one error line must name). Each must exit 2 with exactly that line on stderr.
STARTUP_ERRORS = [
    (["--instance", "300"], ["--instance 300", "0..250"]),
    (["--speedup", "0"], ["--speedup 0", "(0, "]),
    (["--speedup", "-2"], ["--speedup -2"]),
    (["--speedup", "nan"], ["--speedup", "finite"]),
    (["--speedup", "inf"], ["--speedup", "finite"]),
    (["--speedup", "1e300"], ["--speedup 1e+300"]),
    (["--lockstep", "--frame-ms", "15"], ["--frame-ms 15", "whole number of physics steps", "10 ms"]),
    (["--lockstep", "--frame-ms", "0"], ["--frame-ms 0"]),
    (["--lockstep", "--frame-ms", "1e12"], ["--frame-ms 1e+12"]),
    (["--physics-ms", "0"], ["--physics-ms 0"]),
    (["--tcp-port", "70000"], ["--tcp-port 70000", "0..65535"]),
    (["--tcp-port", "-5"], ["--tcp-port -5"]),
    (["--sysid", "0"], ["--sysid 0", "1..255"]),
    (["--out", "udp:127.0.0.1:70000"], ["--out", "udp:127.0.0.1:70000"]),
    (["--lifeline-fd", "99"], ["--lifeline-fd 99", "not an open file descriptor"]),
    (["--idle-exit-s", "-1"], ["--idle-exit-s -1"]),
    (["--idle-exit-s", "nan"], ["--idle-exit-s", "finite"]),
    (["--current", "nan,0"], ["--current nan,0"]),
    (["--wind", "0,0,1e9"], ["--wind 0,0,1e+09"]),
    (["--home", "91,0"], ["--home", "lat_deg", "91"]),
    (["--params", "nope"], ["'nope'", "available"]),
    (["--tlog", "/nonexistent/dir/x.tlog"], ["--tlog /nonexistent/dir/x.tlog"]),
    (["--stats", "/nonexistent/dir/s.json"], ["--stats /nonexistent/dir/s.json"]),
    (["--signing-key-file", "/nonexistent/key"], ["--signing-key-file /nonexistent/key"]),
    (["--no-such-flag"], ["--no-such-flag"]),
    (["--defaults", "/nonexistent/d.parm"], ["--defaults /nonexistent/d.parm", "no such file"]),
    (["--param-schedule", "/nonexistent/s.txt"], ["--param-schedule /nonexistent/s.txt", "no such file"]),
    ("bad-schedule", ["--param-schedule", "s.txt:2", "T_S 'later' is not a number"]),
    ("bad-state-file", ["vehicle-1.json", "--wipe"]),
    ("port-in-use", ["is in use", "--tcp-port"]),
]


def test_every_startup_problem_is_one_error_line_and_exit_2(processes, tmp_path):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    held = holder.getsockname()[1]
    started = []
    for extra, needles in STARTUP_ERRORS:
        tcp = ["--tcp-port", "0"]
        if extra == "bad-state-file":
            extra = ["--state-dir", _bad_state_dir(tmp_path)]
        elif extra == "bad-schedule":
            (tmp_path / "s.txt").write_text("1 SIM_WIND_SPD 2\nlater SIM_WIND_SPD 0\n")
            extra = ["--param-schedule", str(tmp_path / "s.txt")]
        elif extra == "port-in-use":
            extra, tcp = [], ["--tcp-port", str(held)]
            needles = [*needles, str(held)]
        state = [] if "--state-dir" in extra else ["--state-dir", ""]
        argv = ["-m", "sitl", "--vehicle", "asv", "--no-udp", *tcp, *state, *extra]
        proc = processes.python(*argv, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
        started.append((extra, needles, proc))
        if len(started) % 6 == 0:  # a few at a time on a shared machine
            started[-6][2].wait(timeout=60)
    for extra, needles, proc in started:
        out, err = proc.communicate(timeout=60)
        text_err = err.decode("utf-8", "replace")
        lines = text_err.splitlines()
        assert proc.returncode == 2, (extra, proc.returncode, out, text_err)
        assert out == b"", (extra, out)  # no ready line
        assert len(lines) == 1 and lines[0].startswith("coopsim-sitl: error: "), (extra, text_err)
        assert "Traceback" not in text_err
        for needle in needles:
            assert needle in lines[0], (extra, needle, lines[0])
    holder.close()

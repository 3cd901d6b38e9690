"""The ground station's launcher contract, with real processes and real signals (issue 11):

- SIGKILL of `groundstation run`: every SITL it started is gone within 1 s (the lifeline pipe);
- SIGINT / SIGTERM: the vehicles go to their safe mode, every result file is written for the part that
  ran with "interrupted": true, the SITLs are stopped, exit 130 / 143;
- a launch port already held by another process is an error naming the port and that process's PID, and
  the ground station never talks to it.

The SITL PIDs come from the ground station's own "SITL started (pid N)" lines; every one is killed by
PID at the end whatever happens, so a failing test leaves nothing behind.
"""

from __future__ import annotations

import json
import os
import re
import select
import signal
import time
from pathlib import Path

import pytest

from tests.integration.sitl_helpers import start_sitl
from tests.support import REPO

MISSION = REPO / "missions" / "quad2_parallel_lines.toml"
LIFELINE_BOUND_S = 1.0  # issue 11: "within 1 s"; the SITL polls its lifeline in its socket loop
EXIT_BOUND_S = 30.0  # wall: an interrupted lockstep run writes its files and stops its SITLs in a few s


def _state(pid: int) -> str | None:
    """The process's state letter from /proc, or None once it has gone (a zombie counts as gone: it has
    closed every socket and runs nothing)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None
    return None if state in ("Z", "X") else state


def _kill_leftovers(pids: list[int]) -> None:
    for pid in pids:
        if _state(pid) is not None:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _start_run(processes, tmp_path: Path, *extra: str):
    """`groundstation run` (lockstep, free ports) until its vehicles follow their paths; returns the
    process, the SITL PIDs it reported and its output so far."""
    proc = processes.python(
        "-m",
        "groundstation.cli",
        "run",
        str(MISSION),
        "--lockstep",
        "--port-base",
        "auto",
        "--no-record",
        "--out",
        str(tmp_path / "run"),
        *extra,
    )
    assert proc.stdout is not None
    text, pids = "", []
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline:
        r, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
        if not r:
            break
        chunk = os.read(proc.stdout.fileno(), 65536).decode(errors="replace")
        if not chunk:
            break
        text += chunk
        pids = [int(p) for p in re.findall(r"SITL started \(pid (\d+)[,)]", text)]
        # the first segment event: bring-up is over and the mission loop is running
        if "path following" in text:
            return proc, pids, text
    pytest.fail(f"the run did not reach path following:\n{text[-3000:]}")


def _drain(proc, timeout_s: float) -> str:
    out, _ = proc.communicate(timeout=timeout_s)
    return out.decode(errors="replace")


@pytest.mark.parametrize("per_sitl", [1, 2])  # one SITL process per vehicle, or both in one
def test_sigkill_of_the_ground_station_stops_every_sitl_within_a_second(processes, tmp_path, per_sitl):
    proc, pids, text = _start_run(processes, tmp_path, "--vehicles-per-sitl", str(per_sitl))
    try:
        assert len(pids) == 2 and len(set(pids)) == 2 // per_sitl, text
        assert all(_state(p) is not None for p in pids)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)
        t0 = time.monotonic()
        while any(_state(p) is not None for p in pids) and time.monotonic() - t0 < 5.0:
            time.sleep(0.01)
        gone_after_s = time.monotonic() - t0
        assert all(_state(p) is None for p in pids), f"SITLs still running 5 s after SIGKILL: {pids}"
        print(f"SITLs gone {gone_after_s:.3f} s after SIGKILL of the ground station")
        assert gone_after_s <= LIFELINE_BOUND_S, f"SITLs took {gone_after_s:.2f} s to go"
    finally:
        _kill_leftovers(pids)


@pytest.mark.parametrize(
    "signum, status, per_sitl", [(signal.SIGINT, 130, 1), (signal.SIGTERM, 143, 1), (signal.SIGINT, 130, 2)]
)
def test_interrupt_keeps_the_results_and_stops_the_vehicles(processes, tmp_path, signum, status, per_sitl):
    # A long run (the vehicles hold at the end of their paths), interrupted a second (wall) into path
    # following: tens of seconds of sim time in lockstep, far from its end.
    proc, pids, _text = _start_run(
        processes, tmp_path, "--duration", "3000", "--vehicles-per-sitl", str(per_sitl)
    )
    try:
        time.sleep(1.0)
        os.kill(proc.pid, signum)
        out = _drain(proc, EXIT_BOUND_S)
        assert proc.returncode == status, out[-3000:]
        assert "Traceback" not in out
        name = signal.Signals(signum).name
        assert f"interrupted by {name}" in out
        run = tmp_path / "run"
        summary = json.loads((run / "summary.json").read_text())
        assert summary["interrupted"] is True and summary["interrupted_by"] == name
        # It stopped part-way, and the files hold exactly the part that ran.
        assert 0.0 < summary["sim_time_reached_s"] < summary["duration_s"]
        rows = (run / "timeseries.csv").read_text().splitlines()
        last_t = float(rows[-1].split(",")[0])
        assert last_t == pytest.approx(summary["sim_time_reached_s"], abs=0.11)  # one frame (0.1 s)
        events = (run / "events.csv").read_text()
        assert "interrupt" in events
        # each vehicle was put in its class's safe mode (LOITER for the quadcopters) before the stop
        assert events.count("LOITER (interrupted)") == 2, events
        assert json.loads((run / "runinfo.json").read_text())["sim_time_s"] == summary["sim_time_reached_s"]
        t0 = time.monotonic()
        while any(_state(p) is not None for p in pids) and time.monotonic() - t0 < 5.0:
            time.sleep(0.02)
        assert all(_state(p) is None for p in pids), "a SITL outlived the interrupted ground station"
    finally:
        _kill_leftovers(pids)


def test_a_held_launch_port_is_an_error_naming_the_holder(processes, tmp_path):
    """A SITL someone else started on the port the mission would launch on: the ground station refuses,
    names the port and the PID, and leaves that vehicle alone (it keeps running, never armed)."""
    squatter = start_sitl(processes, "quad", "--sysid", "9")
    port = squatter.tcp_port
    proc = processes.python(
        "-m", "groundstation.cli", "run", str(MISSION), "--lockstep", "--port-base", str(port),
        "--no-record", "--quiet", "--out", str(tmp_path / "run"),
    )  # fmt: skip
    out = _drain(proc, 60.0)
    assert proc.returncode == 2, out
    assert "Traceback" not in out
    assert f"TCP port {port}" in out and f"PID {squatter.proc.pid}" in out, out
    assert squatter.proc.poll() is None
    assert "SITL started" not in out


def test_a_sitl_that_cannot_start_shows_its_own_reason(processes, tmp_path):
    """A mission whose vehicle names a parameter set the SITL does not have: the ground station's error
    carries the SITL's own error line, not just an exit code."""
    text = MISSION.read_text().replace('params = "quad-cole2018"', 'params = "no-such-set"', 1)
    assert "no-such-set" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    proc = processes.python(
        "-m", "groundstation.cli", "run", str(bad), "--lockstep", "--port-base", "auto", "--no-record",
        "--quiet", "--out", str(tmp_path / "run"),
    )  # fmt: skip
    out = _drain(proc, 60.0)
    assert proc.returncode == 2, out
    assert "Traceback" not in out
    assert "did not start" in out and "no-such-set" in out, out


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(entry.name))
    return out


SWEEP_BOUND_S = 2.0  # a worker notices its parent has gone within 0.5 s, then its SITLs' lifeline: 1 s


def test_sigkill_of_a_sweep_stops_its_workers_and_their_sitls(processes, tmp_path):
    """`groundstation sweep` SIGKILLed mid-grid: its spawned workers (which run the missions and hold
    the SITLs' lifelines) and every SITL they started are gone within 2 s."""
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'name = "orphans"\nbase = "{MISSION}"\njobs = 2\n[set]\nduration_s = 3000.0\n'
        '[grid]\n"network.seed" = [1, 2]\n'
    )
    out_dir = tmp_path / "sweep"
    proc = processes.python("-m", "groundstation.cli", "sweep", str(spec), "--out", str(out_dir))
    pids: list[int] = []
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and len(pids) < 4:
            # Each SITL's own ready line in its run's log (events.csv is written as the run ends).
            text = "".join(p.read_text(errors="replace") for p in out_dir.glob("run*/logs/sitl-*.log"))
            pids = [int(p) for p in re.findall(r"^ready .* pid=(\d+) ", text, re.MULTILINE)]
            time.sleep(0.1)
        assert len(pids) == 4, f"the sweep's two runs did not start their SITLs: {pids}"
        workers = [p for p in _children(proc.pid) if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text()]
        assert len(workers) == 2, workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)
        t0 = time.monotonic()
        while any(_state(p) is not None for p in pids + workers) and time.monotonic() - t0 < 10.0:
            time.sleep(0.02)
        gone_after_s = time.monotonic() - t0
        left = [p for p in pids + workers if _state(p) is not None]
        assert not left, f"still running 10 s after SIGKILL of the sweep: {left}"
        print(f"sweep workers and SITLs gone {gone_after_s:.3f} s after SIGKILL")
        assert gone_after_s <= SWEEP_BOUND_S
    finally:
        _kill_leftovers(pids + workers)

"""`groundstation sweep --cluster` on a Dask cluster the test starts on loopback (issue 17): a scheduler and
two workers as subprocesses (stopped by PID), a grid of 4 short lockstep runs, one worker killed while it
runs one of them; the scheduler re-runs that run on the other worker and the tables are those of the
local executor, value for value. An unreachable cluster is one line naming the address and the fix."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import psutil
import pytest

from groundstation.outputs.sweep import load_spec, run_sweep
from tests.support import REPO, free_port

DASK = Path(sys.executable).parent / "dask"


def _spec(tmp_path: Path) -> Path:
    spec = tmp_path / "grid.toml"
    spec.write_text(
        f'name = "grid4"\nbase = "{REPO}/missions/asv2_lawnmower.toml"\n'
        "[set]\nduration_s = 6.0\n"
        '[grid]\n"network.loss" = [{kind = "none"}, {kind = "bernoulli", p = 0.4}]\n'
        '"network.seed" = [1, 2]\n'
    )
    return spec


def _wait_workers(address: str, n: int, timeout_s: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout=20, set_as_default=False) as c:
        c.wait_for_workers(n, timeout=timeout_s)


def test_a_grid_on_a_local_dask_cluster_survives_a_killed_worker(tmp_path, processes):
    if not DASK.exists():
        pytest.skip("the dask command line is not installed next to this Python")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {"DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    processes.start(
        [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env
    )
    workers = [
        processes.start(
            [
                str(DASK),
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--local-directory",
                str(tmp_path / f"w{k}"),
            ],
            env=env,
        )  # fmt: skip
        for k in range(2)
    ]
    _wait_workers(address, 2)
    spec = load_spec(_spec(tmp_path))

    # Kill one worker while it runs a mission: its SITL processes are its children.
    import threading

    killed: list[int] = []
    orphans: list[psutil.Process] = []  # the killed worker's SITLs

    def killer() -> None:
        deadline = time.monotonic() + 120.0
        victim = psutil.Process(workers[0].pid)
        while time.monotonic() < deadline and not killed:
            try:
                sitls = [c for c in victim.children(recursive=True) if "sitl" in " ".join(c.cmdline())]
                if sitls:
                    time.sleep(1.0)  # well into the run
                    orphans.extend(
                        c for c in victim.children(recursive=True) if "sitl" in " ".join(c.cmdline())
                    )
                    os.kill(workers[0].pid, signal.SIGKILL)
                    killed.append(workers[0].pid)
                    return
            except psutil.Error:
                return
            time.sleep(0.05)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    cluster_rows = run_sweep(spec, tmp_path / "cluster", progress=False, cluster=address)
    th.join(timeout=5)
    assert killed, "no worker was killed mid-run: the test tested nothing"
    local_rows = run_sweep(spec, tmp_path / "local", jobs=2, progress=False)
    assert cluster_rows == local_rows
    assert (tmp_path / "cluster" / "results.csv").read_text() == (
        tmp_path / "local" / "results.csv"
    ).read_text()
    assert all("error" not in r for r in cluster_rows), cluster_rows
    # the killed worker's SITLs went with it (their lifeline pipe closed)
    assert orphans
    _gone, alive = psutil.wait_procs(orphans, timeout=10.0)
    assert not alive, [p.pid for p in alive]


def test_an_unreachable_cluster_is_one_line_naming_the_address(tmp_path, capsys, monkeypatch):
    import groundstation.outputs.cluster as cluster
    from groundstation.cli import main

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 2.0)  # 10 s in use
    address = f"tcp://127.0.0.1:{free_port()}"
    spec = _spec(tmp_path)
    status = main(["sweep", str(spec), "--cluster", address, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and address in lines[0] and "dask scheduler" in lines[0], err
    assert "Traceback" not in err

"""The sweep runner on a small grid: real lockstep runs in spawned processes, tables read back."""

from __future__ import annotations

import csv
import os

import pytest

from groundstation.outputs.sweep import SweepError, load_spec, points, run_many, run_sweep, set_dotted
from tests.support import REPO


def test_set_dotted_creates_tables_and_indexes_lists():
    data = {"vehicles": [{"id": "a"}, {"id": "b"}], "network": {}}
    set_dotted(data, "network.loss", {"kind": "bernoulli", "p": 0.2})
    set_dotted(data, "vehicles.1.nominal_speed_mps", 0.4)
    set_dotted(data, "clock.mode", "lockstep")
    assert data["network"]["loss"] == {"kind": "bernoulli", "p": 0.2}
    assert data["vehicles"][1]["nominal_speed_mps"] == 0.4
    assert data["clock"] == {"mode": "lockstep"}


def test_spec_errors_name_the_field(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('base = "nope.toml"\n[grid]\n"network.seed" = [1]\n')
    with pytest.raises(SweepError, match="does not exist"):
        load_spec(spec)
    spec.write_text(f'base = "{REPO}/missions/quad2_parallel_lines.toml"\n[grid]\n"network.seed" = 3\n')
    with pytest.raises(SweepError, match="grid.network.seed"):
        load_spec(spec)
    spec.write_text(f'base = "{REPO}/missions/quad2_parallel_lines.toml"\nspeed = 1\n[grid]\na = [1]\n')
    with pytest.raises(SweepError, match="unknown key"):
        load_spec(spec)


def test_small_grid_runs_in_parallel_and_tabulates(tmp_path):
    spec_file = tmp_path / "loss.toml"
    spec_file.write_text(
        f'name = "tiny"\nbase = "{REPO}/missions/quad2_parallel_lines.toml"\njobs = 2\n'
        "[set]\nduration_s = 15.0\n"
        '[grid]\n"network.loss" = [{kind = "none"}, {kind = "bernoulli", p = 0.5}]\n'
    )
    spec = load_spec(spec_file)
    assert len(points(spec)) == 2
    rows = run_sweep(spec, tmp_path / "out", progress=False)
    assert len(rows) == 2
    with open(tmp_path / "out" / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["network.loss"] for r in table] == ["kind=none", "kind=bernoulli p=0.5"]
    assert float(table[0]["dropped_pct"]) == 0.0
    assert 35.0 < float(table[1]["dropped_pct"]) < 65.0  # 300 states per link, Bernoulli(0.5)
    assert "| network.loss |" in (tmp_path / "out" / "results.md").read_text()


def _dies_on_die(item: tuple[str, dict, str, bool]) -> dict:
    """A runner for run_many in a spawned worker: the run named "die" kills its own worker process."""
    if item[0] == "die":
        os._exit(3)
    return {"ran": item[0], "pid": os.getpid()}


@pytest.mark.timeout(120)
def test_a_dying_worker_loses_only_its_own_run_and_never_hangs(tmp_path) -> None:
    """multiprocessing.Pool waited forever for a dead worker; run_many repeats the runs the dead worker's
    pool took down, each alone, and reports the one whose worker dies again."""
    names = ["a", "b", "die", "c", "d"]
    work = [(n, {}, str(tmp_path / n), False) for n in names]
    rows = run_many(work, jobs=2, progress=False, runner=_dies_on_die)
    assert [r.get("ran") for r in rows] == ["a", "b", None, "c", "d"]
    assert "worker process died twice" in rows[2]["error"] and "die" in rows[2]["error"]

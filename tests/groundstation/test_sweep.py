"""The sweep runner on a small grid: real lockstep runs in spawned processes, tables read back."""

from __future__ import annotations

import csv

import pytest

from groundstation.outputs.sweep import SweepError, load_spec, points, run_sweep, set_dotted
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

"""write_report: figures and report.md of a synthetic run directory (budget ~5 s, matplotlib Agg)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from groundstation.outputs.colours import PALETTE_RGB
from groundstation.outputs.report import main, read_timeseries, write_report
from tests.groundstation import synthetic_run

FIGURES = (
    "trajectories_plan.png",
    "trajectories_3d.png",
    "cross_track.png",
    "gamma.png",
    "coordination_truth.png",
    "v_corr.png",
    "speed.png",
)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    run_dir = synthetic_run.write_run(tmp_path_factory.mktemp("run"))
    return run_dir, write_report(run_dir)


def _colour_mask(img: Image.Image, rgb: tuple[int, int, int], tol: int = 12) -> np.ndarray:
    """Pixels within tol of a colour (lines are anti-aliased: their cores keep the colour)."""
    px = np.asarray(img.convert("RGB"), dtype=np.int16)
    return np.all(np.abs(px - np.array(rgb, dtype=np.int16)) <= tol, axis=2)


def test_every_figure_written_and_readable(report):
    run_dir, written = report
    assert [p.name for p in written] == [*FIGURES, "report.md"]
    for name in FIGURES:
        path = run_dir / name
        assert path.stat().st_size > 20_000, name  # a blank Agg canvas of this size is ~5 KB
        with Image.open(path) as img:
            img.verify()
        with Image.open(path) as img:
            w, h = img.size
            assert 800 <= w <= 1600 and 400 <= h <= 1200, (name, img.size)
            # both vehicles' colours (palette order: asv1 blue, quad1 orange) are drawn, except the
            # 3D figure, which shows only the quadcopter
            colours = [PALETTE_RGB[1]] if name == "trajectories_3d.png" else PALETTE_RGB[:2]
            for rgb in colours:
                assert _colour_mask(img, rgb).sum() > 150, (name, rgb)  # a visible line, not a stray pixel


def test_plan_view_is_north_up_east_right(report):
    """asv1 runs north along east = 0 m, then arcs east (to 50 m) at north 50-75 m. North up / east right puts
    its ink in the lower image rows only on the left (the line), and the arc in the upper rows reaching right.
    The legend sits outside the axes at the top right, above the lower band."""
    run_dir, _ = report
    with Image.open(run_dir / "trajectories_plan.png") as img:
        mask = _colour_mask(img, PALETTE_RGB[0])
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    low = xs[(ys > 0.6 * h) & (ys < 0.85 * h)]  # north ~0-20 m: only the line
    high = xs[ys < 0.45 * h]  # north ~45-75 m: the arc (and the legend entries)
    assert low.size > 50 and high.size > 50
    assert low.max() < 0.4 * w  # the line is on the left (east = 0 m) ...
    assert np.percentile(high, 90) > 0.5 * w  # ... and the arc reaches east, to the right


def test_report_md_table_and_figures(report):
    run_dir, _ = report
    md = (run_dir / "report.md").read_text()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert md.startswith("# Run report: synthetic-line-arc")
    assert "| metric | asv1 | quad1 |" in md
    rms = summary["vehicles"]["asv1"]["cross_track_m"]["lines"]["rms"]
    rms_q = summary["vehicles"]["quad1"]["cross_track_m"]["lines"]["rms"]
    assert f"| cross_track_m.lines.rms | {rms:.4g} | {rms_q:.4g} |" in md
    assert "| messages_dropped | 12 | 0 |" in md
    assert "| lost | no | yes |" in md
    assert "| segment_done_s | 30, 60 | 30, 60 |" in md
    assert "- seed: 7" in md
    for name in FIGURES:
        assert f"]({name})" in md
    assert "| 45.00 | quad1 | lost | no heartbeat for 1.5 s, then back |" in md


def test_main_and_clear_errors(tmp_path, capsys):
    run_dir = synthetic_run.write_run(tmp_path / "run")
    assert main([str(run_dir)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == str(run_dir / "report.md")

    assert main([str(tmp_path / "nope")]) == 2
    assert "not a directory" in capsys.readouterr().err

    csv_path = run_dir / "timeseries.csv"
    lines = csv_path.read_text().splitlines()
    csv_path.write_text("\n".join([lines[0].replace("gamma", "gama"), *lines[1:]]) + "\n")
    with pytest.raises(ValueError, match="does not match the run-output contract"):
        read_timeseries(csv_path)
    cells = lines[1].split(",")
    cells[10] = "oops"
    csv_path.write_text("\n".join([lines[0], ",".join(cells)]) + "\n")
    with pytest.raises(ValueError, match=r"timeseries.csv:2: field gamma: 'oops' is not a number"):
        read_timeseries(csv_path)


def test_gaps_in_samples_break_the_lines():
    """A vehicle that stops reporting for 2 s (20 periods at 10 Hz) gets a NaN there and nowhere else."""
    from groundstation.outputs.report import _gapped

    t = [k / 10 for k in range(10)] + [3.0 + k / 10 for k in range(10)]
    y = [float(k) for k in range(20)]
    tg, yg = _gapped(t, y)
    nans = [k for k, v in enumerate(yg) if v != v]
    assert nans == [10] and len(yg) == 21
    assert tg[9] == pytest.approx(0.9) and tg[11] == pytest.approx(3.0)
    assert _gapped(t[:10], y[:10]) == (t[:10], y[:10])  # evenly sampled: unchanged

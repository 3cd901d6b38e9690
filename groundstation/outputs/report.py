"""Report figures and results table of one run, read back from its output directory (the files of
:mod:`groundstation.outputs.contract`).

Figures follow the report's conventions for plan views: north up, east to the right, equal aspect;
planned paths dashed, one colour per vehicle (:mod:`groundstation.outputs.colours`, shared with the Rerun
recorder). matplotlib is imported only inside :func:`write_report`, so reading a run back stays cheap.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.outputs.colours import natural_key, vehicle_colours
from groundstation.outputs.contract import (
    EVENTS_CSV,
    EVENTS_FIELDS,
    PATHS_JSON,
    SUMMARY_JSON,
    TIMESERIES_CSV,
    TIMESERIES_FIELDS,
)
from groundstation.profiles import VEHICLE_CLASSES, nouns, vehicle_profile

MAX_EVENTS_MD = 200  # report.md lists at most this many events; events.csv has them all

_NUMERIC_FIELDS = tuple(f for f in TIMESERIES_FIELDS if f not in ("vehicle", "vclass"))


def parse_float(text: str, where: str) -> float:
    """A CSV cell as float; an empty cell is NaN (e.g. eps with no neighbour heard)."""
    if text is None or text.strip() == "" or text.strip().lower() == "nan":
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise ValueError(
            f"{where}: {text!r} is not a number; write a decimal number or leave it empty"
        ) from None


@dataclass
class VehicleSeries:
    """All timeseries.csv columns of one vehicle, in file order (floats; NaN for empty cells)."""

    vehicle: str
    vclass: str
    columns: dict[str, list[float]] = field(default_factory=lambda: {f: [] for f in _NUMERIC_FIELDS})

    def __getitem__(self, name: str) -> list[float]:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t_s"])


def read_timeseries(path: Path) -> dict[str, VehicleSeries]:
    """timeseries.csv -> {vehicle id: VehicleSeries}; errors name the file, line and field."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; the run loop writes timeseries.csv into the run directory")
    out: dict[str, VehicleSeries] = {}
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != TIMESERIES_FIELDS:
            raise ValueError(
                f"{path}: header {header!r} does not match the run-output contract; expected "
                f"{','.join(TIMESERIES_FIELDS)}"
            )
        index = {name: k for k, name in enumerate(TIMESERIES_FIELDS)}
        for line_no, cells in enumerate(reader, start=2):
            if not cells:
                continue
            if len(cells) != len(TIMESERIES_FIELDS):
                raise ValueError(
                    f"{path}:{line_no}: {len(cells)} fields, expected {len(TIMESERIES_FIELDS)} "
                    f"({','.join(TIMESERIES_FIELDS)})"
                )
            vid = cells[index["vehicle"]]
            vclass = cells[index["vclass"]]
            if vclass not in VEHICLE_CLASSES:
                raise ValueError(
                    f"{path}:{line_no}: vclass={vclass!r}; use one of {', '.join(VEHICLE_CLASSES)}"
                )
            series = out.get(vid)
            if series is None:
                series = out[vid] = VehicleSeries(vid, vclass)
            for name in _NUMERIC_FIELDS:
                series.columns[name].append(
                    parse_float(cells[index[name]], f"{path}:{line_no}: field {name}")
                )
    return out


def read_paths(path: Path) -> dict[str, list[tuple[float, float, float]]]:
    """paths.json -> {vehicle id: [(north_m, east_m, down_m), ...]}."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; the run loop writes paths.json (planned path per vehicle)")
    raw = json.loads(path.read_text())
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected an object {{vehicle id: [[north, east, down], ...]}}")
    out: dict[str, list[tuple[float, float, float]]] = {}
    for vid, points in raw.items():
        try:
            out[vid] = [(float(p[0]), float(p[1]), float(p[2])) for p in points]
        except (TypeError, IndexError, ValueError):
            raise ValueError(
                f"{path}: vehicle {vid!r}: each point must be [north_m, east_m, down_m]"
            ) from None
    return out


def read_events(path: Path) -> list[tuple[float, str, str, str]]:
    """events.csv -> [(t_s, vehicle or '', kind, text)]; a missing file means no events."""
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [f for f in EVENTS_FIELDS if f not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(
                f"{path}: missing column(s) {missing}; expected header {','.join(EVENTS_FIELDS)}"
            )
        return [
            (parse_float(r["t_s"], f"{path}:{k}: field t_s"), r["vehicle"] or "", r["kind"], r["text"])
            for k, r in enumerate(reader, start=2)
        ]


def read_summary(path: Path) -> dict[str, Any]:
    """summary.json; only ``mission`` and ``vehicles`` (id -> metrics dict) are relied on."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; the run loop writes summary.json at the end of a run")
    summary = json.loads(path.read_text())
    if not isinstance(summary, dict) or not isinstance(summary.get("vehicles"), dict):
        raise ValueError(
            f"{path}: expected an object with 'mission' and 'vehicles' ({{id: {{metric: value}}}})"
        )
    return summary


# ----------------------------------------------------------------------------------------------- table


def _flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(_flatten(value, name + "."))
        elif isinstance(value, dict):
            flat[name] = None
        else:
            flat[name] = value
    return flat


def format_value(value: Any) -> str:
    """A metric as table text: numbers to 4 significant digits, lists comma-joined."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    if isinstance(value, list | tuple):
        return ", ".join(format_value(v) for v in value) if value else "–"
    return str(value).replace("|", "\\|").replace("\n", " ")


def results_table(vehicles: dict[str, dict[str, Any]]) -> str:
    """Markdown table, one row per metric and one column per vehicle (metrics in first-seen order)."""
    ids = sorted(vehicles, key=natural_key)
    flat = {vid: _flatten(vehicles[vid]) if isinstance(vehicles[vid], dict) else {} for vid in ids}
    names: list[str] = []
    for vid in ids:
        names.extend(n for n in flat[vid] if n not in names)
    lines = ["| metric | " + " | ".join(ids) + " |", "|---|" + "---:|" * len(ids)]
    for name in names:
        cells = [format_value(flat[vid].get(name)) for vid in ids]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------- figures


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _gapped(t: list[float], *columns: list[float]) -> tuple[list[float], ...]:
    """Columns with a NaN inserted wherever samples stop for > 5 periods (a lost vehicle), so no line is drawn
    across the gap."""
    if len(t) < 3:
        return (t, *columns)
    steps = sorted(b - a for a, b in zip(t, t[1:], strict=False))
    limit = 5.0 * max(steps[len(steps) // 2], 1e-9)
    out: list[list[float]] = [[] for _ in range(1 + len(columns))]
    for k, tk in enumerate(t):
        if k and tk - t[k - 1] > limit:
            for col in out:
                col.append(math.nan)
        out[0].append(tk)
        for col, src in zip(out[1:], columns, strict=True):
            col.append(src[k])
    return tuple(out)


def _segment_changes(series: VehicleSeries) -> list[tuple[float, int]]:
    """(t_s, new segment) at each change of the segment index."""
    changes = []
    seg = series["segment"]
    t = series["t_s"]
    for k in range(1, len(seg)):
        if seg[k] != seg[k - 1] and not math.isnan(seg[k]):
            changes.append((t[k], int(seg[k])))
    return changes


def _line_width(rank: int, count: int) -> float:
    """Earlier vehicles drawn wider, so coinciding lines (vehicles in perfect coordination) stay visible."""
    return 1.2 + 1.4 * (count - 1 - rank) / max(1, count - 1) if count > 1 else 1.4


def _legend(ax) -> None:
    """Legend outside the axes, upper right, so it never hides a curve."""
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.85, borderaxespad=0.0
        )


def write_report(run_dir: Path) -> list[Path]:
    """Write the PNG figures and ``report.md`` into ``run_dir``; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir}: not a directory; pass the run output directory (DIR of the run)")
    series = read_timeseries(run_dir / TIMESERIES_CSV)
    paths = read_paths(run_dir / PATHS_JSON)
    summary = read_summary(run_dir / SUMMARY_JSON)
    events = read_events(run_dir / EVENTS_CSV)
    mission = str(summary.get("mission", run_dir.name))
    ids = sorted(set(series) | set(paths), key=natural_key)
    colour = {vid: _hex(rgb) for vid, rgb in vehicle_colours(ids).items()}
    ts_ids = [vid for vid in ids if vid in series]
    flying = [vid for vid in ts_ids if vehicle_profile(series[vid].vclass).flies]
    width = {vid: _line_width(k, len(ts_ids)) for k, vid in enumerate(ts_ids)}
    figures: list[tuple[str, str, Any]] = []  # (file name, caption, figure)

    # Plan view: north up, east right (report: X right, Y up with X = east here), equal aspect.
    fig, ax = plt.subplots(figsize=(10, 7), dpi=110)
    for vid in ids:
        if vid in paths and paths[vid]:
            ax.plot(
                [p[1] for p in paths[vid]],
                [p[0] for p in paths[vid]],
                "--",
                color=colour[vid],
                lw=1.2,
                alpha=0.8,
                label=f"{vid} planned",
            )
        if vid in series and len(series[vid]):
            s = series[vid]
            _, east, north = _gapped(s["t_s"], s["east_m"], s["north_m"])
            ax.plot(east, north, "-", color=colour[vid], lw=1.6, label=f"{vid} ({s.vclass})")
            ax.plot(s["east_m"][0], s["north_m"][0], "o", color=colour[vid], ms=6)
            ax.plot(s["east_m"][-1], s["north_m"][-1], "s", color=colour[vid], ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_title(f"{mission}: trajectories, plan view (o start, \u25a0 end)")
    ax.grid(True, alpha=0.3)
    _legend(ax)
    fig.tight_layout()
    figures.append(("trajectories_plan.png", "Trajectories in plan view (planned paths dashed)", fig))

    if flying:
        kinds = nouns(series[vid].vclass for vid in flying)
        fig = plt.figure(figsize=(8, 7), dpi=110)
        ax3 = fig.add_subplot(projection="3d")
        for vid in flying:
            s = series[vid]
            if vid in paths and paths[vid]:
                ax3.plot(
                    [p[1] for p in paths[vid]],
                    [p[0] for p in paths[vid]],
                    [-p[2] for p in paths[vid]],
                    "--",
                    color=colour[vid],
                    lw=1.2,
                    alpha=0.8,
                    label=f"{vid} planned",
                )
            _, east, north, down = _gapped(s["t_s"], s["east_m"], s["north_m"], s["down_m"])
            ax3.plot(
                east,
                north,
                [-d for d in down],
                "-",
                color=colour[vid],
                lw=1.6,
                label=vid,
            )
        ax3.set_xlabel("East [m]", labelpad=12)
        ax3.set_ylabel("North [m]", labelpad=12)
        ax3.set_zlabel("Altitude [m]")
        # Altitude from the surface up, so a level flight does not look like a wild climb at mm scale.
        alts = [-d for vid in flying for d in series[vid]["down_m"] if not math.isnan(d)]
        if alts:
            ax3.set_zlim(min(0.0, min(alts)), max(1.0, max(alts)) * 1.15)
        # Box edges in proportion to the data (true shape), but none shorter than 40 % (horizontal) or 30 %
        # (vertical) of the longest, so a long thin lane pattern keeps readable ticks; the plan view is exact.
        x_lo, x_hi = ax3.get_xlim()
        y_lo, y_hi = ax3.get_ylim()
        z_lo, z_hi = ax3.get_zlim()
        span = max(x_hi - x_lo, y_hi - y_lo)
        ax3.set_box_aspect(
            (max(x_hi - x_lo, 0.4 * span), max(y_hi - y_lo, 0.4 * span), max(z_hi - z_lo, 0.3 * span)),
            zoom=0.95,
        )
        ax3.set_title(f"{mission}: {kinds} trajectories in 3D")
        fig.legend(loc="lower right", bbox_to_anchor=(0.98, 0.04), fontsize=8, framealpha=0.85)
        caption = f"{kinds[:1].upper()}{kinds[1:]} trajectories in 3D (altitude up)"
        figures.append(("trajectories_3d.png", caption, fig))

    def time_plot(name: str, caption: str, column: str, ylabel: str, title: str, seg_lines: bool) -> None:
        fig, ax = plt.subplots(figsize=(10, 4.5), dpi=110)
        for vid in ts_ids:
            s = series[vid]
            ax.plot(*_gapped(s["t_s"], s[column]), color=colour[vid], lw=width[vid], label=vid)
            if seg_lines:
                for t_change, _ in _segment_changes(s):
                    ax.axvline(t_change, color=colour[vid], lw=0.7, ls=":", alpha=0.7)
        ax.set_xlabel("Time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        _legend(ax)
        fig.tight_layout()
        figures.append((name, caption, fig))

    time_plot(
        "cross_track.png",
        "Cross-track error vs time (dotted: segment changes)",
        "cross_track_m",
        "Cross-track error [m]",
        f"{mission}: cross-track error (dotted lines: segment changes)",
        True,
    )

    fig, (ax_g, ax_s) = plt.subplots(
        2, 1, figsize=(10, 6.5), dpi=110, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]}
    )
    for vid in ts_ids:
        s = series[vid]
        t, gamma, segment = _gapped(s["t_s"], s["gamma"], s["segment"])
        ax_g.plot(t, gamma, color=colour[vid], lw=width[vid], label=vid)
        ax_s.step(t, segment, where="post", color=colour[vid], lw=width[vid], label=vid)
    ax_g.set_ylabel("Coordination state \u03b3 [-]")
    ax_g.set_title(f"{mission}: coordination state per segment")
    ax_g.grid(True, alpha=0.3)
    _legend(ax_g)
    ax_s.set_ylabel("Segment")
    ax_s.set_xlabel("Time [s]")
    ax_s.yaxis.get_major_locator().set_params(integer=True)
    ax_s.grid(True, alpha=0.3)
    fig.tight_layout()
    figures.append(("gamma.png", "Coordination state gamma and path segment vs time", fig))

    if ts_ids:
        # Issue 10: the coordination error each agent believed beside the true one, and the true spread.
        fig, (ax_e, ax_sp) = plt.subplots(2, 1, figsize=(10, 6.5), dpi=110, sharex=True)
        for vid in ts_ids:
            s = series[vid]
            t, belief, truth = _gapped(s["t_s"], s["eps_belief_s"], s["eps_true_s"])
            ax_e.plot(t, belief, ":", color=colour[vid], lw=1.0, label=f"{vid} belief")
            ax_e.plot(t, truth, "-", color=colour[vid], lw=width[vid], label=f"{vid} truth")
        s0 = series[ts_ids[0]]
        ax_sp.plot(*_gapped(s0["t_s"], s0["spread_true_s"]), color="0.2", lw=1.3)
        ax_e.set_ylabel("eps [s]")
        ax_e.set_title(f"{mission}: coordination error, belief (dotted) vs truth, and the true spread")
        ax_sp.set_ylabel("true spread [s]")
        ax_sp.set_xlabel("Time [s]")
        for ax in (ax_e, ax_sp):
            ax.grid(True, alpha=0.3)
        _legend(ax_e)
        fig.tight_layout()
        figures.append(("coordination_truth.png", "Coordination error, belief vs truth; true spread", fig))

    time_plot(
        "v_corr.png",
        "Correction speed v_corr vs time",
        "v_corr_mps",
        "v_corr [m/s]",
        f"{mission}: coordination correction speed v_corr",
        False,
    )

    rows = max(1, len(ts_ids))
    fig, axes = plt.subplots(rows, 1, figsize=(10, 1.2 + 2.0 * rows), dpi=110, sharex=True, squeeze=False)
    for ax, vid in zip(axes[:, 0], ts_ids, strict=False):
        s = series[vid]
        t, ref, meas = _gapped(s["t_s"], s["speed_ref_mps"], s["speed_mps"])
        ax.plot(t, ref, "--", color="0.25", lw=1.1, label="reference")
        ax.plot(t, meas, "-", color=colour[vid], lw=1.3, label="measured")
        ax.set_ylabel(f"{vid}\nspeed [m/s]")
        ax.grid(True, alpha=0.3)
        _legend(ax)
    axes[0, 0].set_title(f"{mission}: speed reference vs measured speed")
    axes[-1, 0].set_xlabel("Time [s]")
    fig.tight_layout()
    figures.append(("speed.png", "Speed reference (dashed) vs measured speed", fig))

    written: list[Path] = []
    for name, _, fig in figures:
        out = run_dir / name
        fig.savefig(out)
        plt.close(fig)
        written.append(out)

    md = [f"# Run report: {mission}", "", f"Run directory: `{run_dir}`", ""]
    md += ["## Results", "", results_table(summary["vehicles"]), ""]
    extra = {k: v for k, v in summary.items() if k not in ("mission", "vehicles")}
    tables = {
        k: v
        for k, v in extra.items()
        if isinstance(v, dict) and v and all(isinstance(x, dict) for x in v.values())
    }
    scalars = _flatten({k: v for k, v in extra.items() if k not in tables})
    if scalars:
        md += ["Run-level figures:", ""]
        md += [f"- {k}: {format_value(v)}" for k, v in scalars.items()]
        md.append("")
    for name, rows in tables.items():
        # e.g. links: {"asv1->asv2": {"sent": ..., "dropped": ...}}: one row per entry
        cols: list[str] = []
        for row in rows.values():
            cols.extend(c for c in _flatten(row) if c not in cols)
        md += [f"{name}:", "", f"| {name} | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
        for key, row in rows.items():
            flat = _flatten(row)
            md.append(f"| {key} | " + " | ".join(format_value(flat.get(c)) for c in cols) + " |")
        md.append("")
    md += ["## Figures", ""]
    for name, caption, _ in figures:
        md += [f"### {caption}", "", f"![{caption}]({name})", ""]
    md += ["## Events", ""]
    if events:
        md += ["| t [s] | vehicle | kind | text |", "|---:|---|---|---|"]
        md += [f"| {t:.2f} | {v or '–'} | {k} | {format_value(x)} |" for t, v, k, x in events[:MAX_EVENTS_MD]]
        if len(events) > MAX_EVENTS_MD:
            md += ["", f"... and {len(events) - MAX_EVENTS_MD} more in {EVENTS_CSV}."]
    else:
        md.append("No events.")
    report = run_dir / "report.md"
    report.write_text("\n".join(md) + "\n")
    written.append(report)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``groundstation report DIR``: write the figures and report.md of a finished run."""
    parser = argparse.ArgumentParser(prog="groundstation report", description=main.__doc__)
    parser.add_argument(
        "run_dir", type=Path, metavar="DIR", help="run output directory (timeseries.csv, ...)"
    )
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        written = write_report(args.run_dir)
    except UnicodeDecodeError:
        print(
            f"groundstation report: error: {args.run_dir}: a results file is not text (timeseries.csv, "
            "events.csv or summary.json); run the mission again to rewrite them",
            file=sys.stderr,
        )
        return 2
    except (FileNotFoundError, ValueError) as exc:
        print(f"groundstation report: error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Every bad input is one clear line and exit status 2, never a traceback (issue 11, Deliver 3).

The corpus (tests/groundstation/bad_inputs.py) runs in-process through ``groundstation.cli.main``, the
console script's own entry point, with the SITL launcher replaced by a tripwire: every case must be
refused before anything starts (a launch would be an internal error, status 1, and fail the case). A
sample also runs as a real ``python -m groundstation.cli`` process, so what reaches a user's terminal is
checked end to end.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from groundstation import cli
from groundstation.vehicles import fleet
from tests.groundstation.bad_inputs import CASES, REPO, BadInput


def _materialise(case: BadInput, tmp_path) -> list[str]:
    work = tmp_path / "work"
    work.mkdir()
    mission = work / "mission.toml"
    if case.mission is not None:
        mission.write_bytes(case.mission if isinstance(case.mission, bytes) else case.mission.encode())
    spec = work / "spec.toml"
    if case.spec is not None:
        spec.write_bytes(case.spec if isinstance(case.spec, bytes) else case.spec.encode())
    a_file = work / "a-file.txt"
    a_file.write_text("not a directory\n")
    target = tmp_path / "dir"
    target.mkdir()
    for name, content in case.files.items():
        (target / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    fill = {"{mission}": str(mission), "{spec}": str(spec), "{dir}": str(target), "{file}": str(a_file)}
    out = []
    for arg in case.argv:
        for key, value in fill.items():
            arg = arg.replace(key, value)
        out.append(arg)
    return out


def test_the_corpus_is_large_enough():
    assert len(CASES) >= 60  # issue 11: at least 60 bad inputs
    assert len({c.name for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_clear_error(case, tmp_path, capsys, monkeypatch):
    def tripwire(*_args, **_kwargs):
        raise AssertionError("a SITL was launched for an input that should have been refused")

    monkeypatch.setattr(fleet.Fleet, "launch", tripwire)
    argv = _materialise(case, tmp_path)
    try:
        status = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    captured = capsys.readouterr()
    err = captured.err
    assert status == case.status, f"status {status}; stderr:\n{err}\nstdout:\n{captured.out[-2000:]}"
    assert "Traceback" not in err + captured.out
    for fragment in case.expect:
        assert fragment in err, f"{fragment!r} not in the error:\n{err}"
    # one problem, one error line (argparse adds its usage lines before it)
    errors = [line for line in err.splitlines() if line.startswith("error: ") or ": error: " in line]
    assert len(errors) == 1, err


SAMPLE = ["speed absurd", "binary file", "--port-base abc", "--duration nan", "sweep vehicle index beyond"]


@pytest.mark.parametrize("name", SAMPLE)
def test_bad_input_through_the_real_command(name, tmp_path):
    case = next(c for c in CASES if c.name == name)
    argv = _materialise(case, tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *argv],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    for fragment in case.expect:
        assert fragment in proc.stderr


def test_an_unexpected_error_is_one_line_and_a_file(tmp_path, capsys, monkeypatch):
    """The last line of defence: a bug inside a command is one line naming a file with the traceback."""

    def broken(_args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli, "run_from_args", broken)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    status = cli.main(["run", "whatever.toml"])
    err = capsys.readouterr().err
    assert status == 1
    assert "Traceback" not in err and "internal error: ZeroDivisionError: a bug" in err
    reports = list(tmp_path.glob("groundstation-error-*.txt"))
    assert len(reports) == 1 and "Traceback" in reports[0].read_text()

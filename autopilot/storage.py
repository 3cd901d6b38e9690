"""A vehicle's persistent storage: what ArduPilot SITL keeps in its ``eeprom.bin``.

One small JSON file per vehicle instance holds named sections (the signing timestamp, the mission,
fence and rally points, saved parameters ...), so a restarted SITL comes back with what it had, as a
real autopilot does after a power cycle. Each section belongs to one module of the firmware; the
store knows nothing of their contents beyond "strict JSON".

Writes are atomic (a temporary file in the same directory, then ``os.replace``), so a SITL killed in
the middle of a write leaves the previous state, never half a file. A file that cannot be read as
this store's format is an error naming the file and the fix (``--wipe``), never silently dropped.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

FORMAT = "coopsim-vehicle-state"
VERSION = 1


class StorageError(RuntimeError):
    """The state file cannot be read or written; the message names the file and the fix."""


def default_state_dir() -> Path:
    """Where a SITL keeps its state when not told otherwise: ``$XDG_STATE_HOME/coopsim`` (or
    ``~/.local/state/coopsim``), not the current directory, so running from a checkout leaves no
    files in it (ArduPilot SITL writes ``eeprom.bin`` into the current directory; see docs/sitl.md)."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "coopsim"


def state_file(state_dir: Path, sysid: int) -> Path:
    return Path(state_dir) / f"vehicle-{sysid}.json"


def _check_json(value: Any, where: str) -> None:
    """Strict JSON only: finite numbers, string keys, no NaN/Infinity tokens in the file."""
    if isinstance(value, float) and not math.isfinite(value):
        raise StorageError(f"state section {where}: {value!r} is not a finite number")
    if isinstance(value, Mapping):
        for k, v in value.items():
            if not isinstance(k, str):
                raise StorageError(f"state section {where}: key {k!r} is not a string")
            _check_json(v, f"{where}.{k}")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_json(v, f"{where}[{i}]")
    elif not (value is None or isinstance(value, bool | int | float | str)):
        raise StorageError(f"state section {where}: {type(value).__name__} is not JSON")


class VehicleStore:
    """Named JSON sections kept in one file (``path``), or in memory only when ``path`` is None."""

    def __init__(self, path: Path | None, *, wipe: bool = False) -> None:
        self.path = None if path is None else Path(path)
        self._sections: dict[str, Any] = {}
        if self.path is None:
            return
        if wipe:
            self.wipe()
            return
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return
        except OSError as exc:
            raise StorageError(f"cannot read the vehicle state file {self.path}: {exc.strerror}") from None
        try:
            data = json.loads(text)
        except ValueError:
            data = None
        known = isinstance(data, dict) and data.get("format") == FORMAT
        if not (known and isinstance(data.get("sections"), dict)):
            raise StorageError(
                f"{self.path} is not a coopsim vehicle state file; start with --wipe to replace it, "
                "or give another --state-dir"
            )
        if data.get("version") != VERSION:
            raise StorageError(
                f"{self.path} has state version {data.get('version')!r}, this SITL reads {VERSION}; "
                "start with --wipe to replace it"
            )
        self._sections = data["sections"]

    def get(self, section: str, default: Any = None) -> Any:
        return self._sections.get(section, default)

    def put(self, section: str, value: Any) -> None:
        """Set ``section`` and write the file at once (atomically)."""
        _check_json(value, section)
        self._sections[section] = value
        self._write()

    def wipe(self) -> None:
        """Forget everything (ArduPilot SITL's ``--wipe``); the file is removed."""
        self._sections = {}
        if self.path is not None:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise StorageError(
                    f"cannot remove the vehicle state file {self.path}: {exc.strerror}"
                ) from None

    def _write(self) -> None:
        if self.path is None:
            return
        body = json.dumps(
            {"format": FORMAT, "version": VERSION, "sections": self._sections},
            allow_nan=False,
            indent=1,
            sort_keys=True,
        )
        tmp: str | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=self.path.name, suffix=".tmp", dir=self.path.parent)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(body)
            os.replace(tmp, self.path)
            tmp = None
        except OSError as exc:
            raise StorageError(f"cannot write the vehicle state file {self.path}: {exc.strerror}") from None
        finally:
            if tmp is not None:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass

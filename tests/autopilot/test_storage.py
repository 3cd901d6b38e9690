"""The vehicle's persistent store (ArduPilot SITL's eeprom.bin): round trip, atomicity, bad files."""

from __future__ import annotations

import json
import math

import pytest

from autopilot.storage import StorageError, VehicleStore, state_file


def test_sections_survive_a_restart(tmp_path):
    path = state_file(tmp_path, 3)
    store = VehicleStore(path)
    store.put("signing", {"timestamp": 123456789})
    store.put("mission", {"items": [[16, 0.5, 1.0]], "count": 1})
    again = VehicleStore(path)
    assert again.get("signing") == {"timestamp": 123456789}
    assert again.get("mission") == {"items": [[16, 0.5, 1.0]], "count": 1}
    assert again.get("fence", "absent") == "absent"
    # Strict JSON on disk: a reader other than Python must be able to parse it.
    assert "NaN" not in path.read_text() and json.loads(path.read_text())["format"] == "coopsim-vehicle-state"


def test_wipe_forgets_everything(tmp_path):
    path = state_file(tmp_path, 1)
    VehicleStore(path).put("mission", {"count": 4})
    assert VehicleStore(path, wipe=True).get("mission") is None
    assert not path.exists()
    assert VehicleStore(path).get("mission") is None


@pytest.mark.parametrize("bad", [math.nan, math.inf, {1: "x"}, object()])
def test_non_json_values_are_refused_and_nothing_is_written(tmp_path, bad):
    path = state_file(tmp_path, 1)
    store = VehicleStore(path)
    store.put("ok", 1)
    with pytest.raises(StorageError, match="bad"):
        store.put("bad", {"v": bad})
    assert VehicleStore(path).get("bad") is None and VehicleStore(path).get("ok") == 1
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left behind


@pytest.mark.parametrize("text", ["", "{", "[]", '{"format": "other"}',
                                  '{"format": "coopsim-vehicle-state", "version": 99, "sections": {}}'])
def test_a_foreign_or_broken_file_is_an_error_naming_the_fix(tmp_path, text):
    path = state_file(tmp_path, 1)
    path.write_text(text)
    with pytest.raises(StorageError, match="--wipe") as info:
        VehicleStore(path)
    assert str(path) in str(info.value)
    assert VehicleStore(path, wipe=True).get("x") is None


def test_in_memory_store_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = VehicleStore(None)
    store.put("mission", {"count": 2})
    assert store.get("mission") == {"count": 2} and list(tmp_path.iterdir()) == []

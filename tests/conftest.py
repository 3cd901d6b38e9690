"""Fixtures shared by the whole suite (the helpers themselves live in ``tests/support.py``)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support import REPO, Processes, free_port, free_port_block  # noqa: F401 - re-exported


@pytest.fixture
def processes() -> Iterator[Processes]:
    procs = Processes()
    try:
        yield procs
    finally:
        procs.stop_all()

"""Fixtures of the fuzz tests: one bounded wrenchid worker process per session."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path[:0] = [str(Path(__file__).parent), str(Path(__file__).parents[1] / "logs")]

from harness import Worker  # noqa: E402


@pytest.fixture(scope="session")
def worker() -> Iterator[Worker]:
    """A wrenchid process limited to 1.5 GB of address space, for many runs."""
    w = Worker()
    yield w
    w.close()

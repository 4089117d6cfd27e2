"""Fixtures of the simulator tests: the command line run in this process."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pytest

from wrenchid.cli import main


@dataclass
class Run:
    """What one in-process ``wrenchid`` command returned and printed."""

    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def run(capsys: pytest.CaptureFixture[str]) -> Callable[..., Run]:
    """``run(*args)``: ``wrenchid ARGS`` in this process (``wrenchid.cli.main``), its exit
    status and what it printed."""

    def go(*args: str) -> Run:
        capsys.readouterr()
        code = main(list(args))
        out = capsys.readouterr()
        return Run(code, out.out, out.err)

    return go

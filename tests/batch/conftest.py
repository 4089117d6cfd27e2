"""Fixtures of the batch tests, shared by the whole session: the simulated fleet, its batch on
the local pool (through the command line, in-process), and a Dask cluster of separate
processes."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path

import pytest
from batchutil import Cluster, CommandRun, Fleet, cluster, fleet_args, make_fleet

from wrenchid.cli import main


@pytest.fixture(scope="session")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Fleet:
    return make_fleet(tmp_path_factory.mktemp("fleet"))


@pytest.fixture(scope="session")
def pool_run(fleet: Fleet, tmp_path_factory: pytest.TempPathFactory) -> CommandRun:
    """The fleet batch on the local pool, run once through the command line (in-process)."""
    out = tmp_path_factory.mktemp("pool") / "batch"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["batch", *fleet_args(fleet), "--vehicle", str(fleet.mapping), "-o",
                     str(out), "--jobs", "2"])
    return CommandRun(out, code, stdout.getvalue(), stderr.getvalue())


@pytest.fixture(scope="session")
def pool_dir(pool_run: CommandRun) -> Path:
    assert pool_run.code == 0, pool_run.stderr
    return pool_run.out


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """``dask scheduler`` and two ``dask worker`` processes on loopback, stopped at the end of
    the session (or when the test process dies)."""
    pytest.importorskip("distributed")
    with cluster(tmp_path_factory.mktemp("cluster")) as c:
        yield c

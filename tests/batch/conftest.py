"""Fixtures of the batch tests, shared by the whole session: the simulated fleet, its batch on
the local pool (through the command line, in-process), and a Dask cluster of separate
processes.

Under pytest-xdist the session fixtures are built once per xdist worker that needs them: the
tests that use the fleet form one group (``--dist loadgroup`` in pyproject.toml), so that the
fleet is simulated, batched on the pool and given a cluster once, not once per core."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path

import pytest
from batchutil import Cluster, CommandRun, Fleet, cluster, fleet_args, make_fleet

from wrenchid.cli import main

HERE = Path(__file__).resolve().parent
FLEET_GROUP = pytest.mark.xdist_group("batch-fleet")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests of this folder that use the fleet run on one xdist worker."""
    for item in items:
        if HERE in item.path.parents and "fleet" in getattr(item, "fixturenames", ()):
            item.add_marker(FLEET_GROUP)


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

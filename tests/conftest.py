"""Shared fixtures: the real data folder, a seeded generator, the bundled vehicles, fast
flights under drag, and the command line run in-process."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import drag_flights as simulate_drag_flights
from cliutil import CliResult, run_cli

from wrenchid.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
VEHICLES = ROOT / "datasets" / "vehicles"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if SHARED_DATA.is_dir():
        return
    skip = pytest.mark.skip(reason=f"real data folder {SHARED_DATA} is absent")
    for item in items:
        if "shared_data" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data`` (tests using it carry the ``shared_data`` marker)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded random generator."""
    return np.random.default_rng(20171214)


@pytest.fixture
def hummingbird_path() -> Path:
    """The bundled Hummingbird vehicle file (Table III)."""
    return VEHICLES / "hummingbird.yaml"


@pytest.fixture
def hexacopter_path() -> Path:
    """The bundled coaxial hexacopter vehicle file (Table IV)."""
    return VEHICLES / "coaxial_hexacopter.yaml"


@pytest.fixture(autouse=True)
def _close_figures() -> Iterator[None]:
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        import matplotlib.pyplot as plt

        plt.close("all")


@pytest.fixture(scope="session")
def drag_flights() -> dict[str, object]:
    """Fast flights under body and rotor drag, and a hover (tests/_wrench_truth.drag_flights),
    integrated once for the drag and calibration tests."""
    return dict(simulate_drag_flights(load_vehicle(VEHICLES / "hummingbird.yaml")))


@pytest.fixture
def cli() -> Callable[..., CliResult]:
    """:func:`run_cli`: ``cli("replay", log, "-o", out)`` runs the command line in-process."""
    return run_cli

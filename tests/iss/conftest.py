"""Shared inputs of the ISS tests: the bundled gains files and the Appendix gains."""

from __future__ import annotations

from pathlib import Path

import pytest

from wrenchid.iss import Gains, IssResult, check_iss, load_gains

ROOT = Path(__file__).resolve().parents[2]
APPENDIX = ROOT / "datasets" / "gains" / "appendix.yaml"
"""The paper's Appendix gains, with its hand-picked c1 = 0.1, c2 = 0.01."""
HUMMINGBIRD_GAINS = ROOT / "datasets" / "gains" / "hummingbird_impedance.yaml"
"""A position-holding controller for the bundled Hummingbird (mass etc. from its vehicle)."""


@pytest.fixture(scope="session")
def appendix() -> Gains:
    return load_gains(APPENDIX)


@pytest.fixture(scope="session")
def appendix_result(appendix: Gains) -> IssResult:
    """The whole analysis of the Appendix gains with the Remark 3 sweeps (computed once)."""
    return check_iss(appendix, sweeps=True)

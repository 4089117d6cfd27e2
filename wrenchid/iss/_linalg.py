"""Small numerical helpers shared by the ISS modules."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray", "finite_or_none", "pd_tol", "sym_eigvals"]

FloatArray = NDArray[np.float64]


def sym_eigvals(m: FloatArray) -> FloatArray:
    """Ascending eigenvalues of the symmetric part of the square matrix ``m``."""
    return np.asarray(np.linalg.eigvalsh(0.5 * (m + m.T)), dtype=np.float64)


def pd_tol(m: FloatArray) -> float:
    """The threshold above which λmin(m) counts as positive: 1e-12 of max(1, max |m_ij|)."""
    return 1e-12 * max(1.0, float(np.max(np.abs(m))))


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float when finite, else None (JSON has no NaN or infinity)."""
    if x is None or not math.isfinite(x):
        return None
    return float(x)

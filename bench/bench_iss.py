"""Speed of the ISS analysis on the Appendix gains, as ratios against baselines measured here.

Run: ``.venv/bin/python bench/bench_iss.py``. Prints wall times (median of repeats) and:

- the λmin(Q) SDP against a brute-force numpy search on a 200×200 log grid of (c1, c2)
  (the baseline a user would write by hand), with the λmin(Q) each one finds;
- the γ minimiser against evaluating γ with :func:`evaluate_point` on a 60×60 grid;
- one whole ``check_iss`` with and without the Remark 3 sweeps;
- the start-up of the command line (``import wrenchid.cli`` in a fresh interpreter) with and
  without importing cvxpy as well: the cost that makes ``wrenchid.iss`` import cvxpy only when
  an SDP is solved.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wrenchid.iss import (
    check_iss,
    evaluate_point,
    iss_matrices,
    load_gains,
    maximise_lambda_min_q,
    minimise_gamma,
)

ROOT = Path(__file__).resolve().parents[1]


def timed(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def brute_lambda_min_q(g: Any, eps: float, n: int = 200) -> float:
    m0, m1, m2 = (iss_matrices(g, a, b) for a, b in ((0, 0), (1, 0), (0, 1)))
    c1, c2 = np.meshgrid(np.geomspace(1e-4, 0.7, n), np.geomspace(1e-5, 0.9, n), indexing="ij")
    a, b = c1.reshape(-1, 1, 1), c2.reshape(-1, 1, 1)
    p = m0.P + a * (m1.P - m0.P) + b * (m2.P - m0.P)
    q = m0.Q + a * (m1.Q - m0.Q) + b * (m2.Q - m0.Q)
    ok = np.linalg.eigvalsh(p)[:, 0] >= eps
    return float(np.max(np.linalg.eigvalsh(q)[ok, 0]))


def brute_gamma(g: Any, n: int = 60) -> float:
    best = np.inf
    for c1 in np.geomspace(1e-3, 0.7, n):
        for c2 in np.geomspace(1e-5, 0.9, n):
            gam = evaluate_point(g, float(c1), float(c2)).gamma
            if gam is not None:
                best = min(best, gam)
    return float(best)


def startup(modules: str, repeat: int = 5) -> float:
    """Median wall time (s) of a fresh interpreter importing ``modules``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", f"import {modules}"], check=True, cwd=ROOT)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    g = load_gains(ROOT / "datasets" / "gains" / "appendix.yaml")
    maximise_lambda_min_q(g)  # import cvxpy and warm up
    print(f"cores: {os.cpu_count()}")
    t_sdp, sdp = timed(lambda: maximise_lambda_min_q(g, solver="CLARABEL"))
    t_scs, scs = timed(lambda: maximise_lambda_min_q(g, solver="SCS"))
    t_bf, bf = timed(lambda: brute_lambda_min_q(g, sdp.epsilon), repeat=1)
    print(f"max λmin(Q): SDP CLARABEL {t_sdp * 1e3:.1f} ms (λmin {sdp.lambda_min_q_solver:.6f}), "
          f"SCS {t_scs * 1e3:.1f} ms ({scs.lambda_min_q_solver:.6f}), "
          f"numpy 200x200 grid {t_bf * 1e3:.1f} ms ({bf:.6f}); "
          f"grid/SDP time ratio {t_bf / t_sdp:.2f}")
    t_gam, gopt = timed(lambda: minimise_gamma(g))
    t_bg, bg = timed(lambda: brute_gamma(g), repeat=1)
    print(f"min γ: minimise_gamma {t_gam * 1e3:.1f} ms (γ {gopt.gamma:.2f}, "
          f"{gopt.evaluations} evaluations), evaluate_point 60x60 grid {t_bg * 1e3:.0f} ms "
          f"(γ {bg:.2f}); grid/minimiser time ratio {t_bg / t_gam:.1f}")
    t_no, _ = timed(lambda: check_iss(g, sweeps=False), repeat=1)
    t_sw, res = timed(lambda: check_iss(g, sweeps=True), repeat=1)
    rows = 0 if res.sweeps is None else len(res.sweeps)
    print(f"check_iss: {t_no:.2f} s without sweeps, {t_sw:.2f} s with {rows} sweep rows "
          f"(ratio {t_sw / t_no:.1f})")
    t_cli = startup("wrenchid.cli")
    t_cvx = startup("wrenchid.cli, cvxpy")
    print(f"start-up: import wrenchid.cli {t_cli:.2f} s, with cvxpy {t_cvx:.2f} s "
          f"(ratio {t_cvx / t_cli:.2f}, +{t_cvx - t_cli:.2f} s)")


if __name__ == "__main__":
    main()

"""The least-squares core: estimates, honest intervals for autocorrelated residuals, weights,
robust losses, errors in variables, propagated upstream uncertainty, rank checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps

from wrenchid.errors import IdentificationError
from wrenchid.identify.regression import Design, distinct, fit_linear, integrated_time, quality


def _design(X: np.ndarray, y: np.ndarray, names: tuple[str, ...] = ("a", "b"),
            noise: np.ndarray | None = None, upstream: np.ndarray | None = None) -> Design:
    n = y.shape[0]
    return Design.from_blocks(
        X[:, None, :], y[:, None], sample=np.arange(n), time=np.arange(n) * 0.01, log=0,
        channels=("y",), names=names,
        noise=None if noise is None else noise[:, None, :],
        upstream=None if upstream is None else upstream[:, None, :])


def _ar1(rng: np.random.Generator, n: int, a: float, sigma: float) -> np.ndarray:
    e = rng.normal(0.0, sigma * np.sqrt(1 - a * a), n)
    out = sps.lfilter([1.0], [1.0, -a], e)
    return np.asarray(out)


def test_white_noise_matches_numpy_lstsq(rng: np.random.Generator) -> None:
    n = 400
    X = np.column_stack([rng.uniform(0, 2, n), rng.normal(0, 1, n)])
    y = X @ [1.5, -0.7] + rng.normal(0, 0.1, n)
    fit = fit_linear(_design(X, y))
    ref, res, *_ = np.linalg.lstsq(X, y, rcond=None)
    # one channel: the weights are a common factor, so this is plain least squares
    np.testing.assert_allclose(fit.theta, ref, rtol=1e-10)
    # textbook covariance σ²(XᵀX)⁻¹ with σ² = SSR/(n − p)
    s2 = float(res[0]) / (n - 2)
    np.testing.assert_allclose(fit.cov_naive, s2 * np.linalg.inv(X.T @ X), rtol=1e-8)


def test_integrated_time_of_ar1_matches_closed_form(rng: np.random.Generator) -> None:
    # τ = (1 + a) / (1 − a) for an AR(1) process
    for a in (0.0, 0.5, 0.9):
        x = _ar1(rng, 200_000, a, 1.0)
        tau = integrated_time(x)
        assert tau == pytest.approx((1 + a) / (1 - a), rel=0.1)


def test_intervals_keep_their_coverage_with_autocorrelated_residuals() -> None:
    """Slow regressors and AR(1) noise (τ ≈ 39 samples), as in kHz logs: the batch-means
    intervals cover the truth about 95 % of the time; the textbook ones far less."""
    rng = np.random.default_rng(7)
    n, reps = 3000, 200
    t = np.arange(n)
    hit = hit_naive = 0
    for _ in range(reps):
        x1 = 1.0 + 0.5 * np.sin(2 * np.pi * t / 700 + rng.uniform(0, 6.3))
        x2 = _ar1(rng, n, 0.99, 1.0)
        X = np.column_stack([x1, x2])
        y = X @ [2.0, 0.3] + _ar1(rng, n, 0.95, 0.2)
        fit = fit_linear(_design(X, y))
        lo, hi = fit.interval(0.95)
        hit += bool(lo[0] <= 2.0 <= hi[0])
        q = 1.96 * fit.se_naive[0]
        hit_naive += bool(abs(fit.theta[0] - 2.0) <= q)
    cover, cover_naive = hit / reps, hit_naive / reps
    # 200 replicates: a true 95 % coverage lies in [0.91, 0.98] with 95 % probability
    assert 0.90 <= cover <= 0.99
    assert cover_naive < 0.75


def test_channel_weights_follow_the_noise_of_each_channel(rng: np.random.Generator) -> None:
    n = 3000
    x = rng.uniform(1, 2, n)
    X = np.zeros((n, 2, 1))
    X[:, 0, 0] = x
    X[:, 1, 0] = 10 * x
    Y = np.column_stack([3 * x + rng.normal(0, 0.01, n), 30 * x + rng.normal(0, 1.0, n)])
    d = Design.from_blocks(X, Y, sample=np.arange(n), time=np.arange(n) * 1.0, log=0,
                           channels=("quiet", "loud"), names=("k",))
    fit = fit_linear(d)
    assert fit.sigma["quiet"] == pytest.approx(0.01, rel=0.05)
    assert fit.sigma["loud"] == pytest.approx(1.0, rel=0.05)
    # the optimally weighted estimate's variance: 1 / Σ x²(1/σ₁² + 100/σ₂²)
    expected = 1.0 / np.sum(x**2 * (1 / 0.01**2 + 100 / 1.0**2))
    assert fit.se_naive[0] == pytest.approx(np.sqrt(expected), rel=0.05)


@pytest.mark.parametrize("loss", ["huber", "cauchy", "tukey"])
def test_robust_losses_ignore_wild_samples(rng: np.random.Generator, loss: str) -> None:
    n = 2000
    X = np.column_stack([rng.uniform(0, 1, n), np.ones(n)])
    y = X @ [4.0, 1.0] + rng.normal(0, 0.05, n)
    bad = rng.choice(n, 100, replace=False)
    y[bad] += rng.uniform(20, 60, bad.size)
    plain = fit_linear(_design(X, y))
    robust = fit_linear(_design(X, y), loss=loss)
    assert abs(plain.theta[1] - 1.0) > 1.0  # the outliers drag least squares away
    assert robust.theta == pytest.approx([4.0, 1.0], abs=0.02)
    assert robust.outliers >= 90


def test_errors_in_variables_compensation_removes_attenuation() -> None:
    """x observed with noise of known variance ν: least squares is attenuated by
    var(x)/(var(x) + ν); the compensated estimator is not."""
    rng = np.random.default_rng(3)
    n = 20_000
    x = rng.normal(0, 1.0, n)
    nu = 0.25
    xm = x + rng.normal(0, np.sqrt(nu), n)
    y = 2.0 * x + rng.normal(0, 0.1, n)
    X = xm[:, None]
    naive = fit_linear(_design(X, y, names=("k",)))
    comp = fit_linear(_design(X, y, names=("k",), noise=np.full((n, 1), nu)))
    assert naive.theta[0] == pytest.approx(2.0 / (1 + nu), rel=0.02)
    assert comp.theta[0] == pytest.approx(2.0, abs=3 * comp.se[0])
    assert abs(comp.theta[0] - 2.0) < 0.02


def test_upstream_uncertainty_is_propagated() -> None:
    """y = φ z + θ x with φ known only to ±s: the estimate of θ moves by −(Σxz/Σx²) δφ."""
    rng = np.random.default_rng(5)
    n = 5000
    x = rng.uniform(1, 2, n)
    z = 0.5 * x + rng.uniform(0, 1, n)
    phi, s_phi = 3.0, 0.1
    y = 2.0 * x + phi * z + rng.normal(0, 0.01, n)
    X = x[:, None]
    d = _design(X, y - phi * z, names=("theta",), upstream=z[:, None])
    without = fit_linear(d)
    with_up = fit_linear(d, upstream_cov=np.array([[s_phi**2]]))
    gain = np.sum(x * z) / np.sum(x * x)
    expected = np.sqrt(without.se[0] ** 2 + (gain * s_phi) ** 2)
    assert with_up.se[0] == pytest.approx(expected, rel=1e-6)
    assert with_up.theta[0] == pytest.approx(without.theta[0])


def test_rank_deficient_design_names_the_parameters(rng: np.random.Generator) -> None:
    n = 500
    u = rng.uniform(1, 2, n)
    X = np.column_stack([u, 2.0 * u, rng.uniform(0, 1, n)])
    y = u + rng.normal(0, 0.01, n)
    with pytest.raises(IdentificationError, match=r"rank-deficient(?=.*k_upper)(?=.*k_lower)"):
        fit_linear(_design(X, y, names=("k_upper", "k_lower", "other")), context="stand")


def test_zero_regressor_is_reported(rng: np.random.Generator) -> None:
    n = 300
    X = np.column_stack([rng.uniform(1, 2, n), np.zeros(n)])
    with pytest.raises(IdentificationError, match="do not excite i_r"):
        fit_linear(_design(X, X[:, 0] * 2.0, names=("k_q", "i_r")))


def test_too_few_samples() -> None:
    X = np.ones((4, 2))
    X[:, 1] = [1, 2, 3, 4]
    with pytest.raises(IdentificationError, match="at least 9 usable samples"):
        fit_linear(_design(X, X[:, 1]))


def test_quality_r2_and_rms_by_hand(rng: np.random.Generator) -> None:
    n = 100
    X = np.column_stack([rng.uniform(0, 1, n), np.ones(n)])
    y = X @ [1.0, 2.0] + rng.normal(0, 0.1, n)
    d = _design(X, y)
    theta = np.array([1.0, 2.0])
    q = quality(d, theta)
    r = y - X @ theta
    assert q.rms["y"] == pytest.approx(np.sqrt(np.mean(r**2)))
    assert q.r2["y"] == pytest.approx(1 - np.sum(r**2) / np.sum((y - y.mean()) ** 2))



def test_information_from_a_few_bursts_gets_fewer_degrees_of_freedom() -> None:
    """A coefficient seen only in six short bursts of 3000 samples (as the motor-current
    coefficients are seen mostly at a stand's command steps), with a constant offset and AR(1)
    noise (τ = 9 samples): the batch-means variance of the burst coefficient rests on the few
    blocks holding a burst. Its effective degrees of freedom (Satterthwaite, 3 (Σc²)²/Σc⁴ of
    the blocks' contributions) are near the number of bursts, not the 49 of the blocks, while
    the offset, seen in every block, keeps about 49. Over 400 replicates the intervals with the
    effective degrees of freedom covered the truth in 91 % (88 % with 49; the textbook 59 %): a
    true 95 % would lie in [0.93, 0.97], so the block estimate remains somewhat narrow for such
    concentrated information, less so than before."""
    rng = np.random.default_rng(11)
    n, reps = 3000, 400
    x = np.zeros(n)
    for c in np.linspace(200, 2800, 6).astype(int):
        x[c:c + 20] = np.hanning(20)
    X = np.column_stack([x, np.ones(n)])
    hit = hit_k = 0
    dofs = []
    for _ in range(reps):
        y = X @ [1.0, 0.5] + _ar1(rng, n, 0.8, 0.2)
        fit = fit_linear(_design(X, y, names=("burst", "offset")))
        assert fit.dof_parameters is not None
        dofs.append(fit.dof_parameters[0])
        lo, hi = fit.interval(0.95)
        hit += bool(lo[0] <= 1.0 <= hi[0])
        h = fit.t_quantile(0.95) * fit.se[0]
        hit_k += bool(abs(fit.theta[0] - 1.0) <= h)
    assert fit.dof == 49
    assert 5.0 < float(np.median(dofs)) < 15.0
    assert fit.dof_parameters[1] > 40
    assert 0.88 <= hit / reps <= 0.97
    assert hit_k < hit


def test_distinct_is_numpys_unique(rng: np.random.Generator) -> None:
    """The sorting ``distinct`` against ``np.unique`` (the reference) on repeated, sorted,
    negative, single and empty integer arrays."""
    cases = [rng.integers(-50, 50, 10_000), np.repeat(np.arange(300), 6), np.array([7]),
             np.array([], dtype=np.int64), np.tile(np.arange(6), 1000)]
    for a in cases:
        got = distinct(a)
        np.testing.assert_array_equal(got, np.unique(a))
        assert got.dtype == a.dtype


def test_integrated_time_is_that_of_the_direct_autocorrelation(rng: np.random.Generator) -> None:
    """The FFT autocorrelation (zero-padded to a fast length, not a power of two) against the
    direct sums Σ x_t x_{t+k}, through the same Sokal window: a random walk's steps filtered
    to a correlation time of a few samples."""
    x = sps.lfilter([1.0], [1.0, -0.8], rng.standard_normal(3001))
    a = x - x.mean()
    n = a.size
    acf = np.array([np.dot(a[: n - k], a[k:]) for k in range(n // 2 + 1)])
    csum = 1.0 + 2.0 * np.cumsum(acf[1:] / acf[0])
    m = np.arange(1, csum.size + 1)
    expected = float(csum[np.flatnonzero(m >= 5.0 * csum)[0]])
    assert integrated_time(x) == pytest.approx(expected, rel=1e-10)

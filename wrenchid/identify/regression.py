"""Linear least squares with honest uncertainties, shared by every identification mode.

Every identification in wrenchid is linear in its unknowns: each time sample gives a few
equations (the *channels*, e.g. the six axes of an F/T sensor) ``y = X θ``. This module stacks
them into a :class:`Design`, solves it by (iteratively re-)weighted least squares and returns a
:class:`LinearFit` with standard errors that remain valid for time series.

Weights. Channels measured in different units or with different noise get the weight
``1/σ_c²``, with σ_c the residual standard deviation of channel c, estimated from the residuals
and refined by iteration (feasible weighted least squares). A robust loss (Huber, Cauchy or
Tukey) multiplies each row's weight by ``ψ(u)/u`` with ``u = r/σ_c`` (iteratively re-weighted
least squares), so that single wild samples lose their influence.

Standard errors. Residuals of kHz time series are strongly autocorrelated, so the textbook
``σ² (XᵀWX)⁻¹`` is far too optimistic. The covariance here is the sandwich
``A⁻¹ Ω A⁻¹`` with ``A = XᵀWX`` and ``Ω`` the *batch-means* (time-block) estimate of the score
covariance: the samples are split into K contiguous blocks, the score ``Σ w x e`` is summed in
each block, and ``Ω = K/(K−1) Σ_b s_b s_bᵀ``. Blocks are made at least four integrated
autocorrelation times of the scores long, so neighbouring blocks are nearly independent, and
intervals use Student's t with K − 1 degrees of freedom (the fixed-K batch-means result). The
naive covariance is kept for comparison (``inflation`` is the ratio of the two standard errors).

Noisy regressors. A regressor built from a noisy measurement (a derivative of measured rotor
speeds, of the gyro) is attenuated towards zero by the noise it carries (errors in variables).
When the design knows the variance of that noise per row and column (``Design.noise``), the
bias-compensated estimator ``θ = (XᵀWX − Σ w diag(ν))⁻¹ XᵀWy`` removes the attenuation; its
score ``w (x e + ν ⊙ θ)`` enters the same sandwich.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import fft, stats

from wrenchid.errors import IdentificationError

__all__ = [
    "LOSSES",
    "Design",
    "FitQuality",
    "LinearFit",
    "Loss",
    "RankDeficient",
    "distinct",
    "effective_dof",
    "fit_linear",
    "integrated_time",
    "quality",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

Loss = Literal["linear", "huber", "cauchy", "tukey"]
LOSSES: tuple[str, ...] = ("linear", "huber", "cauchy", "tukey")

# tuning constants giving 95 % efficiency under Gaussian noise
_TUNING = {"huber": 1.345, "cauchy": 2.385, "tukey": 4.685}

_MAX_COND = 1e6  # column-scaled condition number beyond which the design counts as singular


def distinct(a: IntArray) -> IntArray:
    """The sorted distinct values of an integer array: ``np.unique(a)`` by sorting (numpy's
    hash-table ``unique`` of numpy 2.3 and later takes 20 to 40 times as long on the 10⁵ to 10⁶
    samples of a flight)."""
    s = np.sort(np.asarray(a).ravel())
    if s.size < 2:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    out: IntArray = s[keep]
    return out


@dataclass(frozen=True)
class Design:
    """Stacked linear equations ``y = X θ``, one row per (sample, channel).

    Attributes:
        X: (m, p) regressors.
        y: (m,) responses.
        sample: (m,) global sample index of each row: increasing with time within a log and
            offset between logs, so that contiguous indices are contiguous in time.
        channel: (m,) index into ``channels`` of each row.
        channels: channel names (e.g. ``fx .. mz``).
        names: parameter names, one per column of X.
        time: (m,) time of each row (s, from the start of its log), for reports.
        log: (m,) index of the log each row comes from.
        noise: optional (m, p) variance of the measurement noise each regressor carries
            (errors in variables), or None when the regressors are taken as exact.
        upstream: optional (m, q) sensitivities ``∂y/∂φ`` of the responses to q parameters φ
            identified earlier (e.g. the propulsion coefficients a flight fit builds its torques
            from), whose covariance :func:`fit_linear` then propagates.
    """

    X: FloatArray
    y: FloatArray
    sample: IntArray
    channel: IntArray
    channels: tuple[str, ...]
    names: tuple[str, ...]
    time: FloatArray
    log: IntArray
    noise: FloatArray | None = None
    upstream: FloatArray | None = None

    @property
    def n_rows(self) -> int:
        """Number of equations m."""
        return int(self.y.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of distinct time samples."""
        return int(distinct(self.sample).size)

    @classmethod
    def from_blocks(
        cls,
        X: FloatArray,
        Y: FloatArray,
        *,
        sample: IntArray,
        time: FloatArray,
        log: int | IntArray,
        channels: Sequence[str],
        names: Sequence[str],
        keep_channels: Sequence[bool] | None = None,
        noise: FloatArray | None = None,
        upstream: FloatArray | None = None,
    ) -> Design:
        """Flatten per-sample blocks into rows.

        Args:
            X: (n, c, p) regressors of each sample and channel.
            Y: (n, c) responses.
            sample: (n,) global sample indices.
            time: (n,) times (s).
            log: index of the log (scalar or (n,)).
            channels: c channel names.
            names: p parameter names.
            keep_channels: optional (c,) mask of channels to use; by default every channel
                whose regressors are not identically zero (a channel the model cannot
                explain carries no information about θ).
            noise: optional (n, c, p) regressor noise variances (see :class:`Design`).
            upstream: optional (n, c, q) response sensitivities (see :class:`Design`).
        """
        n, _c, p = X.shape
        if keep_channels is None:
            keep = np.any(X != 0.0, axis=(0, 2))
        else:
            keep = np.asarray(keep_channels, dtype=bool)
        idx = np.flatnonzero(keep)
        xs = X[:, idx, :].reshape(n * idx.size, p)
        ys = Y[:, idx].reshape(n * idx.size)
        logs = np.broadcast_to(np.asarray(log, dtype=np.int64), (n,))
        return cls(
            X=xs,
            y=ys,
            sample=np.repeat(np.asarray(sample, dtype=np.int64), idx.size),
            channel=np.tile(idx.astype(np.int64), n),
            channels=tuple(channels),
            names=tuple(names),
            time=np.repeat(np.asarray(time, dtype=float), idx.size),
            log=np.repeat(logs, idx.size),
            noise=None if noise is None else noise[:, idx, :].reshape(n * idx.size, p),
            upstream=None if upstream is None else
            upstream[:, idx, :].reshape(n * idx.size, upstream.shape[2]),
        )

    def subset(self, rows: NDArray[np.bool_]) -> Design:
        """The design restricted to the rows where ``rows`` is True."""
        return Design(
            X=self.X[rows], y=self.y[rows], sample=self.sample[rows], channel=self.channel[rows],
            channels=self.channels, names=self.names, time=self.time[rows], log=self.log[rows],
            noise=None if self.noise is None else self.noise[rows],
            upstream=None if self.upstream is None else self.upstream[rows],
        )

    def columns(self, keep: Sequence[int]) -> Design:
        """The design with only the given parameter columns."""
        k = list(keep)
        return Design(
            X=self.X[:, k], y=self.y, sample=self.sample, channel=self.channel,
            channels=self.channels, names=tuple(self.names[i] for i in k), time=self.time,
            log=self.log, noise=None if self.noise is None else self.noise[:, k],
            upstream=self.upstream,
        )

    @classmethod
    def stack(cls, designs: Sequence[Design]) -> Design:
        """Concatenate designs with the same parameters and channels."""
        if not designs:
            raise IdentificationError("no data to fit: every sample was excluded")
        first = designs[0]
        noisy = any(d.noise is not None for d in designs)
        return cls(
            X=np.vstack([d.X for d in designs]),
            y=np.concatenate([d.y for d in designs]),
            sample=np.concatenate([d.sample for d in designs]),
            channel=np.concatenate([d.channel for d in designs]),
            channels=first.channels,
            names=first.names,
            time=np.concatenate([d.time for d in designs]),
            log=np.concatenate([d.log for d in designs]),
            noise=np.vstack([d.noise if d.noise is not None else np.zeros_like(d.X)
                             for d in designs]) if noisy else None,
            upstream=np.vstack([d.upstream for d in designs if d.upstream is not None])
            if all(d.upstream is not None for d in designs) else None,
        )


@dataclass(frozen=True)
class FitQuality:
    """How well a fitted model explains a set of equations.

    Attributes:
        n_samples: distinct time samples.
        n_rows: equations.
        r2: per channel, ``1 − SS_res/SS_tot`` (SS_tot about the channel mean).
        rms: per channel, the RMS residual (units of the channel).
        r2_mean: mean of the per-channel R².
        condition_number: condition number of the column-scaled, weighted design.
    """

    n_samples: int
    n_rows: int
    r2: dict[str, float]
    rms: dict[str, float]
    r2_mean: float
    condition_number: float

    def to_dict(self) -> dict[str, object]:
        """Plain mapping for YAML/JSON."""
        return {
            "samples": self.n_samples,
            "rows": self.n_rows,
            "r2": {k: _round(v) for k, v in self.r2.items()},
            "rms_residual": {k: _round(v) for k, v in self.rms.items()},
            "r2_mean": _round(self.r2_mean),
            "condition_number": _round(self.condition_number),
        }


def _round(x: float, digits: int = 6) -> float:
    if not math.isfinite(x) or x == 0.0:
        return float(x)
    return float(f"{x:.{digits}g}")


@dataclass(frozen=True)
class LinearFit:
    """The solution of a :class:`Design` with its uncertainty.

    Attributes:
        names: parameter names.
        theta: (p,) estimates.
        cov: (p, p) batch-means (autocorrelation-robust) covariance.
        cov_naive: (p, p) the textbook covariance ``σ²(XᵀWX)⁻¹``, for comparison.
        dof: degrees of freedom of the batch-means covariance (blocks − 1).
        n_blocks: number of time blocks used for the covariance.
        block_s: typical block length (samples).
        correlation_samples: integrated autocorrelation time of the scores (samples).
        sigma: per-channel residual standard deviation used for the weights.
        weights: (m,) final row weights (channel weight × robust weight).
        loss: the loss used.
        condition_number: condition number of the column-scaled weighted design.
        outliers: number of rows whose robust weight fell below 0.1.
        warnings: remarks on the fit (short record compared with the correlation time, ...).
        dof_parameters: (p,) effective degrees of freedom of each variance, at most ``dof``:
            fewer when a parameter's information comes from a few blocks (see
            :func:`effective_dof`); the t quantile of each interval uses them.
    """

    names: tuple[str, ...]
    theta: FloatArray
    cov: FloatArray
    cov_naive: FloatArray
    dof: int
    n_blocks: int
    block_samples: float
    correlation_samples: float
    sigma: dict[str, float]
    weights: FloatArray
    loss: str
    condition_number: float
    outliers: int = 0
    warnings: tuple[str, ...] = field(default_factory=tuple)
    dof_parameters: FloatArray | None = None

    @property
    def se(self) -> FloatArray:
        """(p,) standard errors (batch means)."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    @property
    def se_naive(self) -> FloatArray:
        """(p,) textbook standard errors, ignoring autocorrelation."""
        return np.sqrt(np.clip(np.diag(self.cov_naive), 0.0, None))

    def t_quantile(self, level: float = 0.95) -> float:
        """Two-sided Student-t quantile for ``level`` with :attr:`dof` degrees of freedom."""
        return float(stats.t.ppf(0.5 + level / 2.0, self.dof))

    def t_quantiles(self, level: float = 0.95) -> FloatArray:
        """(p,) two-sided Student-t quantiles for ``level``, each with its parameter's effective
        degrees of freedom (:attr:`dof_parameters`, or :attr:`dof` for all)."""
        dof = (np.full(self.theta.shape, float(self.dof)) if self.dof_parameters is None
               else np.asarray(self.dof_parameters, dtype=float))
        out: FloatArray = np.asarray(stats.t.ppf(0.5 + level / 2.0, dof), dtype=float)
        return out

    def interval(self, level: float = 0.95) -> tuple[FloatArray, FloatArray]:
        """(low, high) arrays of the ``level`` confidence intervals."""
        h = self.t_quantiles(level) * self.se
        return self.theta - h, self.theta + h

    def value(self, name: str) -> float:
        """The estimate of one parameter."""
        return float(self.theta[self.names.index(name)])

    def predict(self, X: FloatArray) -> FloatArray:
        """Model output ``X θ`` for regressors (m, p)."""
        out: FloatArray = X @ self.theta
        return out


def _psi_weight(u: FloatArray, loss: str) -> FloatArray:
    """IRLS weight ψ(u)/u for standardized residuals u."""
    if loss == "linear":
        return np.ones_like(u)
    c = _TUNING[loss]
    a = np.abs(u) / c
    if loss == "huber":
        return np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-300))
    if loss == "cauchy":
        out: FloatArray = 1.0 / (1.0 + a**2)
        return out
    return np.where(a < 1.0, (1.0 - a**2) ** 2, 0.0)  # tukey


def integrated_time(x: FloatArray, max_lag: int | None = None) -> float:
    """Integrated autocorrelation time (samples) of the columns of x (n,) or (n, k).

    ``τ = 1 + 2 Σ ρ_k``, summed up to Sokal's automatic window (the first M with M >= 5 τ(M));
    the largest τ over the columns is returned. White noise gives 1.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    if n < 8:
        return 1.0
    a = a - a.mean(axis=0)
    # zero-padded to at least 2n - 1 (no wrap-around), at a length the FFT factors well:
    # a quarter of the time of the next power of two for a flight's 3e5 samples
    nfft = fft.next_fast_len(2 * n - 1, real=True)
    spec = fft.rfft(a, nfft, axis=0)
    acf = fft.irfft(spec * np.conj(spec), nfft, axis=0)[:n]
    var = acf[0]
    good = var > 0
    if not np.any(good):
        return 1.0
    rho = acf[:, good] / var[good]
    lim = n // 2 if max_lag is None else min(max_lag, n // 2)
    best = 1.0
    for j in range(rho.shape[1]):
        csum = 1.0 + 2.0 * np.cumsum(rho[1 : lim + 1, j])
        m_idx = np.arange(1, csum.size + 1)
        ok = np.flatnonzero(m_idx >= 5.0 * csum)
        tau = float(csum[ok[0]]) if ok.size else float(csum[-1])
        best = max(best, tau)
    return max(best, 1.0)


class RankDeficient(IdentificationError):
    """A rank-deficient design; ``parameters`` names the ones the data cannot separate."""

    def __init__(self, message: str, parameters: Sequence[str]) -> None:
        super().__init__(message)
        self.parameters = tuple(parameters)


class _Singular(Exception):
    """The (noise-compensated) normal matrix is singular along ``direction``."""

    def __init__(self, direction: FloatArray) -> None:
        super().__init__("singular")
        self.direction = direction


def _involved(names: Sequence[str], v: FloatArray) -> list[str]:
    return [names[j] for j in np.argsort(-np.abs(v)) if abs(v[j]) > 0.2]


def _scaled_normal(X: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The column scales and the scaled normal matrix ``D⁻¹ XᵀWX D⁻¹`` (unit diagonal)."""
    xw = X * w[:, None]
    scale = np.sqrt(np.einsum("ij,ij->j", xw, X))
    scale = np.where(scale > 0, scale, 1.0)
    return scale, (xw.T @ X) / np.outer(scale, scale)


def _solve(X: FloatArray, y: FloatArray, w: FloatArray,
           nu: FloatArray | None = None) -> tuple[FloatArray, FloatArray, float]:
    """Weighted LS through the column-scaled normal equations; θ, A⁻¹ and the condition number.

    ``A = XᵀWX`` or, with regressor noise variances ``nu`` (m, p), the bias-compensated
    ``XᵀWX − Σ w diag(ν)``. The condition number is that of the scaled design (the square root
    of the normal matrix's).
    """
    scale, a = _scaled_normal(X, w)
    if nu is not None:
        a = a - np.diag(np.sum(w[:, None] * nu, axis=0) / scale**2)
    b = ((X * w[:, None]).T @ y) / scale
    ev, vec = np.linalg.eigh(a)
    if ev[0] <= ev[-1] / _MAX_COND**2:
        raise _Singular(vec[:, 0])
    cond = float(math.sqrt(ev[-1] / ev[0]))
    a_inv = (vec / ev) @ vec.T
    coef = a_inv @ b
    return coef / scale, a_inv / np.outer(scale, scale), cond


def _check_rank(design: Design, w: FloatArray, context: str) -> float:
    """Raise IdentificationError naming the parameters that the data cannot separate."""
    X = design.X
    names = design.names
    zero = [names[j] for j in range(X.shape[1]) if not np.any(X[w > 0, j] != 0.0)]
    if zero:
        raise RankDeficient(
            f"{context}: the data do not excite {', '.join(zero)} (its regressor is zero in every "
            "usable sample); vary the inputs or leave the parameter out", zero
        )
    _, a = _scaled_normal(X, w)
    ev, vec = np.linalg.eigh(a)
    cond = float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf
    if cond > _MAX_COND:
        involved = _involved(names, vec[:, 0])
        raise RankDeficient(
            f"{context}: rank-deficient design (condition number {cond:.3g}): the data cannot "
            f"separate {', '.join(involved)}; their regressors are (nearly) proportional, e.g. "
            "constant or identical rotor speeds; excite them independently (steps, ramps, "
            "differential commands)", involved
        )
    return cond


def fit_linear(
    design: Design,
    *,
    loss: Loss | str = "linear",
    weight_channels: bool = True,
    n_blocks: int | None = None,
    context: str = "fit",
    max_iter: int = 60,
    primary: int | None = None,
    upstream_cov: FloatArray | None = None,
) -> LinearFit:
    """Solve ``y = X θ`` by weighted (robust) least squares with time-block standard errors.

    Args:
        design: the stacked equations.
        loss: ``linear`` (least squares), ``huber``, ``cauchy`` or ``tukey`` (robust IRLS).
        weight_channels: weight each channel by the inverse of its residual variance.
        n_blocks: number of time blocks for the covariance; default chosen from the
            autocorrelation of the scores (see the module docstring).
        context: a label for error messages (``"stand: speed model"``).
        max_iter: IRLS iteration limit.
        primary: the number of leading columns that are the parameters of interest (the rest
            are nuisance parameters such as sensor biases); the block length is chosen from
            the autocorrelation of their scores. Default: every column.
        upstream_cov: (q, q) covariance of the earlier estimates φ the responses depend on
            (``design.upstream``); their uncertainty is added to the covariance:
            ``G Σ_φ Gᵀ`` with ``G = A⁻¹ XᵀW ∂y/∂φ``.

    Raises:
        IdentificationError: too few samples, a parameter without excitation, or a
            rank-deficient design.
    """
    if loss not in LOSSES:
        raise IdentificationError(
            f"{context}: loss: expected one of {', '.join(LOSSES)}, got {loss!r}"
        )
    X, y = design.X, design.y
    m, p = X.shape
    if design.n_samples < 3 * p + 3 or m <= p:
        raise IdentificationError(
            f"{context}: expected at least {3 * p + 3} usable samples for {p} parameters, "
            f"got {design.n_samples}"
        )
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise IdentificationError(f"{context}: non-finite values reached the regression")
    ch = design.channel
    n_ch = len(design.channels)
    used = distinct(ch)
    # start: channels normalised by the spread of their measurements
    cw = np.ones(n_ch)
    for c in used:
        sd = float(np.std(y[ch == c]))
        cw[c] = 1.0 / sd**2 if (weight_channels and sd > 0) else 1.0
    w_row = cw[ch]
    _check_rank(design, w_row, context)
    try:
        theta, ainv, cond, sigma, w_row, robust = _irls(
            design, w_row, loss, weight_channels, max_iter)
    except _Singular as err:
        involved = _involved(design.names, err.direction)
        which = ", ".join(involved)
        raise RankDeficient(
            f"{context}: rank-deficient design: once the measurement noise of the regressors is "
            f"accounted for, the data cannot separate {which}; what tells them apart is noise "
            "(constant or identical rotor speeds?); excite them independently (steps, ramps, "
            "differential commands)", involved
        ) from None
    return _finish(design, theta, ainv, cond, sigma, w_row, robust, loss, context, n_blocks,
                   primary, upstream_cov)


def _irls(design: Design, w_row: FloatArray, loss: str, weight_channels: bool,
          max_iter: int) -> tuple[FloatArray, FloatArray, float, FloatArray, FloatArray,
                                  FloatArray]:
    """Iteratively re-weighted least squares: channel weights from the residuals, robust weights
    from the loss. Returns θ, A⁻¹, the condition number, σ per channel and the final weights."""
    X, y = design.X, design.y
    m, p = X.shape
    ch = design.channel
    used = distinct(ch)
    robust = np.ones(m)
    theta = np.zeros(p)
    sigma = np.ones(len(design.channels))
    y_rms = float(np.sqrt(np.mean(y**2))) if m else 0.0
    for it in range(max_iter):
        w = w_row * robust
        theta_new, _, _ = _solve(X, y, w, design.noise)
        r = y - X @ theta_new
        # per-channel scale: RMS for least squares, MAD for the robust losses
        for c in used:
            rc = r[ch == c]
            if loss == "linear":
                s = float(np.sqrt(np.mean(rc**2)))
            else:
                s = float(1.4826 * np.median(np.abs(rc - np.median(rc))))
                if s <= 0:
                    s = float(np.sqrt(np.mean(rc**2)))
            # noiseless data fit to rounding: keep the weights finite (1e-9 of the channel's
            # RMS, or of a millionth of the whole design's for a channel that is all zeros), or
            # the weighted normal equations overflow
            floor = 1e-9 * max(float(np.sqrt(np.mean(y[ch == c] ** 2))), 1e-6 * y_rms)
            s = max(s, floor)
            sigma[c] = s if s > 0 else 1.0
        if weight_channels:
            w_row = (1.0 / sigma**2)[ch]
        if loss != "linear":
            # a redescending loss starts from the Huber solution so that it cannot lock onto
            # a fit dominated by the outliers
            stage = "huber" if (loss == "tukey" and it < 15) else str(loss)
            robust = _psi_weight(r / sigma[ch], stage)
        change = np.max(np.abs(theta_new - theta) / np.maximum(np.abs(theta_new), 1e-300))
        theta = theta_new
        if it > 0 and change < 1e-10 and not (loss == "tukey" and it < 15):
            break
    theta, ainv, cond = _solve(X, y, w_row * robust, design.noise)
    return theta, ainv, cond, sigma, w_row, robust


def _finish(design: Design, theta: FloatArray, ainv: FloatArray, cond: float, sigma: FloatArray,
            w_row: FloatArray, robust: FloatArray, loss: str, context: str,
            n_blocks: int | None, primary: int | None,
            upstream_cov: FloatArray | None) -> LinearFit:
    """Covariances (textbook and batch means) and the LinearFit."""
    X, y = design.X, design.y
    m, p = X.shape
    used = distinct(design.channel)
    w = w_row * robust
    nu = design.noise
    r = y - X @ theta
    eff = w > 0
    dof_rows = max(int(np.count_nonzero(eff)) - p, 1)
    s2 = float(np.sum(w * r**2) / dof_rows)
    cov_naive = s2 * ainv

    # scores per time sample, then batch means over contiguous blocks of samples
    score_rows = (w * r)[:, None] * X
    if nu is not None:
        score_rows = score_rows + w[:, None] * nu * theta
    uniq, inv = np.unique(design.sample, return_inverse=True)
    n_s = uniq.size
    scores = np.empty((n_s, p))
    for j in range(p):  # the sums of each sample's rows (bincount: a tenth of np.add.at's time)
        scores[:, j] = np.bincount(inv, weights=score_rows[:, j], minlength=n_s)
    tau = integrated_time(scores[:, : (p if primary is None else primary)])
    warnings: list[str] = []
    if n_blocks is None:
        # the variance of any one estimate is a sum of k squared block scores (k − 1 degrees of
        # freedom), whatever the number of parameters
        k_min = 10
        length = 4.0 * tau if tau >= 1.5 else 1.0
        k = min(int(n_s // length), 50)
        if k < k_min:
            k = min(k_min, max(n_s // 2, 2))
            if tau >= 1.5:
                warnings.append(
                    f"{context}: the residuals are correlated over about {tau:.1f} samples and "
                    f"the {n_s} usable samples are too few for independent blocks; the "
                    "intervals may be too narrow"
                )
    else:
        k = max(2, min(int(n_blocks), n_s))
    edges = np.linspace(0, n_s, k + 1).round().astype(int)
    block_of = np.searchsorted(edges[1:], np.arange(n_s), side="right")
    block_scores = np.zeros((k, p))
    np.add.at(block_scores, block_of, scores)
    omega = block_scores.T @ block_scores * (k / (k - 1.0)) * (m - 1.0) / max(m - p, 1.0)
    cov = ainv @ omega @ ainv
    # the block estimate is noisy; never report less than the textbook value
    cov = _at_least(cov, cov_naive)
    dof_p = effective_dof(block_scores @ ainv.T, k - 1)
    if upstream_cov is not None and design.upstream is not None:
        g = ainv @ ((X * w[:, None]).T @ design.upstream)
        up = g @ upstream_cov @ g.T
        # Welch–Satterthwaite: the propagated part is taken as known, not estimated from the
        # blocks, so it adds variance without adding estimation noise
        v_blocks = np.diag(cov)
        ratio = np.where(v_blocks > 0, (v_blocks + np.diag(up)) / np.where(
            v_blocks > 0, v_blocks, 1.0), 1.0)
        dof_p = np.minimum(dof_p * ratio**2, 1e6)
        cov = cov + up
    outliers = int(np.count_nonzero(robust < 0.1)) if loss != "linear" else 0
    return LinearFit(
        names=design.names,
        theta=theta,
        cov=cov,
        cov_naive=cov_naive,
        dof=k - 1,
        n_blocks=k,
        block_samples=n_s / k,
        correlation_samples=tau,
        sigma={design.channels[c]: float(sigma[c]) for c in used},
        weights=w,
        loss=str(loss),
        condition_number=cond,
        outliers=outliers,
        warnings=tuple(warnings),
        dof_parameters=dof_p,
    )


def effective_dof(contrib: FloatArray, cap: int) -> FloatArray:
    """(p,) effective degrees of freedom of each batch-means variance.

    ``contrib`` (K, p) holds each block's contribution ``A⁻¹ s_b`` to each estimate; the
    variance is proportional to ``Σ_b c_b²``. With K blocks of equal weight it has K − 1
    degrees of freedom, but when a parameter's information comes from a few blocks (the
    motor-current coefficients from the command steps of a stand run) the sum is dominated by
    those and is much noisier. Satterthwaite's ``(Σ v_b)² / Σ v_b²`` for a sum of independent
    ``v_b χ²₁`` terms, with ``v_b² ≈ c_b⁴/3``, gives ``3 (Σ c²)² / Σ c⁴``, clipped to
    [1, K − 1] (K blocks of equal variance give about K + 2, hence the cap).
    """
    c2 = np.asarray(contrib, dtype=float) ** 2
    num = 3.0 * np.sum(c2, axis=0) ** 2
    den = np.sum(c2 * c2, axis=0)
    nu = np.where(den > 0, num / np.where(den > 0, den, 1.0), float(cap))
    out: FloatArray = np.clip(nu, 1.0, float(max(cap, 1)))
    return out


def _at_least(cov: FloatArray, floor: FloatArray) -> FloatArray:
    """Scale rows/columns of cov so each variance is at least the floor's (keeps correlations)."""
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    f = np.sqrt(np.clip(np.diag(floor), 0.0, None))
    g = np.maximum(f / d, 1.0)
    out: FloatArray = cov * np.outer(g, g)
    return out


def quality(design: Design, theta: FloatArray, condition_number: float | None = None) -> FitQuality:
    """R², RMS residual per channel and the condition number of ``design`` under ``theta``."""
    if design.n_rows == 0:
        return FitQuality(0, 0, {}, {}, math.nan, math.nan)
    r = design.y - design.X @ theta
    r2: dict[str, float] = {}
    rms: dict[str, float] = {}
    for c in distinct(design.channel):
        sel = design.channel == c
        yc = design.y[sel]
        ss_tot = float(np.sum((yc - yc.mean()) ** 2))
        ss_res = float(np.sum(r[sel] ** 2))
        name = design.channels[int(c)]
        r2[name] = 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan
        rms[name] = math.sqrt(ss_res / yc.size)
    if condition_number is None:
        X = design.X[:, np.any(design.X != 0.0, axis=0)]  # columns this subset excites
        sc = np.linalg.norm(X, axis=0)
        sc = np.where(sc > 0, sc, 1.0)
        s = np.linalg.svd(X / sc, compute_uv=False)
        condition_number = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    finite = [v for v in r2.values() if math.isfinite(v)]
    return FitQuality(
        n_samples=design.n_samples,
        n_rows=design.n_rows,
        r2=r2,
        rms=rms,
        r2_mean=float(np.mean(finite)) if finite else math.nan,
        condition_number=float(condition_number),
    )

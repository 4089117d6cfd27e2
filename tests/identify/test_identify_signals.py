"""Signal conditioning: zero-phase smoothing, derivatives, noise levels, glitches, hold-out."""

from __future__ import annotations

import numpy as np
import pytest

from wrenchid.identify.inputs import first_order_lag
from wrenchid.identify.signals import (
    at_native_samples,
    contiguous_holdout,
    derivative,
    glitch_mask,
    lowpass,
    native_samples,
    noise_gain,
    noise_std,
    upsampling_factor,
)

RATE = 500.0


def test_lowpass_has_no_phase_lag() -> None:
    t = np.arange(0, 20, 1 / RATE)
    x = np.sin(2 * np.pi * 1.0 * t)
    y = lowpass(x, RATE, 15.0)
    mid = slice(1000, -1000)
    # a 1 Hz tone is passed at full amplitude and without delay (Butterworth, forward-backward)
    np.testing.assert_allclose(y[mid], x[mid], atol=1e-6)
    z = lowpass(np.sin(2 * np.pi * 60.0 * t), RATE, 15.0)
    assert np.max(np.abs(z[mid])) < 1e-3


def test_five_point_derivative_accuracy() -> None:
    dt = 1 / RATE
    t = np.arange(0, 2, dt)
    f = 15.0  # the stand's default cut-off
    x = np.sin(2 * np.pi * f * t)
    d = derivative(x, dt)
    exact = 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    # five-point stencil error (ω dt)⁴/30 = 4.2e-5 relative; three-point (ω dt)²/6 = 5.9e-3
    rel = np.max(np.abs(d[5:-5] - exact[5:-5])) / (2 * np.pi * f)
    assert rel == pytest.approx((2 * np.pi * f * dt) ** 4 / 30, rel=0.05)
    three = np.gradient(x, dt)
    rel3 = np.max(np.abs(three[5:-5] - exact[5:-5])) / (2 * np.pi * f)
    assert rel3 == pytest.approx((2 * np.pi * f * dt) ** 2 / 6, rel=0.05)


def test_noise_gain_matches_monte_carlo() -> None:
    rng = np.random.default_rng(1)
    for up in (1, 2):
        e = rng.normal(0, 1, 200_000 // up)
        x = np.interp(np.arange(e.size * up) / up, np.arange(e.size), e)
        for diff in (False, True):
            y = lowpass(x, RATE, 15.0)
            if diff:
                y = derivative(y, 1 / RATE)
            mc = float(np.var(y[2000:-2000]))
            assert noise_gain(RATE, 15.0, up, differentiate=diff) == pytest.approx(mc, rel=0.05)


def test_noise_std_and_upsampling_detection() -> None:
    rng = np.random.default_rng(2)
    n = 60_000
    t = np.arange(n) / RATE
    signal = 500 + 200 * np.sin(2 * np.pi * 0.5 * t)
    native = signal[::2] + rng.normal(0, 2.0, n // 2)
    on_grid = np.interp(np.arange(n) / 2, np.arange(n // 2), native)
    up = upsampling_factor(on_grid)
    assert up == 2
    assert noise_std(on_grid, None, up)[0] == pytest.approx(2.0, rel=0.05)
    assert noise_std(signal + rng.normal(0, 2.0, n), None, 1)[0] == pytest.approx(2.0, rel=0.05)


def test_glitch_mask_finds_erpm_spikes_but_not_steps() -> None:
    rng = np.random.default_rng(3)
    w = 1700 + rng.normal(0, 10, 6000)
    w[3000:] += 300  # a real step in speed
    w[2261] = 1e5  # 6e6 eRPM / 6 pole pairs, as in the Crazyflie multisine log
    w[4567] = 3.3e4
    bad = glitch_mask(w)
    assert set(np.flatnonzero(bad)) == {2261, 4567}


def test_contiguous_holdout_is_the_end_of_the_usable_time() -> None:
    t = np.arange(1000) * 0.01
    usable = np.ones(1000, dtype=bool)
    usable[100:200] = False
    hold = contiguous_holdout(t, usable, 0.3)
    idx = np.flatnonzero(hold)
    assert idx.size == 270
    assert np.all(np.diff(idx) == 1)
    assert idx[-1] == 999


def test_first_order_lag_is_exact_for_a_step() -> None:
    dt, tau = 0.002, 0.03
    u = np.zeros((500, 1))
    u[100:] = 800.0
    w = first_order_lag(u, dt, tau)
    k = np.arange(400)
    # ZOH-exact: ω[100 + k] = 800 (1 − e^{−k dt/τ})
    np.testing.assert_allclose(w[100:, 0], 800 * (1 - np.exp(-k * dt / tau)), rtol=1e-12, atol=1e-9)
    assert np.all(w[:101, 0] == 0.0)


def test_nonlinear_regressor_of_a_slow_stream_is_taken_at_its_native_samples() -> None:
    """A current at 250 Hz on a 500 Hz grid that jumps from 2 A to 29 A between two samples (a
    step of the rotor command): c|c| of the interpolated ramp is short by s(1−s)Δ² at the
    midpoint (182 A²); at the native samples it is the interpolation of the stream's own
    values of c|c|. At the grid rate nothing changes."""
    native_t = np.arange(0.0, 0.2, 1 / 250.0)
    native = np.where(native_t < 0.1, 2.0, 29.0) + 0.01 * np.sin(native_t * 37.0)
    grid_t = np.arange(0.0, native_t[-1] + 1e-12, 1 / RATE)
    grid = np.interp(grid_t, native_t, native)

    def sq(v: np.ndarray) -> np.ndarray:
        return v * np.abs(v)

    knots = native_samples(grid)[0]
    np.testing.assert_array_equal(knots, np.arange(0, grid.size, 2))
    got = at_native_samples(grid, sq)
    np.testing.assert_allclose(got, np.interp(grid_t, native_t, sq(native)), rtol=1e-12)
    mid = int(np.argmin(np.abs(grid_t - (0.1 - 0.002))))
    assert sq(grid)[mid] == pytest.approx(got[mid] - 0.25 * 27.0**2, rel=1e-3)
    # at the grid rate (every sample native) it is the function itself, also for quantised
    # samples of which some lie on the line of their neighbours
    noisy = np.round(np.random.default_rng(0).normal(size=(2000, 3)) * 4.0) / 4.0
    assert np.any(np.diff(noisy, n=2, axis=0) == 0.0)
    np.testing.assert_array_equal(at_native_samples(noisy, sq), sq(noisy))


def test_telemetry_smoothing_is_what_period_means_and_interpolation_do() -> None:
    """The smoothing a slow telemetry stream carries, built independently: means over blocks of
    P grid samples, placed at the blocks' centres and interpolated linearly back onto the grid,
    averaged over the P phases the blocks can have against the signal. That average is linear
    and time-invariant, and the kernel must equal it: unit gain, no shift, odd and even P."""
    from wrenchid.identify.signals import telemetry_smoothing

    rate = 500.0
    t = np.arange(0, 6.0, 1 / rate)
    x = np.sin(2 * np.pi * 3.0 * t) + 0.4 * np.sin(2 * np.pi * 17.0 * t + 1.0)
    for p in (2, 5, 10):
        direct = np.zeros_like(x)
        for phase in range(p):
            n = ((t.size - phase) // p) * p
            means = x[phase:phase + n].reshape(-1, p).mean(axis=1)
            centres = t[phase:phase + n].reshape(-1, p).mean(axis=1)
            direct += np.interp(t, centres, means) / p
        smoothed = telemetry_smoothing(x[:, None], p)[:, 0]
        inner = slice(3 * p, t.size - 3 * p)
        err = np.max(np.abs(smoothed[inner] - direct[inner]))
        assert err < 1e-9, (p, err)
        # and it is not the identity (the 17 Hz tone is attenuated at every P)
        assert np.max(np.abs(x[inner] - smoothed[inner])) > 0.005, p
    ramp = 3.0 * t[:, None] + 1.0
    for p in (4, 5):
        out = telemetry_smoothing(ramp, p)
        np.testing.assert_allclose(out[20:-20], ramp[20:-20], rtol=0, atol=1e-12)
    assert telemetry_smoothing(ramp, 1) is ramp

"""The filtered pseudo-random binary excitation: shape, amplitude, band limit, independence, seeding."""

import numpy as np
import pytest
import scipy.signal as sig

from workbench.excitation import EXCITATION_FILTER_ORDER, bit_period_samples, prbs_wrench


def test_shape_amplitude_and_start_at_rest(rng):
    w = prbs_wrench(rng, 7000, 500.0, 0.3, 0.004, 15.0)
    assert w.shape == (7000, 6)
    assert np.all(w[0] == 0.0)  # the filter starts at rest
    # Filtered binary levels: bounded by the level times the l1 norm of the filter's impulse response.
    sos = sig.butter(EXCITATION_FILTER_ORDER, 15.0, fs=500.0, output="sos")
    impulse = np.zeros(5000)
    impulse[0] = 1.0
    l1 = np.abs(sig.sosfilt(sos, impulse)).sum()
    assert np.abs(w[:, :3]).max() <= 0.3 * l1
    assert np.abs(w[:, 3:]).max() <= 0.004 * l1
    assert np.abs(w[:, :3]).max() >= 0.3 * 0.8
    assert np.abs(w[:, 3:]).max() >= 0.004 * 0.8


def test_band_limited_below_twice_the_cutoff(rng):
    rate, fc = 500.0, 15.0
    w = prbs_wrench(rng, 50000, rate, 1.0, 1.0, fc)
    f, p = sig.welch(w, fs=rate, axis=0, nperseg=2048)
    low = p[f <= fc].sum(axis=0)
    high = p[f >= 4 * fc].sum(axis=0)
    assert np.all(high < 1e-3 * low)


def test_axes_are_uncorrelated_and_zero_mean(rng):
    w = prbs_wrench(rng, 200000, 500.0, 1.0, 1.0, 15.0)
    c = np.corrcoef(w.T)
    off = c[~np.eye(6, dtype=bool)]
    assert np.abs(off).max() < 0.05
    assert np.abs(w.mean(axis=0)).max() < 0.05


def test_seeded_reproducible_and_seed_dependent():
    a = prbs_wrench(np.random.default_rng(1), 1000, 500.0, 1.0, 1.0, 20.0)
    b = prbs_wrench(np.random.default_rng(1), 1000, 500.0, 1.0, 1.0, 20.0)
    c = prbs_wrench(np.random.default_rng(2), 1000, 500.0, 1.0, 1.0, 20.0)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_bit_period():
    assert bit_period_samples(500.0, 15.0) == 17
    assert bit_period_samples(500.0, 240.0) == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_samples": 0}, "n_samples"),
        ({"rate_hz": -1.0}, "rate_hz"),
        ({"amplitude_force_N": float("nan")}, "amplitude_force_N"),
        ({"amplitude_torque_Nm": -1.0}, "amplitude_torque_Nm"),
        ({"cutoff_hz": 300.0}, "cutoff_hz"),
    ],
)
def test_bad_arguments_are_named(rng, kwargs, match):
    args = {
        "n_samples": 100,
        "rate_hz": 500.0,
        "amplitude_force_N": 1.0,
        "amplitude_torque_Nm": 1.0,
        "cutoff_hz": 15.0,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        prbs_wrench(rng, **args)

"""The filtered pseudo-random binary excitation: shape, amplitude, band limit, independence, seeding."""

import numpy as np
import pytest
import scipy.signal as sig

from workbench.simulation.excitation import EXCITATION_FILTER_ORDER, bit_period_samples, prbs_wrench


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


def test_band_pass_leaves_out_the_low_frequencies(rng):
    from workbench.simulation.excitation import prbs_channels

    rate = 500.0
    s = prbs_channels(rng, 50000, rate, 42.0, 25.0)
    assert s.shape == (50000, 6) and np.all(s[0] == 0.0)
    f, p = sig.welch(s, fs=rate, axis=0, nperseg=2048)
    band = p[(f >= 25.0) & (f <= 42.0)].sum(axis=0)
    low = p[f <= 10.0].sum(axis=0)
    assert np.all(low < 1e-2 * band)
    assert np.abs(s.mean(axis=0)).max() < 0.01


def test_shaped_excitation_levels_and_force_point():
    from workbench.simulation.excitation import ShapedExcitation, prbs_channels
    from workbench.simulation.simulate import Excitation

    levels = np.array([2.0, 1.0, 0.5, 0.03, 0.02, 0.01])
    base = Excitation(1.0, 1.0, 42.0, seed=3, force_point_m=(0.0, 0.0, 0.02))
    exc = ShapedExcitation.with_amplitudes(base, levels, low_hz=25.0)
    np.testing.assert_allclose(exc.axis_amplitudes, levels, rtol=1e-15)
    w = exc.samples(1000, 500.0)
    s = prbs_channels(np.random.default_rng(3), 1000, 500.0, 42.0, 25.0) * levels
    np.testing.assert_allclose(w[:, :3], s[:, :3], rtol=1e-15)
    # the force acts at (0, 0, 2 cm): its moment r x f is part of the wrench about the origin
    np.testing.assert_allclose(
        w[:, 3:], s[:, 3:] + np.cross([0.0, 0.0, 0.02], s[:, :3]), rtol=1e-12, atol=1e-15
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"axis_gain": (1.0, -1.0, 1.0, 1.0, 1.0, 1.0)}, "axis_gain"), ({"low_hz": 50.0}, "low_hz")],
)
def test_shaped_excitation_rejects_bad_fields(kwargs, match):
    from workbench.simulation.excitation import ShapedExcitation

    with pytest.raises(ValueError, match=match):
        ShapedExcitation(1.0, 1.0, 42.0, **kwargs)


def test_design_amplitudes_decoupled_channels_fill_their_limits(rng):
    """Channel j drives only output j: each level is its limit over its peak response (the optimum)."""
    from workbench.simulation.excitation import design_amplitudes

    T = 2000
    R = np.zeros((T, 3, 3))
    for j in range(3):
        R[:, j, j] = rng.normal(0, 1 + j, T)
    limits = np.array([1.0, 2.0, 0.5])
    a = design_amplitudes(R, limits)
    expected = limits / np.abs(R[:, [0, 1, 2], [0, 1, 2]]).max(axis=0)
    np.testing.assert_allclose(a, expected, rtol=2e-3)


def test_design_amplitudes_coupled_limits_and_offsets_are_met(rng):
    from workbench.simulation.excitation import design_amplitudes

    T, J, n_out = 3000, 4, 5
    R = rng.normal(0, 1, (T, J, n_out)) * rng.uniform(0.1, 2.0, (1, J, n_out))
    limits = rng.uniform(0.5, 2.0, n_out)
    offsets = np.array([0.0, 0.3, -0.2, 0.0, 0.1]) * limits
    a = design_amplitudes(R, limits, offsets)
    y = np.abs(offsets + np.einsum("tji,j->ti", R, a)).max(axis=0)
    assert np.all(a > 0)
    assert np.all(y <= limits * (1 + 1e-9))
    assert np.max(y / limits) > 0.999  # some limit is active: nothing is left on the table
    # the optimum of the log-volume beats a common scaling of equal levels
    ones = np.einsum("tji,j->ti", R, np.ones(J))
    s = np.min((limits - np.abs(offsets)) / np.abs(ones).max(axis=0))
    assert np.sum(np.log(a)) > J * np.log(s)


def test_design_amplitudes_rejects_bad_input(rng):
    from workbench.simulation.excitation import design_amplitudes

    R = rng.normal(size=(10, 2, 3))
    with pytest.raises(ValueError, match="limits"):
        design_amplitudes(R, [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="offsets"):
        design_amplitudes(R, [1.0, 1.0, 1.0], [0.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        design_amplitudes(R[0], [1.0, 1.0, 1.0])

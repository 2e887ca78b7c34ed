"""The certainty equivalent of N quantiles, against closed forms and hand computations."""

import itertools
import math

import numpy as np
import pytest
import torch as th

from sb3_rsreinforce.common.quantiles import (
    gaussian_quantile_bias,
    huber_quantile_fixed_point,
    quantile_certainty_equivalent,
    quantile_levels,
)


def test_the_levels_are_the_midpoints_and_a_bad_n_is_refused():
    np.testing.assert_allclose(quantile_levels(4), [0.125, 0.375, 0.625, 0.875])
    for bad in (0, -3, 2.0, True):
        with pytest.raises(ValueError, match="n_quantiles"):
            quantile_levels(bad)


def test_a_two_point_law_held_exactly_by_two_atoms_gives_its_certainty_equivalent():
    # outcomes 0 and 1, each with probability 1/2, are the quantiles at levels 1/4 and 3/4: by hand,
    # -log((1 + e^-1) / 2) = -log(0.683939721) = 0.379885493 at beta = -1; log((1 + e^2) / 2) / 2 = 0.716290... at 2
    atoms = th.tensor([0.0, 1.0], dtype=th.float64)
    assert float(quantile_certainty_equivalent(atoms, -1.0)) == pytest.approx(0.379885493, abs=1e-9)
    assert float(quantile_certainty_equivalent(atoms, 2.0)) == pytest.approx(math.log((1 + math.e**2) / 2) / 2, abs=1e-12)
    assert float(quantile_certainty_equivalent(atoms, 0.0)) == 0.5  # the mean


def test_it_reduces_over_the_dimension_asked_and_is_shift_equivariant_and_bounded():
    quantiles = th.tensor([[[0.0, 5.0], [1.0, 6.0], [2.0, 7.0]]], dtype=th.float64)  # (batch 1, 3 quantiles, 2 actions)
    values = quantile_certainty_equivalent(quantiles, -0.7, dim=1)
    assert values.shape == (1, 2)
    assert float(values[0, 1] - values[0, 0]) == pytest.approx(5.0, abs=1e-12)  # CE(theta + c) = CE(theta) + c
    assert 0.0 < float(values[0, 0]) < 1.0  # below the mean 1 at beta < 0, above the lowest atom
    assert float(quantile_certainty_equivalent(quantiles, -1e4, dim=1)[0, 0]) == pytest.approx(0.0, abs=1e-3)  # the min


def test_large_returns_do_not_overflow():
    atoms = th.tensor([1e6, 1e6 + 1.0], dtype=th.float32)  # exp(-1e6) or exp(1e6) would be 0 or inf in float32
    assert float(quantile_certainty_equivalent(atoms, -1.0)) - 1e6 == pytest.approx(0.379885, abs=0.07)  # float32's step
    assert math.isfinite(float(quantile_certainty_equivalent(atoms, 1.0)))


def test_the_gaussian_bias_is_the_tails_and_shrinks_with_n_and_grows_with_beta():
    assert gaussian_quantile_bias(1, -0.5) == pytest.approx(0.25, abs=1e-12)  # one atom, the median: CE = mu
    assert gaussian_quantile_bias(1, -0.5, sigma=2.0) == pytest.approx(1.0, abs=1e-12)  # -beta sigma^2 / 2
    # N = 200 (QR-DQN's default), sigma 1: the printed table of the RSQRDQN page
    assert gaussian_quantile_bias(200, -0.5) == pytest.approx(0.0021, abs=5e-5)
    assert gaussian_quantile_bias(200, -2.0) == pytest.approx(0.0526, abs=5e-5)
    biases = [gaussian_quantile_bias(n, -1.0) for n in (1, 2, 10, 25, 50, 200)]
    assert all(a > b > 0 for a, b in itertools.pairwise(biases))  # above the CE at beta < 0, less with N
    assert gaussian_quantile_bias(25, -0.5) < gaussian_quantile_bias(25, -1.0) < gaussian_quantile_bias(25, -2.0)
    assert gaussian_quantile_bias(25, 0.5) < 0  # risk-seeking: below, by the upper tail it misses


def test_the_huber_fixed_point_is_the_quantile_away_from_mass_and_an_expectile_near_it():
    # kappa -> 0: the quantiles of {0, 2.4} with probability 1/2 each; kappa 1: at tau = 0.05 the atom solves
    # (1 - tau) (-theta) + tau min(2.4 - theta, 1) = 0, theta = tau / (1 - tau) = 0.0526 (by hand)
    np.testing.assert_allclose(
        huber_quantile_fixed_point([0.0, 2.4], [0.5, 0.5], 10, kappa=1e-9), [0] * 5 + [2.4] * 5, atol=1e-8
    )
    atoms = huber_quantile_fixed_point([0.0, 2.4], [0.5, 0.5], 10)
    assert atoms[0] == pytest.approx(0.05 / 0.95, abs=1e-9)
    assert np.all(np.diff(atoms) > 0) and atoms[-1] == pytest.approx(2.4 - 0.05 / 0.95, abs=1e-9)  # the mirror image
    # so the atoms' certainty equivalent at beta = -1 is 0.863, where the law's is 0.606
    assert float(quantile_certainty_equivalent(th.tensor(atoms), -1.0)) == pytest.approx(0.8628, abs=5e-5)


def test_a_vanishing_beta_keeps_the_spreads_term_in_float32():
    atoms = th.tensor([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])  # mean 2.5, variance 35 / 12
    for beta in (1e-6, -1e-6):
        value = float(quantile_certainty_equivalent(atoms, beta))
        assert value == pytest.approx(2.5 + beta * 35 / 24, abs=5e-7)  # float32 at 2.5; logsumexp - log N: off by 3.4e-3

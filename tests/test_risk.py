import math

import numpy as np
import pytest

from sb3_rsreinforce.common.risk import certainty_equivalent, cvar, kish_ess, propose_betas, return_statistics


def test_cvar_by_hand():
    returns = np.array([5.0, -1.0, 3.0, 10.0, 0.0, 7.0, 2.0, 8.0, 4.0, 6.0])
    assert cvar(returns, 0.1) == -1.0  # the single worst of 10
    assert cvar(returns, 0.2) == pytest.approx(-0.5)  # mean of -1, 0
    assert cvar(returns, 0.25) == pytest.approx((-1 + 0 + 2) / 3)  # ceil(2.5) = 3 worst
    assert cvar(returns, 1.0) == pytest.approx(np.mean(returns))
    assert cvar(np.array([3.0, 1.0, 2.0]), 0.1) == 1.0  # fewer than 1/alpha returns: the minimum
    with pytest.raises(ValueError, match="alpha"):
        cvar(returns, 0.0)


def test_certainty_equivalent_by_hand():
    returns = np.array([0.0, 2.4])
    # (1/beta) log((e^0 + e^(2.4 beta)) / 2)
    for beta in (-1.0, -0.1, 0.5):
        assert certainty_equivalent(returns, beta) == pytest.approx(math.log((1 + math.exp(2.4 * beta)) / 2) / beta)
    assert certainty_equivalent(returns, 0.0) == 1.2
    # Risk-averse below the mean, risk-seeking above, the mean as beta -> 0.
    assert certainty_equivalent(returns, -1.0) < 1.2 < certainty_equivalent(returns, 1.0)
    assert certainty_equivalent(returns, 1e-9) == pytest.approx(1.2, rel=1e-6)


def test_certainty_equivalent_does_not_overflow():
    returns = np.array([1000.0, 2000.0])
    assert certainty_equivalent(returns, 1.0) == pytest.approx(2000 - math.log(2))
    assert certainty_equivalent(returns, -1.0) == pytest.approx(1000 + math.log(2))


def test_kish_ess_by_hand():
    assert kish_ess(np.zeros(7)) == pytest.approx(7.0)  # equal weights
    # weights 1, 2, 3: (6)^2 / 14
    assert kish_ess(np.log([1.0, 2.0, 3.0])) == pytest.approx(36 / 14)
    assert kish_ess(np.array([0.0, -1000.0, -1000.0])) == pytest.approx(1.0)  # one dominates, no underflow trouble
    assert kish_ess(np.array([800.0, 800.0])) == pytest.approx(2.0)  # no overflow either


def test_return_statistics():
    stats = return_statistics(np.array([1.0, 2.0, 3.0, 4.0]), beta=0.0, alpha=0.5)
    assert stats == {
        "mean": 2.5,
        "std": pytest.approx(math.sqrt(1.25)),
        "min": 1.0,
        "cvar": 1.5,
        "certainty_equiv": 2.5,
    }


def test_propose_betas_by_hand():
    # samples -2, 0, 2: std sqrt(8/3) = 1.63299; beta = -t / 1.63299 to two significant figures
    result = propose_betas(np.array([-2.0, 0.0, 2.0]))
    assert result["scale"] == pytest.approx(math.sqrt(8 / 3))
    assert result["largest"] == 2.0 and result["n_samples"] == 3
    assert [p["target"] for p in result["proposals"]] == [0.1, 0.3, 1.0]
    assert [p["beta"] for p in result["proposals"]] == [-0.061, -0.18, -0.61]
    assert [p["largest_exponent"] for p in result["proposals"]] == pytest.approx([0.122, 0.36, 1.22])
    seeking = propose_betas([10.0, 30.0], targets=(2.0,), risk="seeking")  # std 10: beta = 2 / 10
    assert seeking["proposals"] == [{"target": 2.0, "beta": 0.2, "largest_exponent": pytest.approx(6.0)}]
    # a shift of the samples changes nothing (returns and advantages alike)
    assert propose_betas([1000.0, 1002.0])["proposals"][0]["beta"] == propose_betas([0.0, 2.0])["proposals"][0]["beta"] == -0.1


@pytest.mark.parametrize(
    ("samples", "kwargs", "message"),
    [
        ([1.0], {}, "at least 2 finite"),
        ([1.0, math.nan], {}, "at least 2 finite"),
        ([3.0, 3.0], {}, "not all be equal"),
        ([0.0, 1.0], {"targets": (0.1, 0.0)}, "targets must be positive"),
        ([0.0, 1.0], {"targets": ()}, "targets must be positive"),
        ([0.0, 1.0], {"risk": "neutral"}, "risk must be 'averse' or 'seeking'"),
    ],
)
def test_propose_betas_rejects_bad_input_by_name(samples, kwargs, message):
    with pytest.raises(ValueError, match=message):
        propose_betas(samples, **kwargs)

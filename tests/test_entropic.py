"""
The recursive entropic criterion (sb3_rsreinforce.common.entropic): its functions against hand computations, and on
the tiny MDP, where every trajectory is enumerated, against the exact backward induction of the criterion: the
critic's expected update vanishes at the exact value, a tabular critic converges to it, and the actor's expected
update is the exact gradient of V(s_0) with the tilting weight (and how far it is without).
"""

import copy
import functools
import math

import numpy as np
import pytest
import torch as th

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.common.entropic import (
    critic_loss,
    linex_loss,
    log_partition_loss,
    preconditioning,
    risk_sensitive_advantage,
    td_sums_before,
    tilting_weights,
)
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.common.risk import certainty_equivalent
from tests import tiny_mdp
from tests.tiny_mdp import HIGH, HORIZON, NEXT_IS_1, REWARDS, START, TinyMDPEnv

BETAS = [-0.5, -0.1, 0.1, 0.5]


def test_risk_sensitive_advantage_by_hand():
    np.testing.assert_allclose(
        risk_sensitive_advantage(np.array([1.0, -2.0, 0.0]), 0.5), [(math.e**0.5 - 1) / 0.5, (math.e**-1 - 1) / 0.5, 0.0]
    )
    np.testing.assert_array_equal(risk_sensitive_advantage(np.array([1.5, -3.0]), 0.0), [1.5, -3.0])
    # It tends to the TD error as beta goes to 0, and is bounded by -1/beta on the side where exp() vanishes.
    np.testing.assert_allclose(risk_sensitive_advantage(np.array([2.0]), 1e-9), [2.0], rtol=1e-8)
    assert risk_sensitive_advantage(np.array([-1e6]), 0.1)[0] == pytest.approx(-10.0)
    with pytest.raises(ExponentialWeightError, match=r"beta \* advantage reaches 100 \(beta = 0.1\)"):
        risk_sensitive_advantage(np.array([3.0, 1000.0]), 0.1)


def test_linex_loss_by_hand():
    u = np.array([2.0, -1.0, 0.0])
    np.testing.assert_allclose(linex_loss(u, 0.5), [(math.e - 1 - 1) / 0.25, (math.e**-0.5 - 1 + 0.5) / 0.25, 0.0])
    np.testing.assert_array_equal(linex_loss(u, 0.0), [2.0, 0.5, 0.0])
    np.testing.assert_allclose(linex_loss(u, -1e-6), u**2 / 2, rtol=1e-5)
    # Its minimiser over a constant V is the certainty equivalent of the targets.
    targets, beta = np.array([0.0, 1.0, 5.0]), -0.7
    grid = np.linspace(-1, 6, 70_001)
    best = grid[np.argmin(linex_loss(targets - grid[:, None], beta).mean(axis=1))]
    assert best == pytest.approx(certainty_equivalent(targets, beta), abs=1e-4)


def test_certainty_equivalent_of_a_distribution_by_hand():
    outcomes, p = np.array([0.0, 10.0]), np.array([0.75, 0.25])
    assert certainty_equivalent(outcomes, -0.2, p) == pytest.approx(math.log(0.75 + 0.25 * math.exp(-2)) / -0.2)
    assert certainty_equivalent(outcomes, 0.0, p) == pytest.approx(2.5)
    assert certainty_equivalent(np.array([1.0, 3.0]), 0.4, np.array([0.5, 0.5])) == pytest.approx(
        certainty_equivalent(np.array([1.0, 3.0]), 0.4)
    )


def test_td_sums_and_tilting_weights_by_hand():
    deltas, starts = np.array([1.0, 2.0, -1.0, 3.0, 0.5]), np.array([1, 0, 0, 1, 0])
    sums, carry = td_sums_before(deltas, starts)
    np.testing.assert_array_equal(sums, [0, 1, 3, 0, 3])
    assert carry == 3.5
    np.testing.assert_allclose(tilting_weights(sums, 0.5), np.exp(0.5 * np.array([0, 1, 3, 0, 3])))
    # Two envs, steps first, an episode carried in from the previous rollout in env 0.
    sums, carry = td_sums_before(np.array([[1.0, 2.0], [1.0, 2.0]]), np.array([[0, 1], [1, 0]]), carried=np.array([5.0, 9.0]))
    np.testing.assert_array_equal(sums, [[5.0, 0.0], [0.0, 2.0]])
    np.testing.assert_array_equal(carry, [1.0, 4.0])
    with pytest.raises(ExponentialWeightError, match="sum of earlier TD errors"):
        tilting_weights(np.array([100.0]), 1.0)


def exact_policy():
    """A float64 copy of the tabular policy at its fixed point (tests/tiny_mdp.py)."""
    model = RSReinforce("MlpPolicy", TinyMDPEnv(), seed=0, policy_kwargs={"net_arch": []})
    return copy.deepcopy(tiny_mdp.set_policy_point(model.policy)).double()


@functools.cache
def policy_probabilities() -> np.ndarray:
    with th.no_grad():
        return tiny_mdp.policy_log_probs(exact_policy()).exp().numpy()


def exact_values(beta: float, gamma: float) -> np.ndarray:
    with th.no_grad():
        return tiny_mdp.entropic_values(exact_policy(), beta, gamma).numpy()


@pytest.mark.parametrize("beta", BETAS)
def test_at_gamma_one_the_criterion_is_the_certainty_equivalent_of_the_return(beta):
    values = exact_values(beta, 1.0)
    policy, table = exact_policy(), tiny_mdp.trajectories()
    with th.no_grad():
        probability = tiny_mdp.trajectory_probabilities(policy, table).numpy()
    returns = tiny_mdp.discounted_returns(table, 1.0)
    for s0 in (0, 1):
        starts_here = table.states[:, 0] == s0
        p = probability[starts_here] / probability[starts_here].sum()
        assert values[0, s0] == pytest.approx(certainty_equivalent(returns[starts_here], beta, p), abs=1e-12)
    assert certainty_equivalent(values[0], beta, START) == pytest.approx(certainty_equivalent(returns, beta, probability))


def one_step_outcomes(values: np.ndarray, t: int, s: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """The targets ``r + gamma V_{t+1}(s')`` of state s at step t, with their probabilities under the policy."""
    pi = policy_probabilities()
    targets, probabilities = [], []
    for a in (0, 1):
        for outcome in (0, 1):
            for nxt in (0, 1):
                p_outcome = HIGH[s, a] if outcome else 1 - HIGH[s, a]
                probabilities.append(pi[s, a] * p_outcome * (NEXT_IS_1[s, a] if nxt else 1 - NEXT_IS_1[s, a]))
                targets.append(REWARDS[s, a, outcome] + gamma * values[t + 1, nxt])
    return np.array(targets), np.array(probabilities)


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("beta", BETAS)
def test_the_critics_expected_update_vanishes_at_the_exact_value(beta, gamma):
    values = exact_values(beta, gamma)
    for t in range(HORIZON):
        for s in (0, 1):
            targets, p = one_step_outcomes(values, t, s, gamma)
            # RSPPO's critic moves V toward V + (exp(beta delta) - 1) / beta: the mean step is 0 here, and so is the
            # LinEx gradient (exp(beta u) - 1) / beta, u = y - V: the same quantity.
            assert abs(p @ risk_sensitive_advantage(targets - values[t, s], beta)) < 1e-6
            shifted = p @ risk_sensitive_advantage(targets - (values[t, s] - 0.1), beta)
            assert shifted > 0.05  # and not elsewhere (a V that is 0.1 too low is pushed up)


@pytest.mark.parametrize("beta", BETAS)
def test_a_tabular_critic_trained_on_enumerated_data_converges_to_the_exact_value(beta):
    gamma, exact = 0.9, exact_values(beta, 0.9)
    critic = np.zeros((HORIZON + 1, 2))
    for _ in range(300):  # semi-gradient steps toward V + A_rs, each state's exact expected update
        for t in range(HORIZON):
            for s in (0, 1):
                targets, p = one_step_outcomes(critic, t, s, gamma)
                critic[t, s] += 0.5 * p @ risk_sensitive_advantage(targets - critic[t, s], beta)
    np.testing.assert_allclose(critic, exact, atol=1e-6)
    assert np.abs(exact[:HORIZON] - exact_values(0.0, gamma)[:HORIZON]).max() > 0.05  # beta matters here


@pytest.mark.parametrize("beta", [-0.7, 0.4])
def test_the_critics_gradient_is_the_linex_gradient_by_hand(beta):
    values = th.tensor([0.5, -1.0, 2.0, 0.0], dtype=th.float64, requires_grad=True)
    targets = th.tensor([3.0, -2.0, 0.5, 0.0], dtype=th.float64)
    [plain] = th.autograd.grad(critic_loss(targets - values, beta), [values])
    u = (targets - values).detach().numpy()
    by_hand = -2 * np.expm1(beta * u) / (beta * 4)  # the LinEx gradient in each V_i, of the batch's mean
    np.testing.assert_allclose(plain.numpy(), by_hand, rtol=1e-6)


def test_preconditioning_turns_the_expected_linex_gradient_into_the_log_partition():
    log_partition = th.tensor([-200.0, -3.0, -1e-8, 0.0, 2.0, 40.0], dtype=th.float64)
    factor = preconditioning(log_partition)
    assert factor[3].item() == 1.0 and (factor > 0).all()
    assert factor[1].item() == pytest.approx(-3.0 / (math.exp(-3.0) - 1.0), rel=1e-12)  # 3.157
    # c(l) (exp(l) - 1) = l: the expected LinEx gradient E[exp(beta u) - 1] = exp(l) - 1 becomes l, linear in the gap
    np.testing.assert_allclose((factor * th.expm1(log_partition)).numpy(), log_partition.numpy(), rtol=1e-9, atol=1e-12)
    clipped = preconditioning(log_partition, clip=2.5)  # and with a clip, l clipped: Huber's loss of the gap
    assert (clipped > 0).all() and clipped[3].item() == 1.0
    np.testing.assert_allclose((clipped * th.expm1(log_partition)).numpy(), [-2.5, -2.5, -1e-8, 0.0, 2.0, 2.5], atol=1e-12)


@pytest.mark.parametrize("beta", [-0.7, 0.4])
def test_factors_multiply_each_errors_linex_gradient(beta):
    values = th.tensor([0.5, -1.0, 2.0], dtype=th.float64, requires_grad=True)
    targets = th.tensor([3.0, -2.0, 0.5], dtype=th.float64)
    factors = th.tensor([2.0, 0.5, 1.0], dtype=th.float64)
    [weighted] = th.autograd.grad(critic_loss(targets - values, beta, factors=factors), [values])
    u = (targets - values).detach().numpy()
    np.testing.assert_allclose(weighted.numpy(), factors.numpy() * -2 * np.expm1(beta * u) / (beta * 3), rtol=1e-6)
    assert critic_loss(targets - values, 0.0, factors=factors).item() == pytest.approx(np.mean(u**2), rel=1e-6)


def test_the_log_partition_fit_is_smallest_at_the_mean_and_the_log_partition_of_what_is_left():
    # z takes -1, 0.5 and 3 with probabilities 1/2, 1/4, 1/4 (as repeated samples)
    z = th.tensor([-1.0, -1.0, 0.5, 3.0], dtype=th.float64)
    mean_z = (-1.0 - 1.0 + 0.5 + 3.0) / 4  # 0.375
    log_partition = math.log((2 * math.exp(-1.0) + math.exp(0.5) + math.exp(3.0)) / 4)
    excess_z = log_partition - mean_z  # log E[exp(z - E z)], > 0 by Jensen
    assert excess_z > 0.5

    def gradients(mean: float, excess: float) -> list[float]:
        m = th.full((4,), mean, dtype=th.float64, requires_grad=True)
        e = th.full((4,), excess, dtype=th.float64, requires_grad=True)
        return [g.sum().item() for g in th.autograd.grad(log_partition_loss(z, m, e, -0.5), [m, e])]

    np.testing.assert_allclose(gradients(mean_z, excess_z), [0.0, 0.0], atol=1e-6)  # float32's loss
    low_mean, low_excess = gradients(mean_z - 0.3, excess_z - 0.3)
    assert low_mean < -0.1 and low_excess < -0.1  # both pushed up from below
    assert gradients(mean_z, excess_z + 0.3)[1] > 0.1
    with pytest.raises(ExponentialWeightError, match="critic error over its estimate"):
        log_partition_loss(th.tensor([200.0]), th.zeros(1), th.zeros(1), -0.5)


def test_per_error_caps_are_each_errors_own_and_the_log_partition_fit_caps_its_tail():
    errors = th.tensor([1.0, -2.0, -10.0], dtype=th.float64, requires_grad=True)  # beta u: -0.5, 1, 5 at beta -0.5
    caps = th.tensor([0.0, 0.5, 4.0], dtype=th.float64)  # the first binds nowhere, the others at 0.5 and 4
    factors = th.tensor([2.0, 1.0, 0.5], dtype=th.float64)
    [gradient] = th.autograd.grad(critic_loss(errors, -0.5, max_exponent=caps, factors=factors), [errors])
    weights = [2.0 * math.expm1(-0.5), math.expm1(0.5), 0.5 * math.expm1(4.0)]  # factor times exp(min(beta u, cap)) - 1
    np.testing.assert_allclose(gradient.numpy(), [2 * w / -0.5 / 3 for w in weights], rtol=1e-6)
    same = critic_loss(errors, -0.5, max_exponent=th.full((3,), 3.0, dtype=th.float64))
    assert same.item() == critic_loss(errors, -0.5, max_exponent=3.0).item()  # a number is a cap for every error
    far = th.tensor([-400.0], dtype=th.float64)  # beta u = 200
    with pytest.raises(ExponentialWeightError, match="critic error"):  # a weight past e^88 is the guard's, cap or not
        critic_loss(far, -0.5, max_exponent=th.tensor([100.0], dtype=th.float64))
    tiny = th.tensor([math.exp(-150.0)], dtype=th.float64)  # the guard weighs the factor in: e^(200 - 150) is fine
    assert critic_loss(far, -0.5, factors=tiny).isfinite()
    # the estimate's fit: past the cap each sample's pull on excess stops at exp(cap)
    z = th.tensor([-1.0, 0.5, 6.0], dtype=th.float64)
    m = th.zeros(3, dtype=th.float64, requires_grad=True)
    e = th.zeros(3, dtype=th.float64, requires_grad=True)
    _, pull = th.autograd.grad(log_partition_loss(z, m, e, -0.5, max_exponent=2.0), [m, e])
    np.testing.assert_allclose(pull.numpy(), [(1 - math.exp(x)) / 3 for x in (-1.0, 0.5, 2.0)], rtol=1e-6)
    assert log_partition_loss(th.tensor([200.0]), th.zeros(1), th.zeros(1), -0.5, max_exponent=2.0).isfinite()


def test_a_capped_log_partition_fit_keeps_its_minimiser_when_the_cap_passes_every_outcomes_log_odds():
    # z takes -1 and 4 with probabilities 0.9 and 0.1. At the minimiser, z - mean - excess = z - log E[exp z] is at most
    # log(1 / p) for an outcome of probability p: here 4 - log(0.9 e^-1 + 0.1 e^4) = 1.67 < log 10 = 2.30.
    outcomes, probabilities = np.array([-1.0, 4.0]), np.array([0.9, 0.1])
    mean_z = float(probabilities @ outcomes)
    excess_z = math.log(probabilities @ np.exp(outcomes - mean_z))
    z = th.tensor([-1.0] * 9 + [4.0], dtype=th.float64)

    def excess_pull(cap: float) -> float:
        m = th.full((10,), mean_z, dtype=th.float64, requires_grad=True)
        e = th.full((10,), excess_z, dtype=th.float64, requires_grad=True)
        return th.autograd.grad(log_partition_loss(z, m, e, -0.5, max_exponent=cap), [m, e])[1].sum().item()

    assert 4.0 - mean_z - excess_z < math.log(10)
    assert excess_pull(math.log(10)) == pytest.approx(0.0, abs=1e-6)  # the minimiser kept
    assert excess_pull(1.0) > 0.05  # a cap under the largest outcome's log-odds moves it down


def actor_comparison(beta: float, gamma: float, tilt: bool, discount: bool, gae_lambda: float) -> tuple[float, float]:
    """(cosine, norm ratio) of the expected actor update against the exact gradient of E_{s0}[V_0(s0)]."""
    policy = exact_policy()
    objective = (th.as_tensor(START) * tiny_mdp.entropic_values(policy, beta, gamma)[0]).sum()
    parameters = list(policy.action_net.parameters())
    exact = th.cat([g.reshape(-1) for g in th.autograd.grad(objective, parameters)]).numpy()
    with th.no_grad():
        values = tiny_mdp.entropic_values(policy, beta, gamma).numpy()
    deltas = tiny_mdp.td_errors(values, gamma)
    sums = np.zeros_like(deltas)  # GAE's sum of TD errors
    for t in reversed(range(HORIZON)):
        sums[:, t] = deltas[:, t] + (gamma * gae_lambda * sums[:, t + 1] if t + 1 < HORIZON else 0.0)
    weights = risk_sensitive_advantage(sums, beta)
    if tilt:
        starts = np.zeros_like(deltas)
        starts[:, 0] = 1
        sums, _ = td_sums_before(deltas.reshape(-1), starts.reshape(-1))
        weights = weights * tilting_weights(sums, beta).reshape(deltas.shape)
    if discount:
        weights = weights * gamma ** np.arange(HORIZON)
    estimate = tiny_mdp.expected_estimate(policy, weights)
    cosine = float(estimate @ exact / (np.linalg.norm(estimate) * np.linalg.norm(exact)))
    return cosine, float(np.linalg.norm(estimate) / np.linalg.norm(exact))


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("beta", BETAS)
def test_with_the_tilting_weight_the_actors_expected_update_is_the_exact_gradient(beta, gamma):
    cosine, ratio = actor_comparison(beta, gamma, tilt=True, discount=True, gae_lambda=0.0)
    assert cosine == pytest.approx(1.0, abs=1e-9) and ratio == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("beta", BETAS)
def test_monte_carlo_advantages_with_the_tilting_weight_are_exact_too_at_gamma_one(beta):
    cosine, ratio = actor_comparison(beta, 1.0, tilt=True, discount=True, gae_lambda=1.0)
    assert cosine == pytest.approx(1.0, abs=1e-9) and ratio == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("beta", BETAS)
def test_without_the_tilting_weight_the_update_is_biased_by_a_measured_amount(beta):
    cosine, ratio = actor_comparison(beta, 1.0, tilt=False, discount=True, gae_lambda=0.0)
    assert abs(ratio - 1.0) > 1e-4 or cosine < 1 - 1e-6  # not the exact gradient...
    assert cosine > 0.9  # ...but close in direction at these betas (docs/modules/rsppo.md has the table)

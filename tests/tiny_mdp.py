"""
A tiny finite MDP whose every trajectory can be enumerated, and the exact quantities computed on it.

Two states, two actions, a fixed horizon of three steps, stochastic transitions and stochastic two-valued rewards.
The observation is the one-hot state, so SB3's ``MlpPolicy`` with ``net_arch=[]`` is a tabular softmax policy
(logits ``W @ onehot(s) + b``). All ``2 * 8 * 8 * 4 = 512`` trajectories and their probabilities under the env are
listed by :func:`trajectories`; with the policy's probabilities this gives exact expectations, and with autograd
the exact gradient of ``E[beta * exp(beta * R(tau))]``.
"""

from itertools import product
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import Env, spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_rsreinforce.common.weights import step_weights
from sb3_rsreinforce.common.options import WeightOptions

HORIZON = 3
START = np.array([0.7, 0.3])
"""P(s_0 = s)."""
NEXT_IS_1 = np.array([[0.2, 0.9], [0.6, 0.3]])
"""P(s_{t+1} = 1 | s_t = s, a_t = a), indexed [s, a]."""
REWARDS = np.array([[[0.0, 2.0], [1.0, 1.5]], [[-1.0, 3.0], [0.5, 0.8]]])
"""The two possible rewards of (s, a), indexed [s, a, outcome]."""
HIGH = np.array([[0.5, 0.3], [0.4, 0.9]])
"""P(outcome = 1 | s, a)."""
POLICY_WEIGHT = ((0.5, -0.3), (-0.2, 0.4))
POLICY_BIAS = (0.1, -0.2)
"""A fixed, non-uniform tabular policy at which gradients are compared (logits ``W @ onehot(s) + b``)."""


class TinyMDPEnv(Env):
    """The tiny MDP as a Gymnasium env: episodes of exactly ``HORIZON`` steps, terminated at the end."""

    observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self):
        self.state = self.t = 0

    def _obs(self) -> np.ndarray:
        return np.eye(2, dtype=np.float32)[self.state]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.t = 0
        self.state = int(self.np_random.random() < START[1])
        return self._obs(), {}

    def step(self, action):
        s, a = self.state, int(action)
        reward = float(REWARDS[s, a, int(self.np_random.random() < HIGH[s, a])])
        self.state = int(self.np_random.random() < NEXT_IS_1[s, a])
        self.t += 1
        return self._obs(), reward, self.t == HORIZON, False, {}


class Trajectories(NamedTuple):
    """Every trajectory of the tiny MDP: arrays with one row per trajectory."""

    env_probability: np.ndarray
    """P(tau) without the policy's factors, shape (K,)."""
    states: np.ndarray
    """(K, HORIZON) ints."""
    actions: np.ndarray
    """(K, HORIZON) ints."""
    rewards: np.ndarray
    """(K, HORIZON) floats."""


def trajectories() -> Trajectories:
    """:return: all 512 trajectories (the state after the last step is not part of a trajectory)"""
    rows = []
    for s0 in (0, 1):
        for steps in product(product((0, 1), (0, 1), (0, 1)), repeat=HORIZON):  # (action, outcome, next state)
            probability, state = START[s0], s0
            states, actions, rewards = [], [], []
            for t, (a, outcome, nxt) in enumerate(steps):
                if t == HORIZON - 1 and nxt == 1:
                    break  # the last next state is not enumerated
                states.append(state)
                actions.append(a)
                rewards.append(REWARDS[state, a, outcome])
                probability *= HIGH[state, a] if outcome else 1 - HIGH[state, a]
                if t < HORIZON - 1:
                    probability *= NEXT_IS_1[state, a] if nxt else 1 - NEXT_IS_1[state, a]
                state = nxt
            else:
                rows.append((probability, states, actions, rewards))
    probability, states, actions, rewards = zip(*rows, strict=True)
    return Trajectories(np.array(probability), np.array(states), np.array(actions), np.array(rewards))


def set_policy_point(policy: ActorCriticPolicy) -> ActorCriticPolicy:
    """Set a tabular policy (``net_arch=[]``) to ``POLICY_WEIGHT`` and ``POLICY_BIAS``; returns it."""
    with th.no_grad():
        policy.action_net.weight.copy_(th.tensor(POLICY_WEIGHT))
        policy.action_net.bias.copy_(th.tensor(POLICY_BIAS))
    return policy


def estimator_weights(beta: float, gamma: float, **options: Any) -> np.ndarray:
    """
    The per-step weights that :func:`sb3_rsreinforce.common.weights.step_weights` (the algorithm's own code) gives
    every trajectory, times ``gamma^t`` when ``gamma_t_weighting=True``: shape (K, HORIZON).

    :param options: ``estimator``, ``baseline``, ``gamma_t_weighting``, ...: the fields of ``WeightOptions``; the
        baseline is ``None`` (the paper's raw weights, the estimators' own) unless given
    """
    rewards = trajectories().rewards
    lengths = np.full(len(rewards), HORIZON)
    weight_options = WeightOptions(**{"baseline": None, **options})
    result = step_weights(rewards.reshape(-1), lengths, gamma=gamma, beta=beta, options=weight_options)
    return (result.weights * result.gamma_t_factors).reshape(-1, HORIZON)


def value_fixed_point(policy: ActorCriticPolicy, step_weights: np.ndarray) -> np.ndarray:
    """
    The state values a baseline fitted by MSE to ``step_weights`` converges to: per state, the mean weight over all
    visits, ``argmin_V E[sum_t (V(s_t) - w_t)^2]``.

    :return: shape (2,)
    """
    table = trajectories()
    with th.no_grad():
        probability = trajectory_probabilities(policy, table).numpy()
    visits = [(probability[:, None] * (table.states == s)) for s in (0, 1)]
    return np.array([(v * step_weights).sum() / v.sum() for v in visits])


def policy_log_probs(policy: ActorCriticPolicy) -> th.Tensor:
    """
    :param policy: SB3 policy on the one-hot observations; for exact results, a float64 copy (``policy.double()``)
    :return: ``log pi(a | s)`` as a (2, 2) tensor [s, a], differentiable in the policy's parameters
    """
    one_hot = th.eye(2, dtype=next(policy.parameters()).dtype, device=policy.device)
    # The policy's own modules; SB3's observation preprocessing (a float32 cast, here) is left out for float64.
    latent_pi = policy.mlp_extractor.forward_actor(policy.pi_features_extractor(one_hot))
    return policy._get_action_dist_from_latent(latent_pi).distribution.logits


def trajectory_log_probs(policy: ActorCriticPolicy, table: Trajectories) -> th.Tensor:
    """:return: (K, HORIZON) tensor of ``log pi(a_t | s_t)`` along every trajectory"""
    log_pi = policy_log_probs(policy)
    return log_pi[th.as_tensor(table.states), th.as_tensor(table.actions)]


def trajectory_probabilities(policy: ActorCriticPolicy, table: Trajectories) -> th.Tensor:
    """:return: (K,) tensor of P(tau) under the env and the policy, differentiable"""
    return th.as_tensor(table.env_probability) * trajectory_log_probs(policy, table).double().sum(dim=1).exp()


def discounted_returns(table: Trajectories, gamma: float) -> np.ndarray:
    """:return: ``R(tau) = sum_t gamma^t r_t`` of every trajectory"""
    return table.rewards @ (gamma ** np.arange(HORIZON))


def exact_gradient(policy: ActorCriticPolicy, beta: float, gamma: float) -> np.ndarray:
    """
    The exact gradient of ``J_beta = E[beta * exp(beta * R(tau))]`` (``E[R(tau)]`` at ``beta == 0``), by autograd
    on the exact expectation over all trajectories.

    :return: the gradient, flattened over the policy's action-net parameters (float64)
    """
    table = trajectories()
    returns = th.as_tensor(discounted_returns(table, gamma))
    utility = returns if beta == 0 else beta * th.exp(beta * returns)
    objective = (trajectory_probabilities(policy, table) * utility).sum()
    return _flat_grad(objective, policy).numpy()


def expected_estimate(policy: ActorCriticPolicy, step_weights: np.ndarray) -> np.ndarray:
    """
    The exact expectation ``E[sum_t a_t * grad log pi(a_t | s_t)]`` of an estimator with per-step weights ``a_t``.

    :param step_weights: (K, HORIZON) weights of every step of every trajectory of :func:`trajectories`
    :return: flattened over the policy's action-net parameters (float64)
    """
    table = trajectories()
    probability = trajectory_probabilities(policy, table).detach()
    log_probs = trajectory_log_probs(policy, table).double()
    surrogate = (probability[:, None] * th.as_tensor(step_weights) * log_probs).sum()
    return _flat_grad(surrogate, policy).numpy()


def score_vectors(policy: ActorCriticPolicy) -> np.ndarray:
    """:return: (2, 2, P) array of ``grad log pi(a | s)`` over the action-net parameters, indexed [s, a]"""
    log_pi = policy_log_probs(policy)
    return np.array([[_flat_grad(log_pi[s, a], policy).numpy() for a in (0, 1)] for s in (0, 1)])


def estimate_moments(policy: ActorCriticPolicy, step_weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Exact mean and covariance of the single-episode estimate ``g(tau) = sum_t a_t * grad log pi(a_t | s_t)``.

    :param step_weights: (K, HORIZON) weights of every step of every trajectory
    :return: ``(mean, covariance)`` over the action-net parameters
    """
    table = trajectories()
    with th.no_grad():
        probability = trajectory_probabilities(policy, table).numpy()
    scores = score_vectors(policy)[table.states, table.actions]  # (K, HORIZON, P)
    estimates = np.einsum("kt,ktp->kp", step_weights, scores)
    mean = probability @ estimates
    centred = estimates - mean
    return mean, np.einsum("k,kp,kq->pq", probability, centred, centred)


def _flat_grad(output: th.Tensor, policy: ActorCriticPolicy) -> th.Tensor:
    parameters = list(policy.action_net.parameters())
    grads = th.autograd.grad(output, parameters, retain_graph=True, allow_unused=True)
    return th.cat([g.reshape(-1).double() for g in grads])


def entropic_values(policy: ActorCriticPolicy, beta: float, gamma: float) -> th.Tensor:
    """
    The recursive entropic criterion of the policy, by exact backward induction over the horizon:
    ``V_t(s) = (1/beta) log E[exp(beta (r + gamma V_{t+1}(s')))]`` over the action, the reward and the next state,
    ``V_HORIZON = 0`` (the expectation at ``beta == 0``). Differentiable in the policy's parameters (value iteration
    through autograd).

    :return: (HORIZON + 1, 2) tensor [t, s]
    """
    log_pi = policy_log_probs(policy).double()
    values = [th.zeros(2, dtype=th.float64)]
    for _ in range(HORIZON):
        later = values[0]
        row = []
        for s in (0, 1):
            exponents, outcomes = [], []
            for a, outcome, nxt in product((0, 1), (0, 1), (0, 1)):
                p = (HIGH[s, a] if outcome else 1 - HIGH[s, a]) * (NEXT_IS_1[s, a] if nxt else 1 - NEXT_IS_1[s, a])
                outcomes.append(REWARDS[s, a, outcome] + gamma * later[nxt])
                exponents.append(log_pi[s, a] + float(np.log(p)))
            y, log_p = th.stack(outcomes), th.stack(exponents)
            row.append((log_p.exp() * y).sum() if beta == 0 else th.logsumexp(beta * y + log_p, dim=0) / beta)
        values.insert(0, th.stack(row))
    return th.stack(values)


def td_errors(values: np.ndarray, gamma: float) -> np.ndarray:
    """
    ``r_t + gamma V_{t+1}(s_{t+1}) - V_t(s_t)`` along every trajectory (``V_HORIZON = 0``: the last step has no next).

    :param values: (HORIZON + 1, 2) array [t, s], e.g. :func:`entropic_values`
    :return: (K, HORIZON)
    """
    table = trajectories()
    t = np.arange(HORIZON)
    later = np.zeros_like(table.rewards)
    later[:, :-1] = values[t[1:], table.states[:, 1:]]
    return table.rewards + gamma * later - values[t, table.states]

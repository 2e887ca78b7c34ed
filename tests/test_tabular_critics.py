"""
Each LinEx member's own ``train``, on a tabular critic, reaches the dynamic programme's values.

The grids' observations are one-hot cells, so ``net_arch=[]`` makes a critic linear in the one-hot cell (and, for the
continuous members, in the action): a table. Its replay buffer is replaced by one fixed batch holding every outcome of
every non-terminal (s, a) as often as its probability says (the grid's moves have probabilities in steps of 1/40), so
the member's own update (its targets, its LinEx loss, its optimiser, its target network and, for the actor-critics,
its actor) runs on the exact expected loss: nothing in the check is a copy of the member's maths. The learning rate
decays as SB3 schedules do (``progress_remaining``, set as ``learn`` sets it), so the fit settles on the fixed point.
The DP is :func:`grid_dp.solve`, value iteration on the grid's own transition lists.
"""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_rsreinforce import RSDDPG, RSDQN, RSSAC, RSTD3
from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp
from tests.test_rsdqn import entropic_optimum

pytestmark = pytest.mark.slow  # 2 to 5 CPU-s a case


def every_outcome(env: SlipperyGridEnv, actions: int) -> list[tuple[int, int, int, float, float]]:
    """:return: ``(s, a, s', r, done)`` rows, each outcome of each non-terminal (s, a) ``40 p`` times"""
    rows = []
    for cell in range(env.n_cells):
        for action in range(actions) if not env.terminal(cell) else ():
            for probability, target, reward in env.transitions(cell, action):
                rows += [(cell, action, target, reward, float(env.terminal(target)))] * round(40 * probability)
    return rows


def fixed_batch(env: SlipperyGridEnv, rows: list, actions: np.ndarray) -> ReplayBufferSamples:
    cells, _, targets, rewards, dones = map(np.array, zip(*rows, strict=True))
    one_hot = np.eye(env.n_cells, dtype=np.float32)
    return ReplayBufferSamples(
        observations=th.as_tensor(one_hot[cells]),
        actions=th.as_tensor(actions),
        next_observations=th.as_tensor(one_hot[targets]),
        dones=th.as_tensor(dones[:, None], dtype=th.float32),
        rewards=th.as_tensor(rewards[:, None], dtype=th.float32),
    )


def train_on(agent, batch: ReplayBufferSamples, rounds: int, steps: int, between=None) -> None:
    """The member's own ``train``, ``rounds`` times ``steps`` gradient steps on ``batch``, the schedule's progress
    falling from 1 to 0 as in ``learn``."""
    agent.set_logger(configure(None, []))
    agent.replay_buffer.sample = lambda *args, **kwargs: batch
    for k in range(rounds):
        agent._current_progress_remaining = 1 - k / rounds
        agent.train(gradient_steps=steps, batch_size=len(batch.rewards))
        if between is not None:
            between()


def decaying(start: float):
    """A learning-rate schedule from ``start`` down to ``start / 100``, geometric in the progress."""
    return lambda progress_remaining: start * 0.01 ** (1 - progress_remaining)


def test_rsdqns_own_update_reaches_the_entropic_optimum_of_the_grid():
    # The target network is copied every 10 gradient steps, as target_update_interval does in learn (which counts env
    # steps, and there are none here). At beta -0.5, the exponential side, the slow one to converge (at 0.5 the same
    # update reaches 1e-6 and the actor-critics' check below takes that side). Measured: the largest error 1.0e-3;
    # the untrained table is 10.6 away.
    beta = -0.5
    env = SlipperyGridEnv()
    *_, terminal = model = grid_dp.model(env)
    rows = every_outcome(env, 4)
    batch = fixed_batch(env, rows, np.array([row[1] for row in rows])[:, None])
    agent = RSDQN(
        "MlpPolicy", env, beta=beta, gamma=1.0, learning_rate=decaying(1.0), policy_kwargs={"net_arch": []}, seed=0
    )  # fmt: skip
    one_hot = th.eye(env.n_cells)
    optimum = entropic_optimum(model, beta, 1.0)
    with th.no_grad():
        assert np.abs(agent.q_net(one_hot).numpy() - optimum)[~terminal].max() > 5.0  # untrained
    train_on(agent, batch, 400, 10, lambda: agent.q_net_target.load_state_dict(agent.q_net.state_dict()))
    with th.no_grad():
        q = agent.q_net(one_hot).numpy()
    np.testing.assert_allclose(q[~terminal], optimum[~terminal], atol=2e-3)
    values, _ = grid_dp.solve(env, beta)
    np.testing.assert_allclose(q.max(axis=1)[~terminal], values[~terminal], atol=2e-3)
    greedy = q.argmax(axis=1)
    assert np.all(optimum[np.arange(env.n_cells), greedy] >= optimum.max(axis=1) - 4e-3)  # an optimal action, or a tie
    risk_neutral, _ = grid_dp.solve(env, 0.0)
    assert np.abs(values - risk_neutral)[~terminal].max() > 0.5  # the mean's fixed point would fail the check


class IgnoredAction(gym.ActionWrapper):
    """A grid with slip 1 (every move random) and a continuous action that changes nothing."""

    def __init__(self, env: SlipperyGridEnv):
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def action(self, action: np.ndarray) -> int:
        return 0


@pytest.mark.parametrize(("algorithm", "beta"), [(RSSAC, -0.1), (RSTD3, -0.1), (RSDDPG, -0.1), (RSTD3, 0.5)])
def test_the_actor_critics_own_update_reaches_the_entropic_value_of_a_random_walk(algorithm, beta):
    # The walk's moves ignore the action, so Q(s, a) = V(s), the entropic value of the walk: Q = w . onehot(s) + v a + b
    # with v = 0. Each outcome is in the batch twice, at actions a and -a, so the batch's actions carry no signal and
    # v = 0 is the fit's fixed point (one-signed actions would let sampling noise set v, and the actor would exploit
    # it). RSSAC at a fixed temperature of 0 (the soft term is the hand check's, in test_rssac.py); each member's own
    # target network, by Polyak averaging at tau = 0.5, its twin critics' minimum and (RSTD3) smoothing noise.
    # Measured: the largest error 7e-7 to 3e-5 (RSSAC and RSDDPG at 0.5, not run: 7e-5 and 9e-5); the untrained critic
    # is 9.8 to 18.5 away.
    env = SlipperyGridEnv(layout=("S..G", "HHHH"), slip=1.0)
    rows = [row for row in every_outcome(env, 1) for _ in range(2)]
    half = np.random.default_rng(0).uniform(-1.0, 1.0, size=(len(rows) // 2, 1)).astype(np.float32)
    batch = fixed_batch(env, rows, np.stack([half, -half], axis=1).reshape(-1, 1))
    extra = {"ent_coef": 0.0} if algorithm is RSSAC else {}
    agent = algorithm(
        "MlpPolicy", IgnoredAction(env), beta=beta, gamma=1.0, tau=0.5, learning_rate=decaying(0.5),
        policy_kwargs={"net_arch": []}, seed=0, **extra,
    )  # fmt: skip
    values, _ = grid_dp.solve(env, beta)
    walking = np.array([not env.terminal(cell) for cell in range(env.n_cells)])
    one_hot, zeros = th.eye(env.n_cells), th.zeros(env.n_cells, 1)
    with th.no_grad():
        assert np.abs(th.cat(agent.critic(one_hot, zeros), dim=1).numpy() - values[:, None])[walking].max() > 3.0
    train_on(agent, batch, 50, 15)
    with th.no_grad():
        for action in (-1.0, 0.0, 1.0):  # every critic, at every action
            q = th.cat(agent.critic(one_hot, zeros + action), dim=1).numpy()
            np.testing.assert_allclose(q[walking], np.repeat(values[walking, None], q.shape[1], axis=1), atol=1e-3)
    risk_neutral, _ = grid_dp.solve(env, 0.0)
    assert np.abs(values - risk_neutral)[walking].max() > 0.5

"""
A fixed-seed run of RSReinforce against a plain reference implementation of the same algorithm, side by side:
the same initial policy, the same random streams, and the algorithm written out in the simplest way (one env,
a Python loop over steps, returns by hand, the mean loss, one Adam step). Speed work that changes what is
learned fails here.
"""

import copy
import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.utils import obs_as_tensor

from sb3_rsreinforce import RSReinforce
from tests.hand import reward_to_go_by_hand


def reference_updates(
    policy, env: gym.Env, first_obs, beta: float, gamma: float, n_episodes: int, updates: int, centred: bool
):
    obs = first_obs
    for _ in range(updates):
        observations, actions, episodes = [], [], []
        for _ in range(n_episodes):
            rewards, done = [], False
            while not done:
                with th.no_grad():
                    action = policy.get_distribution(obs_as_tensor(obs[None], policy.device)).get_actions()
                observations.append(obs)
                actions.append(int(action[0]))
                obs, reward, terminated, truncated, _ = env.step(int(action[0]))
                rewards.append(float(np.float32(reward)))  # the VecEnv hands rewards over as float32
                done = terminated or truncated
            obs, _ = env.reset()
            episodes.append(rewards)
        weights = []
        for rewards in episodes:
            to_go = reward_to_go_by_hand(rewards, gamma)
            weights += [beta * math.expm1(beta * r) if centred else beta * math.exp(beta * r) for r in to_go]
        log_prob = policy.get_distribution(th.as_tensor(np.array(observations))).log_prob(th.as_tensor(actions))
        loss = -(th.as_tensor(weights, dtype=th.float32) * log_prob).mean()
        policy.optimizer.zero_grad()
        loss.backward()
        policy.optimizer.step()
    return policy


@pytest.mark.parametrize(("beta", "options"), [(-0.05, {}), (0.02, {"baseline": None})])
def test_learned_parameters_match_the_reference_implementation(beta, options):
    """The default (centred weights, ``beta * expm1(beta * R_t)``) and the paper's raw weights."""
    model = RSReinforce("MlpPolicy", "CartPole-v1", beta=beta, gamma=0.97, n_episodes=4, seed=3, device="cpu", **options)
    reference_policy = copy.deepcopy(model.policy)  # same initial weights and optimizer state
    torch_state = th.get_rng_state()
    reference_env = gym.make("CartPole-v1")
    first_obs, _ = reference_env.reset(seed=3)  # what the model's DummyVecEnv does for env 0 with seed 3
    for _ in range(3):  # three rollouts, three updates
        model.learn(1, reset_num_timesteps=False)  # the first call resets the env anyway (no last observation)
    assert model._n_updates == 3

    initial = copy.deepcopy(reference_policy.state_dict())
    th.set_rng_state(torch_state)
    reference_updates(reference_policy, reference_env, first_obs, beta, 0.97, n_episodes=4, updates=3, centred=not options)
    for learned, expected in zip(model.policy.state_dict().values(), reference_policy.state_dict().values(), strict=True):
        np.testing.assert_allclose(learned.numpy(), expected.numpy(), rtol=1e-5, atol=1e-6)
    # ...and learning happened: the action head moved.
    assert not th.allclose(initial["action_net.weight"], reference_policy.state_dict()["action_net.weight"])

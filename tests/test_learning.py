"""Learning tests: fixed seeds, small budgets, thresholds with margin."""

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rsreinforce import RSReinforce, make_gymnasium_vec_env
from sb3_rsreinforce.envs import RiskyChoiceEnv

pytestmark = pytest.mark.slow


class SafeProbability(BaseCallback):
    """P(safe action) of the current policy before every rollout."""

    def __init__(self):
        super().__init__()
        self.history: list[float] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.history.append(RiskyChoiceEnv.action_probability(self.model.policy, RiskyChoiceEnv.SAFE))


def train_risky_choice(
    beta: float, seed: int, updates: int, n_envs: int = 1, **kwargs: object
) -> tuple[RSReinforce, np.ndarray]:
    """P(safe) before each of ``updates`` updates of the defaults (10 episodes each) on ``n_envs`` envs."""
    env = RiskyChoiceEnv() if n_envs == 1 else make_vec_env(RiskyChoiceEnv, n_envs=n_envs, seed=seed)
    model = RSReinforce("MlpPolicy", env, beta=beta, seed=seed, **kwargs)
    recorder = SafeProbability()
    model.learn(updates * model.n_episodes, callback=recorder)
    return model, np.array(recorder.history)


def test_risky_choice_env_certainty_equivalents():
    env = RiskyChoiceEnv()
    assert env.certainty_equivalents(0.0) == (1.0, pytest.approx(1.2))
    safe, risky = env.certainty_equivalents(-1.0)
    assert safe == 1.0 and risky == pytest.approx(-np.log(0.5 + 0.5 * np.exp(-2.4)))
    assert env.certainty_equivalents(-1.0)[1] < 1.0 < env.certainty_equivalents(-0.1)[1]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize(
    ("beta", "expected"), [(-1.0, RiskyChoiceEnv.SAFE), (0.0, RiskyChoiceEnv.RISKY), (0.5, RiskyChoiceEnv.RISKY)]
)
def test_risk_averse_beta_takes_the_sure_reward_others_the_gamble(beta, expected, seed):
    # Gamble: 0 or 2.4 with probability 1/2 (mean 1.2); sure reward: 1. Certainty equivalent of the gamble
    # at beta = -1: 0.61 < 1, so the exponential criterion prefers the sure reward; at beta >= 0 the gamble.
    # 10 envs: a batch is one step (seeds 0 to 3 all ended above 0.997 when this was written). Untrained, P(safe) is
    # 0.500 and 0.499 at seeds 0 and 1 (measured): below the threshold of 0.95 either way.
    model, p_safe = train_risky_choice(beta, seed, updates=300, n_envs=10)
    p_expected = p_safe if expected == RiskyChoiceEnv.SAFE else 1 - p_safe
    assert p_expected[-1] > 0.95
    assert model.predict(np.ones((1, 1), dtype=np.float32), deterministic=True)[0][0] == expected


def test_default_optimizer_keeps_the_learned_risk_averse_choice():
    # The failure mode of plain Adam with same-sign weights (the paper's raw weights, baseline=None): after converging,
    # the policy drifts off its arm. Seed 3, one env, measured: P(safe) after update 300 falls to 0.180 with plain Adam
    # (policy_kwargs=dict(optimizer_kwargs=dict(amsgrad=False))) and stays at 0.907 or more with the default AMSGrad;
    # untrained 0.500. With the default centred weights plain Adam stays too (1.000), so they would not test the
    # optimizer.
    _, p_safe = train_risky_choice(-1.0, 3, updates=1000, baseline=None)
    assert p_safe[300:].min() > 0.8


def test_learns_cartpole():
    # The documented settings (zoo_configs/rsreinforce.yml, CartPole-v1): the defaults with beta = -0.01, on gymnasium's
    # native vector env of 10 CartPoles (one episode from each per batch of the default 10: the same estimator, a
    # ninth of the CPU time of one env), seed 0 and 40% of the documented budget, on the session's one torch thread
    # (conftest.py: the thread count changes float rounding, and a learning run amplifies it). Evaluated with sampled
    # actions (a deterministic untrained policy can balance the pole: 397.5 at seed 0), mean of 20 episodes, seeds 0-4
    # (measured): untrained 22.1, 21.7, 21.4, 18.0, 19.6; trained 157.3, 178.9, 166.3, 201.6, 175.2; the threshold 100.
    # The full budget on one env is the README's main job (examples/quickstart.py, 95k steps: 400.6 for seed 0 on one
    # thread); the defaults study (docs/guide/defaults.md) measures five seeds.
    env = make_gymnasium_vec_env("CartPole-v1", 10, "vector_entry_point", seed=0)
    model = RSReinforce("MlpPolicy", env, beta=-0.01, seed=0, device="cpu")
    model.learn(40_000)  # whole episodes overshoot by less than one batch of 10 x 500 steps
    assert model.num_timesteps <= 45_000
    test_env = make_vec_env("CartPole-v1", seed=1000)
    mean_return, _ = evaluate_policy(model, test_env, n_eval_episodes=20, deterministic=False)
    print(f"CartPole-v1 seed 0: {model.num_timesteps} steps, evaluation with sampled actions {mean_return:.1f}")
    assert mean_return >= 100
    assert len(model.ep_info_buffer) == 100  # VecMonitor's episode statistics reach the algorithm

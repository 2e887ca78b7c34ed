"""RSSAC: SAC exactly at beta = 0, the soft LinEx maths' exact fixed point (tabular, against a soft entropic DP), one
update of RSSAC's own built by hand, the actor's direction against the exact gradient, the optimum it learns on a
continuous task, SB3's contract and clear errors. RSSAC's own train on a tabular critic: tests/test_tabular_critics.py."""

import copy
import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.env_util import make_vec_env

from sb3_rsreinforce import RSSAC
from sb3_rsreinforce.common import entropic
from sb3_rsreinforce.common import reference as tabular
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.envs import GaussianChoiceEnv, SlipperyGridEnv, grid_dp
from tests.soft_mdp import actor_comparison
from tests.test_rsdqn import entropic_optimum, one_step_gamble

SMALL = {
    "learning_starts": 100, "buffer_size": 5000, "batch_size": 32, "seed": 3, "device": "cpu",
    "policy_kwargs": {"net_arch": [16]},
}  # fmt: skip


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_at_beta_zero_rssac_is_sac_seed_for_seed():
    ours = RSSAC("MlpPolicy", "Pendulum-v1", beta=0.0, **SMALL).learn(250)
    theirs = SAC("MlpPolicy", "Pendulum-v1", **SMALL).learn(250)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    assert ours._n_updates == theirs._n_updates == 150 and th.equal(ours.log_ent_coef, theirs.log_ent_coef)


def test_sacs_positional_call_means_the_same_for_rssac():
    arguments = ("MlpPolicy", "Pendulum-v1", 5e-4, 2000, 50, 16, 0.02, 0.9, 2, 3)
    names = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps")
    sac, rssac = SAC(*arguments), RSSAC(*arguments)
    assert [getattr(rssac, name) for name in names] == [getattr(sac, name) for name in names] == [
        5e-4, 2000, 50, 16, 0.02, 0.9, 3
    ]  # fmt: skip
    assert rssac.train_freq == sac.train_freq and rssac.beta == -0.01


def test_soft_values_by_hand_and_the_boltzmann_policy_is_best_when_risk_averse():
    q = np.array([[1.0, 0.0], [2.0, 2.0]])
    alpha = 0.5
    np.testing.assert_allclose(tabular.soft_maximum(q, alpha), [0.5 * math.log(math.exp(2) + 1), 2 + 0.5 * math.log(2)])
    np.testing.assert_array_equal(tabular.soft_maximum(q, 0.0), [1.0, 2.0])
    policy = tabular.boltzmann_policy(q, alpha)
    np.testing.assert_allclose(policy[0], [math.exp(2) / (math.exp(2) + 1), 1 / (math.exp(2) + 1)])
    for beta in (-2.0, -0.3, 0.0, 0.3, 2.0):  # Q - alpha log pi is the same for every action: no risk left
        np.testing.assert_allclose(entropic.soft_state_value(q, policy, alpha, beta), tabular.soft_maximum(q, alpha))
    # By hand: pi = (0.5, 0.5) in state 0 at beta = -1: -log(0.5 e^-(1 + 0.5 log 2) + 0.5 e^-(0.5 log 2))
    by_hand = -math.log(0.5 * math.exp(-(1 + 0.5 * math.log(2))) + 0.5 * math.exp(-0.5 * math.log(2)))
    assert entropic.soft_state_value(q, np.full((2, 2), 0.5), alpha, -1.0)[0] == pytest.approx(by_hand)
    others = np.random.default_rng(0).dirichlet(np.ones(2), size=(200, 2))
    for beta in (-2.0, -0.3, 0.0):
        values = np.array([entropic.soft_state_value(q, other, alpha, beta) for other in others])
        assert (values <= tabular.soft_maximum(q, alpha) + 1e-12).all()
        assert (values < tabular.soft_maximum(q, alpha) - 1e-3).mean() > 0.9


@pytest.mark.parametrize("beta", [-1.0, 0.5])
def test_the_soft_linex_iteration_of_a_one_step_gamble_gives_its_certainty_equivalents_by_hand(beta):
    probabilities, rewards, terminal = one_step_gamble()
    q = tabular.linex_q_iteration(probabilities, rewards, terminal, beta, 1.0, alpha=0.3)
    assert q[0, 0] == pytest.approx(1.0, abs=1e-8)  # the next state is terminal: no next action, no bonus
    assert q[0, 1] == pytest.approx(math.log(0.5 + 0.5 * math.exp(2.4 * beta)) / beta, abs=1e-8)


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("beta", [-0.5, 0.5])
def test_the_soft_linex_iteration_with_the_next_action_inside_converges_to_the_soft_entropic_optimum(beta, gamma):
    probabilities, rewards, terminal = model = grid_dp.model(SlipperyGridEnv())
    alpha = 0.3
    q = tabular.linex_q_iteration(probabilities, rewards, terminal, beta, gamma, alpha=alpha)
    optimum = entropic_optimum(model, beta, gamma, alpha)
    np.testing.assert_allclose(q, optimum, atol=1e-6)
    for shift, moved in ((0.0, False), (0.1, True)):  # the expected LinEx gradient vanishes there, and not elsewhere
        targets, weights = tabular.sampled_action_targets(probabilities, rewards, terminal, optimum + shift, gamma, alpha)
        step, _ = tabular.expected_linex_step(targets, weights, optimum + shift, beta)
        assert (np.max(np.abs(step)) > 0.05) if moved else (np.max(np.abs(step)) < 1e-9)
    hard = entropic_optimum(model, beta, gamma)
    assert np.all(optimum >= hard - 1e-9) and np.max(optimum - hard) > 0.05  # the entropy bonus is worth something


def linex(errors: th.Tensor, beta: float) -> th.Tensor:
    """The LinEx loss by its formula, 2 (exp(beta u) - 1 - beta u) / beta^2, element by element."""
    return 2 * (th.exp(beta * errors) - 1 - beta * errors) / beta**2


@pytest.mark.slow  # 2 CPU-s
def test_one_update_at_beta_away_from_zero_is_the_hand_built_one():
    # SAC's step at beta -0.5, rebuilt from its parts on copies of the networks, with the same random draws: the
    # temperature's step first, then the twin critics fitted to r + gamma (min Q_target(s', a') - alpha log pi(a'|s'))
    # by the LinEx loss written out (summed over the critics and halved, as SAC sums and halves its MSEs), then the
    # actor's step on the updated critics, then the target networks' Polyak step at tau.
    model = RSSAC("MlpPolicy", "Pendulum-v1", beta=-0.5, **{**SMALL, "learning_starts": 0}).learn(64)
    data = model.replay_buffer.sample(32)
    rate = model.lr_schedule(1.0)
    actor, critic, critic_target = (copy.deepcopy(net) for net in (model.actor, model.critic, model.critic_target))
    start = copy.deepcopy(model.critic)
    log_alpha = model.log_ent_coef.detach().clone().requires_grad_(True)
    optimizers = [th.optim.SGD(params, lr=rate) for params in (actor.parameters(), critic.parameters(), [log_alpha])]
    model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer = (
        th.optim.SGD(params, lr=rate) for params in (model.actor.parameters(), model.critic.parameters(), [model.log_ent_coef])
    )  # SGD: a first Adam step is lr times the gradient's sign, the same for any loss of the same slopes' signs

    th.manual_seed(7)
    actions, log_prob = actor.action_log_prob(data.observations)
    alpha = th.exp(log_alpha.detach())
    alpha_loss = -(log_alpha * (log_prob.reshape(-1, 1) + model.target_entropy).detach()).mean()
    optimizers[2].zero_grad()
    alpha_loss.backward()
    optimizers[2].step()
    with th.no_grad():
        next_actions, next_log_prob = actor.action_log_prob(data.next_observations)
        q1, q2 = critic_target(data.next_observations, next_actions)
        soft = th.minimum(q1, q2) - alpha * next_log_prob.reshape(-1, 1)
        targets = data.rewards + (1 - data.dones) * model.gamma * soft
    critic_loss = 0.5 * sum(linex(targets - q, -0.5).mean() for q in critic(data.observations, data.actions))
    optimizers[1].zero_grad()
    critic_loss.backward()
    optimizers[1].step()
    actor_loss = (alpha * log_prob.reshape(-1, 1) - th.minimum(*critic(data.observations, actions))).mean()
    optimizers[0].zero_grad()
    actor_loss.backward()
    optimizers[0].step()
    with th.no_grad():
        for target, online in zip(critic_target.parameters(), critic.parameters(), strict=True):
            target.mul_(1 - model.tau).add_(model.tau * online)

    before = {name: value.clone() for name, value in model.policy.state_dict().items()}
    model.replay_buffer.sample = lambda *args, **kwargs: data  # type: ignore[method-assign]
    th.manual_seed(7)
    model.train(gradient_steps=1, batch_size=32)
    for mine, hand in ((model.actor, actor), (model.critic, critic), (model.critic_target, critic_target)):
        for name, value in hand.state_dict().items():
            assert th.allclose(mine.state_dict()[name], value, atol=1e-6), name
    assert model.log_ent_coef.item() == pytest.approx(log_alpha.item(), abs=1e-7)
    changed = [name for name, value in model.policy.state_dict().items() if not th.equal(value, before[name])]
    assert any(name.startswith("actor.") for name in changed) and any(name.startswith("critic.") for name in changed)
    # the check tells the LinEx step from SAC's: the same step with SAC's MSE moves the critics elsewhere
    mse = 0.5 * sum(((targets - q) ** 2).mean() for q in start(data.observations, data.actions))
    mse.backward()
    with th.no_grad():
        pairs = zip(start.parameters(), model.critic.parameters(), strict=True)
        apart = max((value - rate * value.grad - mine).abs().max().item() for value, mine in pairs)
    assert apart > 1e-4  # measured: 0.033, against the tolerance of 1e-6 above


@pytest.mark.parametrize("gamma", [1.0, 0.9])
def test_at_beta_zero_sacs_actor_update_is_the_exact_gradient_of_the_soft_value(gamma):
    cosine, ratio = actor_comparison(0.0, gamma)
    assert cosine == pytest.approx(1.0, abs=1e-9) and ratio == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("beta", [-0.5, 0.5])
def test_away_from_beta_zero_the_actor_update_is_biased_by_a_measured_amount(beta):
    cosine, ratio = actor_comparison(beta, 0.9)
    assert cosine < 1 - 1e-6 or abs(ratio - 1.0) > 1e-4  # not the exact gradient (docs/modules/rssac.md: the table)...
    assert cosine > 0.9  # ...but close in direction


@pytest.mark.parametrize("beta", [0.0, -0.75, -1.0, -2.0, -3.0])
def test_the_gaussian_choices_optimum_is_the_argmax_of_its_certainty_equivalent(beta):
    env = GaussianChoiceEnv(horizon=3, noise=2.0)
    grid = np.linspace(-1.0, 1.0, 2001)
    assert env.optimal_action(beta) == pytest.approx(grid[np.argmax(env.certainty_equivalent(grid, beta))], abs=1e-3)


def test_the_gaussian_choices_rewards_have_the_certainty_equivalent_of_the_formula():
    env = GaussianChoiceEnv(horizon=3, noise=2.0)
    env.reset(seed=0)
    action = np.array([0.3], dtype=np.float32)
    assert [env.step(action)[2] for _ in range(3)] == [False, False, True]
    rewards = np.array([env.step(action)[1] for _ in range(20_000)])  # the same reward law past the end
    assert np.log(np.mean(np.exp(-rewards))) / -1 == pytest.approx(float(env.certainty_equivalent(0.3, -1.0)), abs=0.05)
    assert np.std(rewards) == pytest.approx(float(env.spread(0.3)), rel=0.02) and np.mean(rewards) == pytest.approx(
        0.3, abs=0.03
    )


def test_the_gaussian_choices_optimum_is_its_certainty_equivalents():
    # RSSAC learning it (beta -2: -0.5), and SAC its mean's (1), through a vector env: tests/test_vec_env.py
    env = GaussianChoiceEnv(horizon=1)
    assert env.optimal_action(-2.0) == -0.5 and env.optimal_action(0.0) == 1.0 and env.optimal_action(-1.0) == 0.0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"beta": math.inf}, ValueError, "beta must be a finite real number"),
        ({"beta": None}, TypeError, "beta"),
        ({"cvar_alpha": 1.5}, ValueError, r"cvar_alpha must be in \(0, 1\]"),
        ({"gamma": -0.1}, ValueError, r"gamma must be in \[0.0, 1.0\]"),
    ],
)
def test_bad_input_raises_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        RSSAC("MlpPolicy", "Pendulum-v1", **kwargs)


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_save_load_keeps_beta_the_networks_and_the_temperature(tmp_path):
    model = RSSAC("MlpPolicy", "Pendulum-v1", beta=-0.2, **SMALL).learn(250)
    model.save(tmp_path / "model")
    loaded = RSSAC.load(tmp_path / "model", policy_kwargs=SMALL["policy_kwargs"])
    assert loaded.beta == -0.2 and th.equal(loaded.log_ent_coef, model.log_ent_coef)
    observations = np.random.default_rng(0).normal(size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0], loaded.predict(observations, deterministic=True)[0]
    )
    loaded.set_env(make_vec_env("Pendulum-v1", n_envs=1, seed=1))
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 350


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_the_risk_tags_and_the_run_header_reach_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = RSSAC("MlpPolicy", GaussianChoiceEnv(horizon=2), beta=-0.5, tensorboard_log=str(tmp_path), **SMALL)
    model.learn(300, log_interval=1)
    [run] = tmp_path.iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "rollout/ep_rew_cvar", "train/grad_norm", "train/beta"} <= tags
    assert {"train/ent_coef", "train/ent_coef_loss", "train/critic_loss"} <= tags  # SAC's own
    assert run.name.startswith("RSSAC_") and model._tensorboard_run == str(run)


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_her_dict_observations_and_vecnormalize(tmp_path):
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.envs import BitFlippingEnv
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    her = {"replay_buffer_class": HerReplayBuffer, "replay_buffer_kwargs": {"n_sampled_goal": 2}}
    env = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    model = RSSAC("MultiInputPolicy", env, beta=-0.3, **her, **SMALL).learn(300)
    assert isinstance(model.replay_buffer, HerReplayBuffer) and model._n_updates == 200
    batch = model.replay_buffer.sample(64)
    achieved = batch.next_observations["achieved_goal"].numpy()
    desired = batch.observations["desired_goal"].numpy()
    relabelled = (achieved == desired).all(axis=1)  # HER's virtual goals: reached, reward 0
    assert relabelled.any() and (batch.rewards.numpy().ravel()[relabelled] == 0).all()
    model.save(tmp_path / "her")
    assert RSSAC.load(tmp_path / "her", env=env).replay_buffer_class is HerReplayBuffer

    env = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_reward=False)
    model = RSSAC("MlpPolicy", env, beta=-0.1, **SMALL).learn(200)
    assert model.get_vec_normalize_env() is env and env.obs_rms.count == pytest.approx(201, abs=1e-3)  # + the reset


def test_a_critic_error_whose_exponential_overflows_is_a_clear_error_not_a_nan():
    env = make_vec_env(GaussianChoiceEnv, n_envs=1, seed=0, env_kwargs={"horizon": 1, "noise": 1e3})
    model = RSSAC("MlpPolicy", env, beta=-1.0, **SMALL)
    with pytest.raises(ExponentialWeightError, match="critic error"):
        model.learn(300)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())

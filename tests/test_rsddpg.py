"""RSDDPG: DDPG exactly at beta = 0, DDPG's positional order and settings, the optimum it learns where the answer
is known, and the LinEx critic in place of DDPG's MSE."""

import copy

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DDPG
from stable_baselines3.common.env_util import make_vec_env

from sb3_rsreinforce import RSDDPG
from sb3_rsreinforce.envs import GaussianChoiceEnv

SMALL = {
    "learning_starts": 100, "buffer_size": 5000, "batch_size": 32, "seed": 3, "device": "cpu",
    "policy_kwargs": {"net_arch": [16]},
}  # fmt: skip


def test_at_beta_zero_rsddpg_is_ddpg_seed_for_seed():
    ours = RSDDPG("MlpPolicy", "Pendulum-v1", beta=0.0, **SMALL).learn(250)
    theirs = DDPG("MlpPolicy", "Pendulum-v1", **SMALL).learn(250)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    assert ours._n_updates == theirs._n_updates == 150


def test_ddpgs_positional_call_and_its_settings_of_td3s_tricks_mean_the_same_for_rsddpg():
    arguments = ("MlpPolicy", "Pendulum-v1", 5e-4, 2000, 50, 16, 0.02, 0.9, 2, 3)
    names = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps")
    names += ("policy_delay", "target_policy_noise", "target_noise_clip")
    ddpg, rsddpg = DDPG(*arguments), RSDDPG(*arguments)
    assert [getattr(rsddpg, name) for name in names] == [getattr(ddpg, name) for name in names] == [
        5e-4, 2000, 50, 16, 0.02, 0.9, 3, 1, 0.1, 0.0
    ]  # fmt: skip
    assert len(rsddpg.critic.q_networks) == len(ddpg.critic.q_networks) == 1 and rsddpg.beta == -0.01
    two = RSDDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"n_critics": 2})
    assert len(two.critic.q_networks) == 2  # n_critics given is kept, as DDPG keeps it


def test_one_update_fits_the_critic_by_the_linex_loss_without_smoothing_noise():
    # DDPG's target (no smoothing: the noise is clipped to 0), one critic, the LinEx loss written out: one SGD step of
    # that loss from the same networks gives the same critic, to float precision. SGD, not Adam: a first Adam step is
    # the learning rate times the gradient's sign, the same for any loss whose slopes have the same signs.
    model = RSDDPG("MlpPolicy", "Pendulum-v1", beta=-0.5, **{**SMALL, "learning_starts": 0}).learn(64)
    data = model.replay_buffer.sample(32)
    rate = model.lr_schedule(1.0)
    critic, start = copy.deepcopy(model.critic), copy.deepcopy(model.critic)
    optimizer = th.optim.SGD(critic.parameters(), lr=rate)
    with th.no_grad():
        next_q = model.critic_target(data.next_observations, model.actor_target(data.next_observations))[0]
        target = data.rewards + (1 - data.dones) * model.gamma * next_q
    errors = target - critic(data.observations, data.actions)[0]
    loss = (2 * (th.exp(-0.5 * errors) - 1 + 0.5 * errors) / 0.25).mean()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    state = {key: value.clone() for key, value in model.critic.state_dict().items()}
    model.critic.optimizer = th.optim.SGD(model.critic.parameters(), lr=rate)
    model.actor.optimizer = th.optim.SGD(model.actor.parameters(), lr=0.0)
    model.replay_buffer.sample = lambda *args, **kwargs: data  # type: ignore[method-assign]
    model.train(gradient_steps=1, batch_size=32)
    for name, value in critic.state_dict().items():
        assert not th.equal(value, state[name])
        assert th.allclose(model.critic.state_dict()[name], value, atol=1e-6), name
    # and it tells the LinEx step from DDPG's: an MSE step moves the critic elsewhere (measured: 0.22 apart at the most)
    mse = ((target - start(data.observations, data.actions)[0]) ** 2).mean()
    mse.backward()
    with th.no_grad():
        pairs = zip(start.parameters(), model.critic.parameters(), strict=True)
        apart = max((value - rate * value.grad - mine).abs().max().item() for value, mine in pairs)
    assert apart > 1e-4


@pytest.mark.slow
def test_rsddpg_learns_the_gaussian_choices_risk_averse_optimum():
    # RSTD3's task (tests/test_rstd3.py): the LinEx critic is a + (beta/2)(1+a)^2, whose argmax is -1 - 1/beta = -0.5
    # at beta -2 (DDPG: the mean's, 1). DDPG at 1000 steps: 1.0 at seeds 0-2.
    env = make_vec_env(GaussianChoiceEnv, n_envs=1, seed=0, env_kwargs={"horizon": 1})
    kwargs = {**SMALL, "batch_size": 64, "seed": 0, "gamma": 0.0, "policy_kwargs": {"net_arch": [32, 32]}}
    model = RSDDPG("MlpPolicy", env, beta=-2.0, **kwargs).learn(1500)
    action = model.predict(np.zeros((1, 1), dtype=np.float32), deterministic=True)[0].item()
    # The window, from the criterion: CE(a) = a - (1 + a)^2 here, so |a - a*| < 0.2 is a certainty equivalent within
    # 0.04 of the optimum's -0.75, 2% of the way to the risk-neutral action's -3 (a regret share of 0.018). Untrained
    # at seed 0: -0.179, 0.321 away (CE -0.85), outside it. Seeds 0-9 at 1500 steps:
    # -0.35, -0.56, -0.52, -0.67, -0.63, -0.24, -0.40, -0.71, -0.39, -0.43 (8 of 10 inside; at 2500, 8 of 10 too).
    assert abs(action - GaussianChoiceEnv(horizon=1).optimal_action(-2.0)) < 0.2


def test_save_load_keeps_beta_and_ddpgs_settings_and_the_run_is_named_rsddpg(tmp_path):
    model = RSDDPG("MlpPolicy", "Pendulum-v1", beta=-0.2, tensorboard_log=str(tmp_path / "tb"), **SMALL).learn(150)
    model.save(tmp_path / "model")
    loaded = RSDDPG.load(tmp_path / "model")
    assert (loaded.beta, loaded.policy_delay, loaded.target_noise_clip, len(loaded.critic.q_networks)) == (-0.2, 1, 0.0, 1)
    [run] = (tmp_path / "tb").iterdir()
    assert run.name.startswith("RSDDPG_")

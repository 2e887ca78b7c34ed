"""RSQRDQN: QR-DQN's quantiles, its greedy action by their certainty equivalent; QR-DQN itself at beta = 0."""

import inspect

import numpy as np
import pytest
import torch as th

pytest.importorskip("sb3_contrib")  # the contrib extra (in dev)
from sb3_contrib import QRDQN
from sb3_contrib.qrdqn.policies import QRDQNPolicy
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_rsreinforce import RSQRDQN
from sb3_rsreinforce.common.quantiles import huber_quantile_fixed_point, quantile_certainty_equivalent
from sb3_rsreinforce.envs import RiskyChoiceEnv
from sb3_rsreinforce.rsqrdqn.rsqrdqn import PARENT_DEFAULTS

SMALL = {"learning_starts": 50, "batch_size": 16, "seed": 3, "policy_kwargs": {"net_arch": [16, 16], "n_quantiles": 6}}


def parameters(model) -> list[th.Tensor]:
    return [tensor.clone() for tensor in model.policy.state_dict().values()]


def test_beta_zero_given_qrdqns_defaults_is_qrdqn_seed_for_seed():
    theirs = QRDQN("MlpPolicy", "CartPole-v1", **SMALL).learn(300)
    ours = RSQRDQN("MlpPolicy", "CartPole-v1", beta=0.0, **PARENT_DEFAULTS, **SMALL).learn(300)
    assert ours._n_updates == theirs._n_updates > 50
    assert all(th.equal(a, b) for a, b in zip(parameters(theirs), parameters(ours), strict=True))


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_its_own_update_at_a_vanishing_beta_is_qrdqns_update():
    # beta != 0 runs RSQRDQN's train (the certainty equivalent's argmax in the target): as beta -> 0 it is the mean's
    settings = {**PARENT_DEFAULTS, **SMALL, "target_update_interval": 50}
    theirs = QRDQN("MlpPolicy", "CartPole-v1", **settings).learn(400)
    ours = RSQRDQN("MlpPolicy", "CartPole-v1", beta=1e-9, **settings).learn(400)
    assert ours._n_updates == theirs._n_updates > 80  # and the target network copied 7 times
    assert all(th.equal(a, b) for a, b in zip(parameters(theirs), parameters(ours), strict=True))


def test_three_defaults_are_its_own_and_the_docstring_says_so():
    ours, theirs = inspect.signature(RSQRDQN).parameters, inspect.signature(QRDQN).parameters
    differ = {name for name in theirs if ours[name].default != theirs[name].default}
    assert differ == set(PARENT_DEFAULTS) and all(theirs[name].default == value for name, value in PARENT_DEFAULTS.items())
    text = " ".join((RSQRDQN.__doc__ or "").split())
    assert "learning_rate=1e-3`` (QR-DQN: 5e-5)" in text and "exploration_fraction=0.3`` (0.005)" in text


def hand_set(network, quantiles: np.ndarray) -> None:
    """Make a quantile network output ``quantiles`` ``(n_quantiles, n_actions)`` whatever the observation."""
    last = [module for module in network.modules() if isinstance(module, th.nn.Linear)][-1]
    with th.no_grad():
        last.weight.zero_()
        last.bias.copy_(th.as_tensor(quantiles, dtype=th.float32).reshape(-1))  # the network's view: (N, n_actions)


# action 0: atoms -10 and 10 (mean 0, CE at beta -1: -10 + log 2 = -9.31); action 1: -1 and -1 (mean and CE -1)
SPREAD = np.array([[-10.0, -1.0], [10.0, -1.0]])


@pytest.mark.parametrize(("beta", "greedy"), [(-1.0, 1), (0.0, 0), (0.5, 0)])
def test_the_greedy_action_maximises_the_quantiles_certainty_equivalent(beta, greedy):
    model = RSQRDQN(
        "MlpPolicy", "CartPole-v1", beta=beta, exploration_initial_eps=0.0, **{**SMALL, "policy_kwargs": {"n_quantiles": 2}}
    )
    hand_set(model.quantile_net, SPREAD)
    observation = np.zeros(4, dtype=np.float32)
    assert model.predict(observation, deterministic=True)[0] == greedy
    assert model.predict(observation)[0] == greedy  # epsilon 0: the policy's own action
    np.testing.assert_allclose(
        model.certainty_equivalents(th.zeros(1, 4)).numpy()[0],
        quantile_certainty_equivalent(th.as_tensor(SPREAD, dtype=th.float64), beta, dim=0).numpy(),
        rtol=1e-6,
    )
    model.beta = -1.0 if beta >= 0 else 0.0  # changed after construction: predict acts by the new beta
    assert model.predict(observation, deterministic=True)[0] == 1 - greedy and model.policy.quantile_net.beta == model.beta


def test_the_targets_next_action_is_the_certainty_equivalents_argmax():
    model = RSQRDQN("MlpPolicy", "CartPole-v1", beta=-1.0, gamma=0.5, **{**SMALL, "policy_kwargs": {"n_quantiles": 2}})
    hand_set(model.quantile_net_target, SPREAD)
    batch = ReplayBufferSamples(
        observations=th.zeros(2, 4), actions=th.zeros(2, 1), next_observations=th.zeros(2, 4),
        dones=th.tensor([[0.0], [1.0]]), rewards=th.tensor([[1.0], [2.0]]),
    )  # fmt: skip
    # a* = 1 (CE -1 > -9.31; the mean would take 0): r + gamma theta(s', 1) = 1 - 0.5, twice; after the done, r alone
    np.testing.assert_allclose(model.target_quantiles(batch).numpy(), [[0.5, 0.5], [2.0, 2.0]])
    model.beta = 0.0  # the mean's argmax: action 0, atoms -10 and 10
    np.testing.assert_allclose(model.target_quantiles(batch).numpy(), [[-4.0, 6.0], [2.0, 2.0]])


def test_save_and_load_keep_beta_and_the_choice(tmp_path):
    model = RSQRDQN(
        "MlpPolicy", "CartPole-v1", beta=-1.0, exploration_initial_eps=0.0, **{**SMALL, "policy_kwargs": {"n_quantiles": 2}}
    )
    hand_set(model.quantile_net, SPREAD)
    model.save(tmp_path / "model")
    loaded = RSQRDQN.load(tmp_path / "model")
    assert loaded.beta == loaded.policy.beta == loaded.quantile_net.beta == -1.0
    assert loaded.predict(np.zeros(4, dtype=np.float32), deterministic=True)[0] == 1
    QRDQN("MlpPolicy", "CartPole-v1").save(tmp_path / "parent")
    with pytest.raises(TypeError, match=r"saved by QRDQN .*load it with QRDQN\.load"):
        RSQRDQN.load(tmp_path / "parent")


def test_bad_input_is_refused_at_construction():
    with pytest.raises(ValueError, match="beta"):
        RSQRDQN("MlpPolicy", "CartPole-v1", beta=float("inf"))
    with pytest.raises(ValueError, match="gamma"):
        RSQRDQN("MlpPolicy", "CartPole-v1", gamma=1.5)
    with pytest.raises(TypeError, match="policy: RSQRDQN acts by the certainty equivalent"):
        RSQRDQN(QRDQNPolicy, "CartPole-v1", beta=-1.0)  # QR-DQN's own policy would act by the mean
    with pytest.raises(TypeError, match="positional argument"):
        RSQRDQN(*[None] * 28)  # one past QR-DQN's positional parameters: beta is keyword-only


@pytest.mark.slow
def test_it_learns_the_huber_fixed_points_certainty_equivalents_and_the_safe_choice():
    model = RSQRDQN(
        "MlpPolicy", make_vec_env(RiskyChoiceEnv, n_envs=1, seed=0), beta=-1.0, train_freq=1, target_update_interval=100,
        exploration_fraction=0.5, learning_starts=100, batch_size=16, seed=0,
        policy_kwargs={"net_arch": [32, 32], "n_quantiles": 10},
    )  # fmt: skip
    model.learn(1500)  # untrained (measured, seeds 0-4): CE within 0.06 of 0 for both actions
    values = model.certainty_equivalents(th.ones(1, 1)).numpy()[0]
    # QR-DQN's quantile Huber loss fits the risky arm's {0, 2.4} not by its quantiles (CE 0.606) but by the Huber
    # fixed point (CE 0.863): over seeds 0-4 the learned CE was 0.74 to 0.88, the safe one 1.003 to 1.011
    env = RiskyChoiceEnv()
    huber = float(quantile_certainty_equivalent(th.tensor(huber_quantile_fixed_point([0.0, 2.4], [0.5, 0.5], 10)), -1.0))
    assert values[0] == pytest.approx(env.safe_reward, abs=0.05)
    assert values[1] == pytest.approx(huber, abs=0.15) and abs(values[1] - env.certainty_equivalents(-1.0)[1]) > 0.1
    assert model.predict(np.ones(1, dtype=np.float32), deterministic=True)[0] == RiskyChoiceEnv.SAFE


def test_the_risk_tags_and_the_run_header_reach_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = RSQRDQN(
        "MlpPolicy", make_vec_env(RiskyChoiceEnv, n_envs=1, seed=0), beta=-1.0, tensorboard_log=str(tmp_path), **SMALL
    )
    model.learn(200, log_interval=10)
    [run] = tmp_path.iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "rollout/ep_rew_cvar", "train/beta", "train/loss"} <= tags
    assert run.name.startswith("RSQRDQN_") and model._tensorboard_run == str(run)
    assert model.risk_hparams()["n_quantiles"] == 6


def test_with_gamma_below_one_the_next_action_is_chosen_at_the_same_beta_not_at_beta_gamma():
    # The page's statement for gamma < 1: each state's action maximises the CE, at beta itself, of the discounted return
    # from there on (the CE of the start's discounted return would weigh step t's risk at beta gamma^t). Action 0's
    # atoms -3 and 3 have CE -log((e^3 + e^-3) / 2) = -2.309 at beta -1 and -2 log((e^1.5 + e^-1.5) / 2) = -1.711 at
    # beta gamma = -0.5; action 1's -2 and -2 have CE -2 at both: beta picks 1, beta gamma would pick 0.
    model = RSQRDQN("MlpPolicy", "CartPole-v1", beta=-1.0, gamma=0.5, **{**SMALL, "policy_kwargs": {"n_quantiles": 2}})
    hand_set(model.quantile_net_target, np.array([[-3.0, -2.0], [3.0, -2.0]]))
    batch = ReplayBufferSamples(
        observations=th.zeros(1, 4), actions=th.zeros(1, 1), next_observations=th.zeros(1, 4),
        dones=th.zeros(1, 1), rewards=th.zeros(1, 1),
    )  # fmt: skip
    np.testing.assert_allclose(model.target_quantiles(batch).numpy(), [[-1.0, -1.0]])  # gamma * action 1's atoms
    model.beta = -0.5
    np.testing.assert_allclose(model.target_quantiles(batch).numpy(), [[-1.5, 1.5]])  # at beta gamma: action 0's

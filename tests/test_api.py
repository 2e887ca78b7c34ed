"""What an SB3 user expects of an SB3 algorithm: validation, save/load, continued learning, schedules, spaces."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_rsreinforce import RSDQN, RSPPO, RSSAC, CnnPolicy, MlpPolicy, MultiInputPolicy, RSReinforce, __version__
from sb3_rsreinforce.common.errors import ExponentialWeightError
from tests.envs import CueEnv, KnownRewardEnv, OneStepEnv


def test_package_exports_and_its_version_is_the_changelogs_newest():
    import re
    from pathlib import Path

    changelog = (Path(__file__).resolve().parent.parent / "docs" / "misc" / "changelog.md").read_text()
    newest = re.search(r"^## Release (\d+\.\d+\.\d+)", changelog, flags=re.M)
    assert newest and re.fullmatch(rf"{re.escape(newest.group(1))}(\.dev\d+)?", __version__), (__version__, newest)
    assert RSReinforce.policy_aliases == {"MlpPolicy": MlpPolicy, "CnnPolicy": CnnPolicy, "MultiInputPolicy": MultiInputPolicy}


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"beta": True}, TypeError, "beta must be a finite real number"),
        ({"beta": "0.1"}, TypeError, "beta must be a finite real number"),
        ({"beta": None}, TypeError, "beta"),
        ({"beta": math.nan}, ValueError, "beta must be a finite real number"),
        ({"beta": math.inf}, ValueError, "beta"),
        ({"beta": -math.inf}, ValueError, "beta"),
        ({"n_episodes": 0}, ValueError, r"n_episodes must be a positive integer \(>= 1\)"),
        ({"n_episodes": -3}, ValueError, "n_episodes"),
        ({"n_episodes": 2.5}, TypeError, "n_episodes must be a positive integer"),
        ({"n_episodes": True}, TypeError, "n_episodes"),
        ({"gamma": -0.1}, ValueError, r"gamma must be in \[0.0, 1.0\]"),
        ({"gamma": 1.5}, ValueError, "gamma"),
        ({"gamma": math.nan}, ValueError, "gamma"),
        ({"learning_rate": 0.0}, ValueError, "learning_rate must be a finite real number > 0"),
        ({"learning_rate": -0.01}, ValueError, "learning_rate"),
        ({"learning_rate": math.nan}, ValueError, "learning_rate"),
        ({"learning_rate": "fast"}, TypeError, "learning_rate"),
        ({"learning_rate": lambda progress: -0.01}, ValueError, "learning_rate"),
        ({"max_grad_norm": 0.0}, ValueError, "max_grad_norm"),
        ({"ent_coef": math.inf}, ValueError, "ent_coef"),
        ({"rescale_weights": "yes"}, TypeError, "rescale_weights must be True or False"),
        ({"episode_step_cap": 0}, ValueError, "episode_step_cap"),
        ({"cvar_alpha": 0.0}, ValueError, r"cvar_alpha must be in \(0, 1\]"),
        ({"cvar_alpha": 1.5}, ValueError, r"cvar_alpha must be in \(0, 1\], got 1.5"),
        ({"rollout_buffer_class": dict}, TypeError, "rollout_buffer_class"),
    ],
)
def test_bad_input_raises_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        RSReinforce("MlpPolicy", "CartPole-v1", **kwargs)


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_numpy_numbers_are_accepted():
    model = RSReinforce("MlpPolicy", "CartPole-v1", beta=np.float32(-0.5), n_episodes=np.int64(3), gamma=np.float64(1.0))
    assert model.beta == -0.5 and type(model.beta) is float
    assert model.n_episodes == 3 and type(model.n_episodes) is int


@pytest.mark.slow  # over 1.4 CPU-s: the full run's, not the inner loop's
def test_save_load_round_trips_parameters_and_predictions(tmp_path):
    model = RSReinforce(
        "MlpPolicy",
        "CartPole-v1",
        beta=0.03,
        learning_rate=0.005,
        n_episodes=3,
        gamma=0.95,
        ent_coef=0.01,
        max_grad_norm=2.0,
        rescale_weights=True,
        cvar_alpha=0.25,
        episode_step_cap=1000,
        stats_window_size=7,
        policy_kwargs={"net_arch": [8]},
        seed=3,
    )
    model.learn(300)
    model.save(tmp_path / "model.zip")
    loaded = RSReinforce.load(tmp_path / "model.zip", env=make_vec_env("CartPole-v1", n_envs=1))
    names = ("beta", "n_episodes", "gamma", "ent_coef", "max_grad_norm", "rescale_weights", "cvar_alpha", "episode_step_cap")
    for name in names:
        assert getattr(loaded, name) == getattr(model, name), name
    assert loaded._stats_window_size == 7 and loaded.num_timesteps == model.num_timesteps
    assert loaded.policy_kwargs["net_arch"] == [8]
    assert loaded.policy.optimizer.defaults["amsgrad"] is True

    observations = np.random.default_rng(0).uniform(-0.2, 0.2, size=(64, 4)).astype(np.float32)
    actions, _ = model.predict(observations, deterministic=True)
    loaded_actions, _ = loaded.predict(observations, deterministic=True)
    np.testing.assert_array_equal(actions, loaded_actions)
    for p, q in zip(model.policy.parameters(), loaded.policy.parameters(), strict=True):
        assert th.equal(p, q)
    # The optimizer state travels too, so that continued training is the same training.
    assert loaded.policy.optimizer.state_dict()["state"].keys() == model.policy.optimizer.state_dict()["state"].keys()

    before = [p.clone() for p in loaded.policy.parameters()]
    loaded.learn(300, reset_num_timesteps=False)
    assert loaded.num_timesteps >= model.num_timesteps + 300
    assert any(not th.equal(p, q) for p, q in zip(before, loaded.policy.parameters(), strict=True))


def test_set_env_then_learn():
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=2, seed=0)
    model.learn(12)
    model.set_env(KnownRewardEnv((5.0, 5.0, 5.0)))
    model.learn(12, reset_num_timesteps=False)
    assert model.rollout_buffer.get().returns[-1] == 5.0 and model.num_timesteps == 24


class LearningRateRecorder(BaseCallback):
    def __init__(self):
        super().__init__()
        self.rates: list[float] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:  # after the previous update
        if self.model._n_updates:
            self.rates.append(self.model.policy.optimizer.param_groups[0]["lr"])

    def _on_training_end(self) -> None:
        self.rates.append(self.model.policy.optimizer.param_groups[0]["lr"])


def test_learning_rate_schedule_never_turns_negative_when_episodes_overshoot():
    # 7-step episodes, 2 per update: 14 steps per update, never a divisor of 100.
    model = RSReinforce("MlpPolicy", KnownRewardEnv((1.0,) * 7), learning_rate=lambda progress: 0.01 * progress, n_episodes=2)
    recorder = LearningRateRecorder()
    model.learn(100, callback=recorder)
    assert model.num_timesteps == 112
    assert len(recorder.rates) == 8
    assert all(rate >= 0 for rate in recorder.rates) and recorder.rates[-1] == 0.0
    assert recorder.rates[0] == pytest.approx(0.01 * (1 - 14 / 100))


def test_progress_bar(capsys):  # tqdm and rich are core dependencies: this must not be skipped
    RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=2).learn(60, progress_bar=True)
    out = capsys.readouterr().out
    assert "60/60" in out or "100%" in out


def test_overflow_raises_a_clear_error_unless_weights_are_rescaled():
    env = KnownRewardEnv((50.0, 50.0))  # beta * R_0 = 99.5 > 88.7: exp overflows float32
    with pytest.raises(ExponentialWeightError, match=r"beta=1.0.*max \|beta \* R_t\| = 99.5.*rescale_weights=True"):
        RSReinforce("MlpPolicy", env, beta=1.0, n_episodes=2).learn(4)
    model = RSReinforce("MlpPolicy", env, beta=1.0, n_episodes=2, rescale_weights=True)
    model.learn(40)
    np.testing.assert_allclose(model.rollout_buffer.get().weights, [1.0, np.exp(50.0 - 99.5)] * 2, rtol=1e-12)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


@pytest.mark.parametrize(
    ("baseline", "match"),
    [
        # w = -exp(60) ~ -1e26 fits in float32, but the gradient's square does not: Adam's state would be inf, and
        # clip_grad_norm_'s own norm inf, its clip coefficient inf / inf = NaN (NaN policies, once, deep in training).
        (None, r"the gradient's norm is .*\(beta=-1.0, max \|w_t\| = 1.142\d+e\+26\).*rescale_weights=True"),
        # The value loss squares the weights: inf.
        ("value", r"the loss is not finite \(beta=-1.0, .*value loss inf.*rescale_weights=True"),
    ],
)
def test_weights_whose_square_overflows_raise_a_clear_error_not_a_nan(baseline, match):
    env = KnownRewardEnv((-30.0, -30.0))
    model = RSReinforce("MlpPolicy", env, beta=-1.0, gamma=1.0, baseline=baseline, n_episodes=2)
    with pytest.raises(ExponentialWeightError, match=match):
        model.learn(4)
    model = RSReinforce("MlpPolicy", env, beta=-1.0, gamma=1.0, baseline=baseline, n_episodes=2, rescale_weights=True)
    model.learn(40)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


@pytest.mark.parametrize("algorithm", ["RSReinforce", "RSPPO", "RSDQN", "RSSAC", "RSTD3", "RSDDPG", "RSQRDQN", "RSTQC"])
def test_vecnormalize_reward_normalisation_is_warned_about_by_every_member(algorithm):
    import sb3_rsreinforce

    cls = getattr(sb3_rsreinforce, algorithm)
    env_id = "Pendulum-v1" if algorithm in ("RSSAC", "RSTD3", "RSDDPG", "RSTQC") else "CartPole-v1"
    kwargs = {"n_episodes": 2} if algorithm == "RSReinforce" else {}
    env = VecNormalize(make_vec_env(env_id, n_envs=2), norm_obs=True, norm_reward=True)
    with pytest.warns(UserWarning, match=rf"norm_reward.*Use norm_reward=False with {algorithm}\."):
        cls("MlpPolicy", env, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # observation normalisation alone is fine, and so is beta = 0 (the parent)
        cls("MlpPolicy", VecNormalize(make_vec_env(env_id, n_envs=2), norm_reward=False), **kwargs)
        cls("MlpPolicy", VecNormalize(make_vec_env(env_id, n_envs=2), norm_reward=True), beta=0.0, **kwargs)


def test_n_episodes_not_a_multiple_of_n_envs_is_warned_about():
    with pytest.warns(UserWarning, match="not a multiple of n_envs"):
        RSReinforce("MlpPolicy", make_vec_env("CartPole-v1", n_envs=4), n_episodes=10)


def _learned_action(model, obs=None):
    obs = np.ones((1, 1), dtype=np.float32) if obs is None else obs
    return model.predict(obs, deterministic=True)[0][0]


def _target_distance(a):
    return -np.abs(a - np.array([0.5, -0.5])).sum()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("action_space", "reward_fn", "best", "kwargs"),
    [
        (spaces.Discrete(3), lambda a: float(a == 2), 2, {}),
        (spaces.MultiDiscrete([3, 2]), lambda a: float(a[0] == 1) + float(a[1] == 0), [1, 0], {}),
        (spaces.MultiBinary(3), lambda a: float(np.sum(a == np.array([1, 0, 1]))), [1, 0, 1], {}),
        # Continuous actions: risk-neutral (a risk-averse Gaussian policy also trades mean for spread), and bounds
        # wide enough that clipping does not flatten the reward.
        (spaces.Box(-10, 10, shape=(2,)), _target_distance, [0.5, -0.5], {"beta": 0.0, "total": 4000}),
        (
            spaces.Box(-10, 10, shape=(2,)),
            _target_distance,
            [0.5, -0.5],
            {"beta": 0.0, "total": 4000, "use_sde": True, "learning_rate": 1e-3, "policy_kwargs": {"log_std_init": -2.0}},
        ),
    ],
    ids=["Discrete", "MultiDiscrete", "MultiBinary", "Box", "Box-gSDE"],
)
def test_every_action_space_learns_its_best_action(action_space, reward_fn, best, kwargs):
    kwargs = {"beta": -1.0, **kwargs}
    total = kwargs.pop("total", 3000)
    # One batch of 10 episodes is one step of 10 envs (seeds 0, 1 and 2 all land within 0.16 of the best action).
    # Untrained at seed 0 (measured), none is best: Discrete 1, MultiDiscrete [2, 1], MultiBinary [0, 0, 0], and both Box
    # policies within 0.005 of [0, 0], 0.5 off in each coordinate against atol 0.25. (At seed 2 the untrained Discrete
    # policy already takes 2, and at seed 1 the MultiDiscrete one [1, 0]: seed 0 is the seed these cases can fail at.)
    env = make_vec_env(OneStepEnv, n_envs=10, seed=0, env_kwargs={"action_space": action_space, "reward_fn": reward_fn})
    model = RSReinforce("MlpPolicy", env, n_episodes=10, seed=0, **kwargs)
    model.learn(total)
    learned = _learned_action(model)
    if isinstance(action_space, spaces.Box):
        np.testing.assert_allclose(learned, best, atol=0.25)
    else:
        np.testing.assert_array_equal(learned, best)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "policy"), [("dict", "MultiInputPolicy"), ("image", "CnnPolicy")])
def test_observation_spaces_the_policy_must_read(kind, policy):
    # The reward is 1 for the action equal to a cue shown in the observation: only a policy that reads it wins.
    kwargs = {"features_extractor_kwargs": {"features_dim": 16}} if kind == "image" else {}
    env = make_vec_env(CueEnv, n_envs=2, seed=0, env_kwargs={"kind": kind})
    # The paper's raw weights: every wrong answer is pushed down too. Centred weights (the default) give a wrong
    # answer (return 0) the weight 0, and the CNN settles on one action before it reads the cue (docs: Defaults).
    # The CNN at a learning rate of 1e-3: at the default 0.01 it read the cue in 2000 steps for only 2 of seeds 0-4 on
    # an AVX2 CPU, and for all 5 at 1e-3.
    rate = {"learning_rate": 1e-3} if kind == "image" else {}
    model = RSReinforce(policy, env, beta=-1.0, n_episodes=10, seed=0, policy_kwargs=kwargs, baseline=None, **rate)
    model.learn(3000 if kind == "dict" else 2000)
    rewards = [info["r"] for info in model.ep_info_buffer]
    assert np.mean(rewards[-50:]) > 0.9
    probe = CueEnv(kind)
    for cue in (0, 1):
        probe.cue = cue
        obs = probe._obs()
        obs = {k: np.array([v]) for k, v in obs.items()} if kind == "dict" else np.transpose(obs, (2, 0, 1))[None]
        assert model.predict(obs, deterministic=True)[0][0] == cue


def test_gym_id_and_policy_class_are_accepted():
    model = RSReinforce(MlpPolicy, "CartPole-v1", n_episodes=1, seed=0)
    assert isinstance(model.env.observation_space, spaces.Box)
    assert model.learn(50).num_timesteps >= 50


@pytest.mark.parametrize(
    ("algorithm", "env", "space"),
    [
        (RSReinforce, "Pendulum-v1", "Box([-1. -1. -8.]"),
        (RSPPO, "Pendulum-v1", "Box([-1. -1. -8.]"),
        (RSDQN, "CartPole-v1", "Box(["),
        (RSSAC, "Pendulum-v1", "Box([-1. -1. -8.]"),
    ],
    ids=["RSReinforce", "RSPPO", "RSDQN", "RSSAC"],
)
def test_a_cnn_policy_on_observations_that_are_not_images_is_one_clear_error(algorithm, env, space):
    with pytest.raises(ValueError, match=r"policy='CnnPolicy' reads images .* use 'MlpPolicy'") as info:
        algorithm("CnnPolicy", env)
    assert len(str(info.value).splitlines()) == 1 and space in str(info.value)
    assert str(gym.make(env).observation_space) in str(info.value)


@pytest.mark.parametrize("algorithm", [RSReinforce, RSPPO], ids=lambda cls: cls.__name__)
def test_loading_a_missing_file_names_it(algorithm, tmp_path):
    with pytest.raises(FileNotFoundError, match=r"^no saved model at '.*does_not_exist.zip': give the path"):
        algorithm.load(tmp_path / "does_not_exist.zip")
    with pytest.raises(FileNotFoundError, match=r"does_not_exist' \(nor '.*does_not_exist.zip'\)"):
        algorithm.load(str(tmp_path / "does_not_exist"))
    model = algorithm("MlpPolicy", "CartPole-v1", seed=0)
    model.save(tmp_path / "saved")  # SB3 adds .zip; both spellings load
    assert algorithm.load(tmp_path / "saved").seed == algorithm.load(tmp_path / "saved.zip").seed == 0


def test_loading_another_familys_model_is_one_clear_error(tmp_path):
    RSDQN("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "rsdqn")
    RSPPO("MlpPolicy", "Pendulum-v1", seed=0).save(tmp_path / "rsppo")
    for algorithm, file, held in (
        (RSSAC, "rsdqn", "RSDQNPolicy"),
        (RSPPO, "rsdqn", "RSDQNPolicy"),
        (RSDQN, "rsppo", "ActorCriticPolicy"),
    ):
        with pytest.raises(
            TypeError, match=rf"^{algorithm.__name__}.load: '.*{file}' holds an? {held} .* load it with the algorithm"
        ):
            algorithm.load(tmp_path / file)
    assert isinstance(RSDQN.load(tmp_path / "rsdqn.zip"), RSDQN)


@pytest.mark.parametrize("algorithm", [RSReinforce, RSPPO, RSDQN, RSSAC], ids=lambda cls: cls.__name__)
def test_a_tensorboard_log_that_is_not_a_path_and_a_negative_budget_are_one_clear_error(algorithm, tmp_path):
    env = "Pendulum-v1" if algorithm is RSSAC else "CartPole-v1"
    with pytest.raises(TypeError, match=r"^tensorboard_log must be a folder path \(str or os.PathLike\) or None, got 123"):
        algorithm("MlpPolicy", env, tensorboard_log=123)
    model = algorithm("MlpPolicy", env, tensorboard_log=tmp_path, seed=0)  # a Path is a path
    with pytest.raises(ValueError, match=r"^total_timesteps must be >= 0 \(the number of steps to train\), got -100"):
        model.learn(-100)
    with pytest.raises(TypeError, match=r"total_timesteps must be a number of steps .* got '100'"):
        model.learn("100")  # type: ignore[arg-type]
    assert model.num_timesteps == 0 and model.learn(0).num_timesteps == 0


def test_loading_a_file_another_algorithm_saved_names_both_in_one_line(tmp_path):
    from stable_baselines3 import DQN, PPO

    PPO("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "ppo")
    RSPPO("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "rsppo")
    RSReinforce("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "rsreinforce")
    DQN("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "dqn")
    for algorithm, file, writer in (
        (RSReinforce, "ppo", "PPO"),
        (RSReinforce, "rsppo", "RSPPO"),
        (RSPPO, "rsreinforce", "RSReinforce"),
        (RSPPO, "ppo", "PPO"),
        (RSDQN, "dqn", "DQN"),  # it would load with beta -0.01, the default, which DQN never had
    ):
        with pytest.raises(TypeError) as info:
            algorithm.load(tmp_path / file)
        message = str(info.value)
        assert message.startswith(f"{algorithm.__name__}.load: ") and f"was saved by {writer} (" in message
        assert message.endswith(f"load it with {writer}.load") and len(message.splitlines()) == 1
    assert RSPPO.load(tmp_path / "rsppo").beta == -0.01 and isinstance(RSReinforce.load(tmp_path / "rsreinforce"), RSReinforce)


def test_a_subclass_of_a_member_loads_the_members_files(tmp_path):
    class MyRSDQN(RSDQN):
        pass

    RSDQN("MlpPolicy", "CartPole-v1", seed=0).save(tmp_path / "rsdqn")
    assert isinstance(MyRSDQN.load(tmp_path / "rsdqn"), MyRSDQN)  # its name is not RSDQN's, its family is

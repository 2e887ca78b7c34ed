"""RSDQN: DQN exactly at beta = 0, the LinEx maths' exact fixed point (tabular, against the DP), the certainty
equivalents it learns, SB3's contract and clear errors. RSDQN's own train on a tabular critic:
tests/test_tabular_critics.py."""

import inspect
import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_rsreinforce import RSDQN
from sb3_rsreinforce.rsdqn.rsdqn import PARENT_DEFAULTS
from sb3_rsreinforce.common import entropic
from sb3_rsreinforce.common import reference as tabular
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.common.options import CriticOptions
from sb3_rsreinforce.envs import RiskyChoiceEnv, SlipperyGridEnv, grid_dp

SMALL = {
    "learning_starts": 100, "buffer_size": 5000, "target_update_interval": 200, "seed": 3, "device": "cpu",
    "policy_kwargs": {"net_arch": [16]},
}  # fmt: skip


def test_rsdqns_defaults_are_dqns_but_three_of_its_own():
    ours, theirs = (inspect.signature(algorithm.__init__).parameters for algorithm in (RSDQN, DQN))
    differ = [name for name in theirs if ours[name].default != theirs[name].default]
    assert differ == list(PARENT_DEFAULTS)
    assert [ours[name].default for name in differ] == [1e-3, 500, 0.3]
    assert PARENT_DEFAULTS == {name: theirs[name].default for name in differ}
    model = RSDQN("MlpPolicy", "CartPole-v1", learning_starts=0)
    assert (model.learning_rate, model.target_update_interval, model.exploration_fraction) == (1e-3, 500, 0.3)


@pytest.mark.parametrize("options", [{}, {"precondition": True, "proximal_weight": 1.0}])
def test_at_beta_zero_rsdqn_is_dqn_seed_for_seed(options):
    # Given DQN's defaults where RSDQN has its own (SMALL gives both the target update interval)
    given = {**PARENT_DEFAULTS, **SMALL}
    ours = RSDQN("MlpPolicy", "CartPole-v1", beta=0.0, critic_options=options, **given).learn(600)
    theirs = DQN("MlpPolicy", "CartPole-v1", **SMALL).learn(600)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    assert ours._n_updates == theirs._n_updates == 125


def test_dqns_positional_call_means_the_same_for_rsdqn():
    arguments = ("MlpPolicy", "CartPole-v1", 5e-4, 2000, 50, 16, 0.5, 0.9, 2, 3)
    names = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps")
    dqn, rsdqn = DQN(*arguments), RSDQN(*arguments)
    assert [getattr(rsdqn, name) for name in names] == [getattr(dqn, name) for name in names] == [
        5e-4, 2000, 50, 16, 0.5, 0.9, 3
    ]  # fmt: skip
    assert rsdqn.train_freq == dqn.train_freq and rsdqn.beta == -0.01


def one_step_gamble() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RiskyChoiceEnv as a tabular model: in state 0, action 0 pays 1, action 1 pays 0 or 2.4; 1 and 2 are terminal."""
    probabilities = np.zeros((3, 2, 3))
    rewards = np.zeros((3, 2, 3))
    probabilities[0, 0, 2], rewards[0, 0, 2] = 1.0, 1.0
    probabilities[0, 1, 1], probabilities[0, 1, 2], rewards[0, 1, 2] = 0.5, 0.5, 2.4
    probabilities[1, :, 1] = probabilities[2, :, 2] = 1.0  # terminals stay put
    return probabilities, rewards, np.array([False, True, True])


@pytest.mark.parametrize("beta", [-1.0, -0.1, 0.5])
def test_linex_q_iteration_of_a_one_step_gamble_gives_its_certainty_equivalents_by_hand(beta):
    probabilities, rewards, terminal = one_step_gamble()
    q = tabular.linex_q_iteration(probabilities, rewards, terminal, beta, 1.0)
    assert q[0, 0] == pytest.approx(1.0, abs=1e-8)
    assert q[0, 1] == pytest.approx(math.log(0.5 + 0.5 * math.exp(2.4 * beta)) / beta, abs=1e-8)


def entropic_optimum(model: tuple[np.ndarray, np.ndarray, np.ndarray], beta: float, gamma: float, alpha: float = 0.0):
    """The (soft, with alpha > 0) entropic Bellman optimality operator, iterated to its fixed point."""
    optimum = np.zeros(model[0].shape[:2])
    for _ in range(10_000):
        optimum, previous = tabular.entropic_q_backup(*model, optimum, beta, gamma, alpha), optimum
        if np.max(np.abs(optimum - previous)) < 1e-12:
            return optimum
    raise AssertionError("the backup did not converge")


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("beta", [-0.5, -0.1, 0.1, 0.5])
def test_linex_q_iteration_converges_to_the_entropic_optimum_of_the_grid(beta, gamma):
    env = SlipperyGridEnv()
    probabilities, rewards, terminal = model = grid_dp.model(env)
    q = tabular.linex_q_iteration(probabilities, rewards, terminal, beta, gamma)
    optimum = entropic_optimum(model, beta, gamma)
    np.testing.assert_allclose(q, optimum, atol=1e-6)
    # the critic's expected LinEx gradient vanishes at the optimum, and not elsewhere
    for shift, largest in ((0.0, 1e-9), (0.1, None)):
        targets = tabular.q_targets(rewards, terminal, optimum + shift, gamma)
        step, _ = tabular.expected_linex_step(targets, probabilities, optimum + shift, beta)
        assert np.max(np.abs(step)) < largest if largest else np.max(np.abs(step)) > 0.05
    if gamma == 1.0:  # V* is what the grid's own DP solves
        values, _ = grid_dp.solve(env, beta)
        np.testing.assert_allclose(np.where(terminal, 0.0, q.max(axis=1)), values, atol=1e-6)


def test_the_capped_linex_loss_is_exact_below_its_cap_and_its_tangent_above():
    errors = th.tensor([1.0, -2.0, -10.0], dtype=th.float64, requires_grad=True)  # beta u: -0.5, 1, 5 at beta -0.5
    loss = entropic.critic_loss(errors, -0.5, max_exponent=3.0)
    [gradient] = th.autograd.grad(loss, [errors])
    exact = [2 * (math.expm1(x) - x) / 0.25 for x in (-0.5, 1.0)]
    tangent = 2 * (math.expm1(3.0) - 3.0 + math.expm1(3.0) * 2.0) / 0.25  # f(3) + f'(3) (5 - 3)
    assert loss.item() == pytest.approx((sum(exact) + tangent) / 3, rel=1e-6)
    # d/du of 2 f(beta u) / beta^2 is 2 f'(beta u) / beta; the third error's weight stops at exp(3) - 1
    np.testing.assert_allclose(gradient.numpy(), [2 * math.expm1(x) / -0.5 / 3 for x in (-0.5, 1.0, 3.0)], rtol=1e-6)
    # an error whose exp(beta u) overflows stays finite past the cap
    far = entropic.critic_loss(th.tensor([-1e4, 1.0]), -0.5, max_exponent=3.0)
    by_hand = (2 * (math.expm1(3.0) - 3.0 + math.expm1(3.0) * (5e3 - 3.0)) + 2 * (math.expm1(-0.5) + 0.5)) / 0.25 / 2
    assert far.item() == pytest.approx(by_hand, rel=1e-5)


@pytest.mark.parametrize(("beta", "moved"), [(-0.1, 0.0), (-0.5, 6.23)])
def test_the_cap_leaves_the_grids_fixed_point_where_no_beta_u_reaches_it_and_moves_it_where_one_does(beta, moved):
    # At beta -0.1 no TD error of the optimum has beta u past 1.5, so a cap at 3 changes nothing; at -0.5 the largest
    # is 3.6, and the capped fixed point's state values are up to 6.23 higher (less averse) than the entropic ones.
    # 6.23 is a regression pin, the reference solver's own output when this test was written, not an independent value.
    probabilities, rewards, terminal = model = grid_dp.model(SlipperyGridEnv())
    optimum = entropic_optimum(model, beta, 1.0)
    capped = tabular.linex_q_iteration(probabilities, rewards, terminal, beta, 1.0, max_exponent=3.0)
    shift = np.abs(capped.max(axis=1) - optimum.max(axis=1))[~terminal].max()
    assert shift == pytest.approx(moved, abs=0.01)


@pytest.mark.parametrize(("estimate", "clip"), [("exact", None), ("mean", None), ("exact", 0.2)])
@pytest.mark.parametrize("beta", [-0.5, -0.1, 0.5])
def test_the_preconditioned_proximal_critic_keeps_the_grids_fixed_point(beta, estimate, clip):
    model = grid_dp.model(SlipperyGridEnv())
    np.testing.assert_allclose(tabular_remedy(model, beta, estimate, clip), entropic_optimum(model, beta, 1.0), atol=1e-6)


@pytest.mark.parametrize(("over", "moved"), [(4.0, False), (3.0, True)])
def test_a_cap_above_the_estimate_keeps_the_grids_fixed_point_when_it_passes_every_outcomes_log_odds(over, moved):
    # At the fixed point the estimate is 0 and an outcome of probability p has beta u <= log(1/p). On the grid at
    # beta -0.5 the largest beta u there is 3.6 (the capped-loss test above): a cap 4 above the estimate binds nowhere
    # at the optimum, a cap 3 above it moves the fixed point.
    model = grid_dp.model(SlipperyGridEnv())
    optimum = entropic_optimum(model, -0.5, 1.0)
    q = tabular_remedy(model, -0.5, "exact", 1.0, over)
    shift = np.abs(q - optimum).max()
    assert shift > 1.0 if moved else shift < 1e-6


def tabular_remedy(
    model: tuple[np.ndarray, np.ndarray, np.ndarray], beta: float, estimate: str, clip: float | None, over: float | None = None
) -> np.ndarray:
    """
    RSDQN's precondition=True, precondition_clip, max_exponent_over_estimate and proximal_weight on the expected update
    of the grid's tabular critic: a target network copied every 5 steps, each (s, a)'s LinEx gradient (beta u capped
    at l + over) times c(l) of an estimate l of log E[exp(beta u)] (exact: what the estimate converges to; mean:
    E[beta u] alone, a rough one; with a clip, the expected pull at most clip), plus 2 (Q - Q_target).
    """
    probabilities, rewards, terminal = model
    q = np.zeros(probabilities.shape[:2])
    for step in range(20_000):
        if step % 5 == 0:
            anchors = q.copy()
        z = beta * (tabular.q_targets(rewards, terminal, anchors, 1.0) - q[:, :, None])
        rough = np.sum(probabilities * z, axis=2)
        exact = np.log(np.sum(probabilities * np.exp(z), axis=2))
        log_partition = exact if estimate == "exact" else rough
        factors = entropic.preconditioning(th.as_tensor(log_partition), clip).numpy()
        if over is not None:
            z = np.minimum(z, log_partition[:, :, None] + over)
        gradient = -2 * factors * np.sum(probabilities * np.expm1(z), axis=2) / beta + 2 * (q - anchors)
        q -= 0.05 * gradient
        if step % 5 == 4 and np.abs(q - anchors).max() < 1e-12:
            break
    return q


@pytest.mark.slow
@pytest.mark.parametrize(("beta", "preferred"), [(-1.0, RiskyChoiceEnv.SAFE), (0.5, RiskyChoiceEnv.RISKY)])
def test_the_q_network_learns_the_certainty_equivalents_and_their_preference(beta, preferred):
    model = RSDQN(
        "MlpPolicy", make_vec_env(RiskyChoiceEnv, n_envs=1, seed=0), beta=beta, learning_rate=1e-3, train_freq=1,
        exploration_fraction=0.5, **{**SMALL, "target_update_interval": 100, "seed": 0},
    )  # fmt: skip
    model.learn(2000)  # untrained (measured): Q = (0.477, -0.383), 0.52 or more from the certainty equivalents
    with th.no_grad():
        q = model.q_net(th.ones(1, 1)).numpy()[0]
    # The LinEx fit's fixed point is the buffer's own certainty equivalent of the risky arm's n rewards: by the delta
    # method its standard error is sd(exp(beta R)) / (sqrt(n) |beta| E[exp(beta R)]) (0.046 at beta -1, n about 325;
    # 0.026 at 0.5, n about 1690). The tolerance is 5 of them: over seeds 0-9 the errors reach 3.7 and 3.7 standard
    # errors (SGD's own noise adds to the sample's; at 3000 steps, 3.4 and 4.6), every seed prefers the right arm, and
    # the untrained Q is 11 or more of them away.
    env = RiskyChoiceEnv()
    n = int((model.replay_buffer.actions[: model.replay_buffer.size()] == RiskyChoiceEnv.RISKY).sum())
    weights = np.exp(beta * np.array([env.risky_low, env.risky_high]))
    probabilities = np.array([1 - env.risky_prob, env.risky_prob])
    mean = probabilities @ weights
    standard_error = np.sqrt(probabilities @ (weights - mean) ** 2 / n) / (abs(beta) * mean)
    np.testing.assert_allclose(q, env.certainty_equivalents(beta), atol=5 * standard_error)  # CE: 1.0 and 0.61 or 1.54
    assert np.argmax(q) == preferred and model.predict(np.ones(1), deterministic=True)[0] == preferred


def test_the_linex_update_is_logged_and_not_clipped(tmp_path):
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.5, max_grad_norm=1e-3, **SMALL)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    clipped = []
    real_clip = th.nn.utils.clip_grad_norm_
    th.nn.utils.clip_grad_norm_ = lambda *args, **kwargs: clipped.append(1) or real_clip(*args, **kwargs)
    try:
        model.learn(400)
        assert clipped == []  # max_grad_norm is DQN's, at beta = 0; the LinEx gradient is left as it is
        RSDQN("MlpPolicy", "CartPole-v1", beta=0.0, max_grad_norm=1e-3, **SMALL).learn(400)
        assert len(clipped) == 75  # DQN's own train, at beta = 0: every gradient step
    finally:
        th.nn.utils.clip_grad_norm_ = real_clip
    log = (tmp_path / "progress.csv").read_text().splitlines()
    assert {"train/grad_norm", "train/beta", "train/loss", "rollout/ep_rew_cvar"} <= set(log[0].split(","))


def test_double_q_takes_the_online_networks_choice_valued_by_the_target_network():
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.5, double_q=True, gamma=0.5, **SMALL)
    with th.no_grad():  # the two networks disagree
        for parameter in model.q_net_target.parameters():
            parameter.add_(th.randn(parameter.shape, generator=th.Generator().manual_seed(0)))
    batch = ReplayBufferSamples(
        observations=th.as_tensor(np.random.default_rng(0).normal(size=(6, 4)), dtype=th.float32),
        actions=th.zeros((6, 1), dtype=th.long),
        next_observations=th.as_tensor(np.random.default_rng(1).normal(size=(6, 4)), dtype=th.float32),
        dones=th.tensor([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0]]),
        rewards=th.arange(6, dtype=th.float32).reshape(6, 1),
    )
    with th.no_grad():
        online, target = model.q_net(batch.next_observations), model.q_net_target(batch.next_observations)
    chosen = th.gather(target, 1, online.argmax(dim=1, keepdim=True))
    mask = 1 - batch.dones
    th.testing.assert_close(model.td_targets(batch), batch.rewards + mask * 0.5 * chosen)
    model.double_q = False
    th.testing.assert_close(model.td_targets(batch), batch.rewards + mask * 0.5 * target.max(dim=1, keepdim=True)[0])
    assert not th.equal(chosen, target.max(dim=1, keepdim=True)[0])  # this batch tells the two apart


def test_an_exponent_out_of_range_is_a_clear_error_not_a_nan():
    model = RSDQN(
        "MlpPolicy", make_vec_env(RiskyChoiceEnv, n_envs=1, seed=0, env_kwargs={"risky_high": 1e4}), beta=1.0, **SMALL
    )
    with pytest.raises(ExponentialWeightError, match=r"beta \* critic error reaches .* smaller \|beta\|"):
        model.learn(400)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"beta": math.nan}, ValueError, "beta must be a finite real number"),
        ({"beta": "0.1"}, TypeError, "beta"),
        ({"double_q": "yes"}, TypeError, "double_q must be True or False"),
        ({"critic_options": {"normalize_weights": True}}, TypeError, r"critic_options: no option named 'normalize_weights'"),
        ({"critic_options": "precondition"}, TypeError, "critic_options must be a CriticOptions, a dict of its fields"),
        ({"critic_options": {"max_exponent": 0.0}}, ValueError, r"max_exponent must be a finite real number > 0"),
        ({"critic_options": {"precondition": 1}}, TypeError, "precondition must be True or False"),
        ({"critic_options": {"precondition_clip": 0.0}}, ValueError, r"precondition_clip must be a finite real number > 0"),
        (
            {"critic_options": {"precondition": True, "max_exponent_over_estimate": -1.0}},
            ValueError,
            "max_exponent_over_estimate must be",
        ),
        (
            {"critic_options": {"max_exponent_over_estimate": 5.0}},
            ValueError,
            r"max_exponent_over_estimate=5.0 needs precondition=True",
        ),
        ({"critic_options": {"precondition_clip": 1.0}}, ValueError, r"precondition_clip=1.0 needs precondition=True"),
        ({"critic_options": {"proximal_weight": -1.0}}, ValueError, r"proximal_weight must be in \[0.0, inf\]"),
        ({"critic_options": {"proximal_weight": "1"}}, TypeError, "proximal_weight"),
        ({"cvar_alpha": 0.0}, ValueError, r"cvar_alpha must be in \(0, 1\]"),
        ({"gamma": 1.5}, ValueError, r"gamma must be in \[0.0, 1.0\]"),
    ],
)
def test_bad_input_raises_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        RSDQN("MlpPolicy", "CartPole-v1", **kwargs)


def test_save_load_keeps_the_options_and_the_q_network(tmp_path):
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.2, double_q=True, **SMALL).learn(300)
    model.save(tmp_path / "model")
    loaded = RSDQN.load(tmp_path / "model", policy_kwargs=SMALL["policy_kwargs"])
    assert (loaded.beta, loaded.double_q, loaded.critic_options) == (-0.2, True, CriticOptions())
    observations = np.random.default_rng(0).normal(size=(8, 4)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0], loaded.predict(observations, deterministic=True)[0]
    )
    loaded.set_env(make_vec_env("CartPole-v1", n_envs=1, seed=1))
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps == 500


@pytest.mark.parametrize("over", [None, 0.05])
def test_the_preconditioned_step_is_the_hand_built_one(over):
    import copy

    options = {"precondition": True, "proximal_weight": 0.7, "max_exponent_over_estimate": over}
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.5, critic_options=options, **SMALL).learn(300)
    estimate = model.log_partition_net
    assert estimate is model.policy.log_partition_net  # in the policy, as QR-DQN's quantile net
    q_net, log_partition = copy.deepcopy(model.q_net), copy.deepcopy(estimate)
    q_optimizer = th.optim.Adam(q_net.parameters(), lr=model.lr_schedule(1.0))
    q_optimizer.load_state_dict(copy.deepcopy(model.policy.optimizer.state_dict()))  # Adam's moments, not shared
    e_optimizer = th.optim.Adam(log_partition.parameters(), lr=model.lr_schedule(1.0))
    e_optimizer.load_state_dict(copy.deepcopy(estimate.optimizer.state_dict()))
    batch = model.replay_buffer.sample(32)
    rewards = batch.rewards.clone()
    rewards[::2] = -10.0  # beta u near 5 on half the batch, where the cap binds
    batch = batch._replace(rewards=rewards)
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    model.train(1, 32)

    targets = model.td_targets(batch)  # the target network is untouched by a gradient step
    actions = batch.actions.long()
    q = th.gather(q_net(batch.observations), 1, actions).double()
    mean = th.gather(log_partition.mean(batch.observations), 1, actions).double()
    excess = th.gather(log_partition.excess(batch.observations), 1, actions).double()
    z = -0.5 * (targets.double() - q)
    estimated = mean.detach() + excess.detach().clamp(min=0)
    c = preconditioning_by_hand(estimated)
    if over is None:
        linex = 2 * (c * (th.exp(z) - 1 - z)).mean() / 0.25
    else:  # past l + over, the tangent line
        cap = estimated + over
        capped = th.minimum(z, cap)
        assert bool((z > cap).any()) and bool((z < cap).any())  # the cap binds on some of the batch, not all
        linex = 2 * (c * (th.exp(capped) - 1 - capped + (th.exp(capped) - 1) * (z - capped))).mean() / 0.25
    with th.no_grad():
        anchors = th.gather(model.q_net_target(batch.observations), 1, actions).double()
    proximal = 0.7 * ((q - anchors) ** 2).mean()
    zd = z.detach()
    shifted = zd - mean.detach() - excess
    tail = th.exp(shifted) if over is None else th.exp(shifted.clamp(max=over)) * (1 + shifted - shifted.clamp(max=over))
    fit = ((zd - mean) ** 2 + tail + excess).mean()
    assert model.logger.name_to_value["train/log_partition_loss"] == pytest.approx(fit.item(), rel=1e-5)  # logged too
    q_optimizer.zero_grad(), e_optimizer.zero_grad()
    (linex + proximal + fit).float().backward()
    q_optimizer.step(), e_optimizer.step()
    for mine, reference in zip(model.q_net.parameters(), q_net.parameters(), strict=True):
        th.testing.assert_close(mine, reference, rtol=1e-5, atol=1e-7)
    for mine, reference in zip(estimate.parameters(), log_partition.parameters(), strict=True):
        th.testing.assert_close(mine, reference, rtol=1e-5, atol=1e-7)
    assert not th.equal(next(estimate.parameters()), next(model.q_net.parameters()))


def preconditioning_by_hand(log_partition: th.Tensor) -> th.Tensor:
    return th.where(log_partition == 0, th.ones_like(log_partition), log_partition / th.expm1(log_partition))


def test_save_load_keeps_the_preconditioners_estimate_and_its_optimizer(tmp_path):
    options = {"precondition": True, "precondition_clip": 2.0, "max_exponent_over_estimate": 9.0, "proximal_weight": 0.5}
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.3, critic_options=CriticOptions(**options), **SMALL).learn(300)
    model.save(tmp_path / "model")
    loaded = RSDQN.load(tmp_path / "model")
    assert loaded.critic_options == CriticOptions(**options) and loaded.log_partition_net is loaded.policy.log_partition_net
    saved = model.log_partition_net.state_dict()
    for name, mine in loaded.log_partition_net.state_dict().items():
        assert th.equal(mine, saved[name])
    moments = [state["exp_avg"] for state in loaded.log_partition_net.optimizer.state_dict()["state"].values()]
    assert moments and all(bool(m.abs().sum() > 0) for m in moments)  # Adam's state came back, not a fresh one
    loaded.set_env(make_vec_env("CartPole-v1", n_envs=1, seed=1))
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps == 500
    plain = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.3, **SMALL)
    assert plain.log_partition_net is None and "log_partition_net" not in plain._get_torch_save_params()[0]


def test_the_risk_tags_and_the_run_header_reach_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.1, tensorboard_log=str(tmp_path), **SMALL)
    model.learn(400, log_interval=1)
    [run] = tmp_path.iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "rollout/ep_rew_cvar", "train/grad_norm", "train/beta"} <= tags
    assert run.name.startswith("RSDQN_") and model.risk_hparams()["beta"] == -0.1
    assert model._tensorboard_run == str(run)  # the "Risk" layout and the HParams were written to this run


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_dict_observations_vecnormalize_and_a_stopping_callback(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.envs import SimpleMultiObsEnv
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    model = RSDQN("MultiInputPolicy", SimpleMultiObsEnv(random_start=False), beta=-0.1, **SMALL).learn(300)
    assert model._n_updates == 50 and np.isfinite([p.detach().sum().item() for p in model.policy.parameters()]).all()

    env = VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]), norm_reward=False)
    model = RSDQN("MlpPolicy", env, beta=-0.1, **SMALL).learn(300)
    model.save(tmp_path / "model")
    env.save(str(tmp_path / "vecnormalize.pkl"))
    restored = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make("CartPole-v1")]))
    loaded = RSDQN.load(tmp_path / "model", env=restored)
    assert loaded.get_vec_normalize_env() is restored and restored.obs_rms.count == env.obs_rms.count

    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 150

    stopped = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.1, **SMALL).learn(1000, callback=StopAt())
    assert stopped.num_timesteps == 150 and stopped._n_updates == 12  # steps 100 to 148, every 4th


def test_n_step_targets_use_the_buffers_discounts():
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.1, n_steps=3, **SMALL).learn(300)
    batch = model.replay_buffer.sample(16)
    assert batch.discounts is not None
    with th.no_grad():
        expected = (
            batch.rewards
            + (1 - batch.dones) * batch.discounts * model.q_net_target(batch.next_observations).max(1, keepdim=True)[0]
        )
    th.testing.assert_close(model.td_targets(batch), expected)


def test_a_gradient_whose_square_overflows_float32_is_a_clear_error_not_a_nan():
    # beta * u stays near 10 (no overflow of exp), but the LinEx gradient, 2 expm1(beta u) / beta, is near 1e23
    env = make_vec_env(RiskyChoiceEnv, n_envs=1, seed=0, env_kwargs={"safe_reward": 1e19, "risky_high": 1e19})
    model = RSDQN("MlpPolicy", env, beta=1e-18, **SMALL)
    with pytest.raises(ExponentialWeightError, match=r"the LinEx gradient's norm is .*its square overflows float32"):
        model.learn(400)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())  # no step was taken with it


def test_the_gradient_norm_is_float32s_below_its_overflow_and_float64s_past_it():
    from sb3_rsreinforce.common.torch_utils import LARGEST_GRADIENT_NORM, checked_critic_gradient_norm, gradient_norm

    small, large = th.nn.Parameter(th.zeros(3)), th.nn.Parameter(th.zeros(4))
    small.grad, large.grad = th.tensor([3.0, 4.0, 0.0]), th.full((4,), 1e30)
    assert gradient_norm([small]) == 5.0 and gradient_norm([]) == 0.0
    assert gradient_norm([small, large]) == pytest.approx(2e30, rel=1e-6)  # float32 squares overflow: float64 then
    optimizer = th.optim.Adam([small, large])
    with pytest.raises(ExponentialWeightError, match=r"the LinEx gradient's norm is 2e\+30 \(beta=-0.5\)"):
        checked_critic_gradient_norm(optimizer, -0.5)
    large.grad = th.full((4,), LARGEST_GRADIENT_NORM / 4)
    assert checked_critic_gradient_norm(optimizer, -0.5) == pytest.approx(LARGEST_GRADIENT_NORM / 2, rel=1e-6)

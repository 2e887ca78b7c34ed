"""RSTQC: TQC's truncated quantile critics, its actor maximising their certainty equivalent; TQC itself at beta = 0."""

import inspect

import numpy as np
import pytest
import torch as th

pytest.importorskip("sb3_contrib")  # the contrib extra (in dev)
from sb3_contrib import TQC

from sb3_rsreinforce import RSTQC
from sb3_rsreinforce.common.quantiles import quantile_certainty_equivalent
from sb3_rsreinforce.envs import GaussianChoiceEnv

SMALL = {
    "learning_starts": 50, "batch_size": 16, "seed": 1,
    "policy_kwargs": {"net_arch": [16, 16], "n_quantiles": 5, "n_critics": 2},
}  # fmt: skip


def parameters(model) -> list[th.Tensor]:
    return [tensor.clone() for tensor in model.policy.state_dict().values()]


def test_beta_zero_is_tqc_seed_for_seed():
    theirs = TQC("MlpPolicy", "Pendulum-v1", **SMALL).learn(90)
    ours = RSTQC("MlpPolicy", "Pendulum-v1", beta=0.0, **SMALL).learn(90)
    assert all(th.equal(a, b) for a, b in zip(parameters(theirs), parameters(ours), strict=True))
    assert th.equal(ours.log_ent_coef, theirs.log_ent_coef)  # the temperature too


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_its_own_update_at_a_vanishing_beta_is_tqcs_update():
    # beta != 0 runs RSTQC's train (the actor on the certainty equivalent): as beta -> 0 that is TQC's mean
    theirs = TQC("MlpPolicy", "Pendulum-v1", **SMALL).learn(150)
    ours = RSTQC("MlpPolicy", "Pendulum-v1", beta=1e-7, **SMALL).learn(150)
    assert ours._n_updates == theirs._n_updates == 100
    for a, b in zip(parameters(theirs), parameters(ours), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)  # float32's rounding, grown over 100 updates
    assert float(abs(ours.log_ent_coef - theirs.log_ent_coef).detach()) < 1e-5


def test_the_positional_parameters_and_defaults_are_tqcs():
    ours, theirs = inspect.signature(RSTQC).parameters, inspect.signature(TQC).parameters
    assert [n for n in ours if ours[n].kind is not inspect.Parameter.KEYWORD_ONLY] == list(theirs)
    assert all(ours[name].default == theirs[name].default for name in theirs)
    assert {n for n in ours if ours[n].kind is inspect.Parameter.KEYWORD_ONLY} == {"beta", "cvar_alpha"}


def test_the_actors_value_is_the_certainty_equivalent_of_the_pooled_quantiles():
    model = RSTQC("MlpPolicy", GaussianChoiceEnv(horizon=1), beta=-2.0, **SMALL)
    observations, actions = th.rand(7, 1), th.rand(7, 1) * 2 - 1
    with th.no_grad():
        pooled = model.critic(observations, actions).reshape(7, -1)  # 2 critics x 5 quantiles
        values = model.certainty_equivalents(observations, actions)
    assert pooled.shape == (7, 10)
    np.testing.assert_allclose(values.numpy(), quantile_certainty_equivalent(pooled.double(), -2.0).numpy(), rtol=1e-5)
    assert bool(th.all(values < pooled.mean(dim=1)))  # risk-averse: below the mean that TQC's actor maximises


def test_save_and_load_keep_beta(tmp_path):
    model = RSTQC("MlpPolicy", GaussianChoiceEnv(horizon=1), beta=-2.0, **SMALL)
    model.save(tmp_path / "model")
    loaded = RSTQC.load(tmp_path / "model")
    assert loaded.beta == -2.0 and loaded.top_quantiles_to_drop_per_net == 2
    TQC("MlpPolicy", "Pendulum-v1").save(tmp_path / "parent")
    with pytest.raises(TypeError, match=r"saved by TQC .*load it with TQC\.load"):
        RSTQC.load(tmp_path / "parent")


def test_bad_input_is_refused_at_construction():
    with pytest.raises(ValueError, match="beta"):
        RSTQC("MlpPolicy", "Pendulum-v1", beta=float("nan"))
    with pytest.raises(TypeError, match="beta"):
        RSTQC("MlpPolicy", "Pendulum-v1", beta="strong")


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_the_risk_tags_and_the_run_header_reach_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = RSTQC("MlpPolicy", GaussianChoiceEnv(horizon=2), beta=-0.5, tensorboard_log=str(tmp_path), **SMALL)
    model.learn(120, log_interval=10)
    [run] = tmp_path.iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "train/beta", "train/actor_loss", "train/critic_loss"} <= tags
    assert run.name.startswith("RSTQC_") and model.risk_hparams()["top_quantiles_to_drop_per_net"] == 2

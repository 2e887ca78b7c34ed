"""CriticOptions: one frozen, validated value of the LinEx critics' remedies, and how every LinEx member applies it."""

import numpy as np
import pytest
import torch as th

from sb3_rsreinforce import RSDDPG, RSDQN, RSSAC, RSTD3
from sb3_rsreinforce.common import entropic
from sb3_rsreinforce.common.options import CriticOptions


def small() -> dict:
    """Small settings, a fresh dict each time: SB3 writes into ``policy_kwargs`` (SAC adds ``use_sde``)."""
    return {"learning_starts": 50, "buffer_size": 2000, "batch_size": 16, "seed": 0, "device": "cpu"} | {
        "policy_kwargs": {"net_arch": [8]}
    }


def test_the_options_are_validated_and_frozen_and_read_from_a_dict():
    options = CriticOptions.of({"max_exponent": 3, "proximal_weight": 1})
    assert options == CriticOptions(max_exponent=3.0, proximal_weight=1.0) and CriticOptions.of(None) == CriticOptions()
    assert isinstance(options.max_exponent, float) and CriticOptions.of(options) is options
    with pytest.raises(AttributeError):
        options.max_exponent = 2.0  # type: ignore[misc]
    assert options.hparams() == {
        "max_exponent": 3.0, "precondition": False, "precondition_clip": "none", "max_exponent_over_estimate": "none",
        "proximal_weight": 1.0,
    }  # fmt: skip
    with pytest.raises(TypeError, match="no option named 'clip_gradients'; the options are max_exponent, precondition"):
        CriticOptions.of({"clip_gradients": True})


def test_the_proximal_term_by_hand():
    values = th.tensor([[1.0, 2.0], [0.0, -1.0]], requires_grad=True)
    anchors = th.tensor([[0.5, 2.0], [1.0, -1.0]])
    term = entropic.proximal_term(values, anchors, 0.5)
    assert term.item() == pytest.approx(0.5 * (0.25 + 0 + 1 + 0) / 4)
    [gradient] = th.autograd.grad(term, [values])
    np.testing.assert_allclose(gradient.numpy(), 0.5 * 2 * (values - anchors).detach().numpy() / 4)


@pytest.mark.parametrize("algo", [RSSAC, RSTD3, RSDDPG])
def test_every_continuous_linex_member_caps_its_loss_and_adds_the_proximal_term(algo, monkeypatch):
    import importlib

    module = importlib.import_module((RSTD3 if algo is RSDDPG else algo).__module__)  # RSDDPG trains with RSTD3's train
    seen: dict[str, list] = {"caps": [], "proximal": []}
    real_loss, real_term = module.critic_loss, module.proximal_term

    def loss(errors, beta, max_exponent=None, factors=None):
        seen["caps"].append(max_exponent)
        return real_loss(errors, beta, max_exponent, factors)

    def term(values, anchors, weight):
        seen["proximal"].append((values.detach().clone(), anchors.clone(), weight))
        return real_term(values, anchors, weight)

    monkeypatch.setattr(module, "critic_loss", loss)
    monkeypatch.setattr(module, "proximal_term", term)
    model = algo(
        "MlpPolicy", "Pendulum-v1", beta=-0.5, critic_options={"max_exponent": 2.0, "proximal_weight": 0.3}, **small()
    )
    model.learn(60)
    assert seen["caps"] and set(seen["caps"]) == {2.0}
    values, anchors, weight = seen["proximal"][-1]
    assert weight == 0.3 and values.shape == anchors.shape == (16, len(model.critic.q_networks))
    assert not th.equal(values, anchors)  # the online critics have moved off their targets
    plain = algo("MlpPolicy", "Pendulum-v1", beta=-0.5, **small())
    seen["proximal"].clear()
    plain.learn(60)
    assert seen["caps"][-1] is None and seen["proximal"] == []  # the defaults: the exact LinEx loss, nothing added


@pytest.mark.parametrize("algo", [RSSAC, RSTD3, RSDDPG])
def test_precondition_is_a_clear_error_for_a_continuous_action_critic(algo):
    with pytest.raises(ValueError, match="precondition=True needs a discrete-action critic"):
        algo("MlpPolicy", "Pendulum-v1", critic_options={"precondition": True})


def test_rsdqns_estimate_needs_its_own_policies():
    from stable_baselines3.dqn.policies import DQNPolicy

    with pytest.raises(ValueError, match="precondition=True needs one of RSDQN's policies"):
        RSDQN(DQNPolicy, "CartPole-v1", beta=-0.5, critic_options={"precondition": True})
    assert RSDQN(DQNPolicy, "CartPole-v1", beta=0.0, critic_options={"precondition": True}).log_partition_net is None


@pytest.mark.parametrize("algo", [RSDQN, RSSAC, RSTD3, RSDDPG])
def test_the_options_are_saved_and_loaded(algo, tmp_path):
    env = "CartPole-v1" if algo is RSDQN else "Pendulum-v1"
    model = algo("MlpPolicy", env, beta=-0.2, critic_options=CriticOptions(max_exponent=4.0), **small())
    model.save(tmp_path / "model")
    assert algo.load(tmp_path / "model").critic_options == CriticOptions(max_exponent=4.0)

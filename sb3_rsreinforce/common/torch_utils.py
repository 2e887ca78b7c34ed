"""Torch helpers of the algorithms: action sampling for the collector (with a fast path for SB3's categorical
``ActorCriticPolicy``), and the gradient's norm (in float64 where float32 overflows)."""

import math
from collections.abc import Iterable

import numpy as np
import torch as th
from stable_baselines3.common.distributions import CategoricalDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy

from sb3_rsreinforce.common.errors import ExponentialWeightError


def sample_actions(policy: ActorCriticPolicy, obs: th.Tensor | dict[str, th.Tensor]) -> th.Tensor:
    """
    One policy forward and a sample: ``policy.get_distribution(obs).get_actions()``.

    For SB3's own ``ActorCriticPolicy.get_distribution`` with a categorical distribution (Discrete actions, the
    common case) the same computation is done without building the two distribution objects, which cost more
    than the network: the same logits, and ``torch.multinomial`` on their softmax, as
    ``torch.distributions.Categorical.sample`` does (so the random stream, and what is learned, are the same:
    ``tests/test_reference.py``).

    :param policy: the policy
    :param obs: observations as tensors, on the policy's device
    :return: one sampled action per observation
    """
    if (
        isinstance(policy.action_dist, CategoricalDistribution)
        and type(policy).get_distribution is ActorCriticPolicy.get_distribution
    ):
        features = BasePolicy.extract_features(policy, obs, policy.pi_features_extractor)
        logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
        return th.multinomial(th.softmax(logits, dim=-1), 1, True).squeeze(-1)
    return policy.get_distribution(obs).get_actions()


LARGEST_GRADIENT_NORM = float(np.sqrt(np.finfo(np.float32).max))
"""Beyond this the square of the gradient overflows float32 (Adam's second moment, the norm clip_grad_norm_ computes)."""


def gradient_norm(parameters: Iterable[th.nn.Parameter]) -> float:
    """
    The gradients' total 2-norm, in float64 where float32 would overflow: ``clip_grad_norm_``'s float32 norm is inf
    for a norm past ``LARGEST_GRADIENT_NORM``, and its clip coefficient ``inf / inf`` then turns every gradient into
    NaN. Below that the float32 norm (one fused pass) is the norm, to float32's precision.

    :param parameters: the policy's parameters, after ``backward()``
    """
    gradients = [p.grad.detach() for p in parameters if p.grad is not None]
    if not gradients:
        return 0.0
    norm = float(th.nn.utils.get_total_norm(gradients, foreach=True))
    if math.isfinite(norm):
        return norm
    return float(th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g.double()) for g in gradients])))


def checked_critic_gradient_norm(optimizer: th.optim.Optimizer, beta: float) -> float:
    """
    :func:`gradient_norm` of a LinEx critic's gradient (RSDQN's, RSSAC's), after ``backward()``: of the parameters
    that ``optimizer`` steps (its list, where walking the modules would cost more than the norm on small networks).

    :raises ExponentialWeightError: if its square overflows float32 (Adam's second moment), naming the remedy
    """
    norm = gradient_norm(p for group in optimizer.param_groups for p in group["params"])
    if not norm <= LARGEST_GRADIENT_NORM:
        raise ExponentialWeightError(
            f"the LinEx gradient's norm is {norm:.6g} (beta={beta}): its square overflows float32. "
            "Use a smaller |beta|, or scale the rewards."
        )
    return norm

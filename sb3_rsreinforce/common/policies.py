"""Action sampling for the collector, with a fast path for SB3's categorical ``ActorCriticPolicy``."""

import torch as th
from stable_baselines3.common.distributions import CategoricalDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy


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

"""RSDQN's policies: DQN's, with the preconditioner's estimate network beside the Q-network when it is asked for."""

from typing import Any

import torch as th
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.dqn import policies as dqn

__all__ = ["CnnPolicy", "LogPartitionEstimate", "MlpPolicy", "MultiInputPolicy", "RSDQNPolicy"]


class LogPartitionEstimate(th.nn.Module):
    """
    RSDQN's estimate of ``log E[exp(beta u) | s, a]`` for its preconditioned LinEx loss, in two parts (see
    :func:`~sb3_rsreinforce.common.entropic.log_partition_loss`): ``mean``, of ``E[beta u]``, and ``excess``, of what
    the exponential adds to it. Each is a network of the Q-network's shape (``policy.make_q_net()``: its features
    extractor and ``net_arch``), whose last layer starts at zero, so the estimate starts at 0 (plain LinEx); with the
    policy's optimizer class and keyword arguments.

    :param policy: the DQN policy whose Q-network's shape the two networks take
    :param learning_rate: the optimizer's initial learning rate
    """

    def __init__(self, policy: dqn.DQNPolicy, learning_rate: float) -> None:
        super().__init__()
        self.mean = policy.make_q_net()
        self.excess = policy.make_q_net()
        for network in (self.mean, self.excess):
            last = [m for m in network.modules() if isinstance(m, th.nn.Linear)][-1]
            th.nn.init.zeros_(last.weight)
            th.nn.init.zeros_(last.bias)
        self.optimizer = policy.optimizer_class(self.parameters(), lr=learning_rate, **policy.optimizer_kwargs)  # type: ignore[call-arg]

    def forward(self, observations: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """:return: ``mean`` and ``excess`` at each ``(s, a)``, ``(batch, 1)`` each"""
        index = actions.long()
        return th.gather(self.mean(observations), dim=1, index=index), th.gather(self.excess(observations), 1, index)


class RSDQNPolicy(dqn.DQNPolicy):
    """
    DQN's policy (its Q-network and target network, built as DQN builds them), and with ``log_partition_estimate``
    the preconditioner's estimate, ``log_partition_net`` (:class:`LogPartitionEstimate`), built after them: without
    it, nothing more is drawn from the generator than DQN draws, so RSDQN at ``beta == 0`` is DQN seed for seed.

    :param log_partition_estimate: build ``log_partition_net`` (RSDQN sets it for ``critic_options`` with
        ``precondition`` at ``beta != 0``)
    :param args: DQN's policy's positional parameters
    :param kwargs: DQN's policy's keyword parameters
    """

    def __init__(self, *args: Any, log_partition_estimate: bool = False, **kwargs: Any) -> None:
        self.log_partition_estimate = log_partition_estimate
        self.log_partition_net: LogPartitionEstimate | None = None
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        if self.log_partition_estimate:
            self.log_partition_net = LogPartitionEstimate(self, lr_schedule(1.0))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "log_partition_estimate": self.log_partition_estimate}


MlpPolicy = RSDQNPolicy


class CnnPolicy(RSDQNPolicy, dqn.CnnPolicy):
    """:class:`RSDQNPolicy` with DQN's CNN features extractor (``NatureCNN``) by default."""


class MultiInputPolicy(RSDQNPolicy, dqn.MultiInputPolicy):
    """:class:`RSDQNPolicy` for dict observations (DQN's ``CombinedExtractor``) by default."""

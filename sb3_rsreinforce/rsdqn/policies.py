# This file is here to define MlpPolicy/CnnPolicy/MultiInputPolicy that work for RSDQN (DQN's own), and the
# preconditioner's estimate network
import torch as th
from stable_baselines3.dqn.policies import CnnPolicy, DQNPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "LogPartitionEstimate", "MlpPolicy", "MultiInputPolicy"]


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

    def __init__(self, policy: DQNPolicy, learning_rate: float) -> None:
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

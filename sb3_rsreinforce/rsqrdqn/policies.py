"""RSQRDQN's policies: QR-DQN's, acting by the certainty equivalent of the quantiles in place of their mean."""

from typing import Any

import torch as th
from sb3_contrib.qrdqn import policies as qrdqn
from stable_baselines3.common.type_aliases import PyTorchObs

from sb3_rsreinforce.common.quantiles import quantile_certainty_equivalent

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "RSQRDQNPolicy", "RSQuantileNetwork"]


class RSQuantileNetwork(qrdqn.QuantileNetwork):
    """
    QR-DQN's quantile network, whose greedy action maximises the certainty equivalent of its quantiles,
    :func:`~sb3_rsreinforce.common.quantiles.quantile_certainty_equivalent` (their mean at ``beta == 0``: QR-DQN's).

    :param args: QR-DQN's quantile network's positional parameters
    :param beta: the risk parameter of the certainty equivalent
    :param kwargs: QR-DQN's quantile network's keyword parameters
    """

    def __init__(self, *args: Any, beta: float = 0.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.beta = beta

    def certainty_equivalents(self, observation: PyTorchObs) -> th.Tensor:
        """:return: the certainty equivalent of each action's quantiles, ``(batch, n_actions)``"""
        return quantile_certainty_equivalent(self(observation), self.beta, dim=1)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self.certainty_equivalents(observation).argmax(dim=1).reshape(-1)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "beta": self.beta}


class RSQRDQNPolicy(qrdqn.QRDQNPolicy):
    """
    QR-DQN's policy (its quantile network and target network, built as QR-DQN builds them, so nothing more is drawn
    from the generator), with :class:`RSQuantileNetwork`\\ s: the greedy action maximises the certainty equivalent of
    the quantiles. RSQRDQN passes its ``beta``.

    :param args: QR-DQN's policy's positional parameters
    :param beta: the risk parameter of the certainty equivalent (``0``: QR-DQN's policy)
    :param kwargs: QR-DQN's policy's keyword parameters
    """

    quantile_net: RSQuantileNetwork
    quantile_net_target: RSQuantileNetwork

    def __init__(self, *args: Any, beta: float = 0.0, **kwargs: Any) -> None:
        self.beta = beta  # read by make_quantile_net, which the parent's __init__ calls
        super().__init__(*args, **kwargs)

    def make_quantile_net(self) -> RSQuantileNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return RSQuantileNetwork(**net_args, beta=self.beta).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "beta": self.beta}


MlpPolicy = RSQRDQNPolicy


class CnnPolicy(RSQRDQNPolicy, qrdqn.CnnPolicy):
    """:class:`RSQRDQNPolicy` with QR-DQN's CNN features extractor (``NatureCNN``) by default."""


class MultiInputPolicy(RSQRDQNPolicy, qrdqn.MultiInputPolicy):
    """:class:`RSQRDQNPolicy` for dict observations (QR-DQN's ``CombinedExtractor``) by default."""

"""The weight options of risk-sensitive REINFORCE: one frozen value shared by the algorithm, the buffer and the maths."""

from dataclasses import asdict, dataclass
from typing import Any

from sb3_rsreinforce.common.checks import check_baseline, check_bool, check_choice

ESTIMATORS = ("reward_to_go", "episode")
LOSS_NORMALIZATIONS = ("step", "episode")


@dataclass(frozen=True)
class WeightOptions:
    """
    How a batch of complete episodes becomes the per-step terms of the loss
    ``-sum_t c_t * d_t * (w_t - b(s_t)) * log pi(a_t | s_t)``. Validated on creation.

    :param estimator: ``"reward_to_go"`` (the paper's Eq. 11: ``w_t = beta * exp(beta * R_t)``) or ``"episode"``
        (Eq. 15: ``w_t = beta * exp(beta * R(tau))`` on every step, the exact gradient of ``J_beta``)
    :param baseline: ``None`` (no baseline: the paper's raw weights), ``"beta"`` (the constant beta: centred weights
        ``beta * expm1(beta * R)``), ``"value"`` (a learned state-value baseline ``b(s_t)``) or a float (a constant
        subtracted from every ``w_t``); ``"none"`` is read as ``None``
    :param gamma_t_weighting: ``d_t = gamma^t`` (Algorithm 1, line 8) instead of 1
    :param loss_normalization: ``"step"`` (``c_t = 1/N``, the mean over the batch's ``N`` steps) or ``"episode"``
        (``c_t = 1/(E * T_e)``, the mean over each episode's steps, averaged over the ``E`` episodes)
    :param rescale_weights: divide each batch's weights (and a constant baseline) by their largest magnitude
    """

    estimator: str = "reward_to_go"
    baseline: str | float | None = "beta"
    gamma_t_weighting: bool = False
    loss_normalization: str = "step"
    rescale_weights: bool = False

    def __post_init__(self) -> None:
        # frozen: the checked (and normalised) values are written once, here.
        object.__setattr__(self, "estimator", check_choice("estimator", self.estimator, ESTIMATORS))
        object.__setattr__(self, "baseline", check_baseline(self.baseline))
        object.__setattr__(self, "gamma_t_weighting", check_bool("gamma_t_weighting", self.gamma_t_weighting))
        loss_normalization = check_choice("loss_normalization", self.loss_normalization, LOSS_NORMALIZATIONS)
        object.__setattr__(self, "loss_normalization", loss_normalization)
        object.__setattr__(self, "rescale_weights", check_bool("rescale_weights", self.rescale_weights))

    @property
    def value_baseline(self) -> bool:
        """Whether the baseline is the learned state value."""
        return self.baseline == "value"

    def constant_baseline(self, beta: float) -> float:
        """The constant subtracted from every weight at risk parameter ``beta`` (0.0 for none or a learned one)."""
        if self.baseline == "beta":
            return beta
        return self.baseline if isinstance(self.baseline, float) else 0.0

    def hparams(self) -> dict[str, Any]:
        """The options as TensorBoard HParams: strings and bools (the baseline as ``"none"``, ``"value"``, ``"2.5"``)."""
        return {**asdict(self), "baseline": "none" if self.baseline is None else str(self.baseline)}

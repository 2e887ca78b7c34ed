"""Options as frozen, validated values: RSReinforce's weights (:class:`WeightOptions`), the LinEx critics' remedies
(:class:`CriticOptions`)."""

from dataclasses import asdict, dataclass, fields
from typing import Any

from sb3_rsreinforce.common.checks import check_baseline, check_bool, check_choice, check_positive_real, check_real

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
    :param rescale_weights: divide each batch's weights less the constant baseline by their largest magnitude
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


@dataclass(frozen=True)
class CriticOptions:
    """
    The LinEx critic's remedies for strong risk aversion, where the loss's gradient is bounded on one side and
    exponential on the other (the ``critic-divergence`` study): one value for every member with a LinEx critic
    (RSDQN, RSSAC, RSTD3, RSDDPG), passed as ``critic_options=CriticOptions(...)`` or as a dict of its fields (a YAML
    mapping in the zoo). Validated on creation. The defaults are the exact LinEx loss; every member ignores them at
    ``beta == 0``, where it is its parent.

    :param max_exponent: continue the LinEx loss linearly past ``beta u = max_exponent`` (``u = y - Q``): no
        transition's weight exceeds ``exp(max_exponent)``. It moves the fixed point toward the median where a target's
        ``beta u`` passes it. None: the exact loss
    :param precondition: multiply each transition's LinEx term by ``c(l) = l / (exp(l) - 1)`` of an estimate ``l`` of
        ``log E[exp(beta u) | s, a]``, fitted beside the critic, so the expected pull is linear in the
        certainty-equivalent gap on both sides; the fixed point is kept. RSDQN only (its estimate network is
        discrete-action: :class:`~sb3_rsreinforce.rsdqn.policies.LogPartitionEstimate`)
    :param precondition_clip: with ``precondition``, clip each ``(s, a)``'s expected pull ``l`` to
        ``[-precondition_clip, precondition_clip]``; the fixed point is kept. None: unclipped
    :param max_exponent_over_estimate: with ``precondition``, continue each transition's LinEx term linearly past
        ``beta u = l(s, a) + max_exponent_over_estimate`` (and the estimate's own fit likewise): the fixed point is
        kept wherever every outcome of the target at ``(s, a)`` has probability at least
        ``exp(-max_exponent_over_estimate)`` (a replay buffer of ``N`` transitions: ``log N`` suffices). None: uncapped
    :param proximal_weight: add ``proximal_weight`` times the mean ``(Q(s, a) - Q_target(s, a))^2`` to the critic's
        loss (the target network's own value), at least 0; zero at any fixed point of the target network's updates.
        0: none
    """

    max_exponent: float | None = None
    precondition: bool = False
    precondition_clip: float | None = None
    max_exponent_over_estimate: float | None = None
    proximal_weight: float = 0.0

    def __post_init__(self) -> None:
        for name in ("max_exponent", "precondition_clip", "max_exponent_over_estimate"):
            value = getattr(self, name)
            object.__setattr__(self, name, None if value is None else check_positive_real(name, value))
        object.__setattr__(self, "precondition", check_bool("precondition", self.precondition))
        object.__setattr__(self, "proximal_weight", check_real("proximal_weight", self.proximal_weight, 0.0))
        for name in ("precondition_clip", "max_exponent_over_estimate"):
            if getattr(self, name) is not None and not self.precondition:
                value = getattr(self, name)
                raise ValueError(f"{name}={value!r} needs precondition=True: it acts on the preconditioner's estimate")

    @classmethod
    def of(cls, value: "CriticOptions | dict[str, Any] | None", *, discrete: bool = True) -> "CriticOptions":
        """
        :param value: a ``CriticOptions``, a dict of its fields, or None (the defaults)
        :param discrete: whether the member's critic is over discrete actions (``precondition`` needs it)
        :return: ``value`` as a ``CriticOptions``
        :raises TypeError: neither of those, or a dict with a key that is not a field
        :raises ValueError: a field out of range, or ``precondition`` for a continuous-action critic
        """
        if value is None:
            options = cls()
        elif isinstance(value, cls):
            options = value
        elif isinstance(value, dict):
            unknown = sorted(set(value) - {field.name for field in fields(cls)})
            if unknown:
                names = ", ".join(field.name for field in fields(cls))
                raise TypeError(f"critic_options: no option named {', '.join(map(repr, unknown))}; the options are {names}")
            options = cls(**value)
        else:
            kind = type(value).__name__
            raise TypeError(f"critic_options must be a CriticOptions, a dict of its fields or None, got {kind}")
        if options.precondition and not discrete:
            raise ValueError(
                "critic_options: precondition=True needs a discrete-action critic (RSDQN's estimate network); "
                "max_exponent and proximal_weight work with every LinEx critic"
            )
        return options

    def hparams(self) -> dict[str, Any]:
        """The options as TensorBoard HParams (None as ``"none"``)."""
        return {name: "none" if value is None else value for name, value in asdict(self).items()}

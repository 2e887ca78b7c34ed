"""Risk evaluation of any SB3 model: the distribution of its returns, on top of SB3's ``evaluate_policy``."""

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_rsreinforce.common.checks import check_positive_int, check_real
from sb3_rsreinforce.common.risk import certainty_equivalent, cvar, value_at_risk

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
"""The quantile levels every report holds (NumPy's default, linear interpolation)."""


@dataclass(frozen=True)
class RiskReport:
    """
    The returns of ``n`` evaluation episodes and their risk statistics (from :mod:`sb3_rsreinforce.common.risk`).

    ``var[alpha]`` and ``cvar[alpha]`` use the small-sample rule of :func:`~sb3_rsreinforce.common.risk.cvar`:
    the ``k = max(1, ceil(alpha * n))`` lowest returns; ``certainty_equivalent[beta]`` is
    ``(1/beta) * log(mean(exp(beta * R)))`` (the mean at ``beta == 0``).
    """

    returns: tuple[float, ...]
    lengths: tuple[int, ...]
    deterministic: bool
    mean: float
    std: float
    min: float
    max: float
    quantiles: dict[float, float]
    var: dict[float, float]
    cvar: dict[float, float]
    certainty_equivalent: dict[float, float]
    info_key: str | None = None
    info_flags: tuple[bool, ...] = ()
    """Per episode, whether its last step's ``info[info_key]`` was set (empty without an ``info_key``)."""

    @classmethod
    def from_returns(
        cls,
        returns: Sequence[float],
        lengths: Sequence[int],
        betas: Sequence[float] = (),
        alphas: Sequence[float] = (0.05, 0.1, 0.25),
        deterministic: bool = False,
        info_key: str | None = None,
        info_flags: Sequence[bool] = (),
    ) -> "RiskReport":
        """
        :param returns: one return per episode, non-empty
        :param lengths: one length per episode
        :param betas: risk parameters of the certainty equivalents
        :param alphas: tail fractions of VaR and CVaR, each in (0, 1]
        :param deterministic: whether the actions were deterministic (recorded, not used)
        :param info_key: the info key that ``info_flags`` read, if any
        :param info_flags: per episode, whether its last step's ``info[info_key]`` was set (one per return)
        """
        values = np.asarray(returns, dtype=np.float64)
        if values.ndim != 1 or values.size == 0 or len(lengths) != values.size:
            raise ValueError(f"need one length per return and at least one return, got {len(values)} and {len(lengths)}")
        if info_key is not None and len(info_flags) != values.size:
            raise ValueError(f"need one info flag per return, got {len(info_flags)} for {values.size} returns")
        return cls(
            returns=tuple(float(r) for r in values),
            lengths=tuple(int(length) for length in lengths),
            deterministic=bool(deterministic),
            mean=float(np.mean(values)),
            std=float(np.std(values)),
            min=float(np.min(values)),
            max=float(np.max(values)),
            quantiles={q: float(np.quantile(values, q)) for q in QUANTILES},
            var={float(a): value_at_risk(values, a) for a in alphas},
            cvar={float(a): cvar(values, a) for a in alphas},
            certainty_equivalent={float(b): certainty_equivalent(values, b) for b in betas},
            info_key=info_key,
            info_flags=tuple(bool(flag) for flag in info_flags),
        )

    @property
    def n_episodes(self) -> int:
        return len(self.returns)

    def to_dict(self) -> dict[str, Any]:
        """:return: the report as JSON-ready values (the levels of the dicts as strings, e.g. ``"0.1"``)"""
        return {
            key: {f"{level:g}": value for level, value in item.items()} if isinstance(item, dict) else item
            for key, item in asdict(self).items()
        } | {"n_episodes": self.n_episodes}


def evaluate_risk(
    model: BaseAlgorithm,
    env: gym.Env | VecEnv,
    n_eval_episodes: int = 100,
    deterministic: bool = False,
    betas: Sequence[float] | None = None,
    alphas: Sequence[float] = (0.05, 0.1, 0.25),
    seed: int | None = None,
    info_key: str | None = None,
) -> RiskReport:
    """
    Run ``model`` for ``n_eval_episodes`` episodes with SB3's ``evaluate_policy(..., return_episode_rewards=True)``
    and summarise the returns' risk. Works for any SB3 model (RSReinforce, PPO, A2C, DQN, ...).

    :param model: the model to evaluate
    :param env: a Gymnasium env or a VecEnv (wrap it in a ``Monitor`` to count the original rewards and lengths,
        as ``evaluate_policy`` advises; a VecNormalize's statistics are used as they are)
    :param n_eval_episodes: number of episodes
    :param deterministic: deterministic actions; the default, sampled actions, evaluates the policy that was trained
    :param betas: risk parameters of the certainty equivalents; by default the model's own ``beta`` where it has
        one (RSReinforce), else none
    :param alphas: tail fractions of VaR and CVaR, each in (0, 1]
    :param seed: seed of the evaluation env (``env.seed(seed)`` before the first reset), for a repeatable evaluation
    :param info_key: also record, per episode, whether its last step's ``info[info_key]`` was set (a crash flag,
        say: ``RiskReport.info_flags``)
    :return: the returns, lengths and their risk statistics
    """
    n_eval_episodes = check_positive_int("n_eval_episodes", n_eval_episodes)
    alphas = tuple(check_real("alphas", alpha, 0.0, 1.0) for alpha in alphas)
    if any(alpha == 0 for alpha in alphas):
        raise ValueError(f"alphas must each be in (0, 1], got {alphas}")
    if betas is None:
        own = getattr(model, "beta", None)
        betas = () if own is None else (float(own),)
    betas = tuple(check_real("betas", beta) for beta in betas)
    if not isinstance(env, VecEnv):
        single = env
        env = DummyVecEnv([lambda: single])
    if seed is not None:
        env.seed(seed)
    flags: list[bool] = []

    def record_flag(local: dict[str, Any], _: dict[str, Any]) -> None:
        # evaluate_policy counts an episode at its done (at Monitor's "episode" info when the env has a Monitor)
        if local["done"] and (not local["is_monitor_wrapped"] or "episode" in local["info"]):
            flags.append(bool(local["info"].get(info_key, False)))

    returns, lengths = evaluate_policy(
        model,
        env,
        n_eval_episodes=n_eval_episodes,
        deterministic=deterministic,
        return_episode_rewards=True,
        warn=False,
        callback=record_flag if info_key is not None else None,
    )
    return RiskReport.from_returns(returns, lengths, betas, alphas, deterministic, info_key, flags)  # type: ignore[arg-type]

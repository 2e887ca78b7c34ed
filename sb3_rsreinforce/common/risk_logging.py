"""
What every algorithm of the package adds to SB3's logger: risk statistics of the
returns, and, once per TensorBoard run, the "Risk" custom-scalars layout and the run's HParams.
"""

from collections.abc import Iterable
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_rsreinforce.common.risk import return_statistics

RISK_LAYOUT = {
    "Risk": {
        "Returns: mean, certainty equivalent, CVaR, min": [
            "Multiline",
            ["rollout/ep_rew_mean", "rollout/ep_rew_certainty_equiv", "rollout/ep_rew_cvar", "rollout/ep_rew_min"],
        ],
        "Weights (less the baseline): mean, std": ["Multiline", ["train/weight_mean", "train/weight_std"]],
        "Weights: effective sample size (episodes)": ["Multiline", ["train/weight_ess"]],
    }
}
"""TensorBoard custom-scalars layout written once per run (the "Risk" category): one chart per unit, so the effective
sample size (episodes, up to ``n_episodes``) has an axis of its own beside the weights (their units)."""

HPARAM_METRICS = ("rollout/ep_rew_mean", "rollout/ep_rew_certainty_equiv")
"""Scalar tags whose last value TensorBoard's HParams tab shows per run."""


def record_return_statistics(logger: Logger, episode_infos: Iterable[dict[str, Any]], beta: float, cvar_alpha: float) -> None:
    """
    Record ``rollout/ep_rew_{std,min,cvar,certainty_equiv}`` of the Monitor returns in SB3's episode-info window
    (the window of ``rollout/ep_rew_mean``); nothing when the window is empty.

    :param logger: the model's logger
    :param episode_infos: the model's ``ep_info_buffer``
    :param beta: risk parameter of the certainty equivalent
    :param cvar_alpha: tail fraction of the CVaR
    """
    returns = np.array([info["r"] for info in episode_infos if "r" in info], dtype=np.float64)
    if returns.size == 0:
        return
    stats = return_statistics(returns, beta, cvar_alpha)
    for name in ("std", "min", "cvar", "certainty_equiv"):
        logger.record(f"rollout/ep_rew_{name}", stats[name])


def hparams_summaries(hparams: dict[str, Any]) -> tuple[Any, Any, Any]:
    """
    The three HParams summaries of a run (the experiment, its session's start and end), as SB3's ``HParam`` writes
    them (torch's ``hparams``), with :data:`HPARAM_METRICS` as the metrics and every hyperparameter marked ``differs``:
    torch leaves that flag False, so TensorBoard's HParams tab reported ``differs: false`` for beta across runs of
    different betas, and hid it. Each run writes its own experiment, which knows no other run, and every
    hyperparameter written here is one a user varies across runs.

    :param hparams: the run's hyperparameters (numbers, strings and bools)
    :return: the experiment, session-start and session-end summaries
    """
    from tensorboard.plugins.hparams import plugin_data_pb2
    from torch.utils.tensorboard.summary import hparams as torch_hparams

    experiment, start, end = torch_hparams(hparams, dict.fromkeys(HPARAM_METRICS, 0.0))  # the 0.0s: placeholders
    value = experiment.value[0]
    data = plugin_data_pb2.HParamsPluginData.FromString(value.metadata.plugin_data.content)
    for info in data.experiment.hparam_infos:
        info.differs = True
    value.metadata.plugin_data.content = data.SerializeToString()
    return experiment, start, end


def write_run_header(logger: Logger, hparams: dict[str, Any], written_run: str | None) -> str | None:
    """
    Write the "Risk" layout and the HParams to a TensorBoard run the first time it is seen.

    :param logger: the model's logger, as set up by ``learn``
    :param hparams: the run's hyperparameters (numbers, strings and bools)
    :param written_run: the log folder of the run whose header was last written, if any
    :return: the log folder of the run whose header is written now (``written_run`` if nothing new)
    """
    for output in logger.output_formats:
        if isinstance(output, TensorBoardOutputFormat) and output.writer.log_dir != written_run:
            written_run = output.writer.log_dir
            output.writer.add_custom_scalars(RISK_LAYOUT)
            file_writer = output.writer.file_writer
            assert file_writer is not None  # opened with the SummaryWriter
            for summary in hparams_summaries(hparams):
                file_writer.add_summary(summary)
            output.writer.flush()
    return written_run


class RiskLogging(BaseAlgorithm):
    """
    The logging that every algorithm of the package adds to SB3's (on-policy and off-policy alike, placed before the
    SB3 parent in the bases): at every dump, the risk statistics of the returns in the window of
    ``rollout/ep_rew_mean`` (the Monitor's undiscounted episode returns): ``rollout/ep_rew_std``,
    ``rollout/ep_rew_min``, ``rollout/ep_rew_cvar`` and ``rollout/ep_rew_certainty_equiv``; and once per TensorBoard
    run, the "Risk" layout and the HParams of :meth:`risk_hparams`. Subclasses set ``beta`` and ``cvar_alpha``.
    """

    beta: float
    cvar_alpha: float
    _tensorboard_run: str | None = None

    def risk_hparams(self) -> dict[str, Any]:
        """:return: the run's hyperparameters, for TensorBoard's HParams tab"""
        raise NotImplementedError

    def dump_logs(self, *args: Any) -> None:
        """
        Write the log, with the risk statistics of the returns.

        :param args: the parent's (an on-policy algorithm's ``iteration``; none off-policy)
        """
        assert self.ep_info_buffer is not None
        record_return_statistics(self.logger, self.ep_info_buffer, self.beta, self.cvar_alpha)
        super().dump_logs(*args)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        self._tensorboard_run = write_run_header(self.logger, self.risk_hparams(), self._tensorboard_run)
        return total_timesteps, callback

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_tensorboard_run"]

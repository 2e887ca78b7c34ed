"""RSQRDQN: QR-DQN for the entropic criterion, acting by the certainty equivalent of its quantiles."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from sb3_contrib import QRDQN
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, ReplayBufferSamples, Schedule

from sb3_rsreinforce.common.base import CheckedInputs
from sb3_rsreinforce.common.quantiles import quantile_certainty_equivalent
from sb3_rsreinforce.common.risk_logging import RiskLogging
from sb3_rsreinforce.rsqrdqn.policies import CnnPolicy, MlpPolicy, MultiInputPolicy, RSQRDQNPolicy, RSQuantileNetwork

SelfRSQRDQN = TypeVar("SelfRSQRDQN", bound="RSQRDQN")
PARENT_DEFAULTS: dict[str, Any] = {"learning_rate": 5e-5, "target_update_interval": 10_000, "exploration_fraction": 0.005}
"""QR-DQN's defaults where RSQRDQN has its own (the class docstring says why): ``RSQRDQN(..., **PARENT_DEFAULTS)``
takes QR-DQN's."""


class RSQRDQN(CheckedInputs, RiskLogging, QRDQN):
    """
    Risk-sensitive QR-DQN: sb3-contrib's QR-DQN, whose greedy action, in acting and in the target, maximises the
    certainty equivalent of the learnt quantiles, ``(1/beta) log mean_i exp(beta theta_i(s, a))``
    (:func:`~sb3_rsreinforce.common.quantiles.quantile_certainty_equivalent`), in place of their mean.

    QR-DQN's network, quantile Huber loss and target network are unchanged: the quantiles of
    ``r + gamma Z(s', a*)`` are fitted by a bounded loss, and the exponential enters only in choosing ``a*``, in log
    space; no exponential is in any gradient. With ``gamma = 1`` the certainty equivalent has the tower
    property, ``CE(r + Z') = (1/beta) log E_s'[exp(beta (r + CE(Z' | s')))]``, so the greedy choice backs up the
    entropic Bellman optimality operator, the recursion that :mod:`sb3_rsreinforce.envs.grid_dp` solves exactly, and
    the certainty equivalent of the quantiles at ``(s, a)`` estimates its ``Q(s, a)``. ``beta == 0`` is QR-DQN exactly
    (QR-DQN's own ``train``).

    With ``gamma < 1`` the quantiles are those of the discounted return ``sum_t gamma^t r_t`` under the greedy policy,
    and each state's action maximises the certainty equivalent, at the same ``beta``, of the discounted return from
    that state on. That is neither the recursive entropic value (which applies the certainty equivalent at each step:
    RSDQN's) nor the certainty equivalent of the whole discounted return from the start (whose risk parameter at step
    t would be ``beta gamma^t``); the three agree at ``gamma = 1``.

    The N quantiles stand for the levels ``(i + 1/2) / N``: the lowest sees the return down to level ``1/(2N)`` only,
    so at ``beta < 0`` the certainty equivalent misses the tail below it and errs upward, the more so as ``|beta|``
    times the return's spread grows (:func:`~sb3_rsreinforce.common.quantiles.gaussian_quantile_bias`).

    Every parameter but ``beta`` and ``cvar_alpha`` is QR-DQN's, in QR-DQN's order (keyword-only, those two). Three
    defaults differ from QR-DQN's, which are Atari's, as RSDQN's differ from DQN's and for the same reason:
    ``learning_rate=1e-3`` (QR-DQN: 5e-5), ``target_update_interval=500`` (10,000) and ``exploration_fraction=0.3``
    (0.005). With QR-DQN's, a run of tens of thousands of steps updates its target a handful of times and stops
    exploring before the criterion has seen the hazards it must avoid. Given QR-DQN's three (:data:`PARENT_DEFAULTS`),
    ``beta == 0`` is QR-DQN seed for seed.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: The learning rate, it can be a function of the current progress remaining (from 1 to 0)
        (QR-DQN's default: 5e-5)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1) default 1 for hard update
    :param gamma: the discount factor, in [0, 1]
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (-1: as many as environment steps)
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the quantile network.
    :param target_update_interval: update the target network every ``target_update_interval`` environment steps
        (QR-DQN's default: 10,000)
    :param exploration_fraction: fraction of entire training period over which the exploration rate is reduced
        (QR-DQN's default: 0.005)
    :param exploration_initial_eps: initial value of random action probability
    :param exploration_final_eps: final value of random action probability
    :param max_grad_norm: The maximum value for the gradient clipping (if None, no clipping)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (RSQRDQN adds ``beta``)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as is ``cvar_alpha``): ``beta < 0`` is risk-averse, ``beta > 0``
        risk-seeking, ``beta == 0`` is QR-DQN. It multiplies returns in reward units: scale it with the rewards
    :param cvar_alpha: Tail fraction of ``rollout/ep_rew_cvar``, the mean of the worst ``cvar_alpha`` of the returns
        in the statistics window, in (0, 1]
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: RSQRDQNPolicy
    quantile_net: RSQuantileNetwork
    quantile_net_target: RSQuantileNetwork

    def __init__(
        self,
        policy: str | type[RSQRDQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        target_update_interval: int = 500,
        exploration_fraction: float = 0.3,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.01,
        max_grad_norm: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        *,
        beta: float = -0.01,
        cvar_alpha: float = 0.1,
    ) -> None:
        gamma = self._check_risk_parameters(beta, cvar_alpha, gamma)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            target_update_interval=target_update_interval,
            exploration_fraction=exploration_fraction,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            max_grad_norm=max_grad_norm,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def _setup_model(self) -> None:
        if not (isinstance(self.policy_class, type) and issubclass(self.policy_class, RSQRDQNPolicy)):
            raise TypeError(
                "policy: RSQRDQN acts by the certainty equivalent of the quantiles, which needs one of its own policies "
                "(sb3_rsreinforce.rsqrdqn.policies: 'MlpPolicy', 'CnnPolicy', 'MultiInputPolicy' or an RSQRDQNPolicy), "
                f"got {self.policy_class!r}"
            )
        self.policy_kwargs = {**self.policy_kwargs, "beta": self.beta}
        super()._setup_model()

    def _sync_beta(self) -> None:
        """Give the policy's quantile networks the algorithm's ``beta`` (where it was changed after construction)."""
        if self.policy.beta != self.beta:
            self.policy.beta = self.quantile_net.beta = self.quantile_net_target.beta = self.beta
            self.policy_kwargs = {**self.policy_kwargs, "beta": self.beta}

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """QR-DQN's ``predict`` (epsilon-greedy unless ``deterministic``), greedy by the certainty equivalent."""
        self._sync_beta()
        return super().predict(observation, state, episode_start, deterministic)

    @th.no_grad()
    def target_quantiles(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """
        QR-DQN's target quantiles ``r + gamma theta_i(s', a*)`` (``r`` after a termination), with
        ``a* = argmax_a' CE_beta(theta(s', a'))`` of the target network's quantiles; n-step discounts where the buffer
        gives them.

        :param replay_data: a sampled minibatch
        :return: the target quantiles, ``(batch, n_quantiles)``
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        next_quantiles = self.quantile_net_target(replay_data.next_observations)
        best = quantile_certainty_equivalent(next_quantiles, self.beta, dim=1).argmax(dim=1)
        index = best.view(-1, 1, 1).expand(-1, self.n_quantiles, 1)
        next_quantiles = next_quantiles.gather(dim=2, index=index).squeeze(dim=2)
        return replay_data.rewards + (1 - replay_data.dones) * discounts * next_quantiles

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """
        QR-DQN's update, its target's next action chosen by the certainty equivalent (QR-DQN's own ``train`` at
        ``beta == 0``).

        :param gradient_steps: how many gradient steps
        :param batch_size: the minibatch size
        """
        self._sync_beta()
        if self.beta == 0:
            super().train(gradient_steps, batch_size)
            return
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            targets = self.target_quantiles(replay_data)
            index = replay_data.actions[..., None].long().expand(-1, self.n_quantiles, 1)
            current = th.gather(self.quantile_net(replay_data.observations), dim=2, index=index).squeeze(dim=2)
            loss = quantile_huber_loss(current, targets, sum_over_quantiles=True)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            if self.max_grad_norm is not None:  # the loss is bounded: QR-DQN's clip leaves its fixed point alone
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        self.logger.record("train/beta", self.beta)

    def certainty_equivalents(self, observations: th.Tensor) -> th.Tensor:
        """
        :param observations: a batch of observations, as tensors
        :return: the certainty equivalent at ``beta`` of each action's quantiles, ``(batch, n_actions)``: RSQRDQN's
            estimate of ``Q(s, a)``
        """
        self._sync_beta()
        with th.no_grad():
            return self.quantile_net.certainty_equivalents(observations)

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the batch, gamma, the target network's schedule and the quantiles"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "target_update_interval": self.target_update_interval,
            "n_quantiles": self.n_quantiles,
        }

    def learn(
        self: SelfRSQRDQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RSQRDQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSQRDQN:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

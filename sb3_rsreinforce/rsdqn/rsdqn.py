"""RSDQN: DQN for the entropic criterion, its Q-network fitted by the LinEx loss."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, ReplayBufferSamples, Schedule
from stable_baselines3.dqn.policies import DQNPolicy

from sb3_rsreinforce.common.base import CheckedInputs
from sb3_rsreinforce.common.checks import check_bool
from sb3_rsreinforce.common.entropic import critic_loss, log_partition_loss, preconditioning, proximal_term
from sb3_rsreinforce.common.options import CriticOptions
from sb3_rsreinforce.common.torch_utils import checked_critic_gradient_norm
from sb3_rsreinforce.common.risk_logging import RiskLogging
from sb3_rsreinforce.rsdqn.policies import CnnPolicy, LogPartitionEstimate, MlpPolicy, MultiInputPolicy, RSDQNPolicy

SelfRSDQN = TypeVar("SelfRSDQN", bound="RSDQN")
PARENT_DEFAULTS: dict[str, Any] = {"learning_rate": 1e-4, "target_update_interval": 10_000, "exploration_fraction": 0.1}
"""DQN's defaults where RSDQN has its own (the class docstring says why): ``RSDQN(..., **PARENT_DEFAULTS)`` takes DQN's."""


class RSDQN(CheckedInputs, RiskLogging, DQN):
    """
    Risk-sensitive Deep Q-Network: DQN for the entropic criterion, in certainty-equivalent units,
    ``Q(s, a) = (1/beta) log E[exp(beta (r + gamma max_a' Q(s', a')))]``.

    DQN's one-step target ``y = r + gamma max_a' Q_target(s', a')`` is kept; the Q-network is fitted to it by the
    LinEx loss ``2 (exp(beta u) - 1 - beta u) / beta^2`` (``u = y - Q(s, a)``, in float64), in place of DQN's Huber
    loss. In expectation the LinEx loss is smallest where ``E[exp(beta (y - Q))] = 1``, at the certainty equivalent
    of the target: its fixed point is the entropic Bellman optimality backup, the recursion that
    :mod:`sb3_rsreinforce.envs.grid_dp` solves exactly. Huber's loss would move it toward the median target.
    ``beta == 0`` is DQN exactly (DQN's own ``train``, Huber loss and gradient clip included).

    The LinEx gradient grows as ``exp(beta u)``: at ``beta < 0`` rare bad outcomes carry it. Clipping its norm
    (DQN's ``max_grad_norm``) would shrink exactly those updates and move the fixed point off the certainty
    equivalent, so for ``beta != 0`` RSDQN does not clip; the gradient's norm is logged as ``train/grad_norm``.
    Overflow of ``exp(beta u)`` raises :class:`~sb3_rsreinforce.common.errors.ExponentialWeightError`, never a NaN.

    At strong risk aversion that gradient is bounded by 1 (per transition, in units of ``2 / |beta|``) where Q lies
    below its target and exponential where it lies above, and the fitted Q-values can fall without bound (the
    ``critic-divergence`` study). ``critic_options`` (:class:`~sb3_rsreinforce.common.options.CriticOptions`) holds
    the remedies: ``precondition`` multiplies each transition's LinEx term by
    :func:`~sb3_rsreinforce.common.entropic.preconditioning` of an estimate of ``log E[exp(beta u) | s, a]``
    (the policy's ``log_partition_net``, :class:`~sb3_rsreinforce.rsdqn.policies.LogPartitionEstimate`), so the
    expected pull is linear in the certainty-equivalent gap on both sides; ``proximal_weight`` adds
    ``proximal_weight (Q(s, a) - Q_target(s, a))^2``. Both leave the fixed point where it was.

    Every parameter but ``beta``, ``double_q``, ``critic_options`` and ``cvar_alpha`` is DQN's, in DQN's order, so a
    positional call means what it means for DQN (see SB3's DQN for its paper and code). Those four are keyword-only.
    Three defaults differ from DQN's, which are Atari's (ten million frames, where a target update every 10,000 steps
    is a thousand of them): ``learning_rate=1e-3`` (DQN: 1e-4), ``target_update_interval=500`` (10,000) and
    ``exploration_fraction=0.3`` (0.1). With DQN's, a run of tens of thousands of steps updates its target a handful
    of times and stops exploring before the criterion has seen the hazards it must avoid: on the known-optima
    benchmark's risky-path layouts RSDQN then took the risk-neutral route below the switch and missed the optimal one
    above it. RL Zoo's tuned DQN settings for the classic-control tasks lie around these values. Given DQN's three
    (:data:`PARENT_DEFAULTS`), ``beta == 0`` is DQN seed for seed.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: The learning rate, it can be a function of the current progress remaining (from 1 to 0)
        (DQN's default: 1e-4)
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
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param target_update_interval: update the target network every ``target_update_interval`` environment steps
        (DQN's default: 10,000).
    :param exploration_fraction: fraction of entire training period over which the exploration rate is reduced
        (DQN's default: 0.1)
    :param exploration_initial_eps: initial value of random action probability
    :param exploration_final_eps: final value of random action probability
    :param max_grad_norm: The maximum value for the gradient clipping (at ``beta == 0``: the LinEx gradient is not clipped)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as are the three below): ``beta < 0`` is risk-averse, ``beta > 0``
        risk-seeking, ``beta == 0`` is DQN. It multiplies TD errors in reward units: scale it with the rewards
    :param double_q: Double DQN's target, ``r + gamma Q_target(s', argmax_a' Q(s', a'))``: the online network chooses,
        the target network values (``beta != 0``; DQN's own target at ``beta == 0``)
    :param critic_options: The LinEx critic's remedies for strong risk aversion, a
        :class:`~sb3_rsreinforce.common.options.CriticOptions` or a dict of its fields. None (the default): the exact
        LinEx loss
    :param cvar_alpha: Tail fraction of ``rollout/ep_rew_cvar``, the mean of the worst ``cvar_alpha`` of the returns
        in the statistics window, in (0, 1]
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }

    def __init__(
        self,
        policy: str | type[DQNPolicy],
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
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        *,
        beta: float = -0.01,
        double_q: bool = False,
        critic_options: CriticOptions | dict[str, Any] | None = None,
        cvar_alpha: float = 0.1,
    ) -> None:
        gamma = self._check_risk_parameters(beta, cvar_alpha, gamma)
        self.double_q = check_bool("double_q", double_q)
        self.critic_options = CriticOptions.of(critic_options)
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
        if self.critic_options.precondition and self.beta != 0:  # nothing more drawn at beta == 0: DQN seed for seed
            if not (isinstance(self.policy_class, type) and issubclass(self.policy_class, RSDQNPolicy)):
                raise ValueError(
                    "critic_options: precondition=True needs one of RSDQN's policies (sb3_rsreinforce.rsdqn.policies: "
                    f"'MlpPolicy', 'CnnPolicy', 'MultiInputPolicy' or an RSDQNPolicy), got {self.policy_class!r}"
                )
            self.policy_kwargs = {**self.policy_kwargs, "log_partition_estimate": True}
        super()._setup_model()
        # The estimate lives in the policy, as QR-DQN's quantile net does: saved, loaded and moved with it.
        self.log_partition_net: LogPartitionEstimate | None = getattr(self.policy, "log_partition_net", None)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "log_partition_net"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        if self.log_partition_net is not None:  # its parameters are the policy's; its optimizer is its own
            state_dicts = [*state_dicts, "policy.log_partition_net.optimizer"]
        return state_dicts, variables

    @th.no_grad()
    def td_targets(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """
        DQN's one-step targets ``r + gamma max_a' Q_target(s', a')`` (0 after a termination), or with ``double_q``
        ``r + gamma Q_target(s', argmax_a' Q(s', a'))``; n-step discounts where the buffer gives them.

        :param replay_data: a sampled minibatch
        :return: the targets, ``(batch, 1)``
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        next_q_values = self.q_net_target(replay_data.next_observations)
        if self.double_q:  # the online network picks a', the target network values it
            best = self.q_net(replay_data.next_observations).argmax(dim=1, keepdim=True)
            next_q_values = th.gather(next_q_values, dim=1, index=best)
        else:
            next_q_values = next_q_values.max(dim=1, keepdim=True)[0]
        return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """
        DQN's update with the LinEx loss (DQN's own ``train`` at ``beta == 0``).

        :param gradient_steps: how many gradient steps
        :param batch_size: the minibatch size
        """
        if self.beta == 0:
            super().train(gradient_steps, batch_size)
            return
        self.policy.set_training_mode(True)
        estimate = self.log_partition_net
        optimizers = [self.policy.optimizer] + ([] if estimate is None else [estimate.optimizer])
        self._update_learning_rate(optimizers)
        losses, norms, fits = [], [], []  # fits: the estimate's own, read once after the loop
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            target_q_values = self.td_targets(replay_data)
            actions = replay_data.actions.long()
            current_q_values = th.gather(self.q_net(replay_data.observations), dim=1, index=actions)
            errors = target_q_values - current_q_values
            factors = fit = None
            options = self.critic_options
            caps: float | th.Tensor | None = options.max_exponent
            if estimate is not None:  # c(l) of the estimate l(s, a), and the estimate's own fit to this batch
                mean, excess = estimate(replay_data.observations, actions)
                log_partition = (mean + excess.clamp(min=0)).detach().double()
                factors = preconditioning(log_partition, options.precondition_clip)
                over = options.max_exponent_over_estimate
                if over is not None:  # a cap above the estimate (and under max_exponent, where both are set)
                    caps = log_partition + over if caps is None else (log_partition + over).clamp(max=caps)
                fit = log_partition_loss(self.beta * errors.detach(), mean, excess, self.beta, over)
            # The LinEx loss, whose minimiser is the certainty equivalent of the target (SB3's MSE at beta = 0).
            loss = critic_loss(errors, self.beta, caps, factors)
            if options.proximal_weight:
                with th.no_grad():  # the target network's own value at (s, a)
                    anchors = th.gather(self.q_net_target(replay_data.observations), 1, actions)
                loss = loss + proximal_term(current_q_values, anchors, options.proximal_weight)
            losses.append(loss.item())
            if fit is not None:
                fits.append(fit.detach())
            for optimizer in optimizers:
                optimizer.zero_grad()
            (loss if fit is None else loss + fit).backward()
            norms.append(checked_critic_gradient_norm(self.policy.optimizer, self.beta))
            for optimizer in optimizers:
                optimizer.step()

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        self.logger.record("train/grad_norm", np.mean(norms))
        if fits:  # the estimate's own fit (log_partition_loss), beside the critic's
            self.logger.record("train/log_partition_loss", th.stack(fits).mean().item())
        self.logger.record("train/beta", self.beta)

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the batch, gamma, the target network's schedule and the options"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "target_update_interval": self.target_update_interval,
            "double_q": self.double_q,
            **self.critic_options.hparams(),
        }

    def learn(
        self: SelfRSDQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RSDQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSDQN:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

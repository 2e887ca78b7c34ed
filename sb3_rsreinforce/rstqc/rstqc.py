"""RSTQC: TQC for the entropic criterion, its actor maximising the certainty equivalent of the pooled quantiles."""

from collections.abc import Callable
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from sb3_contrib import TQC
from sb3_contrib.common.utils import quantile_huber_loss
from sb3_contrib.tqc.policies import TQCPolicy
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback
from stable_baselines3.common.utils import polyak_update

from sb3_rsreinforce.common.base import CheckedInputs
from sb3_rsreinforce.common.quantiles import quantile_certainty_equivalent
from sb3_rsreinforce.common.risk_logging import RiskLogging
from sb3_rsreinforce.rstqc.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

SelfRSTQC = TypeVar("SelfRSTQC", bound="RSTQC")


class RSTQC(CheckedInputs, RiskLogging, TQC):
    """
    Risk-sensitive TQC: sb3-contrib's Truncated Quantile Critics, whose actor maximises the certainty equivalent of
    the critics' pooled quantiles at ``(s, pi(s))``, ``(1/beta) log mean_i exp(beta theta_i(s, a))``
    (:func:`~sb3_rsreinforce.common.quantiles.quantile_certainty_equivalent`), in place of their mean, with TQC's
    entropy term: the actor's loss is ``alpha log pi(a|s) - CE_beta(theta(s, a))``, ``a ~ pi(s)`` reparametrised.

    TQC's critics, their truncated target and their quantile Huber loss are unchanged: the quantiles are those of the
    soft return ``r + gamma (Z(s', a') - alpha log pi(a'|s'))``, ``a' ~ pi(s')``, so the policy's own action noise is
    inside the distribution, as it is in RSSAC's LinEx critic, and no exponential is in a critic's gradient. With
    ``gamma = 1`` the certainty equivalent has the tower property, so ``CE_beta(theta(s, a))`` estimates the entropic
    soft value ``Q(s, a)`` of the policy, and the actor's loss is SAC's projection onto the Boltzmann policy
    ``exp(Q / alpha) / Z`` of that value, the best policy at every state for ``beta <= 0`` (RSSAC's docstring).
    ``beta == 0`` is TQC exactly (TQC's own ``train``). With ``gamma < 1`` the quantiles are those of the discounted
    soft return, and ``CE_beta`` of them is the certainty equivalent of the discounted return from ``(s, a)`` on, at
    the same ``beta`` at every state (neither RSSAC's recursive value nor the start's discounted return's).

    TQC's truncation drops the top ``top_quantiles_to_drop_per_net`` quantiles of each critic from the pooled target
    distribution, against overestimation: the fitted distribution then lies below the soft return's, and the more so
    the more steps it is backed up over. At ``beta < 0`` the certainty equivalent weighs the low quantiles most, so it
    is moved less than the mean is, but in the same, pessimistic, direction; ``0`` drops nothing.

    Every parameter but ``beta`` and ``cvar_alpha`` is TQC's, in TQC's order (keyword-only, those two).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer, the same for all networks (quantile critics, actor),
        it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor, in [0, 1]
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient update after each step
    :param action_noise: the action noise type (None by default), this can help for hard exploration problems
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the critics.
    :param ent_coef: Entropy regularization coefficient, or 'auto' to learn it ('auto_0.1': starting at 0.1)
    :param target_update_interval: update the target network every ``target_update_interval`` gradient steps.
    :param target_entropy: target entropy when learning ``ent_coef`` (``ent_coef = 'auto'``)
    :param top_quantiles_to_drop_per_net: Number of quantiles to drop per network
    :param use_sde: Whether to use generalized State Dependent Exploration (gSDE) instead of action noise exploration
    :param sde_sample_freq: Sample a new noise matrix every n steps when using gSDE (-1: only at the rollout's start)
    :param use_sde_at_warmup: Whether to use gSDE instead of uniform sampling during the warm up phase
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as is ``cvar_alpha``): ``beta < 0`` is risk-averse, ``beta > 0``
        risk-seeking, ``beta == 0`` is TQC. It multiplies returns in reward units: scale it with the rewards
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
        policy: str | type[TQCPolicy],
        env: GymEnv | str,
        learning_rate: float | Callable = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        top_quantiles_to_drop_per_net: int = 2,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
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
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            top_quantiles_to_drop_per_net=top_quantiles_to_drop_per_net,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def certainty_equivalents(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        :param observations: a batch of observations, as tensors
        :param actions: an action for each, as tensors (in the policy's scaled range, ``[-1, 1]``)
        :return: the certainty equivalent at ``beta`` of the critics' pooled quantiles at each ``(s, a)``,
            ``(batch,)``: RSTQC's estimate of ``Q(s, a)``
        """
        quantiles = self.critic(observations, actions)  # (batch, n_critics, n_quantiles)
        return quantile_certainty_equivalent(quantiles.flatten(start_dim=1), self.beta)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """
        TQC's update, its actor maximising the certainty equivalent of the pooled quantiles (TQC's own ``train`` at
        ``beta == 0``).

        :param gradient_steps: how many gradient steps
        :param batch_size: the minibatch size
        """
        if self.beta == 0:
            super().train(gradient_steps, batch_size)
            return
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)
        ent_coef_losses, ent_coefs, actor_losses, critic_losses = [], [], [], []
        kept = self.critic.quantiles_total - self.top_quantiles_to_drop_per_net * self.critic.n_critics
        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()
            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:  # TQC's temperature
                ent_coef = th.exp(self.log_ent_coef.detach())
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()  # type: ignore[operator]
                ent_coef_losses.append(ent_coef_loss.item())
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())

            with th.no_grad():  # TQC's truncated target: the pooled next quantiles, sorted, the top ones dropped
                next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
                next_quantiles = self.critic_target(replay_data.next_observations, next_actions)
                next_quantiles = th.sort(next_quantiles.reshape(batch_size, -1))[0][:, :kept]
                soft = next_quantiles - ent_coef * next_log_prob.reshape(-1, 1)
                targets = (replay_data.rewards + (1 - replay_data.dones) * discounts * soft).unsqueeze(dim=1)

            current = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = quantile_huber_loss(current, targets, sum_over_quantiles=False)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            # The actor: the certainty equivalent of the pooled quantiles in place of their mean.
            actor_loss = (
                ent_coef * log_prob - self.certainty_equivalents(replay_data.observations, actions_pi)[:, None]
            ).mean()
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
        self.logger.record("train/beta", self.beta)

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the batch, gamma, tau, the quantiles and their truncation"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "tau": self.tau,
            "n_quantiles": self.critic.n_quantiles,
            "n_critics": self.critic.n_critics,
            "top_quantiles_to_drop_per_net": self.top_quantiles_to_drop_per_net,
        }

    def learn(
        self: SelfRSTQC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RSTQC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSTQC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

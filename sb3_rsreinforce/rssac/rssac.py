"""RSSAC: SAC for the entropic criterion, its twin soft Q-networks fitted by the LinEx loss."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.sac.policies import SACPolicy

from sb3_rsreinforce.rssac.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.common.base import CheckedInputs
from sb3_rsreinforce.common.entropic import critic_loss, proximal_term
from sb3_rsreinforce.common.options import CriticOptions
from sb3_rsreinforce.common.torch_utils import checked_critic_gradient_norm
from sb3_rsreinforce.common.risk_logging import RiskLogging

SelfRSSAC = TypeVar("SelfRSSAC", bound="RSSAC")


class RSSAC(CheckedInputs, RiskLogging, SAC):
    """
    Risk-sensitive Soft Actor-Critic: SAC for the entropic criterion of the soft return, in certainty-equivalent
    units, ``Q(s, a) = (1/beta) log E[exp(beta (r + gamma (Q(s', a') - alpha log pi(a'|s'))))]``, the expectation
    over the next state and the policy's next action.

    SAC's target ``y = r + gamma (min_i Q_target_i(s', a') - alpha log pi(a'|s'))``, with one action ``a'`` sampled
    from the policy per transition, is kept; each of the twin Q-networks is fitted to it by the LinEx loss
    ``2 (exp(beta u) - 1 - beta u) / beta^2`` (``u = y - Q_i(s, a)``, in float64) in place of SAC's MSE. In
    expectation the LinEx loss is smallest at the certainty equivalent of the target, so the policy's own action
    noise is inside the criterion, as it is in RSPPO's: a risk-averse agent counts the spread of its own actions as
    risk. The entropy bonus is part of the return.

    The actor and the temperature are SAC's. SAC's actor update projects the policy onto the Boltzmann policy
    ``exp(Q / alpha) / Z``; under this criterion that policy is the best one at every state for ``beta <= 0``
    (its soft return ``Q - alpha log pi`` is the same for every action, and no policy's certainty equivalent exceeds
    it: :func:`sb3_rsreinforce.common.entropic.soft_state_value`), so only the critic changes, as in TQC or QR-DQN.
    ``beta == 0`` is SAC exactly (SAC's own ``train``).

    Overflow of ``exp(beta u)``, or a critic gradient whose square overflows float32, raises
    :class:`~sb3_rsreinforce.common.errors.ExponentialWeightError`, never a NaN; nothing is clipped.

    Every parameter but ``beta``, ``critic_options`` and ``cvar_alpha`` is SAC's, in SAC's order, so a
    positional call means what it means for SAC (see SB3's SAC for its paper and code). Those three are keyword-only.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer, the same for all networks (Q-Values, Actor),
        it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor, in [0, 1]
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (-1: as many as environment steps)
    :param action_noise: the action noise type (None by default), for hard exploration problems
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
        If ``None``, it will be automatically selected.
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer at a cost of more complexity.
    :param n_steps: When n_step > 1, uses n-step return (with the NStepReplayBuffer) when updating the Q-value network.
    :param ent_coef: Entropy regularization coefficient (the temperature alpha); ``'auto'`` to learn it as SAC does
        (``'auto_0.1'`` for 0.1 as initial value)
    :param target_update_interval: update the target network every ``target_update_interval`` gradient steps.
    :param target_entropy: target entropy when learning ``ent_coef`` (``ent_coef = 'auto'``)
    :param use_sde: Whether to use generalized State Dependent Exploration (gSDE) instead of action noise exploration
    :param sde_sample_freq: Sample a new noise matrix every n steps when using gSDE (-1: at the start of the rollout)
    :param use_sde_at_warmup: Whether to use gSDE instead of uniform sampling during the warm up phase
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as are ``critic_options`` and ``cvar_alpha``): ``beta < 0`` is
        risk-averse, ``beta > 0`` risk-seeking, ``beta == 0`` is SAC. It multiplies TD errors in reward units: scale it
        with the rewards
    :param critic_options: The LinEx critics' remedies for strong risk aversion, a
        :class:`~sb3_rsreinforce.common.options.CriticOptions` or a dict of its fields: ``max_exponent`` and
        ``proximal_weight`` (``precondition`` is RSDQN's). None (the default): the exact LinEx loss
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
        policy: str | type[SACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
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
        critic_options: CriticOptions | dict[str, Any] | None = None,
        cvar_alpha: float = 0.1,
    ) -> None:
        gamma = self._check_risk_parameters(beta, cvar_alpha, gamma)
        self.critic_options = CriticOptions.of(critic_options, discrete=False)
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

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """
        SAC's update with the LinEx critic loss (SAC's own ``train`` at ``beta == 0``).

        :param gradient_steps: how many gradient steps
        :param batch_size: the minibatch size
        """
        if self.beta == 0:
            super().train(gradient_steps, batch_size)
            return
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        ent_coef_losses, ent_coefs, actor_losses, critic_losses, norms = [], [], [], [], []

        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()
            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            # The temperature, as SAC tunes it.
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                ent_coef_losses.append(ent_coef_loss.item())
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())

            # SAC's target, one next action sampled from the policy: it stays inside the certainty equivalent.
            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
                next_q_values = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q_values = th.min(next_q_values, dim=1, keepdim=True)[0] - ent_coef * next_log_prob.reshape(-1, 1)
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            # The LinEx loss of each critic, whose minimiser is the certainty equivalent of the target, summed and halved
            # as SAC sums and halves its MSEs: the mean over the critics' columns, in one pass.
            current_q_values = th.cat(self.critic(replay_data.observations, replay_data.actions), dim=1)
            options = self.critic_options
            critics = 0.5 * len(self.critic.q_networks)
            loss = critics * critic_loss(target_q_values - current_q_values, self.beta, options.max_exponent)
            if options.proximal_weight:  # each critic held near its own target network at (s, a)
                with th.no_grad():
                    anchors = th.cat(self.critic_target(replay_data.observations, replay_data.actions), dim=1)
                loss = loss + critics * proximal_term(current_q_values, anchors, options.proximal_weight)
            critic_losses.append(loss.item())
            self.critic.optimizer.zero_grad()
            loss.backward()
            norms.append(checked_critic_gradient_norm(self.critic.optimizer, self.beta))
            self.critic.optimizer.step()

            # SAC's actor: toward the Boltzmann policy of the (min of the) certainty-equivalent Q-values.
            q_values_pi = th.cat(self.critic(replay_data.observations, actions_pi), dim=1)
            actor_loss = (ent_coef * log_prob - th.min(q_values_pi, dim=1, keepdim=True)[0]).mean()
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
        self.logger.record("train/grad_norm", np.mean(norms))
        self.logger.record("train/beta", self.beta)
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the batch, gamma, tau and the temperature's setting"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "tau": self.tau,
            **self.critic_options.hparams(),
            "ent_coef": str(self.ent_coef),
        }

    def learn(
        self: SelfRSSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RSSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSSAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

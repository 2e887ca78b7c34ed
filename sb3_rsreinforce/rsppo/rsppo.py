"""RSPPO: PPO with the recursive entropic criterion (risk-sensitive advantages and critic)."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv

from sb3_rsreinforce.rsppo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.common.base import CheckedInputs
from sb3_rsreinforce.common.checks import check_bool, check_real
from sb3_rsreinforce.common.entropic import critic_loss, risk_sensitive_advantage, td_sums_before, tilting_weights
from sb3_rsreinforce.common.policy_defaults import with_initial_spread
from sb3_rsreinforce.common.risk_logging import RiskLogging

SelfRSPPO = TypeVar("SelfRSPPO", bound="RSPPO")


def actor_parameters(policy: ActorCriticPolicy) -> list[th.nn.Parameter]:
    """
    The policy's parameters less the critic's own (its value head, the value branch of the MLP extractor, and its
    features extractor when not shared): what RSPPO clips with ``max_grad_norm``.

    :param policy: an actor-critic policy
    :return: the parameters, in ``policy.parameters()`` order
    """
    critic = [policy.value_net, policy.mlp_extractor.value_net]
    if not policy.share_features_extractor:
        critic.append(policy.vf_features_extractor)
    own = {id(parameter) for module in critic for parameter in module.parameters()}
    return [parameter for parameter in policy.parameters() if id(parameter) not in own]


class RSPPO(CheckedInputs, RiskLogging, PPO):
    """
    Risk-sensitive Proximal Policy Optimization: PPO (clip version) for the recursive entropic criterion
    ``V(s) = (1/beta) log E[exp(beta (r + gamma V(s')))]``, in certainty-equivalent units.

    After each rollout, GAE's advantage ``A`` (the ``gamma * lambda``-discounted sum of TD errors) becomes the
    risk-sensitive advantage ``(exp(beta A) - 1) / beta``. PPO's update then runs with these changes: the clipped
    surrogate uses those advantages, and the critic is fitted to GAE's target ``y`` by the LinEx loss
    ``2 (exp(beta u) - 1 - beta u) / beta^2`` (``u = y - V``), whose minimiser is the certainty equivalent of ``y``
    (SB3's MSE at ``beta == 0``). Only beta times a sum of TD errors, or a critic error, is exponentiated, never a
    return. ``beta == 0`` is PPO exactly (PPO's own ``train``), given PPO's initial spread: RSPPO has one default of
    its own, a Gaussian policy on a Box whose narrowest range is under 4 starts at a standard deviation of a quarter
    of that range where PPO starts at 1, which would clip most early actions to the bounds
    (:mod:`~sb3_rsreinforce.common.policy_defaults`); ``policy_kwargs=dict(log_std_init=0.0)`` is PPO's.

    Both exponentials have heavy tails at ``beta < 0``: a rare bad outcome gives one large advantage and one large
    critic error. Two of PPO's per-minibatch rescalings would shrink exactly the minibatches that hold them, so for
    ``beta != 0`` RSPPO leaves them out. The advantages are standardised over the whole rollout, not per minibatch.
    ``max_grad_norm`` clips the actor's gradient alone: clipping the critic's LinEx gradient per minibatch would move
    its fixed point off the certainty equivalent, toward the median outcome. With a shared features extractor
    (CnnPolicy's default) the shared layers are clipped with the actor. ``minibatch_rescaling=True`` keeps PPO's
    two rescalings: at a small ``|beta * A|`` the tails are light, and settings tuned for PPO assume them.

    Every parameter but ``beta``, ``tilting_weight``, ``minibatch_rescaling`` and ``cvar_alpha`` is PPO's, in PPO's
    order, so a positional call means what it means for PPO (see SB3's PPO for its paper and code). Those four are
    keyword-only.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: The learning rate, it can be a function of the current progress remaining (from 1 to 0)
    :param n_steps: The number of steps to run for each environment per update
    :param batch_size: Minibatch size
    :param n_epochs: Number of epoch when optimizing the surrogate loss
    :param gamma: Discount factor, in [0, 1]
    :param gae_lambda: Factor for trade-off of bias vs variance for Generalized Advantage Estimator, in [0, 1]. At
        0 the risk-sensitive advantage is the one-step ``(exp(beta delta) - 1) / beta``, whose mean is 0 at the
        criterion's value; above 0 it exponentiates GAE's sum of TD errors (exact again at 1 when ``gamma == 1``)
    :param clip_range: Clipping parameter, it can be a function of the current progress remaining (from 1 to 0).
    :param clip_range_vf: Clipping parameter for the value function, it can be a function of the current progress
        remaining (from 1 to 0). None (default): no clipping
    :param normalize_advantage: Whether to normalize or not the advantage (over the whole rollout, where PPO
        normalises each minibatch; PPO's way at ``beta == 0`` or with ``minibatch_rescaling``)
    :param ent_coef: Entropy coefficient for the loss calculation
    :param vf_coef: Value function coefficient for the loss calculation
    :param max_grad_norm: The maximum value for the gradient clipping (of the actor's gradient alone, where PPO
        clips actor and critic together; PPO's way at ``beta == 0`` or with ``minibatch_rescaling``)
    :param use_sde: Whether to use generalized State Dependent Exploration (gSDE) instead of action noise exploration
    :param sde_sample_freq: Sample a new noise matrix every n steps when using gSDE; -1: only at the beginning of the
        rollout
    :param rollout_buffer_class: Rollout buffer class to use. If ``None``, it will be automatically selected.
    :param rollout_buffer_kwargs: Keyword arguments to pass to the rollout buffer on creation
    :param target_kl: Limit the KL divergence between updates (early stopping); None: no limit
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation. Without a ``log_std_init``
        (and without gSDE), a Box narrower than 4 gets a quarter of its narrowest range as the initial standard
        deviation (:func:`~sb3_rsreinforce.common.policy_defaults.initial_log_std`)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as are the three below): ``beta < 0`` is risk-averse,
        ``beta > 0`` risk-seeking, ``beta == 0`` is PPO. It multiplies advantages in reward units: scale it with the
        rewards (or normalise them with VecNormalize)
    :param tilting_weight: Multiply step t's advantage by the tilting weight ``exp(beta sum_{k<t} delta_k)`` (the sum
        over its episode's earlier steps, carried across rollouts), the factor that the exact gradient of ``V(s_0)``
        has and PPO's form drops (as PPO drops ``gamma^t``). Off by default: its effect is measured in the docs
    :param minibatch_rescaling: Rescale each minibatch as PPO does: standardise its advantages (with
        ``normalize_advantage``), and clip the actor's and the critic's gradients together with ``max_grad_norm``.
        Off (default): the rollout's advantages are standardised together, and the actor's gradient is clipped alone
    :param cvar_alpha: Tail fraction of ``rollout/ep_rew_cvar``, the mean of the worst ``cvar_alpha`` of the
        returns in the statistics window, in (0, 1]
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = None,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        *,
        beta: float = -0.01,
        tilting_weight: bool = False,
        minibatch_rescaling: bool = False,
        cvar_alpha: float = 0.1,
    ):
        gamma = self._check_risk_parameters(beta, cvar_alpha, gamma)
        self.tilting_weight = check_bool("tilting_weight", tilting_weight)
        self.minibatch_rescaling = check_bool("minibatch_rescaling", minibatch_rescaling)
        self._td_sums: np.ndarray | None = None  # per env: the sum of TD errors of its running episode so far
        gae_lambda = check_real("gae_lambda", gae_lambda, 0.0, 1.0)
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            clip_range=clip_range,
            clip_range_vf=clip_range_vf,
            normalize_advantage=normalize_advantage,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=rollout_buffer_class,
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            target_kl=target_kl,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=_init_setup_model,
        )

    def _setup_model(self) -> None:
        """
        PPO's, with the Gaussian policy's initial spread taken from the action range where ``policy_kwargs`` give no
        ``log_std_init`` (:func:`~sb3_rsreinforce.common.policy_defaults.with_initial_spread`); the saved
        ``policy_kwargs`` stay the user's.
        """
        users = self.policy_kwargs
        self.policy_kwargs = with_initial_spread(users, self.action_space, self.use_sde)
        try:
            super()._setup_model()
        finally:
            self.policy_kwargs = users

    def collect_rollouts(
        self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer, n_rollout_steps: int
    ) -> bool:
        """
        Collect a rollout as PPO does (with GAE), then make its advantages risk-sensitive,
        ``A <- (exp(beta A) - 1) / beta`` (times the tilting weights if asked), and with ``normalize_advantage``
        standardise them over the whole rollout (unless ``minibatch_rescaling``); the critic's targets stay GAE's.
        Callbacks' ``on_rollout_end`` sees GAE's advantages, before the change.

        :raises ExponentialWeightError: if ``exp(beta A)`` overflows float32 (a smaller ``|beta|``, or normalised
            rewards, fixes it)
        """
        collected = super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if collected and self.beta != 0:
            self.logger.record("train/beta_advantage_max", float(np.max(self.beta * rollout_buffer.advantages)))
            advantages = risk_sensitive_advantage(rollout_buffer.advantages, self.beta)
            if self.tilting_weight:
                advantages *= self._tilting_weights(rollout_buffer)
            if self.normalize_advantage and not self.minibatch_rescaling:  # a rare large advantage keeps its step
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            rollout_buffer.advantages = advantages.astype(np.float32)
        return collected

    def _tilting_weights(self, rollout_buffer: RolloutBuffer) -> np.ndarray:
        """
        The tilting weight of every step of the rollout, from the TD errors that GAE's advantages hold:
        ``A_t = delta_t + gamma lambda (1 - start_{t+1}) A_{t+1}``, and ``A = delta`` at the rollout's last step.
        """
        gae = rollout_buffer.advantages.astype(np.float64)
        deltas = gae.copy()
        deltas[:-1] -= self.gamma * self.gae_lambda * (1.0 - rollout_buffer.episode_starts[1:]) * gae[1:]
        if self._td_sums is None or self._td_sums.shape != (self.n_envs,):
            self._td_sums = np.zeros(self.n_envs)
        sums, self._td_sums = td_sums_before(deltas, rollout_buffer.episode_starts, self._td_sums)
        return tilting_weights(sums, self.beta)

    def train(self) -> None:
        """
        Update policy and critic on the rollout buffer: PPO's update (``PPO.train`` itself at ``beta == 0``), with
        the LinEx loss of :func:`critic_loss` in place of the MSE.
        """
        if self.beta == 0:
            super().train()
            return
        clipped = list(self.policy.parameters()) if self.minibatch_rescaling else actor_parameters(self.policy)
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        entropy_losses: list[float] = []
        pg_losses: list[float] = []
        value_losses: list[float] = []
        clip_fractions: list[float] = []
        approx_kl_divs: list[np.ndarray] = []
        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = rollout_data.actions.long().flatten()
                values, log_prob, entropy = self.policy.evaluate_actions(rollout_data.observations, actions)
                values = values.flatten()
                advantages = rollout_data.advantages  # standardised over the rollout already, unless minibatch_rescaling
                if self.minibatch_rescaling and self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                # The clipped surrogate, on the risk-sensitive advantages
                ratio = th.exp(log_prob - rollout_data.old_log_prob)
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                pg_losses.append(policy_loss.item())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                values_pred = values
                if clip_range_vf is not None:
                    values_pred = rollout_data.old_values + th.clamp(
                        values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                    )
                # The critic: LinEx toward GAE's target, where PPO has the MSE
                value_loss = critic_loss(rollout_data.returns - values_pred, self.beta)
                value_losses.append(value_loss.item())
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                entropy_losses.append(entropy_loss.item())
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                with th.no_grad():
                    log_ratio = log_prob - rollout_data.old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(clipped, self.max_grad_norm)  # by default the actor's gradient alone
                self.policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the rollout and update sizes, gamma, GAE's lambda and the two options"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "n_steps": self.n_steps,
            "batch_size": self.batch_size,
            "n_epochs": self.n_epochs,
            "gamma": self.gamma,
            "gae_lambda": self.gae_lambda,
            "tilting_weight": self.tilting_weight,
            "minibatch_rescaling": self.minibatch_rescaling,
        }

    def learn(
        self: SelfRSPPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "RSPPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSPPO:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

import warnings
from dataclasses import fields, replace
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_rsreinforce.rsreinforce.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.common.base import CheckedInputs, warn_about_reward_normalization
from sb3_rsreinforce.common.buffers import EpisodeRolloutBuffer
from sb3_rsreinforce.common.checks import (
    check_bool,
    check_learning_rate,
    check_policy_observations,
    check_positive_int,
    check_positive_real,
    check_real,
    check_tail_fraction,
    check_tensorboard_log,
)
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.common.options import WeightOptions
from sb3_rsreinforce.common.torch_utils import LARGEST_GRADIENT_NORM, gradient_norm, sample_actions
from sb3_rsreinforce.common.risk import kish_ess
from sb3_rsreinforce.common.risk_logging import RiskLogging

SelfRSReinforce = TypeVar("SelfRSReinforce", bound="RSReinforce")


def default_optimizer_kwargs(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """
    The policy's keyword arguments with RSReinforce's default optimizer: Adam with ``amsgrad=True`` (and SB3's
    ``eps=1e-5``), unless ``policy_kwargs`` chooses another optimizer. Applied when the policy is built, so that the
    saved ``policy_kwargs`` are the user's own (``load(..., policy_kwargs=...)`` compares them).

    Without a baseline and with beta < 0 every weight has the same sign, so a batch in which a nearly
    deterministic policy repeats its favourite action pushes that action down by a tiny, consistent gradient,
    while the correction comes from rare large gradients (when another action is sampled). Plain Adam's
    second-moment estimate forgets those rare gradients within ~1/(1 - beta2) updates and then turns the tiny
    consistent push into full-size steps: the policy leaves the optimum it had learned. AMSGrad keeps the
    running maximum of the second moment (Reddi et al., "On the Convergence of Adam and Beyond", ICLR 2018,
    whose counterexample is this rare-large/frequent-small pattern), which removes that drift.
    Pass ``policy_kwargs=dict(optimizer_kwargs=dict(amsgrad=False))`` for the paper's plain Adam.

    :param policy_kwargs: the user's policy keyword arguments
    """
    if policy_kwargs.get("optimizer_class", th.optim.Adam) is not th.optim.Adam:
        return policy_kwargs
    optimizer_kwargs = {"eps": 1e-5, "amsgrad": True, **(policy_kwargs.get("optimizer_kwargs") or {})}
    return {**policy_kwargs, "optimizer_kwargs": optimizer_kwargs}


class RSReinforce(CheckedInputs, RiskLogging, OnPolicyAlgorithm):
    """
    Risk-sensitive REINFORCE: a Monte Carlo policy gradient for the exponential criterion
    ``J_beta = E[beta * exp(beta * R(tau))]``.

    Paper: Noorani & Baras, "Risk-sensitive REINFORCE: A Monte Carlo Policy Gradient Algorithm for Exponential
    Performance Criteria", IEEE CDC 2021, https://arxiv.org/abs/2107.09598

    Each update uses ``n_episodes`` complete episodes collected under the current policy. Every step ``t`` is
    weighted by ``w_t = beta * exp(beta * R_t)``, ``R_t`` the discounted reward-to-go of its episode (Theorem 1,
    Eq. 11); by default the constant ``beta`` is subtracted (centred weights, an unbiased baseline), and the loss is
    ``-mean_t((w_t - beta) * log pi(a_t | s_t))`` over all steps of the batch. ``baseline=None`` is the paper's update.
    ``beta < 0`` is risk-averse, ``beta > 0`` risk-seeking, ``beta == 0`` risk-neutral REINFORCE (``w_t = R_t``).
    In general the loss is ``-sum_t c_t * d_t * (w_t - b(s_t)) * log pi(a_t | s_t)``, with the estimator, the
    baseline ``b``, the discount ``d_t`` and the normalisation ``c_t`` chosen by the parameters below.

    Which episodes form a batch: at the start of a rollout every env begins a fresh episode (envs caught inside
    an episode begun under the previous policy are reset). An episode joins the batch when it *starts*, as long as
    fewer than ``n_episodes`` have joined, and is then recorded to its end; the rollout ends when all joined
    episodes have ended. Because an episode's membership is settled before anything about its length is known,
    the batch is not biased toward short episodes (as "the first ``n_episodes`` to finish" would be). Steps of
    envs outside the batch are taken, counted in ``num_timesteps`` and shown to callbacks, but not learned from.
    A time-limit truncation ends an episode like a termination: nothing is bootstrapped.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy). Its value head is trained only
        with ``baseline="value"``.
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: The learning rate, it can be a function of the current progress remaining (from 1 to 0);
        the progress is clipped at 0, since whole episodes overshoot ``total_timesteps``
    :param n_episodes: Number of complete episodes per gradient update, counted over all envs
    :param gamma: Discount factor, in [0, 1]
    :param ent_coef: Entropy coefficient for the loss calculation
    :param vf_coef: Value function coefficient for the loss calculation (with ``baseline="value"``)
    :param max_grad_norm: The maximum value for the gradient clipping; None (default) does not clip
    :param use_sde: Whether to use generalized State Dependent Exploration (gSDE)
        instead of action noise exploration (default: False)
    :param sde_sample_freq: Sample a new noise matrix every n steps when using gSDE
        Default: -1 (only sample at the beginning of the rollout)
    :param rollout_buffer_class: Rollout buffer class to use (a subclass of ``EpisodeRolloutBuffer``);
        if ``None``, ``EpisodeRolloutBuffer``.
    :param rollout_buffer_kwargs: Keyword arguments to pass to the rollout buffer on creation.
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation. Unless they choose another
        optimizer, the policy uses Adam with ``amsgrad=True`` and ``eps=1e-5`` (see :func:`default_optimizer_kwargs`)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages (such as device or wrappers used), 2 for
        debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: Risk parameter, any finite real: < 0 risk-averse, > 0 risk-seeking, 0 risk-neutral. Keyword-only, as
        are the options after it, as in every member: the parameters before it are SB3's, in ``OnPolicyAlgorithm``'s
        order (``n_episodes``, the rollout's size, in the place of ``n_steps``), so ``RSReinforce("MlpPolicy", env,
        3e-4)`` means ``learning_rate=3e-4``, as for A2C and PPO
    :param estimator: ``"reward_to_go"`` (default, the paper's Eq. 11: ``w_t = beta * exp(beta * R_t)``) or
        ``"episode"`` (Eq. 15: every step weighted by ``beta * exp(beta * R(tau))``, ``R(tau)`` the discounted return
        from t = 0; the unbiased gradient of ``J_beta``)
    :param baseline: ``"beta"`` (default: the constant ``beta``, so the weights are centred,
        ``w_t - beta = beta * expm1(beta * R_t)``; unbiased, and ``(w_t - beta) / beta^2 -> R_t`` as ``beta -> 0``),
        ``None`` (no baseline: the paper's raw weights), ``"value"`` (a state-value baseline: SB3's value head,
        fitted by MSE to the weights ``w_t`` and subtracted from them; a separate network through ``net_arch``) or a
        float (a constant subtracted from every ``w_t``: ``beta=0.0, baseline=100.0`` is REINFORCE with the
        constant baseline ``-1/beta`` of ``beta = -0.01``). With ``rescale_weights`` all of them are taken in the
        rescaled weights' units. See "Defaults, and why" in the docs for the evidence behind the default.
    :param gamma_t_weighting: Multiply step t's term by ``gamma^t`` (Algorithm 1, line 8); off by default
    :param loss_normalization: ``"step"`` (default: the mean over all steps of the batch) or ``"episode"`` (the mean
        over each episode's steps, averaged over the episodes, as in the authors' code)
    :param rescale_weights: Divide each batch's weights, less the constant baseline, by their largest magnitude (one
        positive factor per batch: the gradient's direction is unchanged and no finite beta or return overflows)
    :param cvar_alpha: Tail fraction of ``rollout/ep_rew_cvar``, the mean of the worst ``cvar_alpha`` of the
        returns in the statistics window, in (0, 1]
    :param episode_step_cap: An episode of the batch still running after this many steps raises a RuntimeError
        (learning needs complete episodes: wrap endless environments in a TimeLimit)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    rollout_buffer: EpisodeRolloutBuffer  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 0.01,
        n_episodes: int = 10,
        gamma: float = 0.99,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float | None = None,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        rollout_buffer_class: type[EpisodeRolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
        *,
        beta: float = -0.01,
        estimator: str = "reward_to_go",
        baseline: str | float | None = "beta",
        gamma_t_weighting: bool = False,
        loss_normalization: str = "step",
        rescale_weights: bool = False,
        cvar_alpha: float = 0.1,
        episode_step_cap: int = 100_000,
    ):
        # Validate before the base class builds the environment, so that bad input fails fast and clearly.
        beta = check_real("beta", beta)
        n_episodes = check_positive_int("n_episodes", n_episodes)
        weight_options = WeightOptions(estimator, baseline, gamma_t_weighting, loss_normalization, rescale_weights)
        episode_step_cap = check_positive_int("episode_step_cap", episode_step_cap)
        cvar_alpha = check_tail_fraction("cvar_alpha", cvar_alpha)
        learning_rate = check_learning_rate(learning_rate)
        gamma = check_real("gamma", gamma, 0.0, 1.0)
        ent_coef = check_real("ent_coef", ent_coef)
        vf_coef = check_real("vf_coef", vf_coef, 0.0)
        use_sde = check_bool("use_sde", use_sde)
        stats_window_size = check_positive_int("stats_window_size", stats_window_size)
        if max_grad_norm is not None:
            max_grad_norm = check_positive_real("max_grad_norm", max_grad_norm)
        if rollout_buffer_class is not None and not (
            isinstance(rollout_buffer_class, type) and issubclass(rollout_buffer_class, EpisodeRolloutBuffer)
        ):
            raise TypeError(f"rollout_buffer_class must be a subclass of EpisodeRolloutBuffer, got {rollout_buffer_class!r}")
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=1,  # unused: a rollout is n_episodes complete episodes, however many steps they take
            gamma=gamma,
            gae_lambda=1.0,  # unused: Monte Carlo returns
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,  # type: ignore[arg-type]
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            rollout_buffer_class=rollout_buffer_class,  # type: ignore[arg-type]
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            device=device,
            seed=seed,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Box, spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary),
        )
        self.beta = beta
        self.n_episodes = n_episodes
        self.weight_options = weight_options
        self.episode_step_cap = episode_step_cap
        self.cvar_alpha = cvar_alpha

        if _init_setup_model:
            self._setup_model()

    # The weight options, read one by one (they are set together, at construction, as one frozen WeightOptions).
    @property
    def estimator(self) -> str:
        return self.weight_options.estimator

    @property
    def baseline(self) -> str | float | None:
        return self.weight_options.baseline

    @property
    def gamma_t_weighting(self) -> bool:
        return self.weight_options.gamma_t_weighting

    @property
    def loss_normalization(self) -> str:
        return self.weight_options.loss_normalization

    @property
    def rescale_weights(self) -> bool:
        return self.weight_options.rescale_weights

    def _warn_about_env(self, env: VecEnv) -> None:
        if self.n_episodes % env.num_envs != 0:
            warnings.warn(
                f"n_episodes={self.n_episodes} is not a multiple of n_envs={env.num_envs}: some envs will idle at the "
                "end of each rollout (their steps are taken but not learned from).",
                UserWarning,
                stacklevel=4,
            )
        warn_about_reward_normalization(self)

    def _setup_model(self) -> None:
        check_tensorboard_log(self.tensorboard_log)
        # load() sets attributes by name: weight options given to load(...) as keyword arguments, or stored one by
        # one by older files, land in __dict__ (behind the read-only properties). Fold them into weight_options.
        given = {field.name: self.__dict__.pop(field.name) for field in fields(WeightOptions) if field.name in self.__dict__}
        if given:
            self.weight_options = replace(self.weight_options, **given)
        if self.env is not None:  # here, not in __init__: load() sets the saved n_episodes before it calls this
            self._warn_about_env(self.env)
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)

        check_policy_observations(self.policy_class, self.observation_space, self.policy_kwargs)
        buffer_class: type[EpisodeRolloutBuffer] = self.rollout_buffer_class or EpisodeRolloutBuffer  # type: ignore[assignment]
        self.rollout_buffer_class = buffer_class  # type: ignore[assignment]
        self.rollout_buffer = buffer_class(
            self.observation_space,
            self.action_space,
            n_envs=self.n_envs,
            device=self.device,
            **self.rollout_buffer_kwargs,
        )
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            use_sde=self.use_sde,
            **default_optimizer_kwargs(self.policy_kwargs),
        )
        self.policy = self.policy.to(self.device)
        self._maybe_recommend_cpu()

    def _update_current_progress_remaining(self, num_timesteps: int, total_timesteps: int) -> None:
        # Whole episodes overshoot total_timesteps: clip so that schedules never see a negative progress.
        super()._update_current_progress_remaining(num_timesteps, total_timesteps)
        self._current_progress_remaining = max(0.0, self._current_progress_remaining)

    def collect_rollouts(  # type: ignore[override]
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: EpisodeRolloutBuffer,
        n_rollout_steps: int = 0,
    ) -> bool:
        """
        Collect ``n_episodes`` complete episodes with the current policy into ``rollout_buffer``
        (see the class docstring for which episodes form the batch), and compute their weights.

        :param env: The training environment
        :param callback: Callback that will be called at each step
            (and at the beginning and end of the rollout)
        :param rollout_buffer: Buffer to fill with the episodes
        :param n_rollout_steps: Unused (kept for the base class's signature): a rollout is ``n_episodes`` episodes
        :return: True if the batch was completed, False if a callback stopped the rollout
        """
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_envs = env.num_envs
        # On-policy batches: an episode in progress began under an older policy, so every env starts afresh.
        if not np.all(self._last_episode_starts):
            self._last_obs = env.reset()  # type: ignore[assignment]
            self._last_episode_starts = np.ones(n_envs, dtype=bool)

        rollout_buffer.reset()
        # An episode joins the batch when it starts, while fewer than n_episodes have joined: the first n_envs now.
        recording = np.arange(n_envs) < self.n_episodes
        n_joined = int(recording.sum())
        episode_steps = np.zeros(n_envs, dtype=np.int64)
        if self.use_sde:
            self.policy.reset_noise(n_envs)

        callback.on_rollout_start()

        n_steps = 0  # vec-env steps of this rollout
        while recording.any():
            if self.use_sde and self.sde_sample_freq > 0 and n_steps % self.sde_sample_freq == 0:
                self.policy.reset_noise(n_envs)

            # Sample a_t ~ pi(. | s_t) for every env.
            with th.inference_mode():
                action_tensor = sample_actions(self.policy, obs_as_tensor(self._last_obs, self.device))  # type: ignore[arg-type]
            actions = action_tensor.cpu().numpy().reshape((-1, *self.action_space.shape))  # type: ignore[misc]

            clipped_actions = actions
            if isinstance(self.action_space, spaces.Box):
                if self.policy.squash_output:
                    clipped_actions = self.policy.unscale_action(clipped_actions)
                else:
                    clipped_actions = np.clip(actions, self.action_space.low, self.action_space.high)

            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += n_envs

            callback.update_locals(locals())
            if not callback.on_step():
                return False

            self._update_info_buffer(infos, dones)
            n_steps += 1

            # Store the step of every env; only the steps of episodes in the batch are learned from.
            rollout_buffer.add(self._last_obs, actions, rewards, dones, recording)  # type: ignore[arg-type]
            episode_steps += recording
            for idx in np.flatnonzero(dones):  # env idx starts a new episode: does it join the batch?
                episode_steps[idx] = 0
                recording[idx] = n_joined < self.n_episodes
                n_joined += int(recording[idx])
            if episode_steps.max() >= self.episode_step_cap:
                longest = int(np.argmax(episode_steps))
                raise RuntimeError(
                    f"An episode in env {longest} has run {self.episode_step_cap} steps without ending "
                    f"(episode_step_cap={self.episode_step_cap}). RSReinforce learns from complete episodes only: "
                    "wrap the environment in gymnasium.wrappers.TimeLimit, or raise episode_step_cap."
                )

            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones

        # Eq. 11 (estimator="reward_to_go"): w_t = beta * exp(beta * R_t), R_t the discounted reward-to-go;
        # Eq. 15 (estimator="episode"): w_t = beta * exp(beta * R(tau)). In log space, float64 (common/weights.py).
        rollout_buffer.compute_returns_and_weights(self.gamma, self.beta, self.weight_options)

        callback.update_locals(locals())
        callback.on_rollout_end()

        return True

    def _remedy(self) -> str:
        """What to change when the weights' loss or gradient leaves float32: the rescaling, unless it is on already."""
        if self.weight_options.rescale_weights:
            return "Use a smaller |beta|, scale the rewards, or lower the learning rate."
        return (
            "Pass rescale_weights=True, which divides each batch's weights by their largest magnitude, "
            "or use a smaller |beta|."
        )

    def train(self) -> None:
        """
        One gradient step on the batch of complete episodes in the rollout buffer:
        ``loss = -sum_t c_t * d_t * (w_t - b(s_t)) * log pi(a_t | s_t) + ent_coef * entropy_loss
        [+ vf_coef * sum_t c_t * (V(s_t) - w_t)^2]``; with the defaults, ``-mean_t(w_t * log pi(a_t | s_t))``.
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        batch = self.rollout_buffer.get()
        if (
            self.weight_options.rescale_weights
            and self.weight_options.constant_baseline(self.beta) != 0
            and np.ptp(batch.weights) == 0 < np.ptp(batch.returns)
        ):
            warnings.warn(
                f"every weight of the batch is the same after the constant baseline (beta={self.beta}, "
                f"max |beta * R| = {np.max(np.abs(self.beta * batch.returns)):.3g}): at this |beta * R| the baseline "
                "swamps the differences between the episodes' exp(beta * R), and the update learns nothing from them. "
                "baseline=None keeps them (rescaled, they lie in (0, 1]).",
                stacklevel=2,
            )

        def as_tensor(values: np.ndarray) -> th.Tensor:
            return th.as_tensor(values, dtype=th.float32, device=self.device)

        weights, coefficients = as_tensor(batch.weights), as_tensor(batch.loss_coefficients)
        if self.weight_options.value_baseline:
            values, log_prob, entropy = self.policy.evaluate_actions(batch.observations, batch.actions)
            values = values.flatten()
            # The value head regresses the weights; c_t-weighted MSE.
            value_loss = (coefficients * (values - weights) ** 2).sum()
            # b(s_t) = V(s_t), from the parameters before this step, which did not see this batch: unbiased.
            weights = weights - values.detach()
        else:
            distribution = self.policy.get_distribution(batch.observations)
            log_prob, entropy = distribution.log_prob(batch.actions), distribution.entropy()

        # Theorem 1: the gradient of J_beta is E[sum_t w_t * grad log pi(a_t | s_t)]; c_t normalises, d_t discounts.
        policy_loss = -(as_tensor(batch.loss_coefficients * batch.gamma_t_factors) * weights * log_prob).sum()
        # Entropy loss favours exploration; approximate it by -log_prob when there is no analytical form
        entropy_loss = (coefficients * (log_prob if entropy is None else -entropy)).sum()
        loss = policy_loss + self.ent_coef * entropy_loss
        if self.weight_options.value_baseline:
            loss = loss + self.vf_coef * value_loss

        if not th.isfinite(loss):  # e.g. a value head regressing weights near float32's range: their square overflows
            terms = f"policy loss {policy_loss.item():.6g}"
            if self.weight_options.value_baseline:
                terms += f", value loss {value_loss.item():.6g}"
            raise ExponentialWeightError(
                f"the loss is not finite (beta={self.beta}, max |w_t| = {np.max(np.abs(batch.weights)):.6g}, {terms}). "
                f"{self._remedy()}"
            )
        self.policy.optimizer.zero_grad()
        loss.backward()
        grad_norm = gradient_norm(self.policy.parameters())
        if not grad_norm <= LARGEST_GRADIENT_NORM:
            raise ExponentialWeightError(
                f"the gradient's norm is {grad_norm:.6g} (beta={self.beta}, max |w_t| = {np.max(np.abs(batch.weights)):.6g}): "
                "its square overflows float32, which would leave Adam's second moment infinite (no learning) or the "
                f"parameters NaN. {self._remedy()}"
            )
        if self.max_grad_norm is not None:
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        self.policy.optimizer.step()

        self._n_updates += 1
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/policy_loss", policy_loss.item())
        self.logger.record("train/entropy_loss", entropy_loss.item())
        if self.weight_options.value_baseline:
            self.logger.record("train/value_loss", value_loss.item())
        self.logger.record("train/grad_norm", grad_norm)
        self.logger.record("train/n_episodes", len(batch.episode_lengths))
        self.logger.record("train/beta", self.beta)
        self.logger.record("train/weight_mean", float(np.mean(batch.weights)))
        self.logger.record("train/weight_std", float(np.std(batch.weights)))
        # How many episodes really drive the update: Kish ESS of exp(beta * R(tau)) over the batch's episodes.
        self.logger.record("train/weight_ess", kish_ess(self.beta * batch.episode_returns))
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())

    def risk_hparams(self) -> dict[str, Any]:
        """:return: beta, the learning rate, the batch, gamma and the weight options"""
        return {
            "beta": self.beta,
            "learning_rate": float(self.lr_schedule(1.0)),
            "n_episodes": self.n_episodes,
            "gamma": self.gamma,
            **self.weight_options.hparams(),
        }

    def learn(
        self: SelfRSReinforce,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "RSReinforce",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSReinforce:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

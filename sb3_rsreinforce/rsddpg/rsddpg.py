"""RSDDPG: DDPG for the entropic criterion, as SB3's DDPG is TD3 without its tricks."""

from typing import Any, ClassVar, TypeVar

import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.td3.policies import TD3Policy

from sb3_rsreinforce.common.options import CriticOptions
from sb3_rsreinforce.rsddpg.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_rsreinforce.rstd3.rstd3 import RSTD3

SelfRSDDPG = TypeVar("SelfRSDDPG", bound="RSDDPG")


class RSDDPG(RSTD3):
    """
    Risk-sensitive Deep Deterministic Policy Gradient: RSTD3 without TD3's tricks, as SB3's DDPG is TD3 without them
    (one critic, the actor and the targets updated at every critic update, no target smoothing noise).

    The critic is fitted by the LinEx loss ``2 (exp(beta u) - 1 - beta u) / beta^2`` (``u = y - Q(s, a)``,
    ``y = r + gamma Q_target(s', mu_target(s'))``), whose minimiser in expectation is the certainty equivalent of the
    target: the fixed point is the deterministic policy's entropic Bellman equation, and the actor, which maximises
    ``Q(s, mu(s))``, climbs the entropic value itself. Without the smoothing noise, the certainty equivalent is over
    the next state alone. ``beta == 0`` is DDPG exactly (TD3's ``train``, which DDPG runs).

    Every parameter but ``beta``, ``critic_options`` and ``cvar_alpha`` is DDPG's, in DDPG's order, so a
    positional call means what it means for DDPG. Those three are keyword-only.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate for adam optimizer, the same for all networks (Q-Value, Actor),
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
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (``n_critics`` is 1 unless
        given, as in DDPG)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    :param beta: The risk parameter (keyword-only, as are ``critic_options`` and ``cvar_alpha``): ``beta < 0`` is
        risk-averse, ``beta > 0`` risk-seeking, ``beta == 0`` is DDPG. It multiplies TD errors in reward units: scale it
        with the rewards
    :param critic_options: RSTD3's: ``max_exponent`` and ``proximal_weight`` of a
        :class:`~sb3_rsreinforce.common.options.CriticOptions` (or a dict of them). None (the default): the exact LinEx loss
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
        policy: str | type[TD3Policy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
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
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            # DDPG's settings of TD3's tricks, as SB3's DDPG passes them (the noise's scale must be > 0; clipped to 0)
            policy_delay=1,
            target_noise_clip=0.0,
            target_policy_noise=0.1,
            _init_setup_model=False,
            beta=beta,
            critic_options=critic_options,
            cvar_alpha=cvar_alpha,
        )
        self.policy_kwargs.setdefault("n_critics", 1)  # one critic, as DDPG
        if _init_setup_model:
            self._setup_model()

    def learn(
        self: SelfRSDDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RSDDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRSDDPG:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

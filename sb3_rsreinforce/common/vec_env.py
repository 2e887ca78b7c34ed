"""
gymnasium's vector envs as SB3 ``VecEnv``\\ s: :class:`GymnasiumVecEnv` over any ``gymnasium.vector.VectorEnv`` (sync,
async, or a native vector entry point such as CartPole's), and :func:`make_gymnasium_vec_env`, in the spirit of SB3's
``make_vec_env``.

SB3's semantics, exactly: after a done the returned observation is the new episode's first one, and
``infos[i]["terminal_observation"]`` holds the last; ``infos[i]["TimeLimit.truncated"]`` marks a truncation; the info
of a done env is its last step's (where a per-env ``Monitor`` puts ``"episode"``), and the reset's info goes to
``reset_infos``. gymnasium's ``SAME_STEP`` autoreset gives that directly. Under ``NEXT_STEP`` (gymnasium's default) the
step after a done is a reset step; it is never shown to SB3: the done envs are reset at once, with gymnasium's own
partial reset (``options["reset_mask"]``, sync and async vector envs) or, for CartPole's native vector env, which
has none, its own reset on those envs' columns, drawn from its generator as its next step would draw them.
"""

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers.vector import DictInfoToList
from stable_baselines3.common.env_util import is_wrapped
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn
from sb3_rsreinforce.common.checks import check_positive_int


def _cartpole_partial_reset(env: Any, mask: np.ndarray) -> np.ndarray:
    """CartPole's native ``NEXT_STEP`` reset of the envs in ``mask``, at once: the draws its next step would make."""
    env.state[:, mask] = env.np_random.uniform(low=env.low, high=env.high, size=(4, int(mask.sum())))
    env.steps[mask] = 0
    env.prev_done[mask] = False
    return env.state.T.astype(np.float32)


def _native_partial_resets() -> dict[type, Callable[[Any, np.ndarray], np.ndarray]]:
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    return {CartPoleVectorEnv: _cartpole_partial_reset}


def _describe(space: spaces.Space) -> str:
    """A space in a few words, on one line."""
    return f"{type(space).__name__}, shape {space.shape}, dtype {space.dtype}"


class GymnasiumVecEnv(VecEnv):
    """
    An SB3 ``VecEnv`` over a ``gymnasium.vector.VectorEnv``, with SB3's auto-reset semantics in both of gymnasium's
    autoreset modes (see the module's docstring).

        envs = GymnasiumVecEnv(gym.make_vec("CartPole-v1", num_envs=8, vectorization_mode="vector_entry_point"))
        PPO("MlpPolicy", VecMonitor(envs)).learn(10_000)

    ``seed(s)`` seeds sub-env ``i`` with ``s + i`` at the next reset, as DummyVecEnv does (a native vector env has one
    generator for the batch: it is seeded with ``s``). ``get_attr``, ``set_attr``, ``env_method`` and
    ``env_is_wrapped`` reach the sub-envs of a sync vector env; an async one answers for all of its envs at once (and
    says so for a subset; ``env_is_wrapped`` asks a copy of each sub-env made here from its ``env_fns``). A native one
    is one batched env: ``get_attr`` gives its attribute for each env, ``env_is_wrapped`` is False for each, and
    ``set_attr`` and ``env_method`` say that there are no sub-envs.

    :param vector_env: the vector env, with ``NEXT_STEP`` or ``SAME_STEP`` autoreset
    :raises TypeError: if ``vector_env`` is not a ``gymnasium.vector.VectorEnv``
    :raises ValueError: for ``DISABLED`` autoreset, batched spaces that are not the single spaces batched, or a
        ``NEXT_STEP`` env that cannot reset some of its envs (vector wrappers around it, or a native env without a
        partial reset)
    """

    def __init__(self, vector_env: VectorEnv) -> None:
        if not isinstance(vector_env, VectorEnv):
            raise TypeError(
                f"GymnasiumVecEnv takes a gymnasium.vector.VectorEnv (gymnasium.make_vec(...)), got "
                f"{type(vector_env).__name__}; wrap single envs in SB3's DummyVecEnv"
            )
        mode = AutoresetMode(vector_env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP))
        if mode == AutoresetMode.DISABLED:
            raise ValueError(
                "GymnasiumVecEnv needs autoreset: autoreset_mode DISABLED is not supported (use NEXT_STEP or SAME_STEP)"
            )
        n_envs = vector_env.num_envs
        for name in ("observation", "action"):
            single, batched = getattr(vector_env, f"single_{name}_space"), getattr(vector_env, f"{name}_space")
            if batch_space(single, n_envs) != batched:
                raise ValueError(
                    f"GymnasiumVecEnv: the vector env's {name}_space ({_describe(batched)}) is not its single_{name}_space "
                    f"({_describe(single)}) batched {n_envs} times"
                )
        base = vector_env.unwrapped
        self.partial_reset: Callable[[np.ndarray], Any] | None = None
        self.list_env = DictInfoToList(vector_env)  # gymnasium's own conversion of infos to one dict per env
        if mode == AutoresetMode.NEXT_STEP:
            if isinstance(vector_env, VectorWrapper):
                raise ValueError(
                    "GymnasiumVecEnv: a NEXT_STEP vector env cannot be reset in part through vector wrappers "
                    f"({type(vector_env).__name__}); wrap the sub-envs (make_vec(wrappers=...)), use SB3's VecEnv "
                    "wrappers on top, or autoreset_mode SAME_STEP"
                )
            native = _native_partial_resets().get(type(base))
            if native is not None:
                self.partial_reset = lambda mask: (native(base, mask), {})
            elif isinstance(base, SyncVectorEnv | AsyncVectorEnv):
                self.partial_reset = lambda mask: self.list_env.reset(options={"reset_mask": mask})
            else:
                raise ValueError(
                    f"GymnasiumVecEnv: {type(base).__name__} resets in NEXT_STEP mode and cannot reset some of its envs; "
                    "make it with autoreset_mode SAME_STEP if it has one"
                )
        self.vector_env = vector_env
        self.autoreset_mode = mode
        self._actions: np.ndarray | None = None
        super().__init__(n_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self.render_mode = vector_env.render_mode

    @property
    def sub_envs(self) -> list[gym.Env] | None:
        """The sub-envs of a sync vector env (None for async and native ones)."""
        base = self.vector_env.unwrapped
        return list(base.envs) if isinstance(base, SyncVectorEnv) else None

    def reset(self) -> VecEnvObs:
        seeds: list[int | None] | int | None = None if all(seed is None for seed in self._seeds) else self._seeds
        if seeds is not None and not isinstance(self.vector_env.unwrapped, SyncVectorEnv | AsyncVectorEnv):
            seeds = self._seeds[0]  # one generator for the batch
        distinct = {repr(options) for options in self._options}
        if len(distinct) > 1:
            raise ValueError(f"GymnasiumVecEnv: a vector env takes one options dict for all its envs, got {self._options}")
        options = dict(self._options[0]) if self._options[0] else None
        observations, self.reset_infos = self.list_env.reset(seed=seeds, options=options)  # type: ignore[arg-type]
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminated, truncated, infos = self.list_env.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        if not dones.any():
            return observations, np.asarray(rewards, dtype=np.float32), dones, infos
        terminal = np.flatnonzero(dones)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            for i in terminal:  # the last step's info and observation; the reset's info
                info = infos[i]
                self.reset_infos[i] = {k: v for k, v in info.items() if k not in ("final_obs", "final_info")}
                infos[i] = {**info.get("final_info", {}), "terminal_observation": info["final_obs"]}
        else:
            for i in terminal:
                infos[i] = {**infos[i], "terminal_observation": self._observation(observations, int(i))}
            assert self.partial_reset is not None
            observations, reset_infos = self.partial_reset(dones)
            for i in terminal:
                self.reset_infos[i] = reset_infos[i] if isinstance(reset_infos, list) else {}
        for i in terminal:
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return observations, np.asarray(rewards, dtype=np.float32), dones, infos

    def _observation(self, observations: Any, index: int) -> Any:
        """Env ``index``'s observation, copied out of the batch (a dict of arrays for a Dict space)."""
        if isinstance(self.observation_space, spaces.Dict):
            return {key: np.array(value[index]) for key, value in observations.items()}
        return np.array(observations[index])

    def close(self) -> None:
        self.vector_env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames: Any = self.vector_env.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def _all_at_once(self, method: str, indices: VecEnvIndices) -> None:
        """:raises ValueError: if ``indices`` is not every env (an async vector env answers for all at once)"""
        if self._indices(indices) != list(range(self.num_envs)):
            raise ValueError(f"GymnasiumVecEnv.{method}: an async vector env answers for all its envs at once, not some")

    def _no_sub_envs(self, method: str) -> NotImplementedError:
        name = type(self.vector_env.unwrapped).__name__
        return NotImplementedError(f"GymnasiumVecEnv.{method}: {name} is one batched env, with no sub-envs to reach")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if (envs := self.sub_envs) is not None:
            return [envs[i].get_wrapper_attr(attr_name) for i in self._indices(indices)]
        if isinstance(self.vector_env.unwrapped, AsyncVectorEnv):
            self._all_at_once("get_attr", indices)
            return list(self.vector_env.unwrapped.get_attr(attr_name))
        return [getattr(self.vector_env, attr_name)] * len(self._indices(indices))  # the one batched env's, for each

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if (envs := self.sub_envs) is not None:
            for i in self._indices(indices):
                setattr(envs[i], attr_name, value)
            return
        if isinstance(self.vector_env.unwrapped, AsyncVectorEnv):
            self._all_at_once("set_attr", indices)
            self.vector_env.unwrapped.set_attr(attr_name, [value] * self.num_envs)
            return
        raise self._no_sub_envs("set_attr")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        if (envs := self.sub_envs) is not None:
            return [envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs) for i in self._indices(indices)]
        if isinstance(self.vector_env.unwrapped, AsyncVectorEnv):
            self._all_at_once("env_method", indices)
            return list(self.vector_env.unwrapped.call(method_name, *method_args, **method_kwargs))
        raise self._no_sub_envs("env_method")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        if (envs := self.sub_envs) is not None:
            return [is_wrapped(envs[i], wrapper_class) for i in self._indices(indices)]
        base = self.vector_env.unwrapped
        if isinstance(base, AsyncVectorEnv):  # its sub-envs live in other processes: ask a copy made here
            answers = []
            for i in self._indices(indices):
                copy = base.env_fns[i]()
                answers.append(is_wrapped(copy, wrapper_class))
                copy.close()
            return answers
        return [False] * len(self._indices(indices))  # a native vector env: no sub-envs, so no per-env wrappers


def make_gymnasium_vec_env(
    env_id: str,
    n_envs: int = 1,
    vectorization_mode: str | None = None,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    wrappers: Sequence[Callable[[gym.Env], gym.Wrapper]] | None = None,
    autoreset_mode: str | AutoresetMode = AutoresetMode.SAME_STEP,
    monitor_dir: str | None = None,
) -> VecMonitor:
    """
    ``gymnasium.make_vec`` as an SB3 VecEnv, in the spirit of SB3's ``make_vec_env``: :class:`GymnasiumVecEnv` in a
    ``VecMonitor`` (episode statistics, and a ``monitor.csv`` in ``monitor_dir``).

    :param env_id: a registered env id
    :param n_envs: how many envs
    :param vectorization_mode: ``"sync"``, ``"async"`` or ``"vector_entry_point"`` (a native vector env:
        gymnasium's, or ours for Acrobot-v1); None: the native one where there is one, else sync
    :param seed: sub-env ``i`` gets ``seed + i`` at the first reset (a native vector env: its one generator, ``seed``)
    :param env_kwargs: keyword arguments of the env
    :param wrappers: per-env wrappers (sync and async only; gymnasium's ``make_vec(wrappers=...)``)
    :param autoreset_mode: of sync and async vector envs (a native one has its own)
    :param monitor_dir: where ``VecMonitor`` writes its ``monitor.csv`` (None: nowhere)
    :raises TypeError: ``n_envs`` is not an integer
    :raises ValueError: ``n_envs < 1``, or an unknown ``vectorization_mode``
    """
    n_envs = check_positive_int("n_envs", n_envs)
    if vectorization_mode not in (None, "sync", "async", "vector_entry_point"):
        raise ValueError(
            f"vectorization_mode must be None, 'sync', 'async' or 'vector_entry_point', got {vectorization_mode!r}"
        )
    native = None
    if vectorization_mode in (None, "vector_entry_point"):
        native = native_vector_env(env_id, n_envs, **(env_kwargs or {}))
        if native is None and vectorization_mode is not None:
            raise ValueError(f"make_gymnasium_vec_env: {env_id} has no native vector env (gymnasium's or ours); use sync")
    if native is not None:
        vector_env = native
    else:
        mode = vectorization_mode or "sync"
        vector_kwargs = {"autoreset_mode": AutoresetMode(autoreset_mode)}
        vector_env = gym.make_vec(env_id, n_envs, mode, vector_kwargs=vector_kwargs, wrappers=wrappers, **(env_kwargs or {}))
    env = GymnasiumVecEnv(vector_env)
    if seed is not None:
        env.seed(seed)
    return VecMonitor(env, monitor_dir)


VEC_ENVS = ("dummy", "gymnasium")
"""The collection choices of the studies and of ``risk-eval`` (``--vec-env``): SB3's DummyVecEnv, or gymnasium's
vector env through :class:`GymnasiumVecEnv` (the native one where the env has one)."""


OUR_VECTOR_ENVS = {"Acrobot-v1": "sb3_rsreinforce.envs.acrobot_vector:AcrobotVectorEnv"}
"""Native vector envs of ours, for registered envs that gymnasium has none for: its dynamics, batched."""


def native_vector_env(env_id: str, n_envs: int, **kwargs: Any) -> VectorEnv | None:
    """
    The native vector env of ``env_id``: gymnasium's (its vector entry point) or ours (``OUR_VECTOR_ENVS``), with the
    spec's time limit; None if there is neither.
    """
    import importlib

    spec = gym.spec(env_id)
    if spec.vector_entry_point is not None:
        return gym.make_vec(env_id, n_envs, "vector_entry_point", **kwargs)
    if spec.id not in OUR_VECTOR_ENVS:
        return None
    module, name = OUR_VECTOR_ENVS[spec.id].split(":")
    limit = {} if spec.max_episode_steps is None else {"max_episode_steps": spec.max_episode_steps}
    return getattr(importlib.import_module(module), name)(n_envs, **{**limit, **spec.kwargs, **kwargs})


MAKE_WRAPPERS = (gym.wrappers.TimeLimit, gym.wrappers.OrderEnforcing, gym.wrappers.PassiveEnvChecker)
"""The wrappers ``gymnasium.make`` adds by itself (and their subclasses, rl_zoo3's ``PatchedTimeLimit``): a native
vector env does what they do."""


def vec_env_from_env_fns(env_fns: list[Callable[[], gym.Env]]) -> VecEnv:
    """
    A ``vec_env_cls`` for SB3's ``make_vec_env`` (and so for rl_zoo3: ``rsreinforce-zoo train --vec-env gymnasium``,
    ``risk-eval --vec-env gymnasium``). Where each env is a registered env with a native vector env in a ``Monitor``
    and nothing more (CartPole-v1 as ``make_vec_env`` makes it), perhaps with a
    :class:`~sb3_rsreinforce.envs.perturbation.PhysicsPerturbation` around it (``wrapper_class``, ``risk-eval
    --perturb``), the native vector env, with the same physics, in a ``VecMonitor`` that writes the same file;
    otherwise gymnasium's sync vector env of ``env_fns`` (``SAME_STEP``), each env keeping its own wrappers.

    :param env_fns: one function per env, each returning the env (as ``make_vec_env`` passes them)
    """
    from stable_baselines3.common.monitor import Monitor

    from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, set_physics

    probe = env_fns[0]()
    physics: dict[str, Any] = {}
    monitor: gym.Env = probe
    while isinstance(monitor, PhysicsPerturbation):  # make_vec_env puts wrapper_class around its Monitor
        physics = {**monitor.parameters, **physics}  # an outer perturbation was set last: its values hold
        monitor = monitor.env
    spec, inner = probe.spec, monitor.env if isinstance(monitor, Monitor) else None
    only_make_wrappers = True
    while isinstance(inner, gym.Wrapper):
        only_make_wrappers &= isinstance(inner, MAKE_WRAPPERS)
        inner = inner.env
    native = inner is not None and spec is not None and (spec.vector_entry_point is not None or spec.id in OUR_VECTOR_ENVS)
    if not (native and only_make_wrappers):
        probe.close()
        return GymnasiumVecEnv(SyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.SAME_STEP))
    assert isinstance(monitor, Monitor) and spec is not None
    writer = monitor.results_writer
    filename = None if writer is None else writer.file_handler.name.removesuffix("." + Monitor.EXT)
    info_keywords = monitor.info_keywords
    probe.close()
    kwargs = {**spec.kwargs, **({} if spec.max_episode_steps is None else {"max_episode_steps": spec.max_episode_steps})}
    vector_env = native_vector_env(spec.id, len(env_fns), **kwargs)
    assert vector_env is not None
    if physics:
        set_physics(vector_env, **physics)
    return VecMonitor(GymnasiumVecEnv(vector_env), filename, info_keywords)

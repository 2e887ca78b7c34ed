"""
Throughput: RSReinforce's ``learn`` against SB3's A2C and PPO and against the bare loop it wraps, side by side; and
RSPPO (beta = -0.01, PPO's defaults) against PPO, RSDQN (beta = -0.01, DQN's defaults) against DQN, and RSSAC
(beta = -0.01, SAC's defaults) against SAC on Pendulum-v1 (a fifth of the steps: a gradient step per env step), at
equal settings.

One process, the same env (CartPole-v1), the same network (one hidden layer of 16 ReLU units), one torch thread,
the same step budget; repeats alternate the order of the contenders. The bare loop is the practical limit:
``env.step`` plus one policy forward and a sample per vec step, nothing else. For ``n_envs`` in {1, 8}
(DummyVecEnv; ``--subproc`` adds SubprocVecEnv with 8, which does not help CartPole: its steps are cheaper than the
inter-process round trip; ``--vector`` adds GymnasiumVecEnv over CartPole's native vector env, and 64 envs, where the
bare loop steps the native vector env itself). Then memory: peak resident memory of one rollout and update of 2 episodes
of N steps, for several N, as bytes per stored step against the raw size of an observation plus an action.
Prints one JSON object.

    python benchmarks/throughput.py [--repeats 3] [--steps 10000] [--subproc] [--vector] [--skip-memory] [--only sac rssac]
"""

import argparse
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C, DQN, PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
from torch import nn

from sb3_rsreinforce import RSDQN, RSPPO, RSSAC, RSReinforce, make_gymnasium_vec_env
from sb3_rsreinforce.rsdqn.rsdqn import PARENT_DEFAULTS

POLICY_KWARGS = {"net_arch": {"pi": [16], "vf": [16]}, "activation_fn": nn.ReLU}


CONTINUOUS = (SAC, RSSAC)
"""Timed on Pendulum-v1, for a fifth of the steps; every other algorithm on CartPole-v1."""


RATIOS = (
    ("rsreinforce", "a2c", 2), ("rsreinforce", "ppo", 2), ("rsreinforce", "bare", 2), ("rsppo", "ppo", 3),
    ("rsdqn", "dqn", 3), ("rssac", "sac", 3),
)  # fmt: skip
"""The ratios printed: (numerator, denominator, digits), where both were timed."""


def make_env(n_envs: int, vec_env: str, env_id: str = "CartPole-v1"):
    if vec_env == "gymnasium":  # the native vector env where gymnasium has one (CartPole), else its sync one
        mode = "vector_entry_point" if gym.spec(env_id).vector_entry_point is not None else "sync"
        return make_gymnasium_vec_env(env_id, n_envs, mode, seed=0)
    return make_vec_env(env_id, n_envs=n_envs, seed=0, vec_env_cls=SubprocVecEnv if vec_env == "subproc" else DummyVecEnv)


def time_algorithm(algo: type, n_envs: int, vec_env: str, steps: int) -> float:
    continuous = algo in CONTINUOUS
    env = make_env(n_envs, vec_env, "Pendulum-v1" if continuous else "CartPole-v1")
    steps = steps // 5 if continuous else steps
    # RSReinforce: 10 episodes per update, rounded up to a multiple of n_envs (so that no env idles)
    extra: dict[str, Any] = {"n_episodes": n_envs * math.ceil(10 / n_envs)} if algo is RSReinforce else {}
    extra |= {"beta": -0.01} if algo in (RSPPO, RSDQN, RSSAC) else {}
    extra |= PARENT_DEFAULTS if algo is RSDQN else {}  # DQN's learning rate, target updates and exploration
    value_based = algo in (DQN, RSDQN, *CONTINUOUS)  # Q-networks (and SAC's actor): one hidden layer of 16 too
    policy_kwargs = {"net_arch": [16], "activation_fn": nn.ReLU} if value_based else POLICY_KWARGS
    model = algo("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=0, device="cpu", **extra)
    start = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - start
    env.close()
    return model.num_timesteps / seconds


def time_bare_loop(n_envs: int, vec_env: str, steps: int) -> float:
    """
    env.step + one forward of the same policy network + a categorical sample, per vec step; for ``gymnasium``, the
    native vector env's own ``step``, without GymnasiumVecEnv.
    """
    if vec_env == "gymnasium":
        vector_env = gym.make_vec("CartPole-v1", n_envs, "vector_entry_point")
        policy = ActorCriticPolicy(
            vector_env.single_observation_space, vector_env.single_action_space, lambda _: 0.0, **POLICY_KWARGS
        )
        obs, _ = vector_env.reset(seed=0)
        start, taken = time.perf_counter(), 0
        with th.inference_mode():
            while taken < steps:
                logits = policy.action_net(policy.mlp_extractor.policy_net(th.as_tensor(obs)))
                actions = th.distributions.Categorical(logits=logits, validate_args=False).sample().numpy()
                obs, _, _, _, _ = vector_env.step(actions)
                taken += n_envs
        seconds = time.perf_counter() - start
        vector_env.close()
        return taken / seconds
    env = make_env(n_envs, vec_env)
    policy = ActorCriticPolicy(env.observation_space, env.action_space, lambda _: 0.0, **POLICY_KWARGS)
    obs = env.reset()
    start = time.perf_counter()
    taken = 0
    with th.inference_mode():
        while taken < steps:
            logits = policy.action_net(policy.mlp_extractor.policy_net(th.as_tensor(obs)))
            actions = th.distributions.Categorical(logits=logits, validate_args=False).sample().numpy()
            obs, _, _, _ = env.step(actions)
            taken += n_envs
    seconds = time.perf_counter() - start
    env.close()
    return taken / seconds


class LongEpisodeEnv(gym.Env):
    """Episodes of exactly ``length`` steps; CartPole-sized observations (4 float32) and actions (Discrete(2))."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, length: int):
        self.length, self.t = length, 0
        self.obs = np.zeros(4, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.t = 0
        return self.obs, {}

    def step(self, action):
        self.t += 1
        return self.obs, 1.0, self.t >= self.length, False, {}


def _rss_bytes(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f"{field} not in /proc/self/status")


def peak_memory(episode_length: int) -> dict[str, float]:
    """
    Peak RSS above the RSS before ``learn``, for one rollout + update of 2 episodes of ``episode_length`` steps
    (storage growth, the gathered batch, the tensors and the backward pass all included).
    """
    model = RSReinforce("MlpPolicy", LongEpisodeEnv(episode_length), n_episodes=2, policy_kwargs=POLICY_KWARGS, seed=0)
    Path("/proc/self/clear_refs").write_text("5")  # reset the peak (VmHWM) to the current RSS
    before = _rss_bytes("VmRSS")
    model.learn(1)
    peak = _rss_bytes("VmHWM") - before
    stored = model.rollout_buffer.n_recorded_steps
    buffer_bytes = sum(
        getattr(model.rollout_buffer, name).nbytes for name in ("_observations", "_actions", "_rewards", "_dones", "_recorded")
    )
    return {
        "steps_in_batch": stored,
        "peak_rss_above_start_bytes_per_step": peak / stored,
        "rollout_storage_bytes_per_step": buffer_bytes / stored,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=10_000, help="steps per timing with one env (x4 with 8 envs)")
    parser.add_argument("--subproc", action="store_true", help="also time SubprocVecEnv with 8 envs")
    parser.add_argument(
        "--vector", action="store_true", help="also time GymnasiumVecEnv over CartPole's native vector env, at 1, 8 and 64"
    )
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--only", nargs="+", default=None, help="time these contenders alone (a pair, say)")
    args = parser.parse_args()
    th.set_num_threads(1)
    contenders = {
        "rsreinforce": lambda n, v, s: time_algorithm(RSReinforce, n, v, s),
        "a2c": lambda n, v, s: time_algorithm(A2C, n, v, s),
        "ppo": lambda n, v, s: time_algorithm(PPO, n, v, s),
        "rsppo": lambda n, v, s: time_algorithm(RSPPO, n, v, s),
        "dqn": lambda n, v, s: time_algorithm(DQN, n, v, s),
        "rsdqn": lambda n, v, s: time_algorithm(RSDQN, n, v, s),
        "sac": lambda n, v, s: time_algorithm(SAC, n, v, s),
        "rssac": lambda n, v, s: time_algorithm(RSSAC, n, v, s),
        "bare": time_bare_loop,
    }
    if args.only:
        unknown = sorted(set(args.only) - set(contenders))
        if unknown:
            parser.error(f"--only: unknown contenders {unknown}; choose from {sorted(contenders)}")
        contenders = {name: contenders[name] for name in args.only}
    report: dict[str, Any] = {"env": "CartPole-v1", "network": "16 ReLU", "torch_threads": 1, "repeats": args.repeats}
    settings = [(1, "dummy"), (8, "dummy"), *([(8, "subproc")] if args.subproc else [])]
    if args.vector:
        settings = [(1, "dummy"), (1, "gymnasium"), (8, "dummy"), (8, "gymnasium"), (64, "dummy"), (64, "gymnasium")]
    for n_envs, vec_env in settings:
        steps = args.steps if n_envs == 1 else 4 * args.steps if n_envs <= 8 else 16 * args.steps
        samples: dict[str, list[float]] = {name: [] for name in contenders}
        for repeat in range(args.repeats):
            order = list(contenders) if repeat % 2 == 0 else list(reversed(contenders))
            for name in order:
                samples[name].append(contenders[name](n_envs, vec_env, steps))
        medians = {name: statistics.median(values) for name, values in samples.items()}
        report[f"n_envs={n_envs} {vec_env}"] = {
            "steps_per_timing": steps,
            "steps_per_second_median": {name: round(value) for name, value in medians.items()},
            "steps_per_second_spread": {name: [round(min(v)), round(max(v))] for name, v in samples.items()},
            **{
                f"{ours}/{theirs}": round(medians[ours] / medians[theirs], digits)
                for ours, theirs, digits in RATIOS
                if ours in medians and theirs in medians
            },
        }
    if not args.skip_memory:
        raw = 4 * 4 + 8  # float32[4] observation + int64 action
        rows = [peak_memory(length) for length in (10_000, 25_000, 50_000)]
        slope = (rows[-1]["peak_rss_above_start_bytes_per_step"] * rows[-1]["steps_in_batch"]) - (
            rows[0]["peak_rss_above_start_bytes_per_step"] * rows[0]["steps_in_batch"]
        )
        slope /= rows[-1]["steps_in_batch"] - rows[0]["steps_in_batch"]
        report["memory"] = {
            "batches": [{key: round(value, 1) for key, value in row.items()} for row in rows],
            "peak_bytes_per_extra_step": round(slope, 1),
            "raw_observation_plus_action_bytes": raw,
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

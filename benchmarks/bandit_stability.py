"""
Does a learned choice stay learned? Optimizer and clipping settings on RiskyChoiceEnv, side by side.

For each setting and seed, trains RSReinforce for ``--updates`` updates and follows P(optimal action) before every
update (the optimum for ``--beta`` from the env's certainty equivalents). It counts the seeds that learned the
optimum (P > 0.99 at some update), the seeds that left it afterwards (P < 0.5 at a later update: the jump of a
same-sign push amplified by Adam), and the seeds that end on it. Prints one JSON object.

    python benchmarks/bandit_stability.py --beta -1 --seeds 10 --updates 1000
"""

import argparse
import json
import time

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.envs import RiskyChoiceEnv

SETTINGS = {
    "adam": {"policy_kwargs": {"optimizer_kwargs": {"amsgrad": False}}},
    "adam, max_grad_norm=0.5": {"policy_kwargs": {"optimizer_kwargs": {"amsgrad": False}}, "max_grad_norm": 0.5},
    "amsgrad (default)": {},
    "amsgrad, max_grad_norm=0.5": {"max_grad_norm": 0.5},
}


class ActionProbability(BaseCallback):
    """P(action) of the current policy before every rollout."""

    def __init__(self, action: int):
        super().__init__()
        self.action = action
        self.history: list[float] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.history.append(RiskyChoiceEnv.action_probability(self.model.policy, self.action))


def summarise(history: np.ndarray) -> dict[str, bool]:
    learned_at = np.flatnonzero(history > 0.99)
    learned = len(learned_at) > 0
    return {
        "learned": learned,
        "left_after_learning": learned and bool(np.min(history[learned_at[0] :]) < 0.5),
        "ends_on_optimum": bool(history[-1] > 0.5),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--beta", type=float, default=-1.0)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=1000)
    args = parser.parse_args()
    th.set_num_threads(1)
    env = RiskyChoiceEnv()
    safe, risky = env.certainty_equivalents(args.beta)
    optimum = RiskyChoiceEnv.SAFE if safe > risky else RiskyChoiceEnv.RISKY
    start = time.perf_counter()
    result: dict[str, dict] = {}
    for name, kwargs in SETTINGS.items():
        runs = []
        for seed in range(args.seeds):
            model = RSReinforce("MlpPolicy", RiskyChoiceEnv(), beta=args.beta, seed=seed, **kwargs)
            recorder = ActionProbability(optimum)
            model.learn(args.updates * model.n_episodes, callback=recorder)
            runs.append(summarise(np.array(recorder.history)))
        result[name] = {key: sum(run[key] for run in runs) for key in runs[0]}
    report = {
        "beta": args.beta,
        "optimum": "safe" if optimum == RiskyChoiceEnv.SAFE else "risky",
        "seeds": args.seeds,
        "updates": args.updates,
        "settings": result,
        "seconds": round(time.perf_counter() - start, 1),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

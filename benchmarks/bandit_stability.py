"""
Does a learned risk-averse choice stay learned? Plain Adam against the default (Adam with amsgrad=True).

On RiskyChoiceEnv with beta = -1 (optimum: the safe action), trains each seed for ``--updates`` updates with each
optimizer and counts the seeds whose P(safe) falls below 0.5 after update 300 (after they had learned it).

    python benchmarks/bandit_stability.py --seeds 10 --updates 1000
"""

import argparse
import json

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.envs import RiskyChoiceEnv


class SafeProbability(BaseCallback):
    def __init__(self):
        super().__init__()
        self.history: list[float] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        with th.no_grad():
            self.history.append(float(self.model.policy.get_distribution(th.ones((1, 1))).distribution.probs[0, 0]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=1000)
    parser.add_argument("--beta", type=float, default=-1.0)
    args = parser.parse_args()
    th.set_num_threads(1)
    optimizers = {"adam": {"amsgrad": False}, "amsgrad (default)": {}}
    result: dict[str, dict] = {}
    for name, optimizer_kwargs in optimizers.items():
        minima = []
        for seed in range(args.seeds):
            model = RSReinforce(
                "MlpPolicy", RiskyChoiceEnv(), beta=args.beta, seed=seed, policy_kwargs={"optimizer_kwargs": optimizer_kwargs}
            )
            recorder = SafeProbability()
            model.learn(args.updates * model.n_episodes, callback=recorder)
            minima.append(float(np.min(recorder.history[300:])))
        result[name] = {
            "seeds_leaving_the_optimum": int(np.sum(np.array(minima) < 0.5)),
            "seeds": args.seeds,
            "min_p_safe_after_update_300": [round(m, 4) for m in minima],
        }
    print(json.dumps({"beta": args.beta, "updates": args.updates, **result}, indent=2))


if __name__ == "__main__":
    main()

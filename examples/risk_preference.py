"""
Risk preference on RiskyChoiceEnv: a sure reward of 1 against a 50/50 gamble of 0 or 2.4 (mean 1.2).

For several betas, trains RSReinforce (300 updates of 10 one-step episodes) and prints the learned choice next to
the choice the exponential criterion prefers (the action with the larger certainty equivalent).

    python examples/risk_preference.py [--seeds 3] [--updates 300]
"""

import argparse

import numpy as np

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.envs import RiskyChoiceEnv

BETAS = (-2.0, -1.0, -0.5, -0.1, 0.0, 0.5)
NAMES = {RiskyChoiceEnv.SAFE: "sure reward", RiskyChoiceEnv.RISKY: "gamble"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--updates", type=int, default=300)
    args = parser.parse_args()
    env = RiskyChoiceEnv()
    print(f"{'beta':>6} | {'CE sure':>7} | {'CE gamble':>9} | {'criterion prefers':>17} | learned P(sure reward) per seed")
    for beta in BETAS:
        safe, risky = env.certainty_equivalents(beta)
        preferred = NAMES[RiskyChoiceEnv.SAFE if safe > risky else RiskyChoiceEnv.RISKY]
        p_safe = []
        for seed in range(args.seeds):
            model = RSReinforce("MlpPolicy", RiskyChoiceEnv(), beta=beta, seed=seed)
            model.learn(args.updates * model.n_episodes)
            p_safe.append(RiskyChoiceEnv.action_probability(model.policy, RiskyChoiceEnv.SAFE))
        learned = ", ".join(f"{p:.3f}" for p in p_safe)
        print(f"{beta:>6g} | {safe:>7.3f} | {risky:>9.3f} | {preferred:>17} | {learned} (mean {np.mean(p_safe):.3f})")


if __name__ == "__main__":
    main()

"""
Train risk-sensitive REINFORCE on CartPole-v1 with the documented settings and print its evaluation.

    python examples/quickstart.py [--seed 0] [--timesteps 95000]
"""

import argparse
import time

from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rsreinforce import RSReinforce


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, default=95_000, help="whole episodes overshoot by < one batch")
    parser.add_argument("--beta", type=float, default=-0.01)
    args = parser.parse_args()

    model = RSReinforce("MlpPolicy", "CartPole-v1", beta=args.beta, seed=args.seed, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    seconds = time.perf_counter() - start

    eval_env = make_vec_env("CartPole-v1", n_envs=1, seed=1000 + args.seed)
    mean_return, std_return = evaluate_policy(model, eval_env, n_eval_episodes=20, deterministic=True)
    print(
        f"RSReinforce beta={model.beta} on CartPole-v1, seed {args.seed}: {model.num_timesteps} steps "
        f"({model._n_updates} updates) in {seconds:.0f} s; deterministic evaluation over 20 episodes: "
        f"{mean_return:.1f} +- {std_return:.1f}"
    )


if __name__ == "__main__":
    main()

"""
Train RSReinforce on CartPole-v1 with three betas into one TensorBoard log folder, then print how to look at it.

    python examples/tensorboard_risk_dashboard.py [--log-dir runs/risk] [--timesteps 50000]

In TensorBoard: the SCALARS tab has every tag, CUSTOM SCALARS the "Risk" charts (mean, certainty equivalent,
CVaR and min of the returns in one chart; the weight diagnostics in another), HPARAMS compares the runs by beta.
"""

import argparse

from stable_baselines3.common.utils import safe_mean

from sb3_rsreinforce import RSReinforce

BETAS = (-0.1, -0.01, 0.01)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--log-dir", default="runs/risk")
    parser.add_argument("--timesteps", type=int, default=50_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for beta in BETAS:
        model = RSReinforce("MlpPolicy", "CartPole-v1", beta=beta, tensorboard_log=args.log_dir, seed=args.seed, device="cpu")
        model.learn(args.timesteps, tb_log_name=f"beta_{beta:+g}")
        # rollout/ep_rew_mean's last value: the mean over SB3's window of the last stats_window_size episodes
        mean_return = safe_mean([episode["r"] for episode in model.ep_info_buffer])
        print(f"beta = {beta:+g}: {model.num_timesteps} steps, mean return of the last 100 episodes {mean_return:.1f}")
    print(f"\ntensorboard --logdir {args.log_dir}")
    print(f"python -m sb3_rsreinforce.plot {args.log_dir} -o risk.png --share-y   # the same charts as a PNG")


if __name__ == "__main__":
    main()

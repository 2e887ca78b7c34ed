"""
Check the shipped zoo hyperparameters: train every entry of ``zoo_configs/rsreinforce.yml`` (or of ``--conf-file``)
through rl_zoo3's own hyperparameter handling (``rsreinforce-zoo train``), for several seeds, then evaluate each final
model deterministically on ``--eval-episodes`` episodes, with the env rl_zoo3's ``enjoy`` would build (VecNormalize
statistics included). Prints one JSON object per run as it finishes, then a Markdown summary table.

    python benchmarks/zoo_check.py --seeds 3 --workers 2 [--env CartPole-v1 Acrobot-v1] [--out logs/zoo_check]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import yaml

from sb3_rsreinforce.zoo import config_path


def train_and_evaluate(env_id: str, seed: int, conf: str, out: str, eval_episodes: int) -> dict:
    import torch as th
    from rl_zoo3.utils import create_test_env, get_saved_hyperparams
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_rsreinforce import RSReinforce

    folder = Path(out) / f"seed{seed}"
    start = time.perf_counter()
    command = [sys.executable, "-m", "sb3_rsreinforce.zoo", "train", "--env", env_id, "--seed", str(seed)]
    command += ["--conf-file", conf, "-f", str(folder), "--eval-freq", "-1", "--num-threads", "1", "--verbose", "0"]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "MPLBACKEND": "Agg"})
    seconds = time.perf_counter() - start
    run = max((folder / "rsreinforce").glob(f"{env_id}_*"), key=lambda p: int(p.name.rsplit("_", 1)[1]))
    th.set_num_threads(1)
    hyperparams, stats_path = get_saved_hyperparams(str(run / env_id), test_mode=True)
    env = create_test_env(
        env_id, n_envs=1, stats_path=stats_path, seed=10_000 + seed, should_render=False, hyperparams=hyperparams
    )
    model = RSReinforce.load(run / f"{env_id}.zip", env=env)
    mean, std = evaluate_policy(model, env, n_eval_episodes=eval_episodes, deterministic=True)
    sampled, _ = evaluate_policy(model, env, n_eval_episodes=eval_episodes, deterministic=False)
    return {
        "env": env_id,
        "seed": seed,
        "timesteps": model.num_timesteps,
        "eval_mean": mean,
        "eval_std": std,
        "eval_sampled_mean": sampled,
        "train_s": round(seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--conf-file", default=str(config_path()))
    parser.add_argument("--env", nargs="+", help="env ids (default: every entry of the config)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--out", default="logs/zoo_check")
    args = parser.parse_args()
    envs = args.env or list(yaml.safe_load(Path(args.conf_file).read_text()))
    results = []
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [
            pool.submit(train_and_evaluate, env_id, seed, args.conf_file, str(Path(args.out) / env_id), args.eval_episodes)
            for env_id in envs
            for seed in range(args.seeds)
        ]
        for future in as_completed(futures):
            results.append(future.result())
            print(json.dumps(results[-1]), flush=True)
    print("\n| env | seeds | timesteps | deterministic: mean (per seed) | sampled actions: mean (per seed) |")
    print("| --- | --- | --- | --- | --- |")
    for env_id in envs:
        rows = sorted((r for r in results if r["env"] == env_id), key=lambda r: r["seed"])
        steps = int(np.mean([r["timesteps"] for r in rows]))
        cells = []
        for key in ("eval_mean", "eval_sampled_mean"):
            per_seed = ", ".join(f"{r[key]:.1f}" for r in rows)
            cells.append(f"{np.mean([r[key] for r in rows]):.1f} ({per_seed})")
        print(f"| {env_id} | {len(rows)} | {steps:,} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()

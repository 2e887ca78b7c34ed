"""
Sell a block of shares risk-aversely, and check the result against the known answer: train RSTD3 on
``OptimalExecution-v0`` (Almgren-Chriss's example: 1e6 shares over 5 days in 10 periods, returns in millions of
dollars), then print its schedule beside Almgren-Chriss's closed-form optimum for the same beta, with the exact
certainty equivalent of each.

    python examples/optimal_execution.py [--beta -1.5] [--timesteps 20000] [--algo rstd3]
    python examples/optimal_execution.py --algo rsppo --timesteps 50000

It shows a progress bar while it trains. The defaults (RSTD3, 20,000 steps) take about 5 CPU-minutes: 327 s on one
core of a 2-core machine beside other work, where 2,000 steps took 32 s; RSPPO's and RSReinforce's steps are cheaper.

Under CARA utility with risk aversion A (per million dollars here), the criterion's beta is -A, and the optimal
policy is deterministic: Almgren-Chriss's schedule, TWAP at beta = 0 and ever more front-loaded as beta falls.
"""

import argparse

import gymnasium as gym
import numpy as np
import torch as th

import sb3_rsreinforce
from sb3_rsreinforce.envs.optimal_execution import (
    almgren_chriss_schedule,
    schedule_certainty_equivalent,
    twap_schedule,
)

ALGOS = {
    "rstd3": sb3_rsreinforce.RSTD3,
    "rssac": sb3_rsreinforce.RSSAC,
    "rsppo": sb3_rsreinforce.RSPPO,
    "rsreinforce": sb3_rsreinforce.RSReinforce,
}
SMALL_STD = {"policy_kwargs": {"log_std_init": -1.5}}
KWARGS = {
    "rstd3": {},
    "rssac": {},
    "rsppo": SMALL_STD,
    "rsreinforce": {**SMALL_STD, "estimator": "episode", "learning_rate": 1e-3},
}
"""Beyond the defaults: a Gaussian policy's initial spread inside the [0, 1] action range (SB3 starts it at std 1),
and for RSReinforce the exact estimator and a smaller step; docs/guide/optimal_execution.md measures why."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--beta", type=float, default=-1.5, help="the risk parameter, <= 0 (CARA: -A)")
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="rstd3")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.beta > 0:
        parser.error(f"--beta must be <= 0 (the closed form is risk-averse), got {args.beta}")
    th.set_num_threads(1)  # small MLPs: one torch thread is fastest (docs/guide/performance.md)

    env = gym.make("OptimalExecution-v0")
    model = ALGOS[args.algo]("MlpPolicy", env, beta=args.beta, gamma=1.0, seed=args.seed, device="cpu", **KWARGS[args.algo])
    model.learn(args.timesteps, progress_bar=True)

    problem = env.unwrapped.problem
    observation, _ = env.reset(seed=0)
    holdings, done = [problem.shares], False
    while not done:  # the observation holds no price: one roll-out is the deterministic policy's schedule
        observation, _, done, _, info = env.step(model.predict(observation, deterministic=True)[0])
        holdings.append(info["shares_left"])
    learned, optimum = np.array(holdings), almgren_chriss_schedule(args.beta, problem)

    print(f"{args.algo} at beta {args.beta:g} after {args.timesteps} steps; shares left at the start of each period:")
    print("| period | learned | Almgren-Chriss | TWAP |")
    print("| --- | --- | --- | --- |")
    for period, (mine, best, twap) in enumerate(zip(learned, optimum, twap_schedule(problem), strict=True)):
        print(f"| {period} | {mine:,.0f} | {best:,.0f} | {twap:,.0f} |")
    for name, schedule in (("learned", learned), ("Almgren-Chriss", optimum), ("TWAP", twap_schedule(problem))):
        value = schedule_certainty_equivalent(schedule, args.beta, problem)
        print(f"certainty equivalent of the {name} schedule: {value:.4f} (millions of dollars against arrival)")


if __name__ == "__main__":
    main()

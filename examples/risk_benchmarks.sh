#!/usr/bin/env bash
# The risk benchmarks of docs/guide/risk_benchmarks.md ("What risk sensitivity buys"), on 2 cores.
# Every run's record is kept under docs/results/risk/<benchmark>/runs/ (committed), so rerunning a command resumes
# where it stopped (also in a fresh clone) and then rewrites that benchmark's summary.md, summary.json and figures.
set -euo pipefail
out=docs/results/risk
run() { python -m rsreinforce_experiments "$@" --workers 2; }

# 2a. The risky path against the exact DP: 3 weight arms x 7 betas x 10 seeds (about 25 minutes).
run risky-path --seeds 10 --out "$out/risky_path"

# 2b. Robustness to perturbed physics: rsreinforce at beta -0.01, -0.1 and 0 (the library's defaults), REINFORCE
# with a value baseline, rl_zoo3's PPO; 10 seeds each, 11 evaluation cells of 30 episodes per model.
# CartPole-v1 (1e5 steps per run): 37 minutes; Acrobot-v1 (5e5 steps per run): 76 minutes.
run robustness --env CartPole-v1 --seeds 10 --out "$out/robustness"
run robustness --env CartPole-v1 Acrobot-v1 --seeds 10 --out "$out/robustness"

# 2b's evaluation on gymnasium's native vector env (all 30 episodes of a cell at once), beside SB3's DummyVecEnv of
# 10: rl_zoo3's PPO on CartPole-v1, 5 seeds each (about 4 minutes each on 1 core; docs/guide/performance.md).
run robustness --env CartPole-v1 --arms ppo --seeds 5 --out docs/results/performance/vector_robustness
run robustness --env CartPole-v1 --arms ppo --seeds 5 --vec-env gymnasium --out docs/results/performance/vector_robustness

# 2c. Algorithm 1 as written: one episode per update, the authors' Adam eps (1e-8), and SB3's (1e-5) beside it
# (CartPole: 32 and 17 minutes; Acrobot: 68 minutes, beside other jobs).
run reproduce --env CartPole --seeds 20 --episodes 2000 --episodes-per-update 1 --adam-eps 1e-8 \
    --arms rs reinforce reinforce_const reinforce_value --out "$out/one_episode"
run reproduce --env CartPole --seeds 20 --episodes 2000 --episodes-per-update 1 --adam-eps 1e-5 \
    --arms rs reinforce --out "$out/one_episode"
run reproduce --env Acrobot --seeds 10 --episodes 2000 --episodes-per-update 1 --adam-eps 1e-8 \
    --arms rs reinforce reinforce_const reinforce_value --out "$out/one_episode"

# 2d. RSSAC on a continuous choice whose certainty-equivalent optimum is closed form: 6 betas x 5 seeds, 4000 steps
# each (21 minutes on 1 core beside other jobs).
run gaussian-choice --seeds 5 --out docs/results/rssac/gaussian_choice

# 2e. 2a's arms on 20 random layouts, a beta on each side of each layout's switch, 2 seeds (1 committed so far:
# 1.9 CPU-hours a seed); then RSPPO's misses again at 2a's 150k steps and with one setting changed.
run risky-layouts --seeds 2 --out "$out/risky_layouts"
run risky-layouts --layout-seeds 2 4 5 8 10 --sides below --seeds 1 --arms rsppo --timesteps 150000 \
    --out "$out/risky_layouts_rsppo"
run risky-layouts --layout-seeds 2 4 5 8 10 --sides below --seeds 1 --arms rsppo_entropy rsppo_unnormalised \
    --out "$out/risky_layouts_rsppo"

# 4. Optimal execution: every member against Almgren-Chriss's closed form, then each member's defaults beside the
# options that address why it misses (docs/guide/optimal_execution.md).
run execution --seeds 5 --out "$out/execution"
run execution-options --seeds 3 --out "$out/execution_options"

# 6. Known optima: every member as a user builds it, on every task of known optimum its action space allows.
run known-optima --seeds 5 --out "$out/known_optima"

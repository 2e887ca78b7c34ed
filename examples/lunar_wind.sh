#!/usr/bin/env bash
# Benchmark 3 of docs/guide/risk_benchmarks.md: crashes on windy LunarLander-v3 (gymnasium's wind at its defaults,
# wind_power 15, turbulence_power 1.5), on 2 cores. Each run's record is kept under docs/results/risk/lunar_wind/runs/
# (committed), so rerunning resumes where it stopped (also in a fresh clone) and then rewrites the summary and figures.
set -euo pipefail
out=docs/results/risk/lunar_wind

# 1. The betas: choose-beta's proposals at |beta| * scale = 0.1, 0.3 and 1, from a risk-neutral pilot of each member
#    with its shipped zoo entry (a tenth of the budget: 1e5 steps of RSPPO, 1e4 of RSDQN; about 4 minutes each).
rsreinforce-zoo choose-beta --algo rsppo --env LunarLander-v3 --env-kwargs enable_wind:True -o "$out/choose_beta_rsppo.json"
rsreinforce-zoo choose-beta --algo rsdqn --env LunarLander-v3 --env-kwargs enable_wind:True -o "$out/choose_beta_rsdqn.json"

# 2. PPO, DQN and QR-DQN with rl_zoo3's tuned settings, RSPPO, RSDQN and RSQRDQN with the shipped entries at those
#    betas (the study's defaults; RSQRDQN at RSDQN's strongest), 10 seeds each, at the zoo's budgets (1e6 steps for
#    PPO and RSPPO, 1e5 for the others); QR-DQN and RSQRDQN with 50 quantiles in place of the zoo's 170. RSDQN runs
#    with each critic of --rsdqn-critics (default: linex, the plain LinEx loss, and preconditioned_capped, the remedy
#    that finished every seed: critic_options precondition, precondition_clip 1, max_exponent_over_estimate 11 and
#    proximal_weight 1). Each model: 100 episodes with sampled and with deterministic actions, and 100
#    deterministic ones at wind_power 0, 5, 10, 20.
python -m rsreinforce_experiments lunar-wind --seeds 10 --workers 2 \
    --rsppo-betas -0.0029 -0.0088 -0.029 --rsdqn-betas -0.0081 -0.024 -0.081 --rsqrdqn-betas -0.081 --out "$out"

# 3. The same frontier from risk-eval, on the models the study kept (its zoo folders, not committed): for example
#    PPO against RSPPO at the strongest beta, seeds 0 and 1, crashes as failures.
rsreinforce-zoo risk-eval --env LunarLander-v3 --algo ppo ppo rsppo rsppo \
    -f "$out/zoo/ppo__seed0" "$out/zoo/ppo__seed1" "$out/zoo/rsppo_beta-0.029__seed0" "$out/zoo/rsppo_beta-0.029__seed1" \
    -n 100 --failure-info crashed -o "$out/risk_eval_example"

# 4. Why RSDQN's critic diverges at t = 1: RSDQN probed on the replay buffer every 250 steps until the
#    guard stops it, with the shipped entry and with each of twelve candidate remedies, 3 seeds each, 20k steps.
python -m rsreinforce_experiments critic-divergence --seeds 3 \
    --workers 2 --out docs/results/rsdqn/critic_divergence

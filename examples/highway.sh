#!/usr/bin/env bash
# Benchmark 5 of docs/guide/risk_benchmarks.md: collisions against speed on highway-env's highway-fast-v0, on 2 cores
# (in a clone: pip install "./experiments[highway]"). Each run's record is kept under
# docs/results/risk/highway/runs/ (committed), so rerunning resumes where it stopped and then rewrites the summary.
set -euo pipefail
out=docs/results/risk/highway

# 1. The betas: choose-beta's proposals at |beta| * scale = 0.1, 0.3 and 1, from a risk-neutral pilot with the
#    shipped entry (highway-env's own DQN settings; a tenth of the budget, 2000 steps).
rsreinforce-zoo choose-beta --algo rsdqn --env highway-fast-v0 --gym-packages highway_env -o "$out/choose_beta_rsdqn.json"

# 2. DQN with highway-env's documented settings and RSDQN at those betas with the preconditioned, clipped, capped
#    critic (critic_options: precondition, precondition_clip 1, max_exponent_over_estimate 11, proximal_weight 1), 10 seeds
#    each, 2e4 steps. Each model: 100 episodes with sampled and with deterministic actions, and 100 deterministic ones
#    at vehicles_density 1.5 and 2 (trained at 1).
python -m rsreinforce_experiments highway --seeds 10 --workers 2 --rsdqn-betas -0.11 -0.33 -1.1 --out "$out"

# 3. The same frontier from risk-eval, on the models the study kept (its zoo folders, not committed), with the
#    traffic thickened and collisions as failures.
rsreinforce-zoo risk-eval --env highway-fast-v0 --algo dqn rsdqn \
    -f "$out/zoo/dqn__seed0" "$out/zoo/rsdqn_beta-1.1_preconditioned_capped__seed0" \
    -n 100 --perturb vehicles_density=1.5,2 --failure-info crashed -o "$out/risk_eval_example"

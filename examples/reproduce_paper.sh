#!/usr/bin/env bash
# The full reproduction run behind docs/guide/reproduction.md, the README's "Results" and docs/results/ (about 3.6 hours on 2 cores).
# Rerunning the same commands resumes: finished runs are skipped.
set -euo pipefail
out=${1:-runs/paper}
run() { python -m rsreinforce_experiments reproduce --env CartPole Acrobot --episodes 2000 --workers 2 --out "$out" "$@"; }

# The four arms, 20 seeds each, on CartPole (capped at 200 steps) and Acrobot; both loss normalisations (the mean
# over the batch's steps, and the authors' per-episode mean) for the rs and reinforce arms.
run --seeds 20 --arms rs reinforce --loss-normalizations step episode
run --seeds 20 --arms reinforce_value reinforce_const

# The beta sweep (Fig. 2), 5 seeds per beta, weights rescaled (see the experiments module's docstring). At the
# paper's beta it is the rs arm without the beta^2 scale of its weights.
run --seeds 5 --arms sweep --betas -1 -0.1 -0.01 0.01 0.1 1

# Is the gain a constant baseline? The constant -1/beta under the per-episode loss, 5 seeds.
run --seeds 5 --arms reinforce_const --loss-normalizations episode

# What the repository keeps of it.
mkdir -p docs/results
cp "$out"/summary.md "$out"/summary.json "$out"/learning_curves.png "$out"/beta_sweep.png docs/results/

#!/usr/bin/env bash
# The full reproduction run behind the README's "Results" section and docs/results/ (about 4 hours on 2 cores).
# Rerunning the same commands resumes: finished runs are skipped.
set -euo pipefail
out=${1:-runs/paper}

# The four arms, 20 seeds each, on CartPole (capped at 200 steps) and Acrobot; both loss normalisations for the
# rs and reinforce arms.
python -m sb3_rsreinforce.experiments reproduce --env CartPole Acrobot --seeds 20 --episodes 2000 --workers 2 \
    --out "$out" --arms rs reinforce reinforce_value reinforce_const --loss-normalizations step episode

# The beta sweep (Fig. 2), 5 seeds per beta.
python -m sb3_rsreinforce.experiments reproduce --env CartPole Acrobot --seeds 5 --episodes 2000 --workers 2 \
    --out "$out" --arms sweep --betas -1 -0.1 -0.01 -0.001 0.001 0.01 0.1 1

# The rs arm with rescaled weights (same direction, without the beta^2 scale), 10 seeds: is the gain a baseline?
python -m sb3_rsreinforce.experiments reproduce --env CartPole Acrobot --seeds 10 --episodes 2000 --workers 2 \
    --out "$out" --arms rs_rescaled

# What the repository keeps of it.
mkdir -p docs/results
cp "$out"/summary.md "$out"/summary.json "$out"/learning_curves.png "$out"/beta_sweep.png docs/results/

#!/usr/bin/env bash
# The estimator-defaults study (docs/guide/defaults.md): raw, centred and value-baseline
# weights on SB3's identity envs (10x SB3's budgets) and on CartPole-v1 / Acrobot-v1 at the zoo budgets, seeds 3-7.
# Every run's record is kept in docs/results/defaults/runs/ (a rerun resumes); summary.md is the printed table.
set -euo pipefail
python -m rsreinforce_experiments defaults --settings identity identity_box cartpole acrobot --seeds 5 --first-seed 3 --workers 2 \
    --out docs/results/defaults  # about 40 minutes on 2 cores, most of it Acrobot

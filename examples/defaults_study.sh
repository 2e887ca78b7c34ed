#!/usr/bin/env bash
# The estimator-defaults study of issue 12, section 3 (partial: the SlipperyGridEnv benchmark is still to come).
# Writes docs/results/defaults/*.json; the tables are what the commands print (docs/guide/defaults.md).
set -euo pipefail
out=docs/results/defaults
mkdir -p "$out"
python benchmarks/defaults.py --settings identity identity_box --seeds 3 4 5 --workers 2 --json "$out/identity.json"  # 40 s
python benchmarks/defaults.py --settings cartpole acrobot --seeds 3 4 5 --workers 2 --json "$out/zoo.json"            # ~10 min

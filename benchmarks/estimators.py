"""
Which estimator? Exact bias and variance of each estimator on the tiny MDP (tests/tiny_mdp.py, a test oracle).

Every trajectory is enumerated, so nothing here is sampled: for each beta, the exact gradient of
J_beta = E[beta * exp(beta * R(tau))] (autograd through the exact expectation, SB3's policy class in float64) is
compared with each estimator's exact expectation (cosine similarity, and the ratio of norms: the paper claims
only proportionality, and Adam removes a constant scale) and its exact variance per
batch of 10 episodes (trace of the covariance, divided by |grad J|^2 so that betas compare). The weights come from
the algorithm's own code (``sb3_rsreinforce.common.weights.step_weights``). The policy is the tabular softmax at
``tiny_mdp.POLICY_WEIGHT``, ``POLICY_BIAS``; gamma = 0.9.

    python benchmarks/estimators.py            # Markdown tables
    python benchmarks/estimators.py --json     # the same numbers as JSON
"""

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np

from sb3_rsreinforce import RSReinforce

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the tiny MDP is a test oracle, in tests/
from tests import tiny_mdp

BETAS = (-1.0, -0.1, -0.01, 0.01, 0.1, 1.0)
GAMMA = 0.9
BATCH = 10
ESTIMATORS = {
    "reward_to_go (paper, Eq. 11)": {"estimator": "reward_to_go"},
    "reward_to_go, centred (baseline beta; default)": {"estimator": "reward_to_go", "baseline": "beta"},
    "reward_to_go, gamma_t_weighting (Algorithm 1)": {"estimator": "reward_to_go", "gamma_t_weighting": True},
    "reward_to_go, value baseline": {"estimator": "reward_to_go", "value_baseline": True},
    "episode (Eq. 15, unbiased)": {"estimator": "episode"},
    "episode, centred": {"estimator": "episode", "baseline": "beta"},
    "episode, value baseline": {"estimator": "episode", "value_baseline": True},
}


def measure(policy, beta: float, options: dict) -> dict[str, float]:
    options = dict(options)
    value_baseline = options.pop("value_baseline", False)
    weights = tiny_mdp.estimator_weights(beta, GAMMA, **options)
    if value_baseline:  # the baseline a value head fitted to these weights converges to
        weights = weights - tiny_mdp.value_fixed_point(policy, weights)[tiny_mdp.trajectories().states]
    exact = tiny_mdp.exact_gradient(policy, beta, GAMMA)
    mean, covariance = tiny_mdp.estimate_moments(policy, weights)
    norm = np.linalg.norm(exact)
    return {
        "cosine": float(mean @ exact / (np.linalg.norm(mean) * norm)),
        "norm_ratio": float(np.linalg.norm(mean) / norm),
        "relative_variance": float(np.trace(covariance) / BATCH / norm**2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    args = parser.parse_args()
    model = RSReinforce("MlpPolicy", tiny_mdp.TinyMDPEnv(), gamma=GAMMA, policy_kwargs={"net_arch": []})
    policy = copy.deepcopy(tiny_mdp.set_policy_point(model.policy)).double()
    results = {name: {beta: measure(policy, beta, options) for beta in BETAS} for name, options in ESTIMATORS.items()}
    if args.json:
        print(json.dumps({name: {str(b): r for b, r in rows.items()} for name, rows in results.items()}, indent=2))
        return
    header = "| estimator | " + " | ".join(f"beta = {b:g}" for b in BETAS) + " |"
    rule = "| --- |" + " --- |" * len(BETAS)
    for title, key, fmt in (
        ("Cosine similarity of the estimator's expectation to the exact gradient", "cosine", "{:.4f}"),
        ("Norm ratio |E[g]| / |grad J|", "norm_ratio", "{:.3f}"),
        (f"Variance per batch of {BATCH} episodes, trace(Cov) / |grad J|^2", "relative_variance", "{:.3g}"),
    ):
        print(f"\n{title}:\n\n{header}\n{rule}")
        for name, rows in results.items():
            print(f"| {name} | " + " | ".join(fmt.format(rows[b][key]) for b in BETAS) + " |")


if __name__ == "__main__":
    main()

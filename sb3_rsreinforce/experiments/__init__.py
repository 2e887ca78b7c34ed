"""
Reproduce the paper's experiments with RSReinforce itself: many seeds, worker processes, resumable.

    python -m sb3_rsreinforce.experiments reproduce --env CartPole --seeds 20 --episodes 2000 --workers 2 \\
        --out runs/paper --arms rs reinforce reinforce_value reinforce_const sweep --betas -1 -0.1 -0.01 0.01 0.1 1

Arms (the paper's protocol, from ``zoo_configs/paper/*.yml``: 16 ReLU units, plain Adam, lr 0.01, gamma 0.99,
10 episodes per update):

- ``rs``: risk-sensitive REINFORCE with the paper's beta (-0.01 on CartPole, +0.01 on Acrobot);
- ``reinforce``: beta = 0;
- ``reinforce_value``: beta = 0 with a learned value baseline;
- ``reinforce_const``: beta = 0 with the constant baseline -1/beta of the paper's beta;
- ``rs_rescaled``: ``rs`` with ``rescale_weights=True`` (each batch's weights divided by their largest magnitude):
  the same update direction, without the ``beta^2`` scale that puts the gradients near Adam's ``eps``;
- ``sweep``: risk-sensitive REINFORCE for every beta of ``--betas`` (Fig. 2), with ``rescale_weights=True``: the
  weights' scale ``|beta| * exp(beta * R)`` spans many orders of magnitude across the betas, and at the small end it
  falls below the optimizer's ``eps`` (SB3's Adam default, 1e-5), which would slow small betas for a reason that has
  nothing to do with risk. One positive factor per batch leaves each update's direction as it is (and no beta can
  overflow).

``CartPole`` is CartPole-v1 capped at 200 steps (the paper's CartPole-v0), ``Acrobot`` is ``Acrobot-v1``. Training
stops after exactly ``--episodes`` episodes (a multiple of ``--episodes-per-update``, 10 by default; 1 is
Algorithm 1 as written, and ``--adam-eps 1e-8`` the authors' optimizer setting). Each finished run is written
atomically to ``OUT/runs/<env>/<run>.json``; rerunning into the same ``OUT`` skips finished runs and redoes partial
or corrupt ones. Then ``OUT`` gets ``results.csv``, ``learning_curves.png``, ``beta_sweep.png`` (when the sweep ran),
``summary.json`` and ``summary.md``.

The same runner runs the risk benchmarks: ``risky-path`` (:mod:`~sb3_rsreinforce.experiments.risky_path`) and
``robustness`` (:mod:`~sb3_rsreinforce.experiments.robustness`, which needs the ``zoo`` extra too).

This is the research side of the package, split by role: ``paper`` (the protocol: envs, arms, run specs),
``runner`` (training runs of any spec with the ``Run`` shape, atomic run files, resuming, workers),
``statistics`` (IQM, bootstrap intervals, episodes to threshold), ``report`` (``results.csv``, the summaries and
the figures), ``risky_path`` and ``robustness`` (the risk benchmarks) and ``cli``. It needs
``pip install "sb3-rsreinforce[experiments]"`` (SciPy, Matplotlib, PyYAML), and nothing in the core library imports
it.
"""

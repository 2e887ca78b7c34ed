"""
The studies of sb3-rsreinforce (many seeds, summaries, figures) and the runner they share: a distribution of its
own, ``rsreinforce-experiments``, beside the library, as rl_zoo3 is beside Stable-Baselines3.

    python -m rsreinforce_experiments STUDY [options]      # python -m rsreinforce_experiments --help

- :mod:`~rsreinforce_experiments.studies`: every study, one module each with the same surface (its runs, how
  one run trains and measures, how the records become a summary and figures): ``reproduce`` and ``one-episode``
  (:mod:`~rsreinforce_experiments.studies.paper`), ``risky-path``, ``robustness``, ``defaults``,
  ``learning``, ``zoo-check``, ``gaussian-choice`` and the rest of ``--help``'s list. A new study is a new module
  there and a line in ``STUDIES``.
- :mod:`~rsreinforce_experiments.study`: the shapes of a run and of a study, all that the runner knows.
- :mod:`~rsreinforce_experiments.runner` and :mod:`~rsreinforce_experiments.backends`: training runs of
  any study in worker processes (``local``) or Ray tasks (``ray``), each written atomically to its own file, resumed
  by name, read back.
- :mod:`~rsreinforce_experiments.statistics`: IQM, bootstrap intervals, smoothing, episodes to threshold.
- :mod:`~rsreinforce_experiments.zoo_runs`: training and evaluating through the RL Zoo, as a user does.
- :mod:`~rsreinforce_experiments.cli`: the command line.

Install it from a clone with ``pip install ./experiments`` (it brings ``sb3-rsreinforce[zoo]``, SciPy, Matplotlib and
PyYAML; ``./experiments[ray]`` for ``--backend ray``, ``./experiments[highway]`` for the highway study). The library
imports nothing from it. Micro-benchmarks (throughput, estimator variance, bandit stability) are not studies: they live in
the repository's ``benchmarks/``.
"""

__version__ = "0.4.0.dev0"

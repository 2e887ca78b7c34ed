"""
The research side of the package: studies (many seeds, summaries, figures) and the runner they share.

    python -m sb3_rsreinforce.experiments STUDY [options]      # python -m sb3_rsreinforce.experiments --help

- :mod:`~sb3_rsreinforce.experiments.studies`: every study, one module each with the same surface (its runs, how
  one run trains and measures, how the records become a summary and figures): ``reproduce`` and ``one-episode``
  (:mod:`~sb3_rsreinforce.experiments.studies.paper`), ``risky-path``, ``robustness``, ``defaults``,
  ``learning``, ``zoo-check`` and ``gaussian-choice``. A new study is a new module there and a line in ``STUDIES``.
- :mod:`~sb3_rsreinforce.experiments.study`: the shapes of a run and of a study, all that the runner knows.
- :mod:`~sb3_rsreinforce.experiments.runner` and :mod:`~sb3_rsreinforce.experiments.backends`: training runs of
  any study in worker processes (``local``) or Ray tasks (``ray``), each written atomically to its own file, resumed
  by name, read back.
- :mod:`~sb3_rsreinforce.experiments.statistics`: IQM, bootstrap intervals, smoothing, episodes to threshold.
- :mod:`~sb3_rsreinforce.experiments.zoo_runs`: training and evaluating through the RL Zoo, as a user does.
- :mod:`~sb3_rsreinforce.experiments.cli`: the command line.

It needs ``pip install "sb3-rsreinforce[experiments]"`` (SciPy, Matplotlib, PyYAML), and nothing in the core
library imports it. Micro-benchmarks (throughput, estimator variance, bandit stability) are not studies: they live in
the repository's ``benchmarks/``.
"""

"""zoo_runs reads what a failed zoo training printed: the guard's line and the steps recorded before it."""

from rsreinforce_experiments import zoo_runs


def test_the_guards_line_and_the_steps_before_it_are_read_from_stderr():
    stderr = (
        "rl_zoo3 prints its own lines first\n"
        "rsreinforce-zoo train: error: ExponentialWeightError: overflow (beta=50.0, max |beta * R| = 1e3)\n"
        "rsreinforce-zoo train: removed logs/rsreinforce/CartPole-v1_1: no model was saved "
        "(its Monitor files had recorded 412 steps)\n"
    )
    assert zoo_runs.diverged(stderr) == "overflow (beta=50.0, max |beta * R| = 1e3)"
    assert zoo_runs.steps_before(stderr) == 412
    assert zoo_runs.diverged("a run that finished\n") is None and zoo_runs.steps_before(None) == 0

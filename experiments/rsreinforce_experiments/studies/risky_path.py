"""
Benchmark 2a: a risky path in a sequential task, checked against exact dynamic programming.

``SlipperyGridEnv``'s default layout has a short route along hazards and a longer safe one. The exact DP of the
exponential criterion (:mod:`sb3_rsreinforce.envs.grid_dp`) says which is optimal for each beta: the short one above
beta = -0.1316, the safe one below (down to about -0.9). Each run trains RSReinforce with one weight arm at one beta,
then measures:

- the learned route: the path of the deterministic policy from the start when nothing slips, against the DP's;
- the exact certainty equivalent of the trained (stochastic) policy at the run's beta, over the episodes' 30 steps,
  and its regret against the DP's policy, both by backups through the exact dynamics (no sampling noise);
- with sampled actions (the policy that was trained), ``EVAL_EPISODES`` episodes: the mean return, CVaR_0.1 and the
  hazard rate.

Arms: RSReinforce with each of its weight options, ``raw`` (the paper's ``beta * exp(beta * R_t)``), ``centred``
(``baseline=beta``: ``beta * expm1(beta * R_t)``) and ``value`` (a learned value baseline); and ``rsppo``
(:class:`~sb3_rsreinforce.RSPPO` with PPO's defaults and ``gamma = 1``, the DP's criterion), ``rsppo_tilt``
(the same with ``tilting_weight=True``, the exact gradient's factor) and ``rsppo_minibatch`` (the same with
``minibatch_rescaling=True``, PPO's per-minibatch rescalings); ``rsdqn`` (:class:`~sb3_rsreinforce.RSDQN` with ``gamma = 1``,
DQN's defaults but a learning rate of 1e-3, a target update every 500 steps and exploration over the first 30% of the
run, for 60k steps where DQN's are for Atari's 1e7; its trained policy is the epsilon-greedy one that ``predict``
samples, epsilon 0.05); ``rsqrdqn`` (:class:`~sb3_rsreinforce.RSQRDQN` with ``gamma = 1`` and its defaults, which are
those three; its epsilon-greedy policy's epsilon is QR-DQN's 0.01).
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, write_summary

HELP = "benchmark 2a: learned routes on SlipperyGridEnv against the exact DP"
OUT = "runs/risky_path"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

DEFAULT_ARMS = ("raw", "centred", "value")
ARMS = (*DEFAULT_ARMS, "rsppo", "rsppo_tilt", "rsppo_minibatch", "rsdqn", "rsqrdqn")
SAME_AT_BETA_ZERO = ("centred", "rsppo_tilt", "rsppo_minibatch")
"""Arms that are another arm's runs at beta 0 (``raw``'s, or ``rsppo``'s, which runs ``PPO.train`` there)."""
BETAS = (0.1, 0.0, -0.05, -0.1, -0.2, -0.3, -0.5)
ENV_KWARGS: dict[str, Any] = {"max_steps": 30}
"""The default layout, slip and rewards; episodes truncated at 30 steps (the DP's routes take 4 and 6)."""
TIMESTEPS = 60_000
EVAL_EPISODES = 200
CVAR_ALPHA = 0.1


def arm_kwargs(arm: str, beta: float) -> dict[str, Any]:
    """The arm's algorithm's keyword arguments: the library's defaults, the run's beta, and the arm's own."""
    own: dict[str, Any] = {
        "raw": {"baseline": None},  # the paper's weights (the library's default baseline is "beta" since 2a ran)
        "centred": {"baseline": beta},
        "value": {"baseline": "value"},
        "rsppo": {"gamma": 1.0},
        "rsppo_tilt": {"gamma": 1.0, "tilting_weight": True},
        "rsppo_minibatch": {"gamma": 1.0, "minibatch_rescaling": True},
        "rsppo_entropy": {"gamma": 1.0, "ent_coef": 0.01},
        "rsppo_unnormalised": {"gamma": 1.0, "normalize_advantage": False},
        # DQN's defaults are Atari's (1e7 steps): a target update every 1e4 steps is 6 in a run here
        "rsdqn": {"gamma": 1.0, "learning_rate": 1e-3, "target_update_interval": 500, "exploration_fraction": 0.3},
        "rsqrdqn": {"gamma": 1.0},  # RSQRDQN's defaults are rsdqn's three
    }
    return {"beta": beta, **own[arm]}


def arm_model(arm: str, beta: float, seed: int, env: Any) -> Any:
    """:return: the arm's model (RSReinforce, RSPPO, RSDQN or RSQRDQN with :func:`arm_kwargs`) on ``env``, on the CPU"""
    from sb3_rsreinforce import RSDQN, RSPPO, RSReinforce

    algorithm: Any = RSPPO if arm.startswith("rsppo") else RSDQN if arm == "rsdqn" else RSReinforce
    if arm == "rsqrdqn":
        from sb3_rsreinforce import RSQRDQN as algorithm
    return algorithm("MlpPolicy", env, seed=seed, device="cpu", **arm_kwargs(arm, beta))


@dataclass(frozen=True)
class PathRun:
    """One RSReinforce run on the risky path."""

    arm: str
    beta: float
    seed: int
    timesteps: int = TIMESTEPS

    @property
    def name(self) -> str:
        return f"{self.arm}__beta{self.beta:+g}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / "risky_path" / f"{self.name}.json"

    def kwargs(self) -> dict[str, Any]:
        """The algorithm's keyword arguments: :func:`arm_kwargs`."""
        return arm_kwargs(self.arm, self.beta)

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_measure(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return len(record.get("returns", [])) == EVAL_EPISODES and "route" in record


def policy_probabilities(model: Any, n_cells: int) -> np.ndarray:
    """
    The trained policy's action probabilities in every cell (one-hot observations), ``(n_cells, 4)``: its
    distribution's, or for a Q-network the epsilon-greedy policy that ``predict(deterministic=False)`` samples.
    """
    import torch as th

    with th.no_grad():
        observations = th.eye(n_cells, device=model.device)
        if (q_values := critic_values(model, observations)) is not None:
            greedy = q_values.argmax(dim=1).cpu().numpy()
            probabilities = np.full((n_cells, 4), model.exploration_rate / 4)
            probabilities[np.arange(n_cells), greedy] += 1 - model.exploration_rate
            return probabilities
        return model.policy.get_distribution(observations).distribution.probs.cpu().numpy().astype(np.float64)


def critic_values(model: Any, observations: Any) -> Any:
    """
    A value critic's ``Q(s, a)`` of each move, ``(batch, 4)``: RSDQN's Q-network, or the certainty equivalent of
    RSQRDQN's quantiles; None for a policy-gradient model.
    """
    import torch as th

    with th.no_grad():
        if hasattr(model, "quantile_net"):
            return model.certainty_equivalents(observations)
        return model.q_net(observations) if hasattr(model, "q_net") else None


def start_q_values(model: Any, grid: Any) -> list[float] | None:
    """A value critic's values (:func:`critic_values`) of the four moves at the start (None for a policy-gradient model)."""
    import torch as th

    observation = th.zeros((1, grid.n_cells), device=model.device)
    observation[0, grid.start] = 1.0
    q_values = critic_values(model, observation)
    return None if q_values is None else [float(v) for v in q_values[0].cpu()]


def train_and_measure(run: PathRun) -> dict[str, Any]:
    """
    Train one run, then measure its route, exact certainty equivalent and sampled returns.

    :param run: the arm, beta, seed and budget
    :return: the run's record (``"spec"``, the measurements, and the evaluation's returns and lengths)
    """
    import torch as th
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_rsreinforce.common.risk import cvar
    from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp

    th.set_num_threads(1)
    start = time.perf_counter()
    model = arm_model(run.arm, run.beta, run.seed, Monitor(SlipperyGridEnv(**ENV_KWARGS)))
    model.learn(run.timesteps)
    grid = SlipperyGridEnv(**ENV_KWARGS)
    probabilities = policy_probabilities(model, grid.n_cells)
    greedy = np.argmax(probabilities, axis=1)
    _, dp_policy = grid_dp.solve(grid, run.beta)
    hazards = []

    def count_hazards(local: dict[str, Any], _: dict[str, Any]) -> None:
        if local["done"]:
            hazards.append(bool(local["info"].get("hazard", False)))

    eval_env = Monitor(SlipperyGridEnv(**ENV_KWARGS))
    eval_env.reset(seed=10_000 + run.seed)
    episode_returns, lengths = evaluate_policy(
        model, eval_env, EVAL_EPISODES, deterministic=False, return_episode_rewards=True, callback=count_hazards
    )
    returns = np.asarray(episode_returns, dtype=np.float64)
    horizon = grid.max_steps  # the episodes are truncated: so are their exact values
    exact = float(grid_dp.policy_value(grid, probabilities, run.beta, horizon)[grid.start])
    optimum = float(grid_dp.policy_value(grid, dp_policy, run.beta, horizon)[grid.start])
    return {
        "spec": asdict(run),
        "kwargs": run.kwargs(),
        "seconds": round(time.perf_counter() - start, 2),
        "route": grid_dp.route_name(grid, greedy),
        "dp_route": grid_dp.route_name(grid, dp_policy),
        "exact_ce": exact,
        "dp_ce": optimum,
        "start_probabilities": probabilities[grid.start].tolist(),
        **({"start_q_values": q_values} if (q_values := start_q_values(model, grid)) is not None else {}),
        "returns": returns.tolist(),
        "lengths": np.asarray(lengths, dtype=int).tolist(),
        "hazard_rate": float(np.mean(hazards)),
        "cvar": float(cvar(returns, CVAR_ALPHA)),
    }


RUN = PathRun


def build_runs(
    arms: Sequence[str], betas: Sequence[float], seeds: int, timesteps: int = TIMESTEPS, first_seed: int = 0
) -> list[PathRun]:
    """Every run: per arm, beta and seed (the arms of ``SAME_AT_BETA_ZERO`` are left out at beta 0)."""
    return [
        PathRun(arm, float(beta), seed, timesteps)
        for arm in arms
        for beta in betas
        if not (arm in SAME_AT_BETA_ZERO and beta == 0)
        for seed in range(first_seed, first_seed + seeds)
    ]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Seeds, arms, betas and the training budget."""
    add_seed_arguments(parser, 10)
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(DEFAULT_ARMS))
    parser.add_argument("--betas", nargs="+", type=float, default=list(BETAS))
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS, help="training steps per run")


def runs(args: argparse.Namespace) -> list[PathRun]:
    """:return: :func:`build_runs` of the arguments"""
    return build_runs(args.arms, args.betas, args.seeds, args.timesteps, args.first_seed)


def switch_beta(tolerance: float = 1e-4) -> float:
    """
    The beta where the DP's optimal route switches from short to safe on the study's layout, by bisection on
    [-0.5, 0] (:func:`~sb3_rsreinforce.envs.grid_dp.switch_beta`).

    :param tolerance: width of the final bracket
    """
    from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp

    switch = grid_dp.switch_beta(SlipperyGridEnv(**ENV_KWARGS), tolerance=tolerance)
    assert switch is not None, "the default layout switches routes in [-0.5, 0]"
    return switch


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per (arm, beta): routes, the share matching the DP, and IQMs with 95% bootstrap intervals over seeds."""
    from rsreinforce_experiments.statistics import iqm_with_interval

    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for record in records:
        groups.setdefault((record["spec"]["arm"], record["spec"]["beta"]), []).append(record)
    summary: dict[str, Any] = {}
    for (arm, beta), group in sorted(groups.items(), key=lambda item: (ARMS.index(item[0][0]), -item[0][1])):
        routes = [r["route"] for r in group]
        summary[f"{arm} (beta = {beta:g})"] = {
            "arm": arm,
            "beta": beta,
            "seeds": len(group),
            "dp_route": group[0]["dp_route"],
            "dp_ce": group[0]["dp_ce"],
            "routes": {name: routes.count(name) for name in ("short", "safe", "other")},
            "matches_dp": sum(r["route"] == r["dp_route"] for r in group),
            "regret": iqm_with_interval([r["dp_ce"] - r["exact_ce"] for r in group]),
            "mean": iqm_with_interval([float(np.mean(r["returns"])) for r in group]),
            "cvar": iqm_with_interval([r["cvar"] for r in group]),
            "hazard_rate": iqm_with_interval([r["hazard_rate"] for r in group]),
            "p_up_at_start": float(np.median([r["start_probabilities"][0] for r in group])),
            "seconds": float(sum(r["seconds"] for r in group)),
        }
    return summary


def summary_markdown(summary: dict[str, Any], switch: float) -> str:
    """
    :param summary: :func:`summarize`'s output
    :param switch: the DP's switching beta, for the header
    :return: the Markdown table of ``summary.md``
    """

    from rsreinforce_experiments.statistics import interval_cell

    def cell(metric: dict[str, float], digits: int = 2) -> str:
        return interval_cell(metric, digits)

    lines = [
        f"DP switch: the optimal route is short above beta = {switch:.4f} and safe below.",
        "IQM over seeds [95% bootstrap interval]. On the DP's route: the seeds whose learned route is the DP's (named).",
        "Regret: the DP optimum's certainty equivalent minus the trained policy's, exact, at the run's beta.",
        f"Mean, CVaR_{CVAR_ALPHA:g} and hazard rate: {EVAL_EPISODES} episodes with sampled actions.",
        "P(up) at the start: the trained policy's probability of the safe route's first move (median over seeds).",
        "",
        "| arm | beta | on the DP's route | routes short/safe/other | regret (CE) | mean | CVaR_0.1 | hazard rate |"
        " P(up) at the start |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        routes = "/".join(str(row["routes"][name]) for name in ("short", "safe", "other"))
        lines.append(
            f"| {row['arm']} | {row['beta']:g} | {row['matches_dp']}/{row['seeds']}\u00a0({row['dp_route']}) | {routes} |"
            f" {cell(row['regret'])} | {cell(row['mean'], 1)} | {cell(row['cvar'], 1)} | {cell(row['hazard_rate'], 3)} |"
            f" {row['p_up_at_start']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], switch: float, path: Path) -> None:
    """Three panels over beta, one line per arm: share of seeds on the DP route, CE regret, hazard rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(14, 4), sharex=True, layout="constrained")
    drawn = [arm for arm in ARMS if any(row["arm"] == arm for row in summary.values())]
    for order, arm in enumerate(drawn):
        rows = sorted((row for row in summary.values() if row["arm"] == arm), key=lambda row: row["beta"])
        betas = [row["beta"] for row in rows]
        # each arm drawn thinner than the one before, so that equal values leave the earlier arm visible around it
        style = {"marker": "o", "markersize": max(9 - 2 * order, 3), "linewidth": max(3 - 0.75 * order, 1)}
        (line,) = axes[0].plot(betas, [row["matches_dp"] / row["seeds"] for row in rows], label=arm, **style)
        for axis, metric in ((axes[1], "regret"), (axes[2], "hazard_rate")):
            values = np.array([[row[metric]["iqm"], row[metric]["ci_low"], row[metric]["ci_high"]] for row in rows])
            error = [values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]]
            axis.errorbar(betas, values[:, 0], yerr=error, capsize=3, elinewidth=1, color=line.get_color(), **style)
    titles = ("learned route = DP route", "regret (DP CE - trained CE)", "hazard rate (sampled actions)")
    ylabels = ("fraction of seeds", "certainty equivalent, return units", "falls per episode")
    for axis, title, ylabel in zip(axes, titles, ylabels, strict=True):
        axis.axvline(switch, color="grey", linestyle=":", linewidth=1)
        axis.set_title(title)
        axis.set_xlabel("beta")
        axis.set_ylabel(ylabel)
        axis.grid(alpha=0.3)
    axes[0].set_ylim(-0.05, 1.05)
    figure.legend(loc="outside right center", title="arm")
    figure.suptitle(f"Risky path (SlipperyGridEnv): the DP's route switches short -> safe at beta = {switch:.3f} (dotted)")
    figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``risky_path.png`` in ``out``."""
    switch = switch_beta()
    summary = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    write_summary(out, summary_markdown(summary, switch), {"switch_beta": switch, "groups": summary})
    plot(summary, switch, out / "risky_path.png")
    return summary

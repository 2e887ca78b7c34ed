"""
``rsreinforce-zoo risk-eval``: the risk of models trained with the RL Zoo (by ``rsreinforce-zoo`` or plain rl_zoo3).

    rsreinforce-zoo risk-eval --algo rsreinforce ppo --env CartPole-v1 -f logs [--exp-id 0] -n 100 \\
        [--perturb length=0.5,1.0,2.0] [--deterministic] [-o risk_eval]

Each model is loaded the way rl_zoo3's ``enjoy`` loads it (its saved hyperparameters, env kwargs and VecNormalize
statistics), evaluated with :func:`sb3_rsreinforce.common.evaluation.evaluate_risk` on the nominal env and on every
value of every ``--perturb NAME=V1,V2,...`` (one parameter at a time, :mod:`sb3_rsreinforce.envs.perturbation`),
and reported as a table, ``OUT/risk_eval.json`` and ``OUT/risk_eval.png`` (the empirical CDF of the returns of
every model, one panel per env setting, a row per perturbed parameter). A value equal to the env's own is the nominal
setting, evaluated once. ``--algo``, ``--exp-id`` and ``-f`` take one value or one per model; ``--exp-id 0`` is the
latest experiment, and the table, the JSON and the figure name the one it resolved to.

With two or more models it also writes ``OUT/frontier.png`` and the JSON's ``frontier``: on the nominal env, one
point per algorithm and beta (the models of one algorithm and beta are its seeds: the IQM over them, with a 95%
bootstrap interval), mean return against CVaR at ``--frontier-alpha``; and, where ``--failure-below R`` (a return
below R) or ``--failure-info KEY`` (the last step's ``info[KEY]`` set) says what a failure is, the failure rate.
"""

import argparse
import importlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rsreinforce.common.checks import check_env_id
from sb3_rsreinforce.common.evaluation import RiskReport, evaluate_risk
from sb3_rsreinforce.common.vec_env import VEC_ENVS

PERTURBATION_WRAPPER = "sb3_rsreinforce.envs.perturbation.PhysicsPerturbation"


def parse_perturbation(text: str) -> tuple[str, list[Any]]:
    """``"length=0.5,1,2"`` -> ``("length", [0.5, 1.0, 2.0])``; ``true``/``false`` are bools."""
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise argparse.ArgumentTypeError(f"--perturb takes NAME=V1,V2,... got {text!r}")
    parsed: list[Any] = []
    for value in values.split(","):
        if value.lower() in ("true", "false"):
            parsed.append(value.lower() == "true")
            continue
        try:
            parsed.append(float(value))
        except ValueError:
            raise argparse.ArgumentTypeError(f"--perturb {name}: {value!r} is not a number (nor true/false)") from None
    return name, parsed


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="rsreinforce-zoo risk-eval", description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", nargs="+", default=["rsreinforce"], help="one per model, or one for all")
    parser.add_argument("--env", required=True, help="the env id the models were trained on")
    parser.add_argument("-f", "--folder", nargs="+", default=["logs"], help="rl_zoo3 log folder(s)")
    parser.add_argument("--exp-id", nargs="+", type=int, default=[0], help="experiment id(s); 0: the latest")
    parser.add_argument("-n", "--n-episodes", type=int, default=100, help="evaluation episodes per model and setting")
    parser.add_argument("--perturb", action="append", type=parse_perturbation, default=[], help="NAME=V1,V2,...")
    parser.add_argument("--deterministic", action="store_true", help="deterministic actions (default: sampled)")
    parser.add_argument("--betas", nargs="*", type=float, default=None, help="certainty-equivalent betas")
    parser.add_argument("--alphas", nargs="+", type=float, default=[0.05, 0.1, 0.25], help="VaR/CVaR tail fractions")
    parser.add_argument("--frontier-alpha", type=float, default=0.1, help="the CVaR tail fraction of the frontier")
    failure = parser.add_mutually_exclusive_group()
    failure.add_argument("--failure-below", type=float, default=None, help="a failure is an episode whose return is below R")
    failure.add_argument(
        "--failure-info", default=None, metavar="KEY", help="a failure is an episode ending with info[KEY] set"
    )
    parser.add_argument("--n-envs", type=int, default=1, help="test envs stepped together")
    parser.add_argument(
        "--vec-env", choices=VEC_ENVS, default="dummy", help="gymnasium: its native vector env where the env has one"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, default=Path("risk_eval"), help="folder for the JSON and PNG")
    args = parser.parse_args(argv)
    n_models = max(len(args.algo), len(args.folder), len(args.exp_id))
    for name in ("algo", "folder", "exp_id"):
        values = getattr(args, name)
        if len(values) not in (1, n_models):
            parser.error(f"--{name.replace('_', '-')} takes one value or one per model ({n_models}), got {len(values)}")
        setattr(args, name, values * n_models if len(values) == 1 else values)
    if args.n_episodes < 1:
        parser.error(f"-n must be >= 1, got {args.n_episodes}")
    if args.n_envs < 1:
        parser.error(f"--n-envs must be >= 1, got {args.n_envs}")
    if not 0 < args.frontier_alpha <= 1:
        parser.error(f"--frontier-alpha must be in (0, 1], got {args.frontier_alpha}")
    try:
        check_env_id(args.env)
    except ValueError as error:
        parser.error(str(error))
    args.alphas = sorted({*args.alphas, args.frontier_alpha})
    return args


def resolve_exp_id(algo: str, env_id: str, folder: str, exp_id: int) -> int:
    """
    :return: the experiment ``exp_id`` names: itself, or for 0 the latest one in ``folder`` (rl_zoo3's rule)
    :raises ValueError: for 0, if ``folder`` holds no experiment of ``algo`` on ``env_id``
    """
    from rl_zoo3.utils import EnvironmentName, get_latest_run_id

    if exp_id != 0:
        return exp_id
    latest = get_latest_run_id(os.path.join(folder, algo), EnvironmentName(env_id))
    if latest == 0:
        raise ValueError(f"no {algo} experiment on {env_id} in {os.path.join(folder, algo)}")
    return latest


def load(
    algo: str,
    env_id: str,
    folder: str,
    exp_id: int,
    perturbation: dict[str, Any],
    seed: int,
    n_envs: int = 1,
    vec_env: str = "dummy",
) -> tuple[Any, Any]:
    """
    The model and its test env, as rl_zoo3's ``enjoy`` builds them (with the perturbation as an env wrapper).

    :param n_envs: copies of the test env (a VecEnv of several evaluates the same episodes in fewer, batched steps)
    :param vec_env: one of :data:`~sb3_rsreinforce.common.vec_env.VEC_ENVS` (``"dummy"``: rl_zoo3's DummyVecEnv);
        ``"gymnasium"`` steps CartPole-v1 and Acrobot-v1 in one batched computation, perturbed physics included
    :raises ValueError: for another ``vec_env``
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {', '.join(VEC_ENVS)}, got {vec_env!r}")
    import yaml
    from rl_zoo3 import ALGOS, create_test_env, get_saved_hyperparams
    from stable_baselines3.common.vec_env import DummyVecEnv
    from rl_zoo3.utils import EnvironmentName, get_model_path

    from sb3_rsreinforce.common.vec_env import vec_env_from_env_fns

    env_name = EnvironmentName(env_id)
    exp_id = resolve_exp_id(algo, env_id, folder, exp_id)  # rl_zoo3 would print "Loading latest..." on every call
    _, model_path, log_path = get_model_path(exp_id, folder, algo, env_name)
    hyperparams, stats_path = get_saved_hyperparams(os.path.join(log_path, env_name), norm_reward=False, test_mode=True)
    env_kwargs = hyperparams.pop("env_kwargs", None) or {}
    args_path = Path(log_path) / env_name / "args.yml"
    if args_path.is_file():
        saved = yaml.load(args_path.read_text(), Loader=yaml.UnsafeLoader)  # rl_zoo3's own file
        env_kwargs = saved.get("env_kwargs") or env_kwargs
        for package in saved.get("gym_packages") or []:  # train's --gym-packages, which registered the env
            importlib.import_module(package)
    if perturbation:
        wrappers = hyperparams.get("env_wrapper") or []
        wrappers = wrappers if isinstance(wrappers, list) else [wrappers]
        hyperparams["env_wrapper"] = [*wrappers, {PERTURBATION_WRAPPER: perturbation}]
    # In this process (small envs gain nothing from subprocesses). rl_zoo3 calls vec_env_cls(env_fns) as
    # make_vec_env does, so a function that returns a VecEnv serves as well as a class.
    vec_env_cls: Any = DummyVecEnv if vec_env == "dummy" else vec_env_from_env_fns
    env = create_test_env(
        env_name.gym_id,
        n_envs=n_envs,
        stats_path=stats_path,
        seed=seed,
        log_dir=None,
        should_render=False,
        hyperparams=hyperparams,
        env_kwargs=env_kwargs,
        vec_env_cls=vec_env_cls,
    )
    custom_objects = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    model = ALGOS[algo].load(model_path, device="cpu", custom_objects=custom_objects)
    return model, env


def nominal_values(env: Any, names: Sequence[str]) -> dict[str, Any]:
    """
    The unperturbed values of the parameters ``names`` in the (vectorised) test env ``env``.

    :raises ValueError: a name the env does not have (the message lists the valid ones)
    """
    from sb3_rsreinforce.envs.perturbation import physics

    return physics(env.get_attr("unwrapped", indices=[0])[0], *names)


def settings(perturbations: list[tuple[str, list[Any]]], nominal: dict[str, Any]) -> list[dict[str, Any]]:
    """
    The nominal env, then one setting per value of each perturbed parameter, less the values equal to the nominal
    one (those are the nominal setting: it is evaluated once).
    """
    return [{}] + [{name: value} for name, values in perturbations for value in values if value != nominal[name]]


def setting_label(setting: dict[str, Any]) -> str:
    return "nominal" if not setting else ", ".join(f"{name}={value:g}" for name, value in setting.items())


def plot_ecdfs(
    results: list[dict[str, Any]], perturbations: list[tuple[str, list[Any]]], nominal: dict[str, Any], output: Path
) -> None:
    """
    The empirical CDF of each model's returns, one panel per env setting: a row per perturbed parameter, its values
    in order with the nominal one in its place (the nominal env's returns, marked so), all on one x-scale with tick
    labels on every panel; the legend beside the panels.
    """
    from matplotlib.figure import Figure

    rows: list[list[tuple[str, dict[str, Any]]]] = []  # per parameter: (title, setting) of each panel
    for name, values in perturbations:
        row = []
        for value in sorted({*values, nominal[name]}):
            is_nominal = value == nominal[name]
            row.append((f"{name}={value:g}" + (" (nominal)" if is_nominal else ""), {} if is_nominal else {name: value}))
        rows.append(row)
    rows = rows or [[("nominal", {})]]
    columns = max(len(row) for row in rows)
    figure = Figure(figsize=(3.6 * columns + 2.4, 3.0 * len(rows) + 0.5), layout="constrained")
    grid = figure.subplots(len(rows), columns, squeeze=False, sharex=True, sharey=True)
    for row, panels in zip(grid, rows, strict=True):
        for axis, (title, setting) in zip(row, panels, strict=False):
            for result in results:
                if result["perturbation"] == setting:
                    returns = np.sort(result["report"]["returns"])
                    axis.step(returns, np.arange(1, len(returns) + 1) / len(returns), where="post", label=result["model"])
            axis.set_title(title, fontsize=10)
            axis.tick_params(labelbottom=True, labelleft=True)  # shared scales, but every panel readable alone
            axis.set_xlabel("episode return")
            axis.grid(alpha=0.3)
        row[0].set_ylabel("fraction of episodes\nwith return <= x")
        for axis in row[len(panels) :]:
            axis.set_visible(False)  # a parameter with fewer values than another
    handles, names = grid[0][0].get_legend_handles_labels()
    figure.legend(handles, names, loc="outside right upper", fontsize="small", title="model")
    figure.savefig(output, dpi=110)


def failure_label(failure_below: float | None, failure_info: str | None) -> str | None:
    """What a failure is, in words (None: not defined)."""
    if failure_below is not None:
        return f"return < {failure_below:g}"
    return None if failure_info is None else f"info[{failure_info!r}] set"


def failure_rate(report: dict[str, Any], failure_below: float | None, failure_info: str | None) -> float | None:
    """The fraction of a report's episodes that failed (None where no failure is defined)."""
    if failure_below is not None:
        return float(np.mean(np.asarray(report["returns"]) < failure_below))
    if failure_info is not None:
        return float(np.mean(report["info_flags"]))
    return None


def frontier_points(
    results: list[dict[str, Any]], alpha: float, failure_below: float | None = None, failure_info: str | None = None
) -> list[dict[str, Any]]:
    """
    The frontier on the nominal env: per algorithm and beta (its models are its seeds), in the order they came, the
    IQM over seeds of the mean return, of CVaR_alpha and of the failure rate, each with its 95% bootstrap interval.
    """
    from sb3_rsreinforce.common.statistics import iqm_with_interval

    groups: dict[tuple[str, float | None], list[dict[str, Any]]] = {}
    for row in results:
        if not row["perturbation"]:
            groups.setdefault((row["algo"], row["beta"]), []).append(row)
    points = []
    for (algo, beta), rows in groups.items():
        rates = [failure_rate(row["report"], failure_below, failure_info) for row in rows]
        points.append(
            {
                "label": algo if beta is None else f"{algo}, beta={beta:g}",
                "algo": algo,
                "beta": beta,
                "seeds": len(rows),
                "models": [row["model"] for row in rows],
                "mean": iqm_with_interval([row["report"]["mean"] for row in rows]),
                "cvar": iqm_with_interval([row["report"]["cvar"][f"{alpha:g}"] for row in rows]),
                "failure_rate": None if rates[0] is None else iqm_with_interval(rates),
            }
        )
    return points


def plot_frontier(points: list[dict[str, Any]], alpha: float, failure: str | None, output: Path) -> None:
    """Mean return against CVaR_alpha, one marker per point with its seed intervals; beside it the failure rate."""
    from matplotlib.figure import Figure

    panels = 2 if failure is not None else 1
    figure = Figure(figsize=(5.0 * panels + 2.6, 4.2), layout="constrained")
    axes = figure.subplots(1, panels, squeeze=False, sharex=True)[0]
    markers = "osD^vP*Xh<>"
    for index, point in enumerate(points):
        style = {"marker": markers[index % len(markers)], "color": f"C{index % 10}", "capsize": 3, "linestyle": "none"}
        x = point["mean"]
        xerr = [[x["iqm"] - x["ci_low"]], [x["ci_high"] - x["iqm"]]]
        for axis, metric in zip(axes, ("cvar", "failure_rate"), strict=False):
            y = point[metric]
            yerr = [[y["iqm"] - y["ci_low"]], [y["ci_high"] - y["iqm"]]]
            label = f"{point['label']} ({point['seeds']} seed{'s' if point['seeds'] > 1 else ''})"
            axis.errorbar([x["iqm"]], [y["iqm"]], xerr=xerr, yerr=yerr, label=label, **style)
    axes[0].set(xlabel="mean return (episode return)", ylabel=f"CVaR_{alpha:g} (mean of the worst {alpha:.0%} of returns)")
    axes[0].set_title("mean against tail\nup and right is better", fontsize=10)
    if failure is not None:  # two lines each: a long failure name stays over its panel, clear of the legend
        axes[1].set(xlabel="mean return (episode return)", ylabel="failure rate (fraction of episodes)")
        axes[1].set_title(f"failure: {failure}\ndown and right is better", fontsize=10)
        axes[1].tick_params(labelbottom=True)
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.margins(0.15)  # no marker on the frame
    handles, names = axes[0].get_legend_handles_labels()
    figure.legend(handles, names, loc="outside right upper", fontsize="small", title="algorithm, beta")
    figure.savefig(output, dpi=110)


def main(argv: Sequence[str]) -> None:
    """Evaluate every model in every setting; print the table, write the JSON and the PNG."""
    args = parse_args(argv)
    results: list[dict[str, Any]] = []
    names = [name for name, _ in args.perturb]
    nominal: dict[str, Any] = {}
    for algo, folder, given_id in zip(args.algo, args.folder, args.exp_id, strict=True):
        exp_id = resolve_exp_id(algo, args.env, folder, given_id)
        print(f"{algo}: experiment {exp_id} of {os.path.join(folder, algo)}" + (" (the latest)" if given_id == 0 else ""))
        name = f"{algo} ({Path(folder).name}, exp {exp_id})" if len(set(args.folder)) > 1 else f"{algo} (exp {exp_id})"
        model, env = load(algo, args.env, folder, exp_id, {}, args.seed, args.n_envs, args.vec_env)
        nominal = nominal or nominal_values(env, names)
        for setting in settings(args.perturb, nominal):
            if setting:
                env.close()
                model, env = load(algo, args.env, folder, exp_id, setting, args.seed, args.n_envs, args.vec_env)
            report: RiskReport = evaluate_risk(
                model,
                env,
                args.n_episodes,
                args.deterministic,
                args.betas,
                args.alphas,
                seed=args.seed,
                info_key=args.failure_info,
            )
            results.append(
                {
                    "model": name,
                    "algo": algo,
                    "beta": None if getattr(model, "beta", None) is None else float(model.beta),
                    "exp_id": exp_id,
                    "setting": setting_label(setting),
                    "perturbation": setting,
                    "report": report.to_dict(),
                }
            )
        env.close()
    alpha = min(args.alphas)
    print(f"| model | setting | episodes | mean | std | min | VaR {alpha:g} | CVaR {alpha:g} |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in results:
        r = row["report"]
        print(
            f"| {row['model']} | {row['setting']} | {r['n_episodes']} | {r['mean']:.1f} | {r['std']:.1f} | {r['min']:.1f} "
            f"| {r['var'][f'{alpha:g}']:.1f} | {r['cvar'][f'{alpha:g}']:.1f} |"
        )
    args.output.mkdir(parents=True, exist_ok=True)
    document: dict[str, Any] = {"env": args.env, "nominal": nominal, "results": results}
    written = [args.output / "risk_eval.json", args.output / "risk_eval.png"]
    if len({row["model"] for row in results}) >= 2:
        failure = failure_label(args.failure_below, args.failure_info)
        points = frontier_points(results, args.frontier_alpha, args.failure_below, args.failure_info)
        document["frontier"] = {"alpha": args.frontier_alpha, "failure": failure, "points": points}
        for point in points:
            rate = "" if point["failure_rate"] is None else f", failure rate {point['failure_rate']['iqm']:.3f}"
            print(
                f"frontier: {point['label']}, seeds {point['seeds']}: mean {point['mean']['iqm']:.1f}, "
                f"CVaR {args.frontier_alpha:g} {point['cvar']['iqm']:.1f}{rate}"
            )
        plot_frontier(points, args.frontier_alpha, failure, args.output / "frontier.png")
        written.append(args.output / "frontier.png")
    (args.output / "risk_eval.json").write_text(json.dumps(document, indent=2))
    plot_ecdfs(results, args.perturb, nominal, args.output / "risk_eval.png")
    print("wrote " + ", ".join(str(path) for path in written))

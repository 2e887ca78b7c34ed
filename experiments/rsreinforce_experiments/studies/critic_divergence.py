"""
Why RSDQN's LinEx critic diverges on windy LunarLander at strong risk aversion: the critic's TD errors,
``exp(beta u)`` and the Q-values, measured on the replay buffer every ``PROBE_EVERY`` steps of training until the
guard (:class:`~sb3_rsreinforce.common.errors.ExponentialWeightError`) stops it or the budget ends.

Each run builds RSDQN as ``rsreinforce-zoo train`` does (the shipped ``LunarLander-v3`` entry of
``zoo_configs/rsdqn.yml``, with ``enable_wind=True`` and the run's beta; lunar-wind's arms), and trains it with a
probe: at each probe, ``PROBE_SAMPLES`` transitions drawn from the replay buffer with the probe's own generator
(training's random state is saved and restored around it), their DQN targets ``y`` (the run's target network) and
errors ``u = y - Q(s, a)``. Per probe: the quantiles of ``u``, the largest ``beta u``, ``log mean exp(beta u)``
(0 at the LinEx fixed point), the share of the LinEx gradient's weight ``|exp(beta u) - 1|`` that the largest 1% of
the transitions carry, the mean and largest ``Q(s, a)`` and the mean target, and the norm of the LinEx gradient on
that batch.

    python -m rsreinforce_experiments critic-divergence --seeds 3 --workers 2 \\
        --out docs/results/rsdqn/critic_divergence

Writes ``summary.json`` (per arm and beta: the seeds, how many diverged and at which step, and each seed's probes),
``summary.md`` and ``probes.png`` (per arm and seed: the largest and smallest ``u`` and the mean Q against steps).
"""

import argparse
import contextlib
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary

HELP = "RSDQN's critic on windy LunarLander, probed until it diverges (TD errors' tail, exp(beta u), Q drift)"
OUT = "runs/critic_divergence"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ENV = "LunarLander-v3"
ENV_KWARGS = {"enable_wind": True}
BETAS = (-0.081,)
"""lunar-wind's strongest RSDQN arm (``|beta| * scale`` 1, choose-beta's proposal), where 10 of 10 seeds diverged."""
ARMS: dict[str, dict[str, Any]] = {
    "linex": {},
    "normalized": {"normalize_weights": True},
    "double_q": {"double_q": True},
    "polyak": {"tau": 0.005, "target_update_interval": 1},
    "small_lr": {"learning_rate": 1e-4},
    "capped": {"critic_options": {"max_exponent": 3.0}},
    "preconditioned": {},
    "preconditioned_mean": {},
    "clipped_norm": {"clip_gradients": True},
    "proximal": {},
    "preconditioned_proximal": {},
    "cumulant_proximal": {},
    "cumulant": {},
    "rsdqn_remedy": {"critic_options": {"precondition": True, "proximal_weight": 1.0}},
    "rsdqn_remedy_clipped": {"critic_options": {"precondition": True, "precondition_clip": 1.0, "proximal_weight": 1.0}},
}
"""Each arm's RSDQN keyword arguments beyond the shipped entry's (``linex``: none): the LinEx weights divided by
their batch mean; double Q-learning's target; a Polyak-averaged target network in place of a copy every 250 steps;
a learning rate of 1e-4 in place of 6.3e-4; the LinEx loss linear past ``beta u = 3`` (weights at most e^3 = 20),
which moves the fixed point (measured on the tabular tasks in ``tests/test_rsdqn.py``); ``preconditioned``, a
prototype of this study's (:func:`precondition`), not an RSDQN option; ``preconditioned_mean``, the same with the
estimate fitted to the mean of ``beta u`` by least squares (a function of ``(s, a)`` still, so the fixed point stays);
``clipped_norm``, the gradient's norm clipped at DQN's ``max_grad_norm`` (10; a factor of the batch); ``proximal``, the
LinEx loss plus ``PROXIMAL_WEIGHT (Q(s, a) - Q_target(s, a))^2``, the target network's own value at ``(s, a)``
(zero wherever the online and target networks agree, so at any fixed point); ``preconditioned_proximal``, both;
``cumulant_proximal``, the same with the estimate in two parts: the mean of ``beta u`` by least squares, and what
``log E[exp(beta u)]`` adds to it (at least 0, by Jensen) fitted by ``exp()`` on the centred exponents; ``cumulant``,
that estimate without the proximal term; ``rsdqn_remedy``, RSDQN's own ``precondition=True, proximal_weight=1.0``
(what ``cumulant_proximal`` became, with the estimate's networks built fresh); ``rsdqn_remedy_clipped``, the same
with ``precondition_clip=1``: each ``(s, a)``'s expected pull clipped to 1 in units of ``beta u``."""
RETIRED = ("normalized", "clipped_norm")
"""Arms whose options this study measured not to help (2 of 3 seeds diverged with each, 3 of 3 without) and which
then left RSDQN (``normalize_weights``, ``clip_gradients``): their committed records are read and summarised, but they
are no longer trained."""
PROTOTYPES = {
    "preconditioned": ("exp", 0.0),
    "preconditioned_mean": ("mean", 0.0),
    "proximal": (None, 1.0),
    "preconditioned_proximal": ("exp", 1.0),
    "cumulant_proximal": ("cumulant", 1.0),
    "cumulant": ("cumulant", 0.0),
}
"""The arms whose model :func:`precondition` changes after the zoo builds it: the estimate's fit and the proximal
weight."""
TIMESTEPS = 20_000
"""lunar-wind's seeds diverged after 5k to 13k steps."""
PROBE_EVERY = 250
PROBE_SAMPLES = 4096
QUANTILES = (0.0, 0.001, 0.01, 0.5, 0.99, 1.0)
EXTREMES = 5


def probe(model: Any, rng: np.random.Generator) -> dict[str, Any]:
    """
    The critic's errors on ``PROBE_SAMPLES`` transitions of the replay buffer (see the module's docstring).

    :param model: an RSDQN with at least one transition stored
    :param rng: the probe's own generator (training's NumPy state is restored after the buffer's sampling)
    :return: one probe's numbers, rounded for the record
    """
    import torch as th

    from sb3_rsreinforce.common.entropic import critic_loss
    from sb3_rsreinforce.common.errors import ExponentialWeightError
    from sb3_rsreinforce.common.risk import certainty_equivalent

    buffer = model.replay_buffer
    indices = rng.integers(0, buffer.size(), size=PROBE_SAMPLES)
    state = np.random.get_state()
    try:
        data = buffer._get_samples(indices, env=model._vec_normalize_env)
    finally:
        np.random.set_state(state)
    targets = model.td_targets(data)
    q = th.gather(model.q_net(data.observations), dim=1, index=data.actions.long())
    errors = targets - q
    parameters = [p for p in model.q_net.parameters() if p.requires_grad]
    norm = None  # where the guard's error stops the LinEx loss, the probe keeps the exponent instead
    with contextlib.suppress(ExponentialWeightError):
        gradient = th.autograd.grad(critic_loss(errors, model.beta), parameters)
        norm = float(th.linalg.vector_norm(th.cat([g.double().ravel() for g in gradient])))
    q, targets = q.detach(), targets.detach()
    u = errors.detach().double().cpu().numpy().ravel()
    exponents = model.beta * u
    top = float(np.max(exponents))
    weights = np.abs(np.expm1(exponents))
    largest = np.sort(weights)[::-1][: max(1, PROBE_SAMPLES // 100)]
    return {
        "step": int(model.num_timesteps),
        "u_quantiles": [round(float(x), 3) for x in np.quantile(u, QUANTILES)],
        "max_beta_u": round(top, 3),
        "log_mean_exp_beta_u": round(model.beta * certainty_equivalent(u, model.beta), 4),
        "top1_weight_share": round(float(largest.sum() / weights.sum()), 4) if weights.sum() > 0 else 0.0,
        "q_mean": round(float(q.mean()), 3),
        "q_max": round(float(q.max()), 3),
        "target_mean": round(float(targets.mean()), 3),
        "grad_norm": None if norm is None else round(norm, 3),
        "extremes": extremes(u, data),
    }


def extremes(u: np.ndarray, data: Any) -> dict[str, list[list[float]]]:
    """
    The ``EXTREMES`` transitions of a probe with the smallest and the largest error: each ``[u, reward, done]``, to
    tell whether a crash's -100 (a terminal) or a bootstrapped step carries the tail.
    """
    rewards = data.rewards.cpu().numpy().ravel()
    dones = data.dones.cpu().numpy().ravel()
    order = np.argsort(u)
    pick = {"smallest": order[:EXTREMES], "largest": order[::-1][:EXTREMES]}
    return {
        side: [[round(float(u[i]), 2), round(float(rewards[i]), 2), float(dones[i])] for i in indices]
        for side, indices in pick.items()
    }


@dataclass(frozen=True)
class DivergenceRun:
    """RSDQN, one arm at one beta with one seed, on windy LunarLander with the probe."""

    arm: str
    beta: float
    seed: int
    timesteps: int = TIMESTEPS

    @property
    def name(self) -> str:
        return f"{self.arm}__beta{self.beta:g}__seed{self.seed}__{self.timesteps}steps"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.arm / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        from stable_baselines3.common.callbacks import BaseCallback

        from sb3_rsreinforce.common.errors import ExponentialWeightError

        model = build(self.beta, ARMS[self.arm], self.seed)
        if self.arm in PROTOTYPES:
            model = precondition(model, *PROTOTYPES[self.arm])
        probes: list[dict[str, Any]] = []
        rng = np.random.default_rng(10_000 + self.seed)

        class Probe(BaseCallback):
            def _on_step(self) -> bool:
                if self.num_timesteps % PROBE_EVERY == 0 and model.replay_buffer.size() > 0:
                    probes.append(probe(model, rng))
                return True

        start = time.perf_counter()
        error = None
        try:
            model.learn(self.timesteps, callback=Probe())
        except ExponentialWeightError as caught:
            error = str(caught)
            probes.append(probe(model, rng))  # where it stopped
        finally:
            model.env.close()
        return {
            "spec": asdict(self),
            "train_seconds": round(time.perf_counter() - start, 1),
            "steps": int(model.num_timesteps),
            "diverged": error,
            "probes": probes,
        }

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "probes" in record


RUN = DivergenceRun


def build(beta: float, kwargs: dict[str, Any], seed: int) -> Any:
    """:return: the zoo's RSDQN for windy LunarLander at ``beta`` with ``kwargs`` beyond the shipped entry"""
    import torch as th

    from sb3_rsreinforce.zoo.hyperparams import CONFIG_FILES, config_path
    from sb3_rsreinforce.zoo.manager import zoo_model

    th.set_num_threads(1)
    config = str(config_path(CONFIG_FILES["rsdqn"]))
    return zoo_model("rsdqn", ENV, config, {"beta": beta, **kwargs}, dict(ENV_KWARGS), seed)[0]


def precondition(model: Any, estimate: str | None = "exp", proximal: float = 0.0) -> Any:
    """
    A prototype, for this study only: RSDQN whose LinEx gradient is rescaled per ``(s, a)`` by
    :func:`~sb3_rsreinforce.common.entropic.preconditioning` of an estimate ``l(s, a)`` of ``log E[exp(beta u) | s,
    a]`` by networks copied from the Q-network (last layer zeroed), fitted at each step by ``exp(beta u - l) + l``
    (``estimate="exp"``: smallest at that log-expectation), or by least squares to ``beta u`` (``"mean"``: its mean,
    which it equals where the target is certain, and at most by Jensen), or (``"cumulant"``) as that mean plus a
    second network's fit of the rest by ``exp()`` on the centred exponents; with ``estimate=None`` no factor. Any
    positive factor of ``(s, a)`` alone keeps each ``(s, a)``'s fixed point. With ``proximal`` > 0 the loss adds
    ``proximal (Q(s, a) - Q_target(s, a))^2``, zero wherever the online network agrees with its target network.
    ``model.train`` is replaced. ``"cumulant"`` with ``proximal`` 1 became RSDQN's ``precondition=True,
    proximal_weight=1.0`` (its estimate's networks are built fresh, not copied).

    :return: the model
    """
    import copy
    import types

    import torch as th

    from sb3_rsreinforce.common.entropic import check_exponent, preconditioning
    from sb3_rsreinforce.common.torch_utils import checked_critic_gradient_norm

    def zeroed() -> Any:
        network = copy.deepcopy(model.q_net)
        network.optimizer = th.optim.Adam(network.parameters(), lr=model.lr_schedule(1.0))
        last = [m for m in network.modules() if isinstance(m, th.nn.Linear)][-1]  # 0 at first: c = 1, plain LinEx
        th.nn.init.zeros_(last.weight)
        th.nn.init.zeros_(last.bias)
        return network

    networks = [zeroed() for _ in range(2 if estimate == "cumulant" else 1)]

    def step(network: Any, fit: Any) -> None:
        network.optimizer.zero_grad()
        fit.mean().float().backward()
        network.optimizer.step()

    def fitted_factor(observations: Any, actions: Any, exponents: Any) -> Any:
        outputs = [th.gather(network(observations), dim=1, index=actions).double() for network in networks]
        exponents = exponents.detach()
        if estimate == "mean":
            step(networks[0], (exponents - outputs[0]) ** 2)
            log_partition = outputs[0]
        elif estimate == "cumulant":  # l = mean + what the exponential adds to it
            step(networks[0], (exponents - outputs[0]) ** 2)
            shifted = exponents - outputs[0].detach() - outputs[1]
            check_exponent(shifted.detach().cpu().numpy(), model.beta, "critic error over its estimate")
            step(networks[1], th.exp(shifted) + outputs[1])
            log_partition = outputs[0] + outputs[1].clamp(min=0)
        else:
            shifted = exponents - outputs[0]
            check_exponent(shifted.detach().cpu().numpy(), model.beta, "critic error over its estimate")
            step(networks[0], th.exp(shifted) + outputs[0])
            log_partition = outputs[0]
        return preconditioning(log_partition.detach())

    def train(self: Any, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            targets = self.td_targets(data)
            actions = data.actions.long()
            q = th.gather(self.q_net(data.observations), dim=1, index=actions)
            exponents = self.beta * (targets - q).double()
            factor = 1.0 if estimate is None else fitted_factor(data.observations, actions, exponents)
            check_exponent(exponents.detach().cpu().numpy(), self.beta, "critic error")
            loss = 2 * (factor * (th.expm1(exponents) - exponents)).mean() / self.beta**2
            if proximal:
                with th.no_grad():
                    anchor = th.gather(self.q_net_target(data.observations), dim=1, index=actions)
                loss = loss + proximal * ((q - anchor).double() ** 2).mean()
            self.policy.optimizer.zero_grad()
            loss.float().backward()
            checked_critic_gradient_norm(self.policy.optimizer, self.beta)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps

    model.train = types.MethodType(train, model)
    return model


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arms, betas, seeds and the budget."""
    trainable = [arm for arm in ARMS if arm not in RETIRED]
    parser.add_argument("--arms", nargs="+", choices=trainable, default=trainable)
    parser.add_argument("--betas", nargs="+", type=float, default=list(BETAS))
    add_seed_arguments(parser, 3)
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS, help="training steps per run (or until it diverges)")


def runs(args: argparse.Namespace) -> list[DivergenceRun]:
    """Seed by seed, each arm at each beta."""
    if any(beta >= 0 for beta in args.betas):
        raise ValueError(f"--betas must be < 0 (the divergence is risk-averse RSDQN's), got {args.betas}")
    if args.timesteps < PROBE_EVERY:
        raise ValueError(f"--timesteps must be >= {PROBE_EVERY} (one probe), got {args.timesteps}")
    return [
        DivergenceRun(arm, beta, seed, args.timesteps) for seed in seed_range(args) for arm in args.arms for beta in args.betas
    ]


SERIES = {
    "step": lambda p: p["step"],
    "u_max": lambda p: p["u_quantiles"][-1],
    "u_min": lambda p: p["u_quantiles"][0],
    "q_mean": lambda p: p["q_mean"],
}
"""What ``probes.png`` draws of every probe, kept per run in the summary (the records keep the rest)."""


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per arm and beta: the seeds, how many diverged and where, each seed's probes shown in ``summary.md`` and the
    series that ``probes.png`` draws."""
    summary: dict[str, Any] = {}
    for record in sorted(records, key=lambda r: (list(ARMS).index(r["spec"]["arm"]), -r["spec"]["beta"], r["spec"]["seed"])):
        spec = record["spec"]
        row = summary.setdefault(
            f"{spec['arm']}__beta{spec['beta']:g}",
            {"arm": spec["arm"], "beta": spec["beta"], "seeds": 0, "diverged": 0, "diverged_at": [], "cpu_hours": 0.0,
             "runs": {}},
        )  # fmt: skip
        row["seeds"] += 1
        row["cpu_hours"] = round(row["cpu_hours"] + record["train_seconds"] / 3600, 3)
        if record["diverged"]:
            row["diverged"] += 1
            row["diverged_at"].append(record["steps"])
        probes = record["probes"]
        shown = sorted({0, len(probes) // 2, *range(max(0, len(probes) - 3), len(probes))})
        row["runs"][str(spec["seed"])] = {
            "steps": record["steps"],
            "diverged": record["diverged"],
            "probes": [probes[index] for index in shown],  # the first, the middle and the last three; all in the record
            "series": {name: [value(p) for p in probes] for name, value in SERIES.items()},
        }
    return summary


def summary_markdown(summary: dict[str, Any]) -> str:
    """Per arm and seed: where it stopped, and the probes before that (the first, the middle and the last three)."""
    lines = [
        f"RSDQN on windy {ENV}, the shipped zoo entry; probes of {PROBE_SAMPLES} replayed transitions every "
        f"{PROBE_EVERY} steps. u = y - Q(s, a).",
        "",
        "| arm | beta | seed | step | u min | u 0.1% | u median | max beta u | log mean exp(beta u) | top 1% weight "
        "| mean Q | max Q | mean y | grad norm |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        for seed, run in row["runs"].items():
            for p in run["probes"]:
                quantiles = p["u_quantiles"]
                lines.append(
                    f"| {row['arm']} | {row['beta']:g} | {seed} | {p['step']} | {quantiles[0]:.1f} | {quantiles[1]:.1f} "
                    f"| {quantiles[3]:.2f} | {p['max_beta_u']:.2f} | {p['log_mean_exp_beta_u']:.3g} "
                    f"| {p['top1_weight_share']:.2f} | {p['q_mean']:.1f} | {p['q_max']:.1f} | {p['target_mean']:.1f} "
                    f"| {p['grad_norm'] if p['grad_norm'] is not None else 'overflow'} |"
                )
    lines += ["", "| arm | beta | seeds | diverged | at steps | CPU-h |", "| --- | --- | --- | --- | --- | --- |"]
    for row in summary.values():
        at = ", ".join(str(s) for s in row["diverged_at"]) or "-"
        cells = (row["arm"], f"{row['beta']:g}", row["seeds"], row["diverged"], at, f"{row['cpu_hours']:.2f}")
        lines.append("| " + " | ".join(str(cell) for cell in cells) + " |")
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    """Per arm (rows), each seed's largest and smallest error and its mean Q against training steps (columns)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("largest u: Q far below its target", "u_max"),
        ("smallest u: Q far above its target", "u_min"),
        ("mean Q(s, a)", "q_mean"),
    )
    rows = list(summary.values())
    figure, axes = plt.subplots(
        len(rows), len(panels), figsize=(12, 1.9 * len(rows) + 1.2), sharex="row", sharey="col", squeeze=False
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for line, row in enumerate(rows):
        for index, (seed, run) in enumerate(row["runs"].items()):
            steps = run["series"]["step"]
            for column, (_, name) in enumerate(panels):
                values = run["series"][name]
                axis = axes[line, column]
                axis.plot(steps, values, color=colours[index % len(colours)], label=f"seed {seed}")
                if run["diverged"]:
                    axis.plot(steps[-1], values[-1], "x", color="black", markersize=8)
        label = f"{row['arm']}\nbeta {row['beta']:g}\n{row['diverged']} of {row['seeds']} diverged"
        axes[line, 0].set_ylabel(label, fontsize=8, rotation=0, ha="right", va="center")
        for axis in axes[line]:
            axis.grid(alpha=0.3)
            axis.tick_params(labelsize=7)
    for column, (title, _) in enumerate(panels):
        axes[0, column].set_title(f"{title}\n(return units)", fontsize=9)
        axes[-1, column].set_xlabel("training steps")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles.append(plt.Line2D([], [], marker="x", color="black", linestyle="none"))
    labels.append("the guard stopped it")
    figure.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    figure.suptitle("RSDQN on windy LunarLander: the critic's errors on replayed transitions, until the guard stops it")
    figure.tight_layout(rect=(0, 0.02, 1, 0.99))
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.md``, ``summary.json`` and ``probes.png``."""
    summary = summarize(records)
    write_summary(out, summary_markdown(summary), summary)
    if summary:
        plot(summary, out / "probes.png")
    return summary

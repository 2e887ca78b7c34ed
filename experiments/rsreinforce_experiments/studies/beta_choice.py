"""
Does ``choose-beta`` propose betas where the benchmarks found them useful? Its pilots, run where the answer is known.

Each run is one pilot of :func:`sb3_rsreinforce.choose_beta.choose_beta` (a member at ``beta = 0`` for a tenth of its
budget) with the default targets ``|beta| * scale`` of 0.1, 0.3 and 1:

- on the risky path (benchmark 2a, ``SlipperyGridEnv``), with the settings of its ``rsppo``, ``rsdqn`` and ``raw``
  (RSReinforce) arms, a tenth of their 60k steps; the exact DP says where the route switches (beta = -0.1316), so
  each proposal's side of the switch is known;
- through the RL Zoo's shipped entries, RSPPO on CartPole-v1 and Acrobot-v1 (where benchmark 2b measured beta -0.01
  and -0.1), and RSPPO and RSDQN on windy LunarLander-v3 (whose proposals benchmark 3, ``lunar-wind``, trains).

    python -m rsreinforce_experiments beta-choice --seeds 3 --workers 2 --out docs/results/risk/beta_choice
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary

HELP = "choose-beta's proposals where the benchmarks know the answer: the risky path's switch, CartPole, Acrobot, LunarLander"
OUT = "runs/beta_choice"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

RISKY_PATH = "risky_path"
PILOTS: dict[str, tuple[str, ...]] = {
    RISKY_PATH: ("rsppo", "rsdqn", "rsreinforce"),
    "CartPole-v1": ("rsppo",),
    "Acrobot-v1": ("rsppo",),
    "LunarLander-v3": ("rsppo", "rsdqn"),
}
"""Per setting, the members piloted (LunarLander with wind: ``enable_wind=True``)."""
ENV_KWARGS: dict[str, dict[str, Any]] = {"LunarLander-v3": {"enable_wind": True}}
RISKY_PATH_ARMS = {"rsppo": "rsppo", "rsdqn": "rsdqn", "rsreinforce": "raw"}
"""The risky-path arm whose settings each member's pilot takes."""
BENCHMARKED: dict[tuple[str, str], tuple[float, ...]] = {
    ("CartPole-v1", "rsppo"): (-0.01, -0.1),
    ("Acrobot-v1", "rsppo"): (-0.01, -0.1),
}
"""The betas benchmark 2b measured (``docs/results/rsppo/robustness``), shown at the pilot's ``|beta| * scale``."""


@dataclass(frozen=True)
class PilotRun:
    """One pilot: a member at beta 0 in one setting with one seed."""

    setting: str
    algo: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.algo}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.setting / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        import torch as th

        from sb3_rsreinforce.choose_beta import choose_beta

        th.set_num_threads(1)
        start = time.perf_counter()
        model, steps = self.pilot()
        try:
            result = choose_beta(model, steps)
        finally:
            model.env.close()
        return {"spec": asdict(self), "seconds": round(time.perf_counter() - start, 1), **result}

    def pilot(self) -> tuple[Any, int]:
        """:return: the untrained risk-neutral model and its pilot budget"""
        if self.setting == RISKY_PATH:
            from stable_baselines3.common.monitor import Monitor

            from sb3_rsreinforce import RSDQN, RSPPO, RSReinforce
            from sb3_rsreinforce.envs import SlipperyGridEnv
            from rsreinforce_experiments.studies import risky_path

            algorithm = {"rsppo": RSPPO, "rsdqn": RSDQN, "rsreinforce": RSReinforce}[self.algo]
            kwargs = risky_path.PathRun(RISKY_PATH_ARMS[self.algo], 0.0, self.seed).kwargs()
            env = Monitor(SlipperyGridEnv(**risky_path.ENV_KWARGS))
            return algorithm("MlpPolicy", env, seed=self.seed, device="cpu", **kwargs), risky_path.TIMESTEPS // 10
        from sb3_rsreinforce.choose_beta import build_pilot
        from sb3_rsreinforce.zoo.hyperparams import CONFIG_FILES, config_path

        config = str(config_path(CONFIG_FILES[self.algo]))
        return build_pilot(self.algo, self.setting, config, ENV_KWARGS.get(self.setting, {}), None, self.seed)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return len(record.get("proposals", [])) == 3


RUN = PilotRun


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Settings and seeds."""
    parser.add_argument("--settings", nargs="+", choices=list(PILOTS), default=list(PILOTS))
    add_seed_arguments(parser, 3)


def runs(args: argparse.Namespace) -> list[PilotRun]:
    """Per setting, member and seed."""
    seeds = seed_range(args)
    return [PilotRun(setting, algo, seed) for setting in args.settings for algo in PILOTS[setting] for seed in seeds]


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per setting and member: the scales, the proposals per target (each seed's), and the DP's side of each."""
    from rsreinforce_experiments.studies.risky_path import switch_beta

    switch = switch_beta() if any(r["spec"]["setting"] == RISKY_PATH for r in records) else None
    summary: dict[str, Any] = {}
    for setting, algos in PILOTS.items():
        for algo in algos:
            rows = sorted((r for r in records if (r["spec"]["setting"], r["spec"]["algo"]) == (setting, algo)), key=seed_of)
            if not rows:
                continue
            scales = [row["scale"] for row in rows]
            entry: dict[str, Any] = {
                "quantity": rows[0]["quantity"],
                "seeds": len(rows),
                "pilot_steps": rows[0]["pilot_steps"],
                "scale": {"median": float(np.median(scales)), "min": min(scales), "max": max(scales)},
                "proposals": {
                    f"{p['target']:g}": [row["proposals"][i]["beta"] for row in rows]
                    for i, p in enumerate(rows[0]["proposals"])
                },
                "seconds": float(np.median([row["seconds"] for row in rows])),
            }
            if setting == RISKY_PATH:
                entry["switch"] = switch
                entry["switch_target"] = float(np.median([abs(switch) * s for s in scales]))  # type: ignore[arg-type]
                entry["safe_side"] = {target: sum(b < switch for b in betas) for target, betas in entry["proposals"].items()}
            benchmarked = BENCHMARKED.get((setting, algo), ())
            entry["benchmarked_targets"] = {f"{b:g}": abs(b) * entry["scale"]["median"] for b in benchmarked}
            summary.setdefault(setting, {})[algo] = entry
    return summary


def seed_of(record: dict[str, Any]) -> int:
    return int(record["spec"]["seed"])


def table(summary: dict[str, Any]) -> str:
    """The Markdown summary."""
    lines = [
        "Pilots at beta 0 for a tenth of each budget; scale: the std of what beta multiplies (median [min, max] over "
        "seeds); proposals: each seed's beta at |beta| * scale = 0.1, 0.3 and 1.",
        "",
        "| setting | member | quantity | seeds | pilot steps | scale | beta at 0.1 | beta at 0.3 | beta at 1 | check |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for setting, algos in summary.items():
        for algo, entry in algos.items():
            scale = entry["scale"]
            betas = [", ".join(f"{b:g}" for b in values) for values in entry["proposals"].values()]
            if setting == RISKY_PATH:
                n = entry["seeds"]
                sides = ", ".join(f"{t}: {k}/{n}" for t, k in entry["safe_side"].items())
                check = f"DP switch {entry['switch']:.4f} at |beta| * scale {entry['switch_target']:.2f}; safe side {sides}"
            elif entry["benchmarked_targets"]:
                check = "benchmarked " + ", ".join(f"{b} at {t:.2f}" for b, t in entry["benchmarked_targets"].items())
            else:
                check = ""
            lines.append(
                f"| {setting} | {algo} | {entry['quantity']} | {entry['seeds']} | {entry['pilot_steps']} | "
                f"{scale['median']:.3g} [{scale['min']:.3g}, {scale['max']:.3g}] | " + " | ".join(betas) + f" | {check} |"
            )
    return "\n".join(lines) + "\n"


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.md`` (also printed)."""
    summary = summarise(records)
    write_summary(out, table(summary), summary, echo=True)
    return summary

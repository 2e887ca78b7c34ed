"""
Choosing beta for a new env from a short risk-neutral pilot run: what beta multiplies there, and betas at chosen
values of ``|beta| * scale`` (:func:`sb3_rsreinforce.common.risk.propose_betas`).

    rsreinforce-zoo choose-beta --algo rsppo --env LunarLander-v3 [--env-kwargs enable_wind:True] \\
        [--gym-packages highway_env] [--pilot-steps 100000] [--targets 0.1 0.3 1] [--risk averse] [-o choose_beta.json]

The pilot is the member at ``beta = 0`` (PPO, DQN, REINFORCE exactly) with the shipped zoo entry's other settings,
built the way ``rsreinforce-zoo train`` builds it, for ``--pilot-steps`` (default: a tenth of the entry's budget).
What it measures: RSPPO's GAE advantages of the last rollouts, RSReinforce's episode returns (the last 100
episodes), the TD errors ``y - Q(s, a)`` of RSDQN, RSSAC, RSTD3 and RSDDPG on its replay buffer, and the quantiles'
deviations from their mean (the return's spread at each ``(s, a)``) of RSQRDQN and RSTQC on theirs.
"""

import argparse
import importlib
import json
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_rsreinforce.common.checks import check_env_id
from sb3_rsreinforce.common.risk import BETA_TARGETS, propose_betas
from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsreinforce import RSReinforce

QUANTITIES = {
    "rsreinforce": "return",
    "rsppo": "advantage",
    "rsdqn": "td_error",
    "rssac": "td_error",
    "rstd3": "td_error",
    "rsddpg": "td_error",
    "rsqrdqn": "return_spread",
    "rstqc": "return_spread",
}
"""What beta multiplies in each member's exponential, as :func:`pilot_samples` names it."""
PILOT_SAMPLES = 10_000
"""How many advantages or TD errors are kept: the last rollouts' (at least this many), or this many transitions of an
off-policy pilot's replay buffer."""


class RolloutAdvantages(BaseCallback):
    """
    Keeps the GAE advantages of an on-policy model's last rollouts, at least ``PILOT_SAMPLES`` of them (or all), as
    ``on_rollout_end`` sees them: before RSPPO would change them.
    """

    def __init__(self) -> None:
        super().__init__()
        self.rollouts: deque[np.ndarray] = deque()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        assert isinstance(self.model, OnPolicyAlgorithm)  # choose_beta passes it to on-policy pilots only
        self.rollouts.append(self.model.rollout_buffer.advantages.reshape(-1).astype(np.float64))
        while len(self.rollouts) > 1 and sum(len(r) for r in self.rollouts) - len(self.rollouts[0]) >= PILOT_SAMPLES:
            self.rollouts.popleft()


def check_risk_neutral(model: BaseAlgorithm) -> None:
    """:raises ValueError: if ``model`` has a beta other than 0"""
    beta = getattr(model, "beta", 0.0)
    if beta != 0:
        raise ValueError(f"the pilot must be risk-neutral (beta 0, its parent exactly), got beta={beta}")


def replay_sample(model: OffPolicyAlgorithm) -> ReplayBufferSamples:
    """``PILOT_SAMPLES`` transitions (or all) of an off-policy pilot's replay buffer; :raises ValueError: if it has < 2"""
    buffer = model.replay_buffer
    if buffer is None or buffer.size() < 2:
        raise ValueError("the pilot's replay buffer holds fewer than 2 transitions: call learn first")
    return buffer.sample(min(PILOT_SAMPLES, buffer.size()), env=model._vec_normalize_env)


def twin_critic_errors(model: SAC | TD3, data: ReplayBufferSamples) -> np.ndarray:
    """
    The TD errors of each critic of SAC (RSSAC) or TD3 (RSTD3; DDPG's and RSDDPG's one) against their parent's target:
    SAC's soft target with one next action sampled from the policy, TD3's with its clipped smoothing noise on the target
    actor's action.
    """
    with th.no_grad():
        if isinstance(model, SAC):
            next_actions, next_log_prob = model.actor.action_log_prob(data.next_observations)
            ent_coef = th.exp(model.log_ent_coef) if model.log_ent_coef is not None else model.ent_coef_tensor
            bonus = -ent_coef * next_log_prob.reshape(-1, 1)
        else:
            noise = data.actions.clone().normal_(0, model.target_policy_noise)
            noise = noise.clamp(-model.target_noise_clip, model.target_noise_clip)
            next_actions = (model.actor_target(data.next_observations) + noise).clamp(-1, 1)
            bonus = th.zeros_like(data.rewards)
        next_q = th.cat(model.critic_target(data.next_observations, next_actions), dim=1).min(dim=1, keepdim=True)[0]
        targets = data.rewards + (1 - data.dones) * model.gamma * (next_q + bonus)
        errors = targets - th.cat(model.critic(data.observations, data.actions), dim=1)
    return errors.cpu().numpy().reshape(-1).astype(np.float64)


def quantile_spreads(model: OffPolicyAlgorithm) -> np.ndarray | None:
    """
    What beta multiplies in a quantile critic's certainty equivalent, ``(1/beta) log mean_i exp(beta theta_i)``: the
    quantiles' deviations from their mean, ``theta_i(s, a) - mean_i theta_i(s, a)``, at each transition's ``(s, a)``
    (QR-DQN's and RSQRDQN's quantile network; TQC's and RSTQC's critics, pooled), on ``PILOT_SAMPLES`` transitions of
    its replay buffer. Their standard deviation is the return's spread at ``(s, a)``, as the critic sees it.

    :return: the deviations, or None for a model with no quantile critic
    :raises ValueError: if its replay buffer holds fewer than 2 transitions
    """
    quantile_net: Any = getattr(model, "quantile_net", None)
    critic: Any = getattr(model.policy, "critic", None)
    if quantile_net is None and not hasattr(critic, "quantiles_total"):
        return None
    data = replay_sample(model)
    with th.no_grad():
        if quantile_net is not None:  # (batch, n_quantiles, n_actions) at the taken actions
            quantiles = quantile_net(data.observations)
            index = data.actions.long()[..., None].expand(-1, quantiles.shape[1], 1)
            quantiles = quantiles.gather(dim=2, index=index).squeeze(dim=2)
        else:  # TQC's critics: (batch, n_critics, n_quantiles)
            quantiles = critic(data.observations, data.actions).flatten(start_dim=1)
    deviations = quantiles - quantiles.mean(dim=1, keepdim=True)
    return deviations.cpu().numpy().reshape(-1).astype(np.float64)


def pilot_samples(model: BaseAlgorithm, advantages: RolloutAdvantages | None = None) -> tuple[str, np.ndarray]:
    """
    What beta multiplies, from a risk-neutral model after its pilot run (``learn``): the last 100 episode returns of
    RSReinforce (its Monitor's), the GAE advantages of PPO, A2C or RSPPO (those ``advantages`` kept, else the last
    rollout's), or the TD errors of RSDQN, or of SAC, RSSAC, TD3, RSTD3, DDPG and RSDDPG (each critic,
    :func:`twin_critic_errors`), or the quantiles' spreads of QR-DQN, RSQRDQN, TQC and RSTQC
    (:func:`quantile_spreads`), on ``PILOT_SAMPLES`` transitions of its replay buffer.

    :param model: the pilot, at ``beta == 0`` (or an SB3 on-policy parent), after ``learn``
    :param advantages: the callback that was passed to the on-policy pilot's ``learn``
    :return: the quantity's name (``"return"``, ``"advantage"``, ``"td_error"`` or ``"return_spread"``) and its samples
    :raises ValueError: if the model is not risk-neutral, or has not collected anything yet
    :raises TypeError: for another kind of model
    """
    check_risk_neutral(model)
    if isinstance(model, RSReinforce):
        returns = np.array([info["r"] for info in model.ep_info_buffer or []], dtype=np.float64)
        if returns.size < 2:
            raise ValueError(f"the pilot finished {returns.size} episodes (Monitor's); it needs 2 or more: run it longer")
        return "return", returns
    if isinstance(model, OnPolicyAlgorithm):
        if advantages is not None and advantages.rollouts:
            return "advantage", np.concatenate(advantages.rollouts)
        if not model.rollout_buffer.full:
            raise ValueError("the pilot has not collected a rollout yet: call learn first")
        return "advantage", model.rollout_buffer.advantages.reshape(-1).astype(np.float64)
    if isinstance(model, RSDQN):
        data = replay_sample(model)
        with th.no_grad():
            q_values = th.gather(model.q_net(data.observations), dim=1, index=data.actions.long())
            errors = model.td_targets(data) - q_values
        return "td_error", errors.cpu().numpy().reshape(-1).astype(np.float64)
    if isinstance(model, SAC | TD3):
        return "td_error", twin_critic_errors(model, replay_sample(model))
    if isinstance(model, OffPolicyAlgorithm):
        spreads = quantile_spreads(model)
        if spreads is not None:
            return "return_spread", spreads
    kind = type(model).__name__
    raise TypeError(
        "pilot_samples takes RSReinforce, an on-policy actor-critic (PPO, RSPPO), RSDQN, SAC, RSSAC, TD3, RSTD3, DDPG, "
        f"RSDDPG, QR-DQN, RSQRDQN, TQC or RSTQC, got {kind}"
    )


def choose_beta(
    model: BaseAlgorithm, pilot_steps: int, targets: tuple[float, ...] = BETA_TARGETS, risk: str = "averse"
) -> dict[str, Any]:
    """
    Run the risk-neutral ``model`` for ``pilot_steps`` and propose betas from what it measured::

        pilot = RSPPO("MlpPolicy", env, beta=0.0, seed=0)
        choose_beta(pilot, 20_000)["proposals"]   # [{"target": 0.1, "beta": ..., "largest_exponent": ...}, ...]

    :param model: a member at ``beta == 0`` (or PPO, A2C), not trained yet
    :param pilot_steps: the pilot's budget (``learn(pilot_steps)``)
    :param targets: the ``|beta| * scale`` of each proposal
    :param risk: ``"averse"`` (beta < 0) or ``"seeking"`` (beta > 0)
    :return: :func:`~sb3_rsreinforce.common.risk.propose_betas`'s result with ``quantity`` and ``pilot_steps``
    """
    propose_betas(np.array([0.0, 1.0]), targets, risk)  # bad targets or risk: an error now, not after the pilot
    check_risk_neutral(model)
    on_policy = isinstance(model, OnPolicyAlgorithm) and not isinstance(model, RSReinforce)
    advantages = RolloutAdvantages() if on_policy else None
    model.learn(pilot_steps, callback=advantages)
    quantity, samples = pilot_samples(model, advantages)
    return {"quantity": quantity, "pilot_steps": int(pilot_steps), **propose_betas(samples, targets, risk)}


def two_figures(value: float) -> str:
    """``value`` to two significant figures, as the proposals are: ``0.93``, ``2.8``, ``3.0``, ``10``, ``1.2e+02``"""
    return f"{value:#.2g}".rstrip(".")


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    from rl_zoo3.utils import StoreDict

    from sb3_rsreinforce.common.text import plain_text

    parser = argparse.ArgumentParser(
        prog="rsreinforce-zoo choose-beta",
        description=plain_text(__doc__ or ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--algo", default="rsreinforce", choices=sorted(QUANTITIES), help="the member to choose beta for (as train's)"
    )
    parser.add_argument("--env", required=True, help="the env id (with a shipped zoo entry, or --conf-file's)")
    parser.add_argument("--env-kwargs", nargs="+", action=StoreDict, default={}, help="as rl_zoo3's train: k:v ...")
    parser.add_argument(
        "--gym-packages", nargs="+", default=[], help="modules to import first, which register the env (highway_env)"
    )
    parser.add_argument("--conf-file", default=None, help="a YAML of hyperparameters (default: the shipped one)")
    parser.add_argument("--pilot-steps", type=int, default=None, help="the pilot's budget (default: a tenth of the entry's)")
    parser.add_argument("--targets", nargs="+", type=float, default=list(BETA_TARGETS), help="|beta| * scale of each")
    parser.add_argument("--risk", choices=("averse", "seeking"), default="averse")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, default=Path("choose_beta.json"), help="the JSON written")
    args = parser.parse_args(argv)
    if args.pilot_steps is not None and args.pilot_steps < 1:
        parser.error(f"--pilot-steps must be >= 1, got {args.pilot_steps}")
    if any(not target > 0 for target in args.targets):
        parser.error(f"--targets must be positive, got {args.targets}")
    for package in args.gym_packages:
        try:
            importlib.import_module(package)
        except ImportError as error:
            parser.error(f"--gym-packages: cannot import {package} ({error})")
    try:
        check_env_id(args.env)
    except ValueError as error:
        parser.error(str(error))
    return args


def build_pilot(algo: str, env_id: str, config: str, env_kwargs: dict[str, Any], pilot_steps: int | None, seed: int) -> Any:
    """:return: the zoo's model for ``algo`` on ``env_id`` at ``beta = 0`` (with the entry's other settings), and its budget"""
    from sb3_rsreinforce.zoo.manager import zoo_model

    model, budget = zoo_model(algo, env_id, config, {"beta": 0.0}, env_kwargs, seed)
    return model, pilot_steps if pilot_steps is not None else max(1, budget // 10)


def main(argv: Sequence[str]) -> None:
    """Run the pilot, print the proposals, write the JSON."""
    from sb3_rsreinforce.zoo.hyperparams import CONFIG_FILES, config_path

    args = parse_args(argv)
    config = args.conf_file or str(config_path(CONFIG_FILES[args.algo]))
    model, steps = build_pilot(args.algo, args.env, config, args.env_kwargs, args.pilot_steps, args.seed)
    try:
        result = choose_beta(model, steps, tuple(args.targets), args.risk)
    finally:
        model.env.close()
    print(f"{args.algo} on {args.env}: pilot at beta 0 for {steps} steps, with the zoo entry's settings")
    print(
        f"{result['quantity']}s: scale (std) {result['scale']:.4g}, largest |x| {result['largest']:.4g} "
        f"over {result['n_samples']} samples"
    )
    print("| |beta| * scale | beta | |beta| * largest |x| |")
    print("| --- | --- | --- |")
    for proposal in result["proposals"]:
        print(f"| {proposal['target']:g} | {proposal['beta']:g} | {two_figures(proposal['largest_exponent'])} |")
    document = {"algo": args.algo, "env": args.env, "env_kwargs": args.env_kwargs, "seed": args.seed, **result}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(document, indent=2))
    print(f"wrote {args.output}; train with -params beta:{result['proposals'][0]['beta']:g} (or another proposal)")

"""
How many torch threads for small MLPs on the CPU? SB3's SAC and PPO (and RSSAC, RSPPO) trained with 1 and with 2
intra-op threads (``th.set_num_threads``), side by side in one process with alternating repeats, on a quiet machine
and beside ``--load`` busy processes (one per core is a machine that runs something else: a second training, a
test run). Prints the steps per second of each, and the ratio of 1 thread to 2; one JSON line per timing.

    python benchmarks/threads.py [--load 0 2] [--repeats 2] [--sac-steps 600] [--ppo-steps 4096]
"""

import argparse
import json
import multiprocessing
import statistics
import time
from collections.abc import Callable

import torch as th
from stable_baselines3 import PPO, SAC

from sb3_rsreinforce import RSPPO, RSSAC


def busy() -> None:
    """A process that keeps one core busy, as another job would."""
    while True:
        pass


def timed(build: Callable[[], object], steps: int, threads: int) -> float:
    """:return: steps per second of ``build()``'s ``learn(steps)`` with ``threads`` torch threads"""
    th.set_num_threads(threads)
    model = build()
    start = time.perf_counter()
    model.learn(steps)  # type: ignore[attr-defined]
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--load", nargs="+", type=int, default=[0, 2], help="busy processes beside the timing")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--sac-steps", type=int, default=600, help="SAC's and RSSAC's steps (after 100 random ones)")
    parser.add_argument("--ppo-steps", type=int, default=4096)
    args = parser.parse_args()
    algorithms = {
        "SAC": (lambda: SAC("MlpPolicy", "Pendulum-v1", learning_starts=100, seed=0, device="cpu"), args.sac_steps),
        "RSSAC": (
            lambda: RSSAC("MlpPolicy", "Pendulum-v1", beta=-0.01, learning_starts=100, seed=0, device="cpu"),
            args.sac_steps,
        ),
        "PPO": (lambda: PPO("MlpPolicy", "CartPole-v1", n_steps=1024, seed=0, device="cpu"), args.ppo_steps),
        "RSPPO": (lambda: RSPPO("MlpPolicy", "CartPole-v1", beta=-0.01, n_steps=1024, seed=0, device="cpu"), args.ppo_steps),
    }
    rows = []
    for load in args.load:
        workers = [multiprocessing.Process(target=busy, daemon=True) for _ in range(load)]
        for worker in workers:
            worker.start()
        try:
            for name, (build, steps) in algorithms.items():
                speeds: dict[int, list[float]] = {1: [], 2: []}
                for _ in range(args.repeats):
                    for threads in (1, 2):  # alternating: both see the same drift of the machine
                        speeds[threads].append(timed(build, steps, threads))
                        record = {"algo": name, "load": load, "threads": threads, "steps_per_s": round(speeds[threads][-1], 1)}
                        print(json.dumps(record), flush=True)
                one, two = statistics.median(speeds[1]), statistics.median(speeds[2])
                rows.append((name, load, one, two))
        finally:
            for worker in workers:
                worker.terminate()
    print("\n| algo | busy processes | 1 thread (steps/s) | 2 threads (steps/s) | 1 thread / 2 threads |")
    print("| --- | --- | --- | --- | --- |")
    for name, load, one, two in rows:
        print(f"| {name} | {load} | {one:,.0f} | {two:,.0f} | {one / two:.2f} |")


if __name__ == "__main__":
    main()

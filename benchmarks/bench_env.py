"""The step rate of the Gymnasium environment `ciliahop/CiliaHop-v0`.

A random policy (duties uniform in [−1, 1], seeded) steps one `CiliaHopEnv` STEPS times, then a
`gymnasium.vector.SyncVectorEnv` of N of them (one core call per robot), then a
`CiliaHopVectorEnv` of each size in BATCH (one call of the core's batch per step); it prints
environment steps per second of wall time (a vector step counts its robots) and the simulated
time per wall second, and the steps per second of the process's CPU time (all its threads), which
other work on a shared machine disturbs less than the wall time.

    python benchmarks/bench_env.py                   # 500 steps of 0.01 s; Sync of 4; 4, 16, 64
    python benchmarks/bench_env.py --steps 100 --num-envs 2 --batch 2 8 --step-s 0.02
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from ciliahop.envs import CiliaHopEnv, make_sync_vector_env, make_vector_env


def single(steps: int, step_s: float) -> tuple[float, float]:
    env = CiliaHopEnv(step_s=step_s, episode_s=1e9)
    env.action_space.seed(0)
    env.reset(seed=0)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        env.step(env.action_space.sample())
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def vector(envs: Any, steps: int, num_envs: int) -> tuple[float, float]:
    envs.action_space.seed(0)
    envs.reset(seed=0)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        envs.step(envs.action_space.sample())
    robot_steps = steps * num_envs
    rates = robot_steps / (time.perf_counter() - wall), robot_steps / (time.process_time() - cpu)
    envs.close()
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--step-s", type=float, default=0.01)
    parser.add_argument("--num-envs", type=int, default=4, help="robots of the SyncVectorEnv")
    parser.add_argument("--batch", type=int, nargs="*", default=[4, 16, 64])
    a = parser.parse_args()

    def show(form: str, rates: tuple[float, float]) -> None:
        wall, cpu = rates
        print(f"| {form} | {wall:.0f} | {wall * a.step_s:.2f} | {cpu:.0f} |", flush=True)

    print("| form | env steps/s | simulated s per wall s | env steps per CPU s |")
    print("|---|---|---|---|")
    show(f"one `CiliaHopEnv` ({a.step_s:g} s steps)", single(a.steps, a.step_s))
    sync = make_sync_vector_env(a.num_envs, step_s=a.step_s, episode_s=1e9)
    show(f"`SyncVectorEnv` of {a.num_envs}", vector(sync, a.steps, a.num_envs))
    for n in a.batch:
        batch = make_vector_env(n, step_s=a.step_s, episode_s=1e9)
        # as many robot steps as the others make, at least 20 batch steps
        show(f"`CiliaHopVectorEnv` of {n}", vector(batch, max(a.steps // n, 20), n))


if __name__ == "__main__":
    main()

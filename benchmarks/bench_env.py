"""The step rate of the Gymnasium environment `ciliahop/CiliaHop-v0`.

A random policy (duties uniform in [−1, 1], seeded) steps one `CiliaHopEnv` STEPS times, then a
`gymnasium.vector.SyncVectorEnv` of N of them; it prints environment steps per second of wall
time (a vector step counts N) and the simulated time per wall second.

    python benchmarks/bench_env.py                   # 500 steps of 0.01 s; 4 robots
    python benchmarks/bench_env.py --steps 100 --num-envs 2 --step-s 0.02
"""

from __future__ import annotations

import argparse
import time

from ciliahop.envs import CiliaHopEnv, make_vector_env


def single(steps: int, step_s: float) -> float:
    env = CiliaHopEnv(step_s=step_s, episode_s=1e9)
    env.action_space.seed(0)
    env.reset(seed=0)
    started = time.perf_counter()
    for _ in range(steps):
        env.step(env.action_space.sample())
    return steps / (time.perf_counter() - started)


def vector(steps: int, step_s: float, num_envs: int) -> float:
    envs = make_vector_env(num_envs, step_s=step_s, episode_s=1e9)
    envs.action_space.seed(0)
    envs.reset(seed=0)
    started = time.perf_counter()
    for _ in range(steps):
        envs.step(envs.action_space.sample())
    rate = steps * num_envs / (time.perf_counter() - started)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--step-s", type=float, default=0.01)
    parser.add_argument("--num-envs", type=int, default=4)
    a = parser.parse_args()
    one = single(a.steps, a.step_s)
    print(f"single env: {one:.0f} steps/s ({one * a.step_s:.2f} simulated s per wall s)")
    many = vector(a.steps, a.step_s, a.num_envs)
    print(
        f"SyncVectorEnv of {a.num_envs}: {many:.0f} env steps/s "
        f"({many * a.step_s:.2f} simulated s per wall s)"
    )


if __name__ == "__main__":
    main()

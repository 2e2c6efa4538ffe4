"""A policy for the go-to task trained with stable-baselines3 (PPO), compared with the `goto`
controller and with constant drive (docs/control.md, "A policy trained on the go-to task").

The task: the default robot reaches a target 10 mm ahead of its rest and stops there, seeing
only its noisy sensors (`ciliahop.sensors.default_sensors`). The policy sets the duty every
STEP_S = 0.1 s; its reward is the progress toward the target (`CiliaHopEnv`'s
`progress_weight`), whose sum over an episode is largest for an episode that ends on the
target, minus a small energy penalty. It sees the last FRAMES observations (the speed is not
sensed: it must be inferred from successive positions), normalised (`VecNormalize`).

After training, one episode of EPISODE_S of each: the policy (deterministic), the `goto`
controller (`control.kind = "goto"`) and constant drive at duty 1 (Table I). Prints a table
(final error, time to the ±0.5 mm band, overshoot, energy drawn) and draws X(t).

Needs the optional extra: ``pip install "ciliahop[rl]"`` (stable-baselines3, torch).

    python benchmarks/train_goto_policy.py                     # 100,000 steps, ~10 min, 1 core
    python benchmarks/train_goto_policy.py --timesteps 2000 --out /tmp/policy.png   # a smoke run
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from typing import Any

import ciliahop
import numpy as np
from ciliahop.envs import CiliaHopEnv

EPISODE_S = 30.0
STEP_S = 0.1
TARGET_DISTANCE_M = 0.01
BAND_M = 5e-4
FRAMES = 4
ENERGY_WEIGHT = 10.0  # per J: the 3 V motor draws about 1e-3 J/s, so 0.3 of reward per episode
ENV_OPTIONS = {
    "step_s": STEP_S,
    "control_rate_hz": 1000.0,  # the goto controller's rate; each update ends an integrator step
    "episode_s": EPISODE_S,
    "target_distance_m": TARGET_DISTANCE_M,
    "target_band_m": BAND_M,
    "energy_weight": ENERGY_WEIGHT,
    "terminate_on": ("flipped", "escaped"),  # not "target": it must stop there, not pass it
}


def figures(t_s: np.ndarray, x_m: np.ndarray, target_m: float, energy_j: float) -> dict[str, float]:
    """Final error, time to the band (first entry, NaN if never), overshoot, energy."""
    inside = np.flatnonzero(np.abs(x_m - target_m) <= BAND_M)
    return {
        "final_error_mm": (x_m[-1] - target_m) * 1e3,
        "time_to_band_s": float(t_s[inside[0]]) if inside.size else math.nan,
        "overshoot_mm": max(float(x_m.max()) - target_m, 0.0) * 1e3,
        "energy_j": energy_j,
    }


def controller_run(overrides: dict[str, object], target_m: float) -> tuple[np.ndarray, ...]:
    run = ciliahop.simulate(EPISODE_S, overrides=overrides, rate_hz=1.0 / STEP_S)
    return run["t_s"], run["x_m"], np.float64(run.summary["energy_drawn_j"])


def policy_run(model: Any, normalize: Any) -> tuple[np.ndarray, np.ndarray, float, float]:
    """One deterministic episode of the policy: t, X_G, the target and the energy drawn."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    robot = DummyVecEnv([lambda: CiliaHopEnv(**ENV_OPTIONS)])
    env = VecFrameStack(robot, FRAMES)
    env.seed(1)
    obs = env.reset()
    start = robot.reset_infos[0]
    t, x, energy = [0.0], [start["x_m"]], 0.0
    for step in range(1, round(EPISODE_S / STEP_S) + 1):
        action, _ = model.predict(normalize.normalize_obs(obs), deterministic=True)
        obs, _, done, infos = env.step(action)
        t.append(step * STEP_S)
        x.append(infos[0]["x_m"])
        energy += infos[0]["energy_drawn_j"]
        if done[0]:
            break
    return np.array(t), np.array(x), float(start["target_x_m"]), energy


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="docs/figures/goto_policy.png")
    a = parser.parse_args(argv)

    import matplotlib
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    torch.set_num_threads(1)
    train = VecNormalize(
        VecFrameStack(DummyVecEnv([lambda: CiliaHopEnv(**ENV_OPTIONS)]), FRAMES),
        norm_obs=True,
        norm_reward=True,
    )
    model = PPO(
        "MlpPolicy", train, n_steps=1024, batch_size=128, gamma=0.995, seed=a.seed, verbose=0
    )
    started = time.perf_counter()
    model.learn(total_timesteps=a.timesteps)
    wall = time.perf_counter() - started
    print(f"trained {a.timesteps} steps ({a.timesteps * STEP_S:g} s simulated) in {wall:.0f} s")
    train.training = False

    t, x, target, energy = policy_run(model, train)
    rest = x[0]
    goto = {"control.kind": "goto", "run.target_x_m": target}
    rows = {
        f"PPO policy ({a.timesteps} steps)": (t, x, energy),
        "`goto` controller": controller_run(goto, target),
        "constant duty 1": controller_run({"motor.duty": 1.0}, target),
    }
    print("| drive | final error (mm) | time to ±0.5 mm (s) | overshoot (mm) | energy (J) |")
    print("|---|---|---|---|---|")
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (label, (t_s, x_m, energy_j)), color in zip(rows.items(), ("C2", "C0", "C3"), strict=True):
        f = figures(t_s, x_m, target, float(energy_j))
        print(
            f"| {label} | {f['final_error_mm']:+.2f} | {f['time_to_band_s']:.1f} | "
            f"{f['overshoot_mm']:.2f} | {f['energy_j']:.2e} |"
        )
        ax.plot(t_s, (x_m - rest) * 1e3, color=color, label=label)
    ax.axhspan(
        (target - rest - BAND_M) * 1e3,
        (target - rest + BAND_M) * 1e3,
        color="0.85",
        label="±0.5 mm",
    )
    ax.set(
        xlabel="t (s)",
        ylabel="X − X(0) (mm)",
        ylim=(-1.0, 2.0 * TARGET_DISTANCE_M * 1e3),
        title="Reach 10 mm and stop: a trained policy, the goto controller, constant drive",
    )
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

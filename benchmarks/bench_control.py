"""The switched PWM drive against the averaged one, and the cost of a Python controller.

For each carrier frequency (50 Hz to 50 kHz) and each armature inductance (0 and 1 mH), the
default robot runs DURATION s at duty 0.5 with the carrier's edges resolved (each a time
event) and averaged (motor.pwm_edges = "averaged": the period-averaged supply, the ripple's
loss in closed form), and against the averaged drive (motor.pwm_hz = 0) of the same
inductance it reports: the relative error of the mean rotor speed ω over the last tenth of
the run, the peak-to-peak ripple of ω there (relative to its mean), the relative excess of
the energy drawn, that excess against the resolved run's (averaged rows), the forward
displacement, and the wall time and steps of the run (sampled at 20 kHz, a resolved carrier
at 20 samples a period). "auto" picks the averaged row where
1 / (f τ_m) <= 1e-3 (from 34 kHz here).
Then the wall time of a run whose duty a Python callable sets at 1 kHz against the same run
under the built-in controller (control.kind = "speed" held at the same duty by its limits: the
same updates, the same motion).

    python benchmarks/bench_control.py                 # 0.3 s runs
    python benchmarks/bench_control.py --duration 0.1 --carriers 50 1000 50000
"""

from __future__ import annotations

import argparse
import time

import ciliahop
import numpy as np

CARRIERS_HZ = (50.0, 200.0, 1_000.0, 5_000.0, 20_000.0, 50_000.0)
INDUCTANCES_H = (0.0, 1e-3)


def one(duration_s: float, pwm_hz: float, inductance_h: float, edges: str) -> dict[str, float]:
    overrides = {
        "motor.duty": 0.5,
        "motor.pwm_hz": pwm_hz,
        "motor.inductance_h": inductance_h,
        "motor.pwm_edges": edges,
        # the step counts of docs/control.md's table are DOP853's
        "solver.method": "dop853",
    }
    # samples fine enough to see a resolved carrier's ripple (an averaged one has none)
    rate_hz = max(20_000.0, 20.0 * pwm_hz) if edges == "resolved" else 20_000.0
    started = time.perf_counter()
    r = ciliahop.simulate(duration_s, overrides=overrides, rate_hz=rate_hz)
    wall = time.perf_counter() - started
    t, w, angle = r["t_s"], r["motor_speed_rad_s"], r["motor_angle_rad"]
    tail = t >= 0.9 * duration_s
    first = int(np.argmax(tail))
    return {
        # the mean over the tail whatever the sampling: the angle turned over the time taken
        "mean_w": float((angle[-1] - angle[first]) / (t[-1] - t[first])),
        "ripple": float(np.ptp(w[tail]) / np.mean(w[tail])),
        "energy_j": float(r["energy_drawn_j"][-1]),
        "dx_m": float(r["x_m"][-1] - r["x_m"][0]),
        "wall_s": wall,
        "steps": float(r.stats["steps"]),
    }


def pwm_table(duration_s: float, carriers: list[float]) -> None:
    print(
        f"{'L_M (H)':>8} {'carrier':>8} {'edges':>9} {'ω error':>10} {'ω ripple':>10} "
        f"{'energy +':>10} {'vs resolved':>11} {'ΔX (µm)':>9} {'wall (s)':>9} {'steps':>8}"
    )
    for inductance in INDUCTANCES_H:
        ref = one(duration_s, 0.0, inductance, "resolved")
        print(
            f"{inductance:8g} {'averaged':>8} {'–':>9} {0:10.1e} {ref['ripple']:10.1e} {0:10.1e} "
            f"{'–':>11} {ref['dx_m'] * 1e6:9.2f} {ref['wall_s']:9.3f} {ref['steps']:8.0f}"
        )
        for f in carriers:
            resolved_excess = 0.0
            for edges in ("resolved", "averaged"):
                s = one(duration_s, f, inductance, edges)
                excess = s["energy_j"] / ref["energy_j"] - 1
                if edges == "resolved":
                    resolved_excess, against = excess, "–"
                else:
                    against = f"{excess / resolved_excess - 1:+11.1e}"
                print(
                    f"{inductance:8g} {f:8g} {edges:>9} {s['mean_w'] / ref['mean_w'] - 1:10.1e} "
                    f"{s['ripple']:10.1e} {excess:10.2g} {against:>11} "
                    f"{s['dx_m'] * 1e6:9.2f} {s['wall_s']:9.3f} {s['steps']:8.0f}"
                )


def controller_cost(duration_s: float, repeats: int) -> None:
    def held(t_s: float, seen: object) -> float:
        return 0.5

    built_in = {"control.kind": "speed", "control.duty_min": 0.5, "control.duty_max": 0.5}

    def best(**kwargs: object) -> float:
        walls = []
        for _ in range(repeats):
            started = time.perf_counter()
            ciliahop.simulate(duration_s, rate_hz=100, **kwargs)  # type: ignore[arg-type]
            walls.append(time.perf_counter() - started)
        return min(walls)

    base = best(overrides={"motor.duty": 0.5})
    core = best(overrides=built_in)
    python = best(controller=held)
    print(
        f"{duration_s:g} s at 1 kHz updates: feed-forward {base:.3f} s, built-in controller "
        f"{core:.3f} s, Python controller {python:.3f} s: {python / core:.2f}x the built-in, "
        f"{python / base:.2f}x the feed-forward"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.3, help="simulated s per run")
    parser.add_argument("--carriers", type=float, nargs="*", default=list(CARRIERS_HZ))
    parser.add_argument("--controller-duration", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.carriers:
        pwm_table(args.duration, args.carriers)
    controller_cost(args.controller_duration, args.repeats)


if __name__ == "__main__":
    main()

"""The steady gait against brute force: long runs of several designs, their speed over the last
whole periods and their period read at the Poincaré section itself, beside the gait solver.

    python benchmarks/gait_brute_force.py --duration 300 \
        --write benchmarks/data/gait_brute_force.json

Each design runs `--duration` seconds from rest (simulate_batch, all cores); then 40 section
crossings are taken from its final state. The brute-force speed is ΔX/Δt over the last whole
period of crossings; the period is the smallest k with s_{n+k} = s_n there. The gait solver
(`ciliahop.gait.steady_gait`) runs on each design from rest, and its wall time and the
simulated time it cost are printed with the relative difference of the speeds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import ciliahop
from ciliahop.gait import poincare_sections, steady_gait

DESIGNS = [
    {"cilia.angle_deg": a, "motor.supply_voltage_v": v}
    for a in (50.0, 60.0, 70.0, 80.0)
    for v in (2.0, 3.0)
] + [{"cilia.angle_deg": 70.0, "motor.supply_voltage_v": 4.0}]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0, help="brute-force run (s)")
    parser.add_argument("--write", type=Path, default=None, help="store the results as JSON")
    parser.add_argument("--designs", type=int, default=len(DESIGNS), help="the first N designs")
    args = parser.parse_args()
    designs = DESIGNS[: args.designs]

    started = time.perf_counter()
    runs = ciliahop.simulate_batch(designs, args.duration, rate_hz=1.0)
    brute_wall = time.perf_counter() - started
    rows = []
    print(f"brute force: {len(designs)} runs of {args.duration:g} s in {brute_wall:.1f} s wall")
    header = (
        "angle  volts | brute mm/s  k | gait mm/s  k stable  tau_s | diff %  gait s_sim  wall s"
    )
    print(header)
    for overrides, run in zip(designs, runs, strict=True):
        t0 = time.perf_counter()
        gait = steady_gait(overrides=overrides)
        gait_wall = time.perf_counter() - t0
        sections = poincare_sections(
            run.final_state, 40, section_deg=gait.section_deg, overrides=overrides
        )
        k = sections.period()
        brute = sections.speed_m_s(k or 1)
        diff = 100.0 * (gait.steady_speed_m_s - brute) / abs(brute)
        row = {
            **overrides,
            "duration_s": args.duration,
            "brute_speed_m_s": brute,
            "brute_period_revs": k,
            "gait_found": gait.found,
            "gait_speed_m_s": gait.steady_speed_m_s,
            "gait_period_revs": gait.period_revs,
            "gait_stable": gait.stable,
            "gait_slow_time_constant_s": gait.slow_time_constant_s,
            "gait_simulated_s": gait.simulated_s,
            "gait_wall_s": gait_wall,
            "section_deg": gait.section_deg,
            "difference_percent": diff,
        }
        rows.append(row)
        print(
            f"{overrides['cilia.angle_deg']:5.0f}  {overrides['motor.supply_voltage_v']:5.1f} | "
            f"{brute * 1e3:10.5f} {k:2d} | "
            f"{gait.steady_speed_m_s * 1e3:9.5f} {gait.period_revs:2d} "
            f"{gait.stable!s:6s} {gait.slow_time_constant_s:6.1f} | {diff:6.3f} "
            f"{gait.simulated_s:10.2f} {gait_wall:7.2f}"
        )
    if args.write is not None:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps({"designs": rows}, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.write}")


if __name__ == "__main__":
    main()

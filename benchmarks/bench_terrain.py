"""Speed of the default robot on 10 m of Ryugu-like terrain beside the same robot on flat
ground, in one run (the terrain target: within 2x of flat); with --construction, how the time
and memory of building a terrain grow with its rocks and profile points.

    python benchmarks/bench_terrain.py [--duration 30] [--repeat 3] [--law anchored]
    python benchmarks/bench_terrain.py --construction [--largest 1e6]

The terrain: a self-affine roughness (RMS 0.5 mm, Hurst 0.8, wavelengths 2 mm to 0.5 m) and a
power-law rock field (alpha = 2.65, Ryugu's; 20 rocks per metre of 5 mm to 40 mm) from
x = 0.15 m to 10.15 m, at Ryugu's gravity. The robot starts in the middle of it, its lowest tip
0.5 mm above the highest ground under its tips, and lands and walks there; on flat ground it
starts 0.5 mm above the surface with the same gravity. Prints, for each, the wall time per simulated
second of the integration (best of --repeat, less the run's setup: validating the config,
building the terrain and the start, measured on a 1 ms run and printed beside it), the wall time
per simulated second with the setup, right-hand-side evaluations, events and kink events per
simulated second, the distance walked, and the ratio terrain / flat of the integration.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import resource
import tempfile
import time
from pathlib import Path

import ciliahop
import numpy as np
from ciliahop import _core
from ciliahop.ranges import MAX_ENTRIES
from ciliahop.terrain import compose

X0_M = 5.0
# The default robot's COM height with its undeformed tips on flat ground, plus 0.5 mm.
Z0_ABOVE_TIPS_M = 0.035 + 5e-4

RYUGU_LIKE = {
    "environment.site": "ryugu",
    "terrain.x_min_m": 0.15,
    "terrain.x_max_m": 10.15,
    "terrain.roughness.rms_m": 5e-4,
    "terrain.roughness.hurst": 0.8,
    "terrain.roughness.wavelength_min_m": 0.002,
    "terrain.roughness.wavelength_max_m": 0.5,
    "terrain.roughness.seed": 1,
    "terrain.rock_field.per_metre": 20.0,
    "terrain.rock_field.alpha": 2.65,
    "terrain.rock_field.d_min_m": 0.005,
    "terrain.rock_field.d_max_m": 0.04,
    "terrain.rock_field.seed": 1,
}


def best_wall_s(overrides: dict, duration_s: float, repeat: int) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = ciliahop.simulate(duration_s, overrides=overrides, rate_hz=100.0)
        best = min(best, time.perf_counter() - start)
    return best, result


def measure(overrides: dict, duration_s: float, repeat: int) -> dict:
    ciliahop.simulate(0.2, overrides=overrides, rate_hz=100.0)  # warm-up
    # The setup of a run (validating the config, building the terrain, the start) is paid once
    # per run: measured on a 1 ms run and reported apart from the integration.
    setup_s, _ = best_wall_s(overrides, 1e-3, max(repeat, 5))
    best, result = best_wall_s(overrides, duration_s, repeat)
    assert result is not None
    return {
        "setup_ms": setup_s * 1e3,
        "ms_per_s": (best - setup_s) / duration_s * 1e3,
        "wall_ms_per_s": best / duration_s * 1e3,
        "rhs_per_s": result.stats["rhs_evaluations"] / duration_s,
        "events_per_s": result.stats["events"] / duration_s,
        "kinks_per_s": result.stats.get("kink_events", 0) / duration_s,
        "walked_mm": result.summary["displacement_m"] * 1e3,
    }


CONSTRUCTION_DOC = """Building terrains of n rocks or profile points, each in a fresh process:
  rock field   n rocks sampled on 10 m of track (per_metre = n / 10; 1e6 is the documented
               top, 1e5 per metre), diameters 5-50 mm, alpha 2.65;
  rocks        n explicit rocks (rows [x_m, radius_m, height_m]) along n mm of track;
  points_file  a CSV of n x, z lines (a sine 0.1 mm high every 10 µm).
The time is `load_params`: reading and checking the config, composing the terrain, the core's
pieces, its checks and the start on it; the memory is the process's peak resident size above
its size once ciliahop is imported. The growth is log10 of the time's ratio to the last size
(1.0 is linear; the construction before the envelope grew with 3.0)."""


def _build_once(kind: str, n: int, folder: str) -> tuple[float, float, int] | str:
    """In a fresh process: (seconds, MiB above the start, pieces) of building one terrain, or
    the key that refuses it."""
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    overrides: dict = {}
    if kind == "rock field":
        overrides = {
            "terrain.rock_field.per_metre": n / 10.0,
            "terrain.x_max_m": 10.15,
            "terrain.rock_field.seed": 1,
        }
    elif kind == "rocks":
        rng = np.random.default_rng(1)
        x = np.sort(rng.uniform(0.15, 0.15 + 1e-3 * n, n))
        radius = rng.uniform(0.002, 0.01, n)
        overrides = {"terrain.rocks": np.column_stack([x, radius, radius / 3]).tolist()}
    else:
        path = Path(folder) / f"profile-{n}.csv"
        if not path.exists():
            x = 0.2 + 1e-5 * np.arange(n)
            with path.open("w") as f:
                f.write("x_m,z_m\n")
                np.savetxt(f, np.column_stack([x, 1e-4 * np.sin(300 * x)]), "%.17g", ",")
        overrides = {"terrain.points_file": str(path)}
    start = time.perf_counter()
    try:
        params = ciliahop.load_params(overrides=overrides)
    except ciliahop.ConfigError as err:
        return str(err.key)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    pieces = len(_core.terrain_profile(params.to_core_dict(), [0.0])["boundaries_m"]) + 1
    return seconds, (peak - base) / 1024.0, pieces


def construction(largest: float) -> None:
    print(CONSTRUCTION_DOC)
    sizes = [10**k for k in range(2, int(math.log10(largest)) + 1)]
    context = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory() as folder:
        for kind in ("rock field", "rocks", "points_file"):
            print(
                f"\n{kind:12} {'n':>9} {'seconds':>9} {'growth':>7} {'MiB':>8} {'B/n':>6} "
                f"{'pieces':>9}"
            )
            last = None
            for n in sizes:
                if kind == "rocks" and n > MAX_ENTRIES["terrain.rocks"][0]:
                    print(f"{'':12} {n:9.0e} refused by `terrain.rocks` (its size bound)")
                    continue
                with context.Pool(1) as pool:
                    built = pool.apply(_build_once, (kind, n, folder))
                if isinstance(built, str):
                    print(f"{'':12} {n:9.0e} refused by `{built}`")
                    continue
                seconds, mib, pieces = built
                growth = f"{math.log10(seconds / last):7.2f}" if last else f"{'':7}"
                last = seconds
                per = mib * 2**20 / n
                print(f"{'':12} {n:9.0e} {seconds:9.3f} {growth} {mib:8.1f} {per:6.0f} {pieces:9d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--law", choices=["anchored", "printed"], default="anchored")
    parser.add_argument(
        "--construction", action="store_true", help="time and memory of building terrains"
    )
    parser.add_argument("--largest", type=float, default=1e6, help="with --construction")
    args = parser.parse_args()
    if args.construction:
        construction(args.largest)
        return
    law = {"contact.law": args.law, "body.x0_m": X0_M}
    params = ciliahop.load_params(overrides={**RYUGU_LIKE, **law, "body.z0_m": 1.0})
    core = compose(params)
    under_tips = np.linspace(X0_M - 0.045, X0_M + 0.045, 901).tolist()
    ground_m = float(np.max(_core.terrain_profile(params.to_core_dict(), under_tips)["z_m"]))
    terrain = {**RYUGU_LIKE, **law, "body.z0_m": Z0_ABOVE_TIPS_M + ground_m}
    flat = {"environment.site": "ryugu", **law, "body.z0_m": Z0_ABOVE_TIPS_M}
    print(
        f"terrain: {len(core['points_m'])} profile points, {len(core['rocks'])} rocks over 10 m; "
        f"{args.law} law, {args.duration:g} s, best of {args.repeat}"
    )
    rows = {"flat": measure(flat, args.duration, args.repeat)}
    rows["terrain"] = measure(terrain, args.duration, args.repeat)
    print(
        f"{'':8} {'ms/sim s':>9} {'(wall)':>9} {'setup ms':>9} {'rhs/s':>9} {'events/s':>9} "
        f"{'kinks/s':>8} {'walked mm':>10}"
    )
    for name, r in rows.items():
        print(
            f"{name:8} {r['ms_per_s']:9.2f} {r['wall_ms_per_s']:9.2f} {r['setup_ms']:9.1f} "
            f"{r['rhs_per_s']:9.0f} {r['events_per_s']:9.0f} {r['kinks_per_s']:8.1f} "
            f"{r['walked_mm']:10.2f}"
        )
    ratio = rows["terrain"]["ms_per_s"] / rows["flat"]["ms_per_s"]
    print(f"terrain / flat: {ratio:.2f}x (target <= 2x)")


if __name__ == "__main__":
    main()

"""Speed and memory of the core on the default robot (preset table1, the anchored law) beside
the printed law (preset paper).

    python benchmarks/bench_core.py [--duration 30] [--repeat 5] [--batch 64] [--batch-repeat 2]
        [--long 1000]

Prints, for each law side by side: wall time per simulated second of one run (best of
--repeat), steps, right-hand-side evaluations and events per simulated second; the speed-up of
`simulate_batch` on 2 threads over 1 (RAYON_NUM_THREADS, each in a fresh process since the
thread pool is sized once; alternated, best of --batch-repeat); and the peak resident memory of
a --long second run at 1 kHz, kept in memory and streamed to a Parquet file.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

_CHILD = r"""
import json, resource, sys, time
import ciliahop
mode, duration, count = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
if mode == "batch":
    variants = [{"motor.supply_voltage_v": 2.0 + 2.0 * k / count} for k in range(count)]
    ciliahop.simulate_batch(variants[:2], 0.1, keep_samples=False)  # warm-up
    start = time.perf_counter()
    ciliahop.simulate_batch(variants, duration, keep_samples=False)
    print(json.dumps({"wall_s": time.perf_counter() - start}))
elif mode == "stream":
    import os, tempfile
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.parquet")
        result = ciliahop.simulate_to_parquet(path, duration, rate_hz=1000.0)
        rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        mib = os.path.getsize(path) / 2**20
    print(json.dumps({"rss_mib": rss_mib, "rows": result.samples_written, "file_mib": mib}))
else:
    result = ciliahop.simulate(duration, rate_hz=1000.0)
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"rss_mib": rss_mib, "rows": len(result), "columns": len(result.columns)}))
"""


def _child(mode: str, duration_s: float, count: int, threads: int | None = None) -> dict:
    env = dict(os.environ)
    if threads is not None:
        env["RAYON_NUM_THREADS"] = str(threads)
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, mode, str(duration_s), str(count)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--duration", type=float, default=30.0, help="simulated time of one run (s)"
    )
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--batch", type=int, default=64, help="runs in the batch test")
    parser.add_argument("--batch-duration", type=float, default=10.0, help="each batch run (s)")
    parser.add_argument(
        "--batch-repeat", type=int, default=2, help="batch timings per thread count, alternated"
    )
    parser.add_argument("--long", type=float, default=1000.0, help="the memory run (s)")
    args = parser.parse_args(argv)

    import ciliahop

    ciliahop.simulate(0.1)  # load the extension before timing
    print(f"one run, {args.duration:g} s simulated at 1 kHz output (best of {args.repeat}):")
    for preset, law in (("table1", "anchored"), ("paper", "printed")):
        walls = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            result = ciliahop.simulate(args.duration, preset=preset)
            walls.append(time.perf_counter() - start)
        best = min(walls)
        stats = result.stats
        per_s = {k: stats[k] / args.duration for k in ("steps", "rhs_evaluations", "events")}
        print(
            f"  {law:8s} ({preset}): {best:.4f} s wall = {1e3 * best / args.duration:.3f} ms per "
            f"simulated second; per simulated second {per_s['steps']:.0f} steps, "
            f"{per_s['rhs_evaluations']:.0f} RHS evaluations "
            f"({1e9 * best / stats['rhs_evaluations']:.0f} ns each all included), "
            f"{per_s['events']:.0f} events; "
            f"energy created {result.summary['energy_created_j']:.2e} J"
        )

    # Alternated, best of each: a shared machine's load comes and goes within a minute.
    walls: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(args.batch_repeat):
        for threads in (1, 2):
            walls[threads].append(
                _child("batch", args.batch_duration, args.batch, threads)["wall_s"]
            )
    one, two = min(walls[1]), min(walls[2])
    print(
        f"simulate_batch, {args.batch} runs of {args.batch_duration:g} s (summary only, "
        f"best of {args.batch_repeat}):"
    )
    print(f"  1 thread {one:.3f} s, 2 threads {two:.3f} s: speed-up {one / two:.2f}")

    memory = _child("long", args.long, 0)
    print(
        f"one {args.long:g} s run at 1 kHz ({memory['rows']} rows x {memory['columns']} columns): "
        f"peak resident memory {memory['rss_mib']:.0f} MiB in memory (`simulate`)"
    )
    streamed = _child("stream", args.long, 0)
    print(
        f"  streamed to Parquet (`simulate_to_parquet`, {streamed['file_mib']:.0f} MiB file): "
        f"peak resident memory {streamed['rss_mib']:.0f} MiB"
    )


if __name__ == "__main__":
    main()

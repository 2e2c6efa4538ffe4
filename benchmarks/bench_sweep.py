"""Throughput of a design sweep: in-process batches, a Python loop of single runs, and Dask.

A design sweep: RUNS simulations of DURATION s of the default robot (preset table1; or
--preset paper, the printed law),
cilia angle in [50°, 75°] and supply voltage in [2, 4] V by Latin hypercube, with every
summary metric recorded to a Parquet dataset. It reports

- the in-process sweep (`ciliahop sweep`'s default: batches through `simulate_batch` on the
  core's thread pool, every core), in runs per second, dataset writing included;
- a Python loop of single `ciliahop.simulate` calls over the same points (samples recorded at
  the default 1 kHz, as a loop written by hand would): LOOP_RUNS of them are timed and the
  time extrapolated to RUNS, and the ratio of the two;
- the same sweep on a local Dask cluster of one single-threaded worker process per core,
  its overhead per run against in-process and the ratio of the wall times (cluster start-up
  reported apart), and a check that both datasets hold the same numbers.

    python benchmarks/bench_sweep.py                      # the full 10,000 × 10 s
    python benchmarks/bench_sweep.py --runs 500 --duration 2 --loop-runs 20
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import ciliahop
from ciliahop.design.backends import DaskBackend, InProcessBackend
from ciliahop.design.spec import parse_spec
from ciliahop.design.sweep import load_sweep, run_sweep


def make_spec(runs: int, duration_s: float) -> str:
    return f"""
duration_s = {duration_s!r}
[parameters]
"cilia.angle_deg" = {{ low = 50.0, high = 75.0 }}
"motor.supply_voltage_v" = {{ low = 2.0, high = 4.0 }}
[sampling]
method = "lhs"
n = {runs}
seed = 1
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10_000, help="runs in the sweep (10000)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated s per run (10)")
    parser.add_argument(
        "--loop-runs", type=int, default=100, help="single runs timed for the loop (100)"
    )
    parser.add_argument("--batch-size", type=int, default=256, help="runs per batch (256)")
    parser.add_argument(
        "--preset",
        default="table1",
        help="the robot: table1 (the anchored law, default) or paper (the printed law)",
    )
    parser.add_argument(
        "--method",
        default=None,
        help="solver.method of every run (the preset's: dop853), e.g. segmented",
    )
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="Dask workers (one per core)"
    )
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask back end")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()

    spec = parse_spec(make_spec(args.runs, args.duration), file="bench")
    method = {} if args.method is None else {"solver.method": args.method}
    base = ciliahop.load_params(preset=args.preset, overrides=method)
    figures: dict[str, object] = {
        "runs": args.runs,
        "preset": args.preset,
        "method": base.solver.method,
        "duration_s": args.duration,
        "batch_size": args.batch_size,
        "cores": os.cpu_count(),
        "rayon_threads": os.environ.get("RAYON_NUM_THREADS", "all cores"),
        "load_average_before": os.getloadavg()[0],
    }

    def say(text: str) -> None:
        if not args.json:
            print(text, flush=True)

    say(
        f"sweep of {args.runs} runs × {args.duration:g} s of preset {args.preset} "
        f"({figures['method']}), angle and "
        "supply voltage varied "
        f"(load average {figures['load_average_before']:.2f} on {os.cpu_count()} cores)"
    )
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        # warm up (imports, the summary probe) so that neither back end pays it
        run_sweep(parse_spec(make_spec(4, 0.01)), base, Path(tmp) / "warm-up")
        started, started_cpu = time.perf_counter(), time.process_time()
        with InProcessBackend() as backend:
            local = run_sweep(
                spec, base, Path(tmp) / "local", backend=backend, batch_size=args.batch_size
            )
        in_process_s = time.perf_counter() - started
        in_process_cpu_s = time.process_time() - started_cpu
        figures.update(
            in_process_s=in_process_s,
            in_process_cpu_s=in_process_cpu_s,
            in_process_runs_per_s=args.runs / in_process_s,
            ok=local.ok,
            failed=local.failed,
            invalid=local.invalid,
        )
        say(
            f"in-process: {in_process_s:.1f} s, {args.runs / in_process_s:.1f} runs/s, "
            f"{in_process_cpu_s:.0f} s of CPU time "
            f"({local.ok} ok, {local.failed} failed, {local.invalid} invalid)"
        )

        # a hand-written loop over the same points: time a subset, extrapolate
        frame = load_sweep(Path(tmp) / "local")
        points = frame[list(spec.parameters)].head(args.loop_runs).to_dict("records")
        started = time.perf_counter()
        for point in points:
            ciliahop.simulate(args.duration, preset=args.preset, overrides={**point, **method})
        per_run_s = (time.perf_counter() - started) / len(points)
        loop_s = per_run_s * args.runs
        figures.update(
            loop_runs_timed=len(points),
            loop_s_per_run=per_run_s,
            loop_extrapolated_s=loop_s,
            speedup_over_loop=loop_s / in_process_s,
        )
        say(
            f"Python loop of simulate(): {per_run_s * 1e3:.1f} ms per run over {len(points)} "
            f"runs, so {loop_s:.0f} s for {args.runs} (extrapolated): the sweep is "
            f"{loop_s / in_process_s:.1f}× faster"
        )

        if not args.no_dask:
            started = time.perf_counter()
            backend = DaskBackend(cluster="local", workers=args.workers)
            startup_s = time.perf_counter() - started
            try:
                started = time.perf_counter()
                remote = run_sweep(
                    spec, base, Path(tmp) / "dask", backend=backend, batch_size=args.batch_size
                )
                dask_s = time.perf_counter() - started
            finally:
                backend.close()
            same = load_sweep(Path(tmp) / "dask").equals(frame)
            overhead_ms = (dask_s - in_process_s) / args.runs * 1e3
            figures.update(
                dask_workers=args.workers,
                dask_startup_s=startup_s,
                dask_s=dask_s,
                dask_runs_per_s=args.runs / dask_s,
                dask_overhead_ms_per_run=overhead_ms,
                dask_over_in_process=dask_s / in_process_s,
                dask_same_numbers=same,
                dask_ran=remote.ran,
            )
            say(
                f"Dask local cluster ({args.workers} workers × 1 thread; start-up "
                f"{startup_s:.1f} s apart): {dask_s:.1f} s, {args.runs / dask_s:.1f} runs/s, "
                f"{dask_s / in_process_s:.3f}× in-process, {overhead_ms:+.3f} ms per run; "
                f"same numbers: {same}"
            )
    figures["load_average_after"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

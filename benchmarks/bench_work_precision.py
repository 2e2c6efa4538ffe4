"""Work against precision of the integrators: DOP853 restarted at every switch (the default
and the reference) and the segmented integrator (DOPRI5 on the short segments between switches).

    python benchmarks/bench_work_precision.py [--duration 10] [--preset table1 paper]
        [--rtol 1e-6 1e-7 1e-8 1e-9 1e-10] [--method dop853 segmented] [--repeat 2]

For each preset, method and rtol (atol = 1e-3 rtol), against the reference (DOP853 at rtol
1e-12, atol 1e-15, docs/numerics.md, "The work-precision plan"): wall time per simulated
second and the process's CPU time per simulated second (best of --repeat; on a loaded
machine the CPU time is the steadier figure), the largest position error of the centre of
mass over the 1 kHz samples, |energy_created| over the energy throughput (eccentric work +
damper and friction dissipation), and the counters: right-hand-side evaluations per event,
per-cilium evaluations per simulated second (whole evaluations x cilia; the event slots
evaluated alone are not counted), events per simulated second, rejected steps, and the
events against the reference's.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def _run(preset: str, duration_s: float, rtol: float, atol: float, repeat: int, method: str):
    import ciliahop

    overrides = {"solver.rtol": rtol, "solver.atol": atol, "solver.method": method}
    best, best_cpu = math.inf, math.inf
    result = None
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = ciliahop.simulate(duration_s, preset=preset, overrides=overrides)
        best = min(best, time.perf_counter() - start)
        best_cpu = min(best_cpu, time.process_time() - start_cpu)
    assert result is not None
    return (best, best_cpu), result


def _row(
    preset: str, label: str, times: tuple[float, float], run, reference, duration_s: float
) -> str:
    s, st = run.summary, run.stats
    throughput = s["work_eccentric_j"] + s["dissipated_dampers_j"] + s["dissipated_friction_j"]
    x, z = np.asarray(run["x_m"]), np.asarray(run["z_m"])
    x_ref, z_ref = np.asarray(reference["x_m"]), np.asarray(reference["z_m"])
    n = min(len(x), len(x_ref))
    error = float(np.max(np.hypot(x[:n] - x_ref[:n], z[:n] - z_ref[:n])))
    cilia = len(run.start["anchors_m"])
    events = max(st["events"], 1)
    return (
        f"{preset:7s} {label:>13s} {1e3 * times[0] / duration_s:9.2f} "
        f"{1e3 * times[1] / duration_s:8.2f} {error:10.2e} "
        f"{abs(s['energy_created_j']) / throughput:10.2e} {st['rhs_evaluations'] / events:8.1f} "
        f"{st['rhs_evaluations'] * cilia / duration_s:10.0f} {st['events'] / duration_s:8.0f} "
        f"{st['rejected_steps']:6d} {st['events'] - reference.stats['events']:+7d}"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument("--preset", nargs="+", default=["table1", "paper"])
    parser.add_argument("--rtol", nargs="+", type=float, default=[1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
    parser.add_argument("--method", nargs="+", default=["dop853", "segmented"])
    parser.add_argument("--repeat", type=int, default=2, help="timings per point (best)")
    args = parser.parse_args(argv)

    import ciliahop

    ciliahop.simulate(0.1)  # load the extension before timing
    print(
        "preset  method    rtol  wall ms/s  cpu ms/s  max |dG| m  |E_c|/thru  RHS/evt "
        " cilium-ev/s  evt/s  rejct  evt-ref"
    )
    for preset in args.preset:
        ref_wall, reference = _run(preset, args.duration, 1e-12, 1e-15, 1, "dop853")
        # The methods alternate at each tolerance, so that a machine's drift hits both alike.
        for rtol in args.rtol:
            for method in args.method:
                wall, run = _run(preset, args.duration, rtol, 1e-3 * rtol, args.repeat, method)
                label = f"{method[:9]} {rtol:.0e}"
                print(_row(preset, label, wall, run, reference, args.duration))
        print(_row(preset, "dop853 ref", ref_wall, reference, reference, args.duration))


if __name__ == "__main__":
    main()

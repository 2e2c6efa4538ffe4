"""Work against precision of the integrators: DOP853 restarted at every switch (the reference)
and the segmented integrator (DOPRI5 on the short segments between switches; the default).

    python benchmarks/bench_work_precision.py [--duration 10] [--preset table1 paper]
        [--rtol 1e-6 1e-7 1e-8 1e-9 1e-10] [--method dop853 segmented] [--repeat 2]
        [--plot work_precision.png]

For each preset, method and rtol (atol = 1e-3 rtol), against the reference (DOP853 at rtol
1e-12, atol 1e-15, docs/numerics.md, "The work-precision plan"): wall time per simulated
second and the process's CPU time per simulated second (best of --repeat; on a loaded
machine the CPU time is the steadier figure), the largest position error of the centre of
mass over the 1 kHz samples, |energy_created| over the energy throughput (eccentric work +
damper and friction dissipation), and the counters: right-hand-side evaluations per event,
per-cilium evaluations per simulated second (whole evaluations x cilia; the event slots
evaluated alone are not counted), events per simulated second, rejected steps, and the
events against the reference's. `--plot` draws the CPU time per simulated second against both
errors, a line per method and a row per preset, each point labelled with its rtol.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _run(preset: str, duration_s: float, rtol: float, atol: float, method: str):
    """One run and its (wall, CPU) time."""
    import ciliahop

    overrides = {"solver.rtol": rtol, "solver.atol": atol, "solver.method": method}
    start, start_cpu = time.perf_counter(), time.process_time()
    result = ciliahop.simulate(duration_s, preset=preset, overrides=overrides)
    return (time.perf_counter() - start, time.process_time() - start_cpu), result


def _errors(run, reference) -> tuple[float, float]:
    """The largest distance of G from the reference's (m) and |energy created| / throughput."""
    s = run.summary
    throughput = s["work_eccentric_j"] + s["dissipated_dampers_j"] + s["dissipated_friction_j"]
    x, z = np.asarray(run["x_m"]), np.asarray(run["z_m"])
    x_ref, z_ref = np.asarray(reference["x_m"]), np.asarray(reference["z_m"])
    n = min(len(x), len(x_ref))
    error = float(np.max(np.hypot(x[:n] - x_ref[:n], z[:n] - z_ref[:n])))
    return error, abs(s["energy_created_j"]) / throughput


def _row(
    preset: str, label: str, times: tuple[float, float], run, reference, duration_s: float
) -> str:
    st = run.stats
    error, energy = _errors(run, reference)
    cilia = len(run.start["anchors_m"])
    events = max(st["events"], 1)
    return (
        f"{preset:7s} {label:>13s} {1e3 * times[0] / duration_s:9.2f} "
        f"{1e3 * times[1] / duration_s:8.2f} {error:10.2e} "
        f"{energy:10.2e} {st['rhs_evaluations'] / events:8.1f} "
        f"{st['rhs_evaluations'] * cilia / duration_s:10.0f} {st['events'] / duration_s:8.0f} "
        f"{st['rejected_steps']:6d} {st['events'] - reference.stats['events']:+7d}"
    )


def _plot(points: dict, path: str) -> None:
    """CPU ms per simulated second against the position and the energy error, per preset. A
    preset whose energy created is its law's own (the printed law's, a quarter of the
    throughput at every tolerance) gets no energy panel."""
    from ciliahop._figures import add_grid, new_figure, save_png
    from matplotlib.ticker import FormatStrFormatter

    presets = list(dict.fromkeys(preset for preset, _ in points))
    figure = new_figure(9.0, 3.6 * len(presets), dpi=110)
    axes = figure.subplots(len(presets), 2, squeeze=False)
    for row, preset in enumerate(presets):
        lines = {method: line for (name, method), line in points.items() if name == preset}
        audit_closes = min(energy for line in lines.values() for *_, energy in line) < 1e-3
        for method, line in lines.items():
            rtols, cpu_ms, errors, energies = zip(*line, strict=True)
            for ax, x in zip(axes[row], (errors, energies), strict=True):
                if x is energies and not audit_closes:
                    continue
                ax.loglog(x, cpu_ms, "o-", label=method)
                for rtol, xi, yi in zip(rtols, x, cpu_ms, strict=True):
                    ax.annotate(
                        f"{rtol:.0e}",
                        (xi, yi),
                        fontsize=7,
                        xytext=(3, 3),
                        textcoords="offset points",
                    )
        left, right = axes[row]
        left.set_xlabel("largest |ΔG| against DOP853 at rtol 1e-12 (m)")
        left.set_ylabel(f"{preset}: CPU ms per simulated s")
        if audit_closes:
            right.set_xlabel("|energy created| / energy throughput")
        else:
            right.set_axis_off()
            right.text(
                0.5,
                0.5,
                "energy created: the law's own,\nnot the integrator's",
                ha="center",
                va="center",
                transform=right.transAxes,
            )
        for ax in (left, right) if audit_closes else (left,):
            add_grid(ax, which="both")
            ax.legend(fontsize=8)
            ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    print(f"wrote {save_png(figure, path)}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument("--preset", nargs="+", default=["table1", "paper"])
    parser.add_argument("--rtol", nargs="+", type=float, default=[1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
    parser.add_argument("--method", nargs="+", default=["dop853", "segmented"])
    parser.add_argument(
        "--repeat", type=int, default=2, help="passes over every point; the best timing of each"
    )
    parser.add_argument("--plot", default=None, help="write the work-precision figure (PNG)")
    args = parser.parse_args(argv)

    import ciliahop

    ciliahop.simulate(0.1)  # load the extension before timing
    print(
        "preset  method    rtol  wall ms/s  cpu ms/s  max |dG| m  |E_c|/thru  RHS/evt "
        " cilium-ev/s  evt/s  rejct  evt-ref"
    )
    points: dict[tuple[str, str], list[tuple[float, float, float, float]]] = {}
    for preset in args.preset:
        ref_wall, reference = _run(preset, args.duration, 1e-12, 1e-15, "dop853")
        # The methods alternate at each tolerance, and each repeat passes over every point, so
        # that a minute in which the machine is slow costs one timing of each, not all of one.
        grid = [(rtol, method) for rtol in args.rtol for method in args.method]
        best: dict[tuple[float, str], tuple[tuple[float, float], object]] = {}
        for _ in range(args.repeat):
            for rtol, method in grid:
                times, run = _run(preset, args.duration, rtol, 1e-3 * rtol, method)
                if (rtol, method) in best:
                    kept = best[rtol, method][0]
                    times = (min(times[0], kept[0]), min(times[1], kept[1]))
                best[rtol, method] = (times, run)
        for rtol, method in grid:
            times, run = best[rtol, method]
            label = f"{method[:9]} {rtol:.0e}"
            print(_row(preset, label, times, run, reference, args.duration))
            error, energy = _errors(run, reference)
            cpu_ms = 1e3 * times[1] / args.duration
            points.setdefault((preset, method), []).append((rtol, cpu_ms, error, energy))
        print(_row(preset, "dop853 ref", ref_wall, reference, reference, args.duration))
    if args.plot:
        _plot(points, args.plot)


if __name__ == "__main__":
    main()

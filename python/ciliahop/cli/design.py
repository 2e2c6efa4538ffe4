"""`ciliahop sweep`, `optimize`, `sensitivity`, `plot-sweep`: design exploration.

In-process or on Dask.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self

import click
from rich.table import Table
from rich.text import Text

from .._plain import plain
from ._common import (
    EXIT_INTERRUPTED,
    backend_from_options,
    backend_options,
    check_output_path,
    config_options,
    fail,
    format_number,
    load_from_options,
    make_parent,
    print_json,
    reports_errors,
    stderr_console,
    stdout_console,
)

if TYPE_CHECKING:
    from ..config import Params
    from ..design.spec import DesignSpec

COMMANDS: list[click.Command] = []

EXIT_BUDGET = 3
"""Exit code of a sweep stopped by its --max-wall-time (the rest can be resumed)."""


class RunProgress:
    """A progress bar of runs on stderr with the rate and the time remaining; only on a
    terminal, so that logs of batch jobs stay clean."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.console = stderr_console()
        self._progress: Any = None
        self._task: Any = None

    def __call__(self, completed: int, total: int) -> None:
        if not self.console.is_terminal:
            return
        if self._progress is None:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn(self.label),
                BarColumn(),
                MofNCompleteColumn(),
                TaskProgressColumn(),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self.console,
                transient=True,
            )
            self._progress.start()
            self._started = time.perf_counter()
            self._task = self._progress.add_task(self.label, total=total, rate="")
        elapsed = time.perf_counter() - self._started
        rate = f"{completed / elapsed:,.1f} runs/s" if completed and elapsed > 0 else ""
        self._progress.update(self._task, completed=completed, total=total, rate=rate)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()


def _say_what_points_are(spec: DesignSpec, spec_path: Path) -> None:
    """An old spec (a duration, no mode) keeps its meaning, and says once, as its work starts,
    what else there is."""
    if spec.mode is None and spec.duration_s is not None:
        click.echo(
            f"note: {spec_path} ranks {spec.duration_s:g} s runs from rest (the robot takes "
            'minutes to reach its speed); mode = "steady" ranks steady gaits',
            err=True,
        )


def _load(
    spec_path: Path, preset: str, config: Path | None, sets: tuple[str, ...]
) -> tuple[DesignSpec, Params]:
    from ..design.spec import load_spec

    spec = load_spec(spec_path)
    base = load_from_options(preset, config, sets)
    if spec.steady:
        from ..design.sweep import apply_fixed
        from ..gait import check_periodic

        check_periodic(apply_fixed(spec, base))
    return spec, base


SPEC_ARGUMENT = click.argument(
    "spec_path", metavar="SPEC.toml", type=click.Path(dir_okay=False, path_type=Path)
)


# ---------------------------------------------------------------------------------------------


def _list_metrics(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    """--list-metrics: every metric a spec may record, one a line, then exit."""
    if not value or ctx.resilient_parsing:
        return
    from ..design.spec import summary_metrics
    from ..gait import GAIT_METRICS

    for name in summary_metrics():
        click.echo(name)
    for name in GAIT_METRICS:
        if name not in summary_metrics():
            click.echo(f'{name}  (mode = "steady")')
    ctx.exit(0)


@click.command("sweep")
@click.option(
    "--list-metrics",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_list_metrics,
    help="Print every metric a spec may record (`metrics`, objectives, constraints) and exit.",
)
@SPEC_ARGUMENT
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    metavar="DIR",
    help="Dataset directory: one Parquet part per batch and _sweep.json (the spec's hash).",
)
@click.option(
    "--resume", is_flag=True, help="Continue the sweep in --out: run only the run ids not there."
)
@click.option(
    "--run-wall-time",
    "run_wall_s",
    type=click.FloatRange(min=0.0, min_open=True),
    metavar="SECONDS",
    help=(
        "Wall-time budget of each run: a run over it is a failed row (WallTimeBudget). "
        "The step budget of each run is --set solver.max_steps=N (or [fixed] in the spec)."
    ),
)
@click.option(
    "--max-wall-time",
    "max_wall_s",
    type=click.FloatRange(min=0.0, min_open=True),
    metavar="SECONDS",
    help=(
        "Wall-time budget of the whole sweep: no batch starts after it, the parts written "
        "so far are kept and --resume continues (exit code 3)."
    ),
)
@config_options
@backend_options
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON on stdout.")
@reports_errors
def sweep(
    spec_path: Path,
    out: Path,
    resume: bool,
    run_wall_s: float | None,
    max_wall_s: float | None,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
    as_json: bool,
) -> None:
    """Run every point of a sweep spec and write one row per run to a Parquet dataset.

    The spec (TOML; docs/design.md) names the parameters (grid `values`, or `low`/`high`
    bounds sampled by grid, random, lhs or sobol), [fixed] keys, duration_s and the metrics.
    The robot is --preset/--config/--set with [fixed] on top. Each row holds a run id (a hash
    of the parameters), the parameters, the metrics, a status (ok, failed, invalid) and the
    error. Parts are written as batches finish: after an interruption, --resume runs the rest.

    \b
    Examples:
      ciliahop sweep angle-voltage.toml --out sweeps/av
      ciliahop sweep angle-voltage.toml --out sweeps/av --resume --scheduler tcp://10.0.0.5:8786
    """
    from ..design.sweep import SweepPlan, check_directory, describe_counts, run_sweep

    spec, base = _load(spec_path, preset, config, sets)
    plan = SweepPlan.make(spec, base)
    check_directory(out, plan.manifest(), resume=resume, bad=[] if resume else None)
    backend = backend_from_options(scheduler, cluster, workers, connect_timeout_s)
    _say_what_points_are(spec, spec_path)
    written = {"runs": 0}

    def count(_path: Path, runs: int) -> None:
        written["runs"] += runs

    try:
        with backend, RunProgress("sweep") as progress:
            report = run_sweep(
                spec,
                base,
                out,
                backend=backend,
                resume=resume,
                batch_size=batch_size,
                progress=progress,
                on_part=count,
                run_wall_s=run_wall_s,
                max_wall_s=max_wall_s,
            )
    except KeyboardInterrupt:
        fail(
            f"interrupted: {written['runs']} runs were written to {out}; continue with --resume",
            code=EXIT_INTERRUPTED,
        )
    for part in report.unreadable:
        click.echo(
            f"warning: {out}: the part {part} was unreadable; set aside as .unreadable-*, its "
            "points were run again",
            err=True,
        )
    if as_json:
        print_json(
            {
                "out": str(out),
                "points": report.points,
                "already_done": report.skipped,
                "ran": report.ran,
                "ok": report.ok,
                "failed": report.failed,
                "invalid": report.invalid,
                "duplicates": report.duplicates,
                "parts": report.parts,
                "wall_time_s": report.wall_s,
                "runs_per_s": report.runs_per_s if report.ran else None,
                "backend": report.backend,
                "unreadable_parts": report.unreadable,
                "budget_reached": report.budget_reached,
            }
        )
        if report.budget_reached:
            sys.exit(EXIT_BUDGET)
        return
    if not report.ran and not report.budget_reached:
        click.echo(f"{out}: all {report.points} runs are done; nothing to run")
        return
    resumed = f"; {report.skipped} were already done" if report.skipped else ""
    click.echo(
        f"ran {report.ran} of {report.points} runs ({describe_counts(report)}) in "
        f"{report.wall_s:.1f} s, {report.runs_per_s:,.1f} runs/s, {report.backend}, "
        f"{base.contact.law} law{resumed}"
    )
    click.echo(f"wrote {report.parts} part{'s' if report.parts != 1 else ''} to {out}")
    if report.budget_reached:
        fail(
            f"the sweep's wall-time budget of {max_wall_s:g} s was reached after {report.ran} of "
            f"{report.points - report.skipped} runs; continue with --resume",
            code=EXIT_BUDGET,
        )


COMMANDS.append(sweep)


# ---------------------------------------------------------------------------------------------


@click.command("optimize")
@SPEC_ARGUMENT
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    metavar="DIR",
    help=(
        "New directory for history.parquet, best.toml (one objective) or pareto/NNN.toml "
        "(several), and convergence.png or pareto.png."
    ),
)
@click.option(
    "--algorithm",
    type=click.Choice(["cmaes", "nsga2", "random"]),
    help="Override the spec's [optimize] algorithm (random: uniform search, a baseline).",
)
@config_options
@backend_options
@reports_errors
def optimize(
    spec_path: Path,
    out: Path,
    algorithm: str | None,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
) -> None:
    """Optimise the robot over the spec's bounded parameters: CMA-ES for one objective,
    NSGA-II for several (e.g. speed against energy per metre).

    The spec's [optimize] section names the objectives ({metric, goal = "max"|"min"}),
    constraints ({metric, max, min}), the budget of evaluations and the population. Designs
    keep μ0·|tanφ| < 1 by construction. The best design or each Pareto design is written as
    a complete config: `ciliahop simulate --config DIR/best.toml` runs it.

    \b
    Example:
      ciliahop optimize speed-energy.toml --out opt/speed-energy --cluster local
    """
    from ..design.optimize import optimize_spec
    from ..design.outputs import check_output_directory, write_outputs

    spec, base = _load(spec_path, preset, config, sets)
    if spec.optimize is None:
        fail(f"{spec_path}: the spec has no [optimize] section (docs/design.md)")
    if algorithm == "cmaes" and len(spec.optimize.objectives) != 1:
        fail(
            f"--algorithm cmaes optimises one objective; {spec_path} has "
            f"{len(spec.optimize.objectives)}: use nsga2"
        )
    check_output_directory(out)
    # refuse a bad problem before any cluster starts
    from ..design.optimize import RobotProblem

    notes = RobotProblem(spec, base).notes
    console = stdout_console()
    click.echo(f"optimizing the {base.contact.law} law's robot", err=True)
    for note in notes:
        click.echo(f"note: {note}", err=True)
    backend = backend_from_options(scheduler, cluster, workers, connect_timeout_s)
    _say_what_points_are(spec, spec_path)
    try:
        with backend, RunProgress("optimize") as progress:
            result = optimize_spec(
                spec,
                base,
                backend=backend,
                batch_size=batch_size,
                algorithm=algorithm,
                on_generation=lambda _g, done, budget: progress(done, budget),
            )
    except KeyboardInterrupt:
        fail("interrupted: nothing was written", code=EXIT_INTERRUPTED)
    written = write_outputs(result, out)
    objectives = spec.optimize.objectives
    table = Table(title=_optimum_title(result), title_justify="left")
    table.add_column("design" if len(objectives) > 1 else "")
    # long names fold rather than lose their tail (the unit)
    for key in spec.bounded_keys:
        table.add_column(key, justify="right", overflow="fold")
    for item in objectives:
        table.add_column(f"{item.metric} ({item.goal})", justify="right", overflow="fold")
    for rank, row in enumerate(result.best[:20]):
        name = f"{rank:03d}" if len(objectives) > 1 else "best"
        cells = [format_number(plain(result.history.at[row, k])) for k in spec.bounded_keys]
        cells += [format_number(plain(result.history.at[row, o.metric])) for o in objectives]
        table.add_row(Text(name), *(Text(c) for c in cells))
    console.print(table)
    if len(result.best) > 20:
        click.echo(f"... and {len(result.best) - 20} more in {out / 'pareto'}")
    if not result.best:
        click.echo("no feasible design was found: relax the constraints or widen the bounds")
    click.echo(f"wrote {len(written)} files to {out}")


def _optimum_title(result: Any) -> str:
    h = result.history
    feasible = int(h["feasible"].sum())
    kind = (
        "best design"
        if len(result.spec.optimize.objectives) == 1
        else (f"Pareto set ({len(result.best)} designs)")
    )
    return f"{result.algorithm_name}: {kind} of {len(h)} evaluations ({feasible} feasible)"


COMMANDS.append(optimize)


# ---------------------------------------------------------------------------------------------


@click.command("sensitivity")
@SPEC_ARGUMENT
@click.option(
    "--out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    metavar="DIR",
    help="New directory for indices.parquet, runs.parquet and sensitivity.png.",
)
@config_options
@backend_options
@click.option("--json", "as_json", is_flag=True, help="Print the indices as JSON on stdout.")
@reports_errors
def sensitivity(
    spec_path: Path,
    out: Path,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
    as_json: bool,
) -> None:
    """Sobol first-order and total indices (SALib) of metrics over the spec's bounded
    parameters, with bootstrap confidence intervals: a table, a bar plot and the runs.

    The spec's [sensitivity] section sets the base sample size n (a power of 2; n × (d + 2)
    runs for d parameters), the seed, the confidence level and the metrics (default: the
    spec's metrics).

    \b
    Example:
      ciliahop sensitivity cilia.toml --out sens/cilia
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .._io import atomic_path
    from ..design.outputs import check_output_directory
    from ..design.plots import plot_sensitivity
    from ..design.sensitivity import SensitivityError, analyse_spec

    spec, base = _load(spec_path, preset, config, sets)
    check_output_directory(out)

    def write(frame: Any, path: Path) -> None:
        with atomic_path(path) as tmp:
            pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), tmp)

    from ..design.sensitivity import check_spec

    check_spec(spec, base)  # before any cluster starts
    backend = backend_from_options(scheduler, cluster, workers, connect_timeout_s)
    _say_what_points_are(spec, spec_path)
    try:
        with backend, RunProgress("sensitivity") as progress:
            result = analyse_spec(
                spec, base, backend=backend, batch_size=batch_size, progress=progress
            )
    except KeyboardInterrupt:
        fail("interrupted: nothing was written", code=EXIT_INTERRUPTED)
    except SensitivityError as err:
        out.mkdir(parents=True, exist_ok=True)
        write(err.samples, out / "runs.parquet")
        fail(f"{err} (the runs are in {out / 'runs.parquet'})")
    out.mkdir(parents=True, exist_ok=True)
    write(result.indices, out / "indices.parquet")
    assert result.samples is not None
    write(result.samples, out / "runs.parquet")
    plot = plot_sensitivity(result.indices, out / "sensitivity.png", confidence=result.confidence)
    if as_json:
        print_json(
            {
                "n": result.n,
                "confidence": result.confidence,
                "indices": result.indices.to_dict(orient="records"),
            }
        )
        return
    console = stdout_console()
    level = f"{result.confidence:.0%}"
    table = Table(
        title=f"Sobol indices, N = {result.n} ({len(result.samples)} runs), ± {level} interval",
        title_justify="left",
    )
    for name in ("metric", "parameter"):
        table.add_column(name)
    table.add_column("S1", justify="right")
    table.add_column("ST", justify="right")
    for metric, rows in result.indices.groupby("metric", sort=False):
        for _, row in rows.iterrows():
            table.add_row(
                Text(str(metric)),
                Text(str(row["parameter"])),
                Text(_pm(row["S1"], row["S1_conf"])),
                Text(_pm(row["ST"], row["ST_conf"])),
            )
        table.add_section()
    console.print(table)
    click.echo(f"wrote {out / 'indices.parquet'}, {out / 'runs.parquet'} and {plot}")


def _pm(value: float, conf: float) -> str:
    if math.isnan(value):  # a constant metric
        return "–"
    return f"{value:.3f} ± {conf:.3f}"


COMMANDS.append(sensitivity)


# ---------------------------------------------------------------------------------------------


@click.command("plot-sweep")
@click.argument("sweep_dir", metavar="DIR", type=click.Path(file_okay=False, path_type=Path))
@click.option("--x", "x", required=True, metavar="KEY", help="Parameter on the horizontal axis.")
@click.option("--y", "y", metavar="KEY", help="Second parameter: draw a heat map over (x, y).")
@click.option("--metric", required=True, metavar="NAME", help="Metric to plot (a column).")
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.png",
    help="The PNG to write (default: DIR/_plots/METRIC-vs-X[-Y].png, which readers skip).",
)
@reports_errors
def plot_sweep(sweep_dir: Path, x: str, y: str | None, metric: str, output: Path | None) -> None:
    """Plot a metric of a sweep against one parameter, or as a heat map over two.

    With one parameter every run is a dot, with the mean and the range over the other
    parameters at each value (or in bins of scattered samples); with --y each cell holds the
    mean. Failed and invalid runs are left out and counted in the title.

    \b
    Examples:
      ciliahop plot-sweep sweeps/av --x cilia.angle_deg --metric mean_velocity_m_s
      ciliahop plot-sweep sweeps/av --x cilia.angle_deg --y motor.supply_voltage_v \\
          --metric energy_per_metre_j_m
    """
    from ..design.plots import plot_sweep as draw
    from ..design.sweep import load_sweep, read_manifest

    check_output_path(output, "--output", (".png",))
    manifest = read_manifest(sweep_dir)
    parameters = list(manifest.get("parameters", []))
    metrics = list(manifest.get("metrics", []))
    for option, key in (("--x", x), ("--y", y)):
        if key is not None and key not in parameters:
            valid = ", ".join(parameters) or "none"
            fail(
                f"{option} {key}: not a parameter of the sweep in {sweep_dir} "
                f"(its parameters: {valid})"
            )
    if y is not None and y == x:
        fail(f"--y {y}: is the same parameter as --x")
    if metric not in metrics:
        from ..design.spec import metrics_text

        fail(
            f"--metric {metric}: not recorded by the sweep in {sweep_dir} "
            f"({metrics_text(list(metrics), metric)})"
        )
    unreadable: list[str] = []
    frame = load_sweep(sweep_dir, unreadable=unreadable)
    for part in unreadable:
        click.echo(
            f"warning: {sweep_dir}: skipped the unreadable part {part}; "
            "`ciliahop sweep SPEC --out DIR --resume` runs its points again",
            err=True,
        )
    if frame.empty:
        fail(f"{sweep_dir}: the sweep has no rows yet")
    for option, key in (("--x", x), ("--y", y)):
        if key is not None and y is not None and frame[key].dtype.kind not in "fiub":
            fail(
                f"{option} {key}: a heat map needs numeric parameters; this one holds lists "
                "or names (plot it alone with --x)"
            )
    if not ((frame["status"] == "ok").any()):
        fail(f"{sweep_dir}: no run succeeded, nothing to plot")
    scales = {
        k: v.get("scale") == "log"
        for k, v in manifest.get("spec", {}).get("parameters", {}).items()
    }
    if output is None:
        name = f"{metric}-vs-{x}" + (f"-{y}" if y else "") + ".png"
        output = sweep_dir / "_plots" / name
    make_parent(output)
    path = draw(
        frame,
        output,
        x=x,
        y=y,
        metric=metric,
        log_x=scales.get(x, False),
        log_y=scales.get(y, False) if y else False,
    )
    click.echo(f"wrote the plot to {path}")


COMMANDS.append(plot_sweep)

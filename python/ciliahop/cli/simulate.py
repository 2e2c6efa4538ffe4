"""`ciliahop simulate`: one run, written to CSV or Parquet, plotted, summarised."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import click

from .._io import partial_path
from ..config import load_params, parse_assignments
from ..state import load_state
from ._common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    check_output_path,
    config_options,
    fail,
    finishing_writes,
    load_from_options,
    make_parent,
    positive_finite,
    print_json,
    reports_errors,
    simulate_with_progress,
    stdout_console,
    summary_table,
)

OUTPUT_SUFFIXES = (".csv", ".parquet")


@click.command("simulate")
@config_options
@click.option(
    "--duration",
    "duration_s",
    type=float,
    default=10.0,
    show_default=True,
    callback=positive_finite,
    metavar="SECONDS",
    help="Simulated time (s).",
)
@click.option(
    "--rate",
    "rate_hz",
    type=float,
    default=1000.0,
    show_default=True,
    callback=positive_finite,
    metavar="HZ",
    help="Sampling rate of the recorded columns (Hz); samples at t = k / rate, from t = 0.",
)
@click.option(
    "--output",
    "-o",
    "output",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv|FILE.parquet",
    help=(
        "Write the recorded columns, each name ending in its unit (t_s, x_m, z_m, theta_rad, "
        "motor_speed_rad_s, ...). The extension chooses the format; Parquet also stores the "
        "parameters and the summary as metadata, and is written while the run goes (a run of "
        "any length in bounded memory). A failed run writes what was computed."
    ),
)
@click.option(
    "--forces",
    is_flag=True,
    help="Also record the contact forces of every cilium (N), one column per cilium.",
)
@click.option(
    "--plot",
    "plot",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.png",
    help="Plot X (mm; the paper's Fig. 9), Z (mm), θ (rad) and motor ω (rad/s) against time (s).",
)
@click.option(
    "--max-wall-time",
    "max_wall_s",
    type=float,
    default=None,
    callback=lambda ctx, param, v: None if v is None else positive_finite(ctx, param, v),
    metavar="SECONDS",
    help=(
        "Wall-time budget: stop the run after this long and write what was computed, as "
        "for a failure (the step budget is --set solver.max_steps=N)."
    ),
)
@click.option(
    "--resume",
    "resume",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.json|FILE.parquet",
    help=(
        "Go on from a saved state (--save-state, or the Parquet file of an earlier run) for "
        "--duration more, bit for bit as if that run had not stopped. Its saved parameters "
        "are used (--config replaces them, --set applies on top; --preset is not used)."
    ),
)
@click.option(
    "--save-state",
    "save_state",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.json",
    help=(
        "Write the run's final hybrid state (continuous state, modes, anchors, airborne "
        "shapes, step control) and its parameters as JSON, for --resume: a checkpoint."
    ),
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help=(
        "Print the status, error, start height, summary and solver statistics as JSON on "
        "stdout instead of the table (non-finite numbers as null)."
    ),
)
@reports_errors
def simulate(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duration_s: float,
    rate_hz: float,
    output: Path | None,
    forces: bool,
    plot: Path | None,
    max_wall_s: float | None,
    resume: Path | None,
    save_state: Path | None,
    as_json: bool,
) -> None:
    """Simulate the robot and print a summary of the run.

    Parameters come from --preset, then --config, then each --set. Bad input is refused
    before the run with one line on stderr and exit code 2; a numerical failure writes what
    was computed to --output, reports the time and the quantity that failed, and exits with
    code 2 (130 if interrupted with Ctrl-C). A failed or interrupted run's samples go to
    FILE.partial.csv (or .parquet) beside --output, never over a previous result; --max-wall-time
    bounds the run's wall time and `--set solver.max_steps=N` its steps.

    \b
    Examples:
      ciliahop simulate --duration 20 --set motor.duty=0.6 --output run.parquet
      ciliahop simulate --config robot.toml --plot run.png --json
      ciliahop simulate --duration 60 --output part2.parquet --resume part1.parquet
    """
    fmt = check_output_path(output, "--output", OUTPUT_SUFFIXES)
    check_output_path(plot, "--plot", (".png",))
    check_output_path(save_state, "--save-state", (".json",))
    state = None
    if resume is not None:
        state = load_state(resume)
        saved_params = state.params if config is None else None
        params = (
            load_from_options(preset, config, sets)
            if saved_params is None
            else load_params(preset=None, config=saved_params, overrides=parse_assignments(sets))
        )
    else:
        params = load_from_options(preset, config, sets)
    make_parent(output)
    make_parent(plot)
    make_parent(save_state)

    # Parquet output is written while the run goes, so a run of any length fits in memory
    streamed = output is not None and fmt == ".parquet"
    started = time.perf_counter()
    result, failure = simulate_with_progress(
        params,
        duration_s,
        rate_hz=rate_hz,
        record_forces=forces,
        max_wall_s=max_wall_s,
        stream_to=output if streamed else None,
        initial_state=state,
    )
    wall_s = time.perf_counter() - started

    # a failed or interrupted run never replaces a previous result: its samples go to
    # FILE.partial.EXT (CSV: with a first "# partial run: ..." line; Parquet: status "failed")
    written = output if failure is None or output is None else partial_path(output)
    if streamed:
        written = result.written_to  # a device or a FIFO was written in place
    plot_written = plot if failure is None or plot is None else partial_path(plot)
    samples = result.samples_written if streamed else len(result)
    with finishing_writes("writing the results") as writes:
        if written is not None and not streamed:
            result.to_csv(written, comment=None if failure is None else f"partial run: {failure}")
        if plot_written is not None and samples > 0:
            from ..api import read_parquet
            from ..plotting import plot_run

            source = read_parquet(result.written_to) if result.written_to else result
            plot_run(source, plot_written)
        if save_state is not None and result.final_state is not None:
            result.final_state.save(save_state)

    if as_json:
        print_json(
            {
                "status": result.status,
                "error": result.error,
                "contact_law": result.contact_law,
                "energy_audit": result.energy_audit,
                "z0_m": result.z0_m,
                "start": result.start,
                "duration_s": duration_s,
                "samples": samples,
                "wall_time_s": wall_s,
                "summary": result.summary,
                "stats": result.stats,
            }
        )
    else:
        console = stdout_console()
        run = {
            "status": result.status,
            "contact_law": result.contact_law,
            "energy_audit": result.energy_audit,
            "z0_m": result.z0_m,
            "samples": samples,
            "wall_time_s": wall_s,
        }
        groups: dict[str, Mapping[str, Any]] = {
            "run": run,
            "summary": result.summary,
            "solver": result.stats,
        }
        console.print(summary_table(f"Simulated {duration_s:g} s", groups))
        if written is not None:
            console.print(f"wrote {samples} samples to {written}")
        if plot_written is not None and samples > 0:
            console.print(f"wrote the plot to {plot_written}")
        if save_state is not None and result.final_state is not None:
            console.print(f"wrote the final state to {save_state} (resume with --resume)")

    if failure is not None:
        code = EXIT_INTERRUPTED if failure.kind == "Interrupted" else EXIT_FAILED
        saved = ""
        if written is not None:
            kept = f"; {output} left untouched" if output is not None and output.exists() else ""
            saved = f" ({samples} samples written to {written}{kept})"
        fail(f"{failure}{saved}", code=code)
    if writes["interrupted"]:
        fail(f"interrupted (Ctrl-C) after writing {written or plot_written}", code=EXIT_INTERRUPTED)

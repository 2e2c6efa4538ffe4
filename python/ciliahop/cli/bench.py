"""`ciliahop bench`: wall time and solver work of the default robot."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import click
from rich.table import Table

from .. import api
from ._common import (
    config_options,
    format_number,
    load_from_options,
    positive_finite,
    print_json,
    reports_errors,
    stdout_console,
)

# the core's names for the counts, first match wins
_STEP_KEYS = ("steps", "accepted_steps", "n_steps")
_RHS_KEYS = ("rhs_evaluations", "rhs_evals", "n_rhs", "rhs_calls", "nfev")


@click.command("bench")
@config_options
@click.option(
    "--duration",
    "duration_s",
    type=float,
    default=30.0,
    show_default=True,
    callback=positive_finite,
    metavar="SECONDS",
    help="Simulated time of each run (s).",
)
@click.option(
    "--repeat",
    type=click.IntRange(min=1),
    default=3,
    show_default=True,
    help="Number of timed runs; the fastest is reported, with the median beside it.",
)
@click.option(
    "--rate",
    "rate_hz",
    type=float,
    default=1000.0,
    show_default=True,
    callback=positive_finite,
    metavar="HZ",
    help="Sampling rate of the recorded columns (Hz), as in `ciliahop simulate`.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the measurements as JSON.")
@reports_errors
def bench(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duration_s: float,
    repeat: int,
    rate_hz: float,
    as_json: bool,
) -> None:
    """Time the simulation of the robot (Table I unless told otherwise).

    Reports the wall time (s) of the fastest of --repeat runs and their median, the wall time
    per simulated second (ms/s), the integrator steps, the right-hand-side evaluations and
    the evaluations per second of wall time.
    """
    params = load_from_options(preset, config, sets)
    walls: list[float] = []
    result = None
    for _ in range(repeat):
        started = time.perf_counter()
        result = api.simulate(duration_s, preset=None, config=params, rate_hz=rate_hz)
        walls.append(time.perf_counter() - started)
    assert result is not None
    best, median = min(walls), statistics.median(walls)
    steps = _first(result.stats, _STEP_KEYS)
    rhs = _first(result.stats, _RHS_KEYS)
    report: dict[str, Any] = {
        "duration_s": duration_s,
        "repeat": repeat,
        "wall_best_s": best,
        "wall_median_s": median,
        "wall_per_simulated_second_ms": 1e3 * best / duration_s,
        "steps": steps,
        "rhs_evaluations": rhs,
        "rhs_evaluations_per_wall_second": None if rhs is None else rhs / best,
        "rhs_evaluations_per_simulated_second": None if rhs is None else rhs / duration_s,
        "stats": result.stats,
    }
    if as_json:
        print_json(report)
        return
    table = Table(
        title=f"Benchmark: {duration_s:g} s simulated, best of {repeat}", title_justify="left"
    )
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    rows = [
        ("wall time, best", best, "s"),
        ("wall time, median", median, "s"),
        ("wall time per simulated second", 1e3 * best / duration_s, "ms/s"),
        ("steps", steps, ""),
        ("right-hand-side evaluations", rhs, ""),
        ("evaluations per wall second", report["rhs_evaluations_per_wall_second"], "1/s"),
        ("evaluations per simulated second", report["rhs_evaluations_per_simulated_second"], "1/s"),
    ]
    shown = {*_STEP_KEYS, *_RHS_KEYS}
    rows += [(name, value, "") for name, value in result.stats.items() if name not in shown]
    for name, value, unit in rows:
        table.add_row(name, "–" if value is None else format_number(value), unit)
    stdout_console().print(table)


def _first(stats: dict[str, int], keys: tuple[str, ...]) -> int | None:
    for key in keys:
        if key in stats:
            return int(stats[key])
    return None

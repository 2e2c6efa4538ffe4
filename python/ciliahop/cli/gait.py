"""`ciliahop gait`: the steady gait found directly (period, speed, stability, energy), and its
continuation along a parameter."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ._common import (
    check_output_path,
    config_options,
    load_from_options,
    make_parent,
    print_json,
    reports_errors,
    stdout_console,
    summary_table,
)


@click.command("gait")
@config_options
@click.option(
    "--max-period",
    type=click.IntRange(1, 64),
    default=16,
    show_default=True,
    help="The longest period tried (motor revolutions).",
)
@click.option(
    "--warmup",
    "warmup_s",
    type=click.FloatRange(0.05, 600.0),
    default=1.0,
    show_default=True,
    metavar="SECONDS",
    help="Simulated time before the search starts (past the start's transient).",
)
@click.option(
    "--section",
    "section_deg",
    type=float,
    default=None,
    metavar="DEG",
    help="The Poincaré section's rotor angle ψ = θ + Ω (deg); default: where the warm-up "
    "shows the fewest tips on the ground.",
)
@click.option(
    "--continue",
    "continuation",
    default=None,
    metavar="KEY=FROM:TO",
    help="Follow the gait along a numeric key (e.g. motor.supply_voltage_v=1:5), detecting "
    "folds and period doublings; writes a table with --output.",
)
@click.option(
    "--steps",
    type=click.IntRange(2, 1000),
    default=17,
    show_default=True,
    help="Points of the continuation, FROM and TO included.",
)
@click.option(
    "--output",
    "-o",
    "output",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv|FILE.parquet",
    help="The continuation's table: one row per point, with its gait's figures.",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.png",
    help="The bifurcation diagram: steady speed against the key, stable solid, unstable "
    "dashed, the period marked.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
@reports_errors
def gait(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    max_period: int,
    warmup_s: float,
    section_deg: float | None,
    continuation: str | None,
    steps: int,
    output: Path | None,
    plot: Path | None,
    as_json: bool,
) -> None:
    """Find the robot's steady gait: the periodic orbit it settles to at constant drive on
    flat ground, without running for minutes.

    Newton's method on the k-revolution map at a Poincaré section (the rotor's angle) finds
    the orbit; the map's Jacobian gives its Floquet multipliers: stability, the slow mode's
    time constant, period doublings. The period k is found, not assumed. Where no period up
    to --max-period closes, it says so and reports the long-run mean speed with its standard
    error instead.

    \b
    Examples:
      ciliahop gait
      ciliahop gait --set cilia.angle_deg=60 --set motor.supply_voltage_v=2 --json
      ciliahop gait --continue motor.supply_voltage_v=1:5 -o branch.csv --plot branch.png
    """
    from ..gait import continue_gait, steady_gait

    check_output_path(output, "--output", (".csv", ".parquet"))
    check_output_path(plot, "--plot", (".png",))
    params = load_from_options(preset, config, sets)
    if continuation is None:
        found = steady_gait(
            preset=None,
            config=params,
            max_period=max_period,
            warmup_s=warmup_s,
            section_deg=section_deg,
        )
        if as_json:
            print_json(found.as_dict())
            return
        figures = found.as_dict()
        figures.pop("multipliers")
        moduli = figures.pop("multiplier_moduli")
        figures["largest_multipliers"] = ", ".join(f"{m:.6f}" for m in moduli[:4])
        stdout_console().print(summary_table("Steady gait", {"gait": figures}))
        return
    key, _, span = continuation.partition("=")
    start, _, stop = span.partition(":")
    try:
        values = [float(start), float(stop)]
    except ValueError:
        raise click.BadParameter(
            f"{continuation!r}: give KEY=FROM:TO with numbers, e.g. motor.supply_voltage_v=1:5",
            param_hint="--continue",
        ) from None
    if not all(math.isfinite(v) for v in values) or not key:
        raise click.BadParameter(
            f"{continuation!r}: give KEY=FROM:TO with finite numbers", param_hint="--continue"
        )
    branch = continue_gait(
        key,
        values[0],
        values[1],
        steps=steps,
        preset=None,
        config=params,
        max_period=max_period,
        warmup_s=warmup_s,
        section_deg=section_deg,
    )
    make_parent(output)
    make_parent(plot)
    if output is not None:
        branch.write(output)
    if plot is not None:
        branch.plot(plot)
    if as_json:
        print_json(branch.as_dict())
        return
    console = stdout_console()
    console.print(branch.table())
    for note in branch.notes:
        console.print(note)
    if output is not None:
        console.print(f"wrote {len(branch.rows)} points to {output}")
    if plot is not None:
        console.print(f"wrote the bifurcation diagram to {plot}")

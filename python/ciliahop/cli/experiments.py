"""`ciliahop frequency`, `friction`, `compare`, `fit`: the paper's experiments on measured data.

Figs. 4b, 7, 8 and 9 of the paper.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.table import Table
from rich.text import Text

from .._io import atomic_path, partial_path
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
    positive_finite,
    print_json,
    reports_errors,
    stderr_console,
    stdout_console,
    summary_table,
    unit_of,
)

COMMANDS: list[click.Command] = []


def _plot_option(what: str) -> Any:
    return click.option(
        "--plot",
        "plot",
        type=click.Path(dir_okay=False, path_type=Path),
        metavar="FILE.png",
        help=what,
    )


def _json_option(what: str) -> Any:
    return click.option("--json", "as_json", is_flag=True, help=what)


def _write_csv(path: Path, columns: Mapping[str, Any]) -> None:
    import pandas as pd

    frame = pd.DataFrame({name: np.asarray(values) for name, values in columns.items()})
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def _columns_table(title: str, columns: Mapping[str, Iterable[Any]]) -> Table:
    table = Table(title=title, title_justify="left")
    for name in columns:
        table.add_column(name, justify="right")
    for row in zip(*columns.values(), strict=True):
        table.add_row(*(Text(format_number(plain(v))) for v in row))
    return table


# ---------------------------------------------------------------------------------------------
# frequency


def _parse_duties(text: str) -> list[float]:
    duties = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            value = float(item)
        except ValueError:
            fail(f'--duties {text}: "{item}" is not a number')
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            fail(f"--duties {text}: {item} is outside [0, 1] (a PWM duty is a fraction)")
        duties.append(value)
    if not duties:
        fail(f'--duties "{text}": give at least one duty, e.g. --duties 0.2,0.5,1.0')
    return duties


def _parse_point(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    try:
        x, z = (float(p) for p in parts)
    except ValueError:
        fail(f'--sensor-point "{text}": must be X_M,Z_M, two numbers in metres (e.g. 0,-0.02)')
    if not (math.isfinite(x) and math.isfinite(z)):
        fail(f'--sensor-point "{text}": the coordinates must be finite')
    return x, z


@click.command("frequency", short_help="Vibration frequency against PWM duty (Fig. 7).")
@config_options
@click.option(
    "--duties",
    default=",".join(f"{d:g}" for d in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)),
    show_default=True,
    metavar="D1,D2,...",
    help="PWM duties to simulate, fractions in [0, 1], comma-separated.",
)
@click.option(
    "--measured",
    type=click.Path(path_type=Path),
    metavar="FILE.csv",
    help=(
        "Measured frequencies (columns duty, frequency_hz) to overlay; the supply voltage "
        "that best explains them under the motor model is estimated."
    ),
)
@click.option(
    "--settle",
    "settle_s",
    type=float,
    default=None,
    metavar="SECONDS",
    help="Time for the motor to reach steady state before the FFT window (s) [default: ten "
    "motor time constants, at least 0.2 s].",
)
@click.option(
    "--window",
    "window_s",
    type=float,
    default=2.0,
    show_default=True,
    callback=positive_finite,
    metavar="SECONDS",
    help="Length of the FFT window (s); the FFT's bin width is 1/window.",
)
@click.option(
    "--rate",
    "rate_hz",
    type=float,
    default=5000.0,
    show_default=True,
    callback=positive_finite,
    metavar="HZ",
    help="Sampling rate of the vibration sensor (Hz).",
)
@click.option(
    "--sensor-point",
    metavar="X_M,Z_M",
    help="Sensor position in the body frame (m) [default: the middle of the cilia base, "
    "(mean r_ix, mean r_iz)].",
)
@click.option(
    "--axis",
    type=click.Choice(["z", "x"]),
    default="z",
    show_default=True,
    help="Sensor axis in the body frame: z normal to the cilia base, x along it.",
)
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv",
    help="Write the table: duty, frequency_hz (sensor FFT), motor_frequency_hz (the motor's "
    "mean ω/2π), no_load_frequency_hz (duty·V/(2πK_E)).",
)
@_plot_option("Plot Fig. 7: frequency against duty with the fit and the no-load line.")
@_json_option("Print the results as one JSON object on stdout instead of the tables.")
@backend_options
@reports_errors
def frequency(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duties: str,
    measured: Path | None,
    settle_s: float | None,
    window_s: float,
    rate_hz: float,
    sensor_point: str | None,
    axis: str,
    output: Path | None,
    plot: Path | None,
    as_json: bool,
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
) -> None:
    """Vibration frequency against PWM duty (the paper's Fig. 7).

    Simulates each duty, records a vibration sensor on the cilia base (the body's specific
    force at --sensor-point, in body axes) once the motor is in steady state, finds its
    dominant frequency by FFT with interpolation between bins, and fits frequency =
    a·duty + b. With --measured, overlays measurements and estimates the supply voltage.

    \b
    Examples:
      ciliahop frequency --plot fig7.png
      ciliahop frequency --measured freq.csv --set motor.supply_voltage_v=3.3 --json
    """
    from ..experiments import frequency as exp

    check_output_path(output, "--output", (".csv",))
    check_output_path(plot, "--plot", (".png",))
    duty_values = _parse_duties(duties)
    point = _parse_point(sensor_point)
    if settle_s is not None and not (math.isfinite(settle_s) and settle_s >= 0.0):
        fail(f"--settle {settle_s}: must be a finite number ≥ 0 (s)")
    params = load_from_options(preset, config, sets)
    data = exp.read_frequency_measurements(measured) if measured is not None else None
    with backend_from_options(scheduler, cluster, workers, connect_timeout_s) as backend:
        sweep = exp.frequency_sweep(
            duty_values,
            preset=None,
            config=params,
            settle_s=settle_s,
            window_s=window_s,
            rate_hz=rate_hz,
            sensor_point_m=point,
            axis=axis,
            backend=backend,
            batch_size=batch_size,
        )
    voltage = exp.estimate_supply_voltage(data.duty, data.frequency_hz, params) if data else None
    make_parent(output)
    make_parent(plot)
    if output is not None:
        _write_csv(output, sweep.table())
    if plot is not None:
        exp.plot_frequency(sweep, plot, measured=data, voltage=voltage)

    report = sweep.as_dict(data, voltage)
    if as_json:
        print_json(report)
        return
    console = stdout_console()
    console.print(_columns_table("Vibration frequency (Hz) by duty", sweep.table()))
    fit = sweep.fit
    summary: dict[str, Any] = {
        "fit_slope_hz": fit.slope_hz,
        "fit_intercept_hz": fit.intercept_hz,
        "no_load_slope_hz": report["no_load_slope_hz"],
        "fft_resolution_hz": sweep.resolution_hz,
    }
    if voltage is not None:
        summary["supply_voltage_v"] = voltage.supply_voltage_v
        summary["supply_voltage_stderr_v"] = voltage.stderr_v
        summary["measured_rms_residual_hz"] = voltage.rms_residual_hz
    console.print(summary_table("Fit: frequency = slope·duty + intercept", {"fit": summary}))
    _report_files(console, output, plot)


def _report_files(
    console: Any, output: Path | None, plot: Path | None, what: str = "table"
) -> None:
    if output is not None:
        console.print(f"wrote the {what} to {output}")
    if plot is not None:
        console.print(f"wrote the plot to {plot}")


COMMANDS.append(frequency)


# ---------------------------------------------------------------------------------------------
# friction


@click.command("friction", short_help="Friction coefficient μ0 from slope-test angles (Fig. 8).")
@click.argument("angles", type=click.Path(path_type=Path), metavar="ANGLES.csv")
@config_options
@click.option(
    "--simulate",
    "run_test",
    is_flag=True,
    help="Also run the slope test in the simulator (motor off, tilt raised step by step) and "
    "report the tilts at which the model starts to slide each way, with the prediction.",
)
@click.option(
    "--simulate-with",
    type=click.Choice(["identified", "config"]),
    default="identified",
    show_default=True,
    help="μ0 of the simulated test: the pooled one identified from ANGLES.csv, or the "
    "configured cilia.friction_mu0.",
)
@click.option(
    "--step",
    "step_deg",
    type=float,
    default=0.5,
    show_default=True,
    callback=positive_finite,
    metavar="DEG",
    help="Tilt step of the simulated test (deg).",
)
@click.option(
    "--tolerance",
    "tolerance_deg",
    type=float,
    default=1e-3,
    show_default=True,
    callback=positive_finite,
    metavar="DEG",
    help="Width to which each simulated onset is bisected (deg).",
)
@click.option(
    "--hold",
    "hold_s",
    type=float,
    default=1.0,
    show_default=True,
    callback=positive_finite,
    metavar="SECONDS",
    help="How long each simulated tilt is held (s).",
)
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv",
    help="Write the per-trial table: trial, direction, angle_deg, mu_apparent (tan α), mu0.",
)
@_plot_option("Plot Fig. 8: angles and μ0 per trial; with --simulate, the simulated test.")
@_json_option(
    "Print one JSON object: mu0 (pooled), mu0_forward, mu0_backward, ci95 (pooled), std, n, "
    "per direction details, and slope_test with --simulate."
)
@backend_options
@reports_errors
def friction(
    angles: Path,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    run_test: bool,
    simulate_with: str,
    step_deg: float,
    tolerance_deg: float,
    hold_s: float,
    output: Path | None,
    plot: Path | None,
    as_json: bool,
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
) -> None:
    """Identify the friction coefficient μ0 from slope-test angles (the paper's Fig. 8).

    ANGLES.csv has the columns trial, direction and angle_deg: the plate's tilt (deg) at which
    the cilia unit started to slide, forward (toward +X, where μ+ applies) or backward (toward
    −X, μ−). Each angle is taken as the angle of friction, tan α = μ±, and eq. 7 is inverted
    at the configured cilia angle φ for μ0; the means, standard deviations and 95 % intervals
    (Student's t) are reported per direction and pooled.

    \b
    Examples:
      ciliahop friction angles.csv --plot fig8.png
      ciliahop friction angles.csv --simulate --json
      ciliahop friction angles.csv --simulate --cluster local
    """
    from ..experiments import friction as exp

    check_output_path(output, "--output", (".csv",))
    check_output_path(plot, "--plot", (".png",))
    if not run_test and (scheduler or cluster or workers):
        fail("--scheduler, --cluster and --workers apply to --simulate: the slope test's runs")
    params = load_from_options(preset, config, sets)
    phi = exp.cilia_angle_deg(params)
    trials = exp.read_slope_angles(angles)
    result = exp.identify_mu0(trials, phi)

    test = prediction = None
    if run_test:
        mu0 = result.pooled.mean if simulate_with == "identified" else None
        test_params = params if mu0 is None else params.with_overrides({"cilia.friction_mu0": mu0})
        prediction = exp.predicted_onset(test_params)
        with backend_from_options(scheduler, cluster, workers, connect_timeout_s) as backend:
            test = exp.slope_test(
                test_params,
                step_deg=step_deg,
                tolerance_deg=tolerance_deg,
                hold_s=hold_s,
                backend=backend,
                batch_size=batch_size,
            )
    make_parent(output)
    make_parent(plot)
    if output is not None:
        _write_csv(output, result.table())
    if plot is not None:
        exp.plot_friction(result, plot, test=test, prediction=prediction)

    if as_json:
        print_json(result.as_dict(test, prediction))
        return
    console = stdout_console()
    rows: dict[str, Any] = {"pooled μ0": result.pooled}
    if result.forward is not None:
        rows["forward μ0 (from μ+)"] = result.forward
    if result.backward is not None:
        rows["backward μ0 (from μ−)"] = result.backward
    table = Table(title=f"μ0 from eq. 7 at φ = {phi:g}°", title_justify="left")
    for name in ("", "mean", "std", "n", "95 % CI"):
        table.add_column(name, justify="right" if name else "left")
    for label, est in rows.items():
        table.add_row(
            label,
            f"{est.mean:.5g}",
            format_number(est.std),
            str(est.n),
            f"[{est.ci95[0]:.5g}, {est.ci95[1]:.5g}]",
        )
    console.print(table)
    if test is not None and prediction is not None:
        onset = Table(
            title=f"Simulated slope test ({test_params.contact.law} law, motor off, "
            f"μ0 = {test.mu0:.5g}): tilt in the sliding direction at the onset (deg)",
            title_justify="left",
        )
        for name in ("direction", "simulated", "predicted", "paper: tan α = μ±"):
            onset.add_column(name, justify="right" if name != "direction" else "left")
        onset.add_row(
            "forward",
            f"{test.onset_forward_deg:.4f}",
            f"{prediction.forward_deg:.4f}",
            f"{prediction.paper_forward_deg:.4f}",
        )
        onset.add_row(
            "backward",
            f"{test.onset_backward_deg:.4f}",
            f"{prediction.backward_deg:.4f}",
            f"{prediction.paper_backward_deg:.4f}",
        )
        console.print(onset)
    _report_files(console, output, plot)


COMMANDS.append(friction)


# ---------------------------------------------------------------------------------------------
# compare and fit


_CUTOFF = click.option(
    "--cutoff-hz",
    "cutoff_hz",
    type=float,
    default=2.0,
    show_default=True,
    callback=positive_finite,
    metavar="HZ",
    help="Cutoff of the zero-phase 3rd-order Butterworth low-pass that turns positions into "
    "velocity (Fig. 4b), below the Nyquist frequency of the measurement.",
)
_ALIGN = click.option(
    "--align",
    type=click.Choice(["fit", "first"]),
    default="fit",
    show_default=True,
    help="Shift of the simulated X onto the measurement: fit minimises the RMS difference "
    "(the start estimated from every sample), first matches the first sample.",
)


@click.command("compare", short_help="A measured trajectory against the simulation (Figs. 4b, 9).")
@click.argument("measured", type=click.Path(path_type=Path), metavar="MEASURED.csv")
@config_options
@_CUTOFF
@_ALIGN
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv",
    help="Write the aligned series: t_s, x_measured_m, x_simulated_m, vx_measured_m_s, "
    "vx_simulated_m_s (and z, θ when measured).",
)
@click.option(
    "--sensor",
    type=click.Choice(["mocap"]),
    default=None,
    help="Compare with what the config's simulated motion capture reads ([sensors.mocap]: its "
    "noise, bias and delay) instead of the true motion.",
)
@_plot_option("Plot Fig. 9: measured and simulated X, velocity and their difference.")
@_json_option("Print one JSON object: rmse_x_m, final_error_x_m, mean_velocity_error_m_s and more.")
@backend_options
@reports_errors
def compare(
    measured: Path,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    cutoff_hz: float,
    align: str,
    output: Path | None,
    sensor: str | None,
    plot: Path | None,
    as_json: bool,
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
) -> None:
    """Compare a measured trajectory with the simulation (the paper's Figs. 4b and 9).

    MEASURED.csv has the columns t_s and x_m (optionally z_m, theta_rad); its first sample is
    taken as the motor's start. The model is run for the same duration and sampled at the
    same instants; velocities of both come from the same zero-phase Butterworth low-pass.

    \b
    Examples:
      ciliahop compare run.csv --plot fig9.png
      ciliahop compare run.csv --config tuned.toml --json
      ciliahop compare run.csv --set sensors.mocap.rate_hz=100 --sensor mocap
    """
    from ..experiments import compare as exp

    check_output_path(output, "--output", (".csv",))
    check_output_path(plot, "--plot", (".png",))
    params = load_from_options(preset, config, sets)
    trajectory = exp.read_trajectory(measured)
    del batch_size  # one run: one batch
    with backend_from_options(scheduler, cluster, workers, connect_timeout_s) as backend:
        comparison = exp.compare_with_params(
            trajectory, params, cutoff_hz=cutoff_hz, align=align, sensor=sensor, backend=backend
        )
    make_parent(output)
    make_parent(plot)
    if output is not None:
        _write_csv(output, comparison.table())
    if plot is not None:
        exp.plot_comparison([("simulated", comparison)], plot)
    report = comparison.as_dict()
    if as_json:
        print_json(report)
        return
    console = stdout_console()
    console.print(
        summary_table(
            f"{trajectory.name}: simulated ({params.contact.law} law) against measured",
            {"metrics": {k: v for k, v in report.items() if k != "contact_law"}},
        )
    )
    _report_files(console, output, plot)


COMMANDS.append(compare)


@click.command("fit", short_help="Tune config keys to a measured trajectory (Fig. 9).")
@click.argument("measured", type=click.Path(path_type=Path), metavar="MEASURED.csv")
@config_options
@click.option(
    "--free",
    "free",
    multiple=True,
    metavar="KEY=LO:HI",
    help="A config key to tune within [LO, HI], e.g. --free cilia.friction_mu0=0.1:0.35. "
    "Repeatable; at least one.",
)
@click.option(
    "--popsize",
    type=click.IntRange(min=2),
    default=8,
    show_default=True,
    help="CMA-ES population: simulations per generation (run in parallel).",
)
@click.option(
    "--generations",
    type=click.IntRange(min=1),
    default=20,
    show_default=True,
    help="CMA-ES generations of the global stage.",
)
@click.option(
    "--sigma0",
    type=float,
    default=0.25,
    show_default=True,
    metavar="FRACTION",
    help="CMA-ES initial step, as a fraction of each bound interval, in (0, 1].",
)
@click.option("--seed", type=int, default=1, show_default=True, help="CMA-ES random seed.")
@click.option(
    "--no-polish",
    is_flag=True,
    help="Skip the local least-squares stage after CMA-ES.",
)
@click.option(
    "--jacobian-step",
    type=float,
    default=0.01,
    show_default=True,
    metavar="FRACTION",
    help="Central-difference step of the Jacobian, as a fraction of each value.",
)
@_CUTOFF
@_ALIGN
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.toml|FILE.csv",
    help="Write the tuned config as TOML (read back by --config), or, for .csv, the table of "
    "key, value, stderr, initial, lo, hi.",
)
@_plot_option("Plot the Fig. 9 overlay before and after tuning.")
@_json_option(
    'Print one JSON object: {"params": {KEY: {"value", "stderr", ...}}, "rmse_x_m", '
    '"before", "after", ...}.'
)
@backend_options
@reports_errors
def fit(
    measured: Path,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    free: tuple[str, ...],
    popsize: int,
    generations: int,
    sigma0: float,
    seed: int,
    no_polish: bool,
    jacobian_step: float,
    cutoff_hz: float,
    align: str,
    output: Path | None,
    plot: Path | None,
    as_json: bool,
    scheduler: str | None,
    cluster: str | None,
    workers: int | None,
    batch_size: int,
    connect_timeout_s: float,
) -> None:
    """Tune config keys to a measured trajectory (the tuning proposed for Fig. 9).

    Minimises the RMS difference of simulated and measured X(t) over the --free keys within
    their bounds: CMA-ES (one parallel batch of simulations per generation), then a local
    least-squares polish. Standard errors come from the Jacobian at the optimum.

    \b
    Examples:
      ciliahop fit run.csv --free cilia.friction_mu0=0.15:0.35 \\
          --free motor.eccentric_radius_m=0.0025:0.004 --output tuned.toml --plot fit.png
    """
    from ..experiments import compare as cmp
    from ..experiments import fit as exp

    fmt = check_output_path(output, "--output", (".toml", ".csv"))
    check_output_path(plot, "--plot", (".png",))
    if not (math.isfinite(jacobian_step) and 0.0 < jacobian_step < 0.5):
        fail(f"--jacobian-step {jacobian_step}: must be in (0, 0.5)")
    if not (math.isfinite(sigma0) and 0.0 < sigma0 <= 1.0):
        fail(f"--sigma0 {sigma0}: must be in (0, 1]")
    params = load_from_options(preset, config, sets)
    free_list = exp.parse_free(list(free), params)
    trajectory = cmp.read_trajectory(measured)
    console = stderr_console()
    backend = backend_from_options(scheduler, cluster, workers, connect_timeout_s)
    try:
        with backend, console.status("fitting", spinner="dots") if console.is_terminal else _Null():
            result = exp.fit_trajectory(
                trajectory,
                free_list,
                preset=None,
                config=params,
                popsize=popsize,
                generations=generations,
                sigma0=sigma0,
                seed=seed,
                polish=not no_polish,
                jacobian_step=jacobian_step,
                cutoff_hz=cutoff_hz,
                align=align,
                backend=backend,
                batch_size=batch_size,
            )
    except exp.FitInterrupted as err:
        _write_partial_fit(err, output, fmt)
    make_parent(output)
    make_parent(plot)
    if output is not None:
        if fmt == ".toml":
            exp.write_tuned_config(result, output)
        else:
            fitted = result.params_dict()
            _write_csv(
                output,
                {
                    "key": list(fitted),
                    **{
                        name: [row[name] for row in fitted.values()]
                        for name in ("value", "stderr", "initial", "lo", "hi")
                    },
                },
            )
    if plot is not None:
        cmp.plot_comparison(
            [("before", result.before), ("after tuning", result.after)],
            plot,
            title=f"{trajectory.name}: X(t) before and after tuning "
            + ", ".join(f.key for f in result.free),
        )
    if as_json:
        print_json(result.as_dict())
        return
    out = stdout_console()
    table = Table(title=f"Tuned parameters ({params.contact.law} law)", title_justify="left")
    for name in ("key", "value", "stderr", "initial", "bounds"):
        table.add_column(name, justify="left" if name == "key" else "right")
    for key, row in result.params_dict().items():
        flag = " (at a bound)" if row["at_bound"] else ""
        table.add_row(
            key,
            f"{row['value']:.6g}{flag}",
            f"{row['stderr']:.2g}",
            f"{row['initial']:.6g}",
            f"[{row['lo']:g}, {row['hi']:g}]",
        )
    out.print(table)
    metrics = Table(title="Simulated against measured", title_justify="left")
    for name in ("quantity", "before", "after", "unit"):
        metrics.add_column(name, justify="left" if name in ("quantity", "unit") else "right")
    before, after = result.before.metrics(), result.after.metrics()
    for name, value in before.items():
        metrics.add_row(name, format_number(value), format_number(after[name]), unit_of(name))
    out.print(metrics)
    out.print(f"{result.evaluations} simulations, {len(result.history)} CMA-ES generations")
    _report_files(out, output, plot, what="tuned config" if fmt == ".toml" else "table")


def _write_partial_fit(err: Any, output: Path | None, fmt: str | None) -> None:
    """Ctrl-C during a fit: the best parameters so far go to OUTPUT.partial.toml (a config
    headed by the mark), never over --output; exit code 130."""
    written = ""
    if output is not None and fmt == ".toml" and err.tuned is not None:
        target = partial_path(output)
        make_parent(target)
        head = (
            f"# partial: `ciliahop fit` interrupted after {err.evaluations} simulations; the "
            f"best so far (RMS X difference {err.rmse_x_m * 1e3:.4g} mm), not converged\n"
        )
        with atomic_path(target) as tmp:
            tmp.write_text(head + err.tuned.to_toml(), encoding="utf-8")
        written = f"; the best parameters so far were written to {target}"
    fail(f"{err}{written}", code=EXIT_INTERRUPTED)


class _Null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


COMMANDS.append(fit)

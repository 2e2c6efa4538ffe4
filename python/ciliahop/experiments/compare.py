"""Simulated against measured motion: the velocity of Fig. 4b and the X(t) overlay of Fig. 9.

A measured trajectory (motion capture of the test bed) is compared with a run of the model
under the same conditions. The measurement's first sample is taken as the motor's start
(t = 0); the simulated X(t) is shifted to the measured start position. Velocities come from
the positions through a zero-phase (forward-backward) third-order Butterworth low-pass, the
paper's filter of Fig. 4b, applied alike to the measured and the simulated positions, so that
both velocities carry the same smoothing.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import signal

from .._figures import add_grid, new_figure, save_png
from .._plain import json_text
from ..api import ConfigArg, Result, run_failure, simulate_batch
from ..config import DEFAULT_PRESET, Params, load_params
from ..design.backends import DEFAULT_BATCH_SIZE, Backend, map_runs
from ..errors import ConfigError
from ._io import MeasurementError, read_table

__all__ = [
    "ALIGN_MODES",
    "Comparison",
    "Trajectory",
    "butterworth_velocity",
    "compare_trajectory",
    "compare_with_params",
    "lowpass",
    "plot_comparison",
    "read_trajectory",
    "simulate_at",
    "trajectory",
]

ALIGN_MODES: tuple[str, ...] = ("fit", "first")
"""How the simulated X is shifted onto the measured start: "fit" by the constant that
minimises the RMS difference (the start position estimated from every sample, not from one
noisy one), "first" onto the first measured sample."""

PLAUSIBLE = {
    "t_s": (-1e9, 1e9, "about 30 years"),
    "x_m": (-1e4, 1e4, "the robot's travel, as `body.x0_m`"),
    "z_m": (-1.0, 100.0, "the robot's height above the surface"),
    "theta_rad": (-1e3, 1e3, "the robot's pitch"),
}
"""The plausible range (low, high, reason) of each trajectory column, in its unit: a value
outside it is a unit or file mistake (x = 1e300 m), refused with its line."""

MIN_SAMPLES = 16
"""The fewest samples a trajectory may have (the zero-phase filter needs a few periods of
padding at each end)."""

# Sample times whose steps differ by less than this fraction count as evenly spaced.
_EVEN_SPACING = 1e-3


@dataclass(frozen=True)
class Trajectory:
    """A measured trajectory, time strictly increasing.

    Attributes:
        t_s: sample times (s), as measured.
        x_m: X of the centre of mass along the surface (m).
        z_m, theta_rad: height (m) and pitch (rad), or None when not measured.
        path: the file it was read from (None when built from arrays).
        lines: the file line of each sample (None when built from arrays).
    """

    t_s: npt.NDArray[np.float64]
    x_m: npt.NDArray[np.float64]
    z_m: npt.NDArray[np.float64] | None = None
    theta_rad: npt.NDArray[np.float64] | None = None
    path: Path | None = None
    lines: npt.NDArray[np.int64] | None = None

    @property
    def duration_s(self) -> float:
        """Time from the first sample to the last (s)."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def t_rel_s(self) -> npt.NDArray[np.float64]:
        """Time since the first sample (s): the simulation's time."""
        return self.t_s - self.t_s[0]

    @property
    def name(self) -> str:
        """The file's name, or "measured" when built from arrays."""
        return self.path.name if self.path is not None else "measured"


def _check_times(t: npt.NDArray[np.float64], where: Any) -> None:
    """Refuse repeated or decreasing times; `where(row)` builds the located error."""
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0.0))
    if bad.size:
        row = int(bad[0]) + 1
        kind = "repeats" if steps[row - 1] == 0.0 else "goes back from"
        raise where(
            row,
            f"column `t_s` = {float(t[row]):.10g} {kind} the previous sample's "
            f"{float(t[row - 1]):.10g}: times must increase strictly",
            float(t[row]),
        )


def read_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """Read a measured trajectory: a CSV with the columns `t_s` and `x_m`, and optionally
    `z_m` and `theta_rad`; time must increase strictly.

    Raises:
        MeasurementError: naming the file, line, column and value of the first problem.
    """
    table = read_table(
        path, ("t_s", "x_m"), ("z_m", "theta_rad"), what="trajectory", min_rows=MIN_SAMPLES
    )

    def column(name: str, unit: str) -> npt.NDArray[np.float64]:
        low, high, reason = PLAUSIBLE[name]
        return table.numbers(name, unit=unit, low=low, high=high, reason=reason)

    t = column("t_s", "s")
    _check_times(t, lambda row, msg, value: table.error(msg, row=row, column="t_s", value=value))
    return Trajectory(
        t_s=t,
        x_m=column("x_m", "m"),
        z_m=column("z_m", "m") if table.has("z_m") else None,
        theta_rad=column("theta_rad", "rad") if table.has("theta_rad") else None,
        path=table.path,
        lines=table.lines,
    )


def trajectory(
    t_s: npt.ArrayLike,
    x_m: npt.ArrayLike,
    z_m: npt.ArrayLike | None = None,
    theta_rad: npt.ArrayLike | None = None,
) -> Trajectory:
    """A `Trajectory` from arrays, checked as `read_trajectory` checks a file (the error names
    the sample index)."""

    def array(name: str, values: npt.ArrayLike | None) -> npt.NDArray[np.float64] | None:
        if values is None:
            return None
        out = np.asarray(values, dtype=np.float64).ravel()
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:
            raise MeasurementError(
                f"{name}[{int(bad[0])}] = {float(out[bad[0]]):.10g}: must be finite",
                key=name,
            )
        low, high, reason = PLAUSIBLE[name]
        bad = np.flatnonzero((out < low) | (out > high))
        if bad.size:
            raise MeasurementError(
                f"{name}[{int(bad[0])}] = {float(out[bad[0]]):.10g}: outside the plausible "
                f"range [{low:g}, {high:g}] ({reason})",
                key=name,
                value=float(out[bad[0]]),
            )
        return out

    t = array("t_s", t_s)
    x = array("x_m", x_m)
    assert t is not None and x is not None
    columns = {"x_m": x, "z_m": array("z_m", z_m), "theta_rad": array("theta_rad", theta_rad)}
    for name, values in columns.items():
        if values is not None and values.shape != t.shape:
            raise MeasurementError(
                f"{name} has {values.shape[0]} samples but t_s has {t.shape[0]}", key=name
            )
    if t.shape[0] < MIN_SAMPLES:
        raise MeasurementError(
            f"a trajectory needs at least {MIN_SAMPLES} samples, not {t.shape[0]}", key="t_s"
        )

    def where(row: int, message: str, value: float) -> MeasurementError:
        return MeasurementError(
            message.replace("column `t_s`", f"t_s[{row}]"), key="t_s", value=value
        )

    _check_times(t, where)
    return Trajectory(t, x, columns["z_m"], columns["theta_rad"])


# ---------------------------------------------------------------------------------------------
# The filter of Fig. 4b.


def _even_grid(t_s: npt.NDArray[np.float64]) -> tuple[bool, float]:
    steps = np.diff(t_s)
    step = float(np.median(steps))
    return bool(np.max(np.abs(steps - step)) <= _EVEN_SPACING * step), step


def lowpass(
    t_s: npt.ArrayLike, values: npt.ArrayLike, cutoff_hz: float, order: int = 3
) -> npt.NDArray[np.float64]:
    """Zero-phase Butterworth low-pass of samples at times `t_s` (s).

    The filter of order `order` is run forward and backward (second-order sections,
    `scipy.signal.sosfiltfilt`), so it has no phase lag and its gain is the square of the
    Butterworth's: −6 dB at `cutoff_hz`. The ends are padded by odd reflection over three
    periods 1/cutoff, about a straight line fitted to the first (last) period of samples.
    Unevenly spaced samples are interpolated onto an even grid at
    their median step, filtered, and interpolated back.

    Raises:
        ConfigError: when `cutoff_hz` is not below the Nyquist frequency.
    """
    t = np.asarray(t_s, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    even, step = _even_grid(t)
    rate = 1.0 / step
    if not (math.isfinite(cutoff_hz) and 0.0 < cutoff_hz < 0.5 * rate):
        raise ConfigError(
            f"cutoff {float(cutoff_hz):.10g} Hz: must be > 0 and below the Nyquist "
            f"frequency {0.5 * rate:.6g} Hz of the {rate:.6g} Hz samples",
            key="cutoff_hz",
            value=cutoff_hz,
        )
    grid = t if even else np.arange(t[0], t[-1] + 0.5 * step, step)
    x_grid = x if even else np.interp(grid, t, x)
    sos = signal.butter(order, cutoff_hz, btype="low", fs=rate, output="sos")
    n = x_grid.shape[0]
    pad = min(n - 1, math.ceil(3.0 * rate / cutoff_hz))
    # odd reflection about each end, pivoting on a line fitted over one period 1/cutoff rather
    # than on the end sample itself, whose noise the reflection would double into a step
    span = max(3, min(n, math.ceil(rate / cutoff_hz)))
    k = np.arange(span, dtype=np.float64)
    start = np.polyval(np.polyfit(k, x_grid[:span], 2), 0.0)
    end = np.polyval(np.polyfit(k, x_grid[n - span :], 2), span - 1.0)
    padded = np.concatenate(
        [2.0 * start - x_grid[pad:0:-1], x_grid, 2.0 * end - x_grid[n - 2 : n - 2 - pad : -1]]
    )
    filtered = signal.sosfiltfilt(sos, padded, padtype=None)[pad : pad + n]
    return filtered if even else np.interp(t, grid, filtered)


def butterworth_velocity(
    t_s: npt.ArrayLike, x_m: npt.ArrayLike, cutoff_hz: float, order: int = 3
) -> npt.NDArray[np.float64]:
    """Velocity (m/s) from positions as in Fig. 4b: the zero-phase Butterworth low-pass of
    `lowpass`, then second-order central differences (one-sided at the ends)."""
    t = np.asarray(t_s, dtype=np.float64)
    return np.gradient(lowpass(t, x_m, cutoff_hz, order), t)


# ---------------------------------------------------------------------------------------------
# The simulation of the same conditions.


def _simulation_rate(measured: Trajectory) -> float:
    even, step = _even_grid(measured.t_s)
    # on an even grid the simulation samples at the measured instants; otherwise finely
    # enough that linear interpolation between its samples is exact to well below a micron
    return (
        1.0 / step
        if even
        else min(20_000.0, max(1000.0, 4.0 / float(np.min(np.diff(measured.t_s)))))
    )


SENSORS = ("mocap",)
"""The sensors whose readings `compare` can take for the simulated motion (`--sensor`)."""


def _check_sensor(sensor: str | None, params_list: Sequence[Params]) -> None:
    if sensor is None:
        return
    if sensor not in SENSORS:
        raise ConfigError(
            f"sensor {sensor!r}: must be one of " + ", ".join(f'"{s}"' for s in SENSORS),
            key="sensor",
            value=sensor,
        )
    if any(getattr(p.sensors, sensor).rate_hz <= 0 for p in params_list):
        raise ConfigError(
            f"the simulated {sensor} is off: `sensors.{sensor}.rate_hz` = 0; set it (e.g. "
            f"--set sensors.{sensor}.rate_hz=100, the measurement's rate)",
            key=f"sensors.{sensor}.rate_hz",
            value=0.0,
        )


def simulate_at(
    measured: Trajectory,
    params_list: Sequence[Params],
    *,
    sensor: str | None = None,
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> list[dict[str, npt.NDArray[np.float64]] | None]:
    """Run each parameter set for the measured duration (in parallel, on `backend`: in this
    process when None) and sample X, Z and θ at the measured instants (time since the first
    sample). A failed run gives None. With `sensor` ("mocap"), X, Z and θ are the readings of
    the config's `[sensors.mocap]` (its noise, bias and delay; held between readings) rather
    than the truth."""
    runs = _sampled_runs(measured, params_list, sensor, backend, batch_size)
    return [None if isinstance(run, Result) else run for run in runs]


def _sampled_runs(
    measured: Trajectory,
    params_list: Sequence[Params],
    sensor: str | None,
    backend: Backend | None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> list[dict[str, npt.NDArray[np.float64]] | Result]:
    """`simulate_at`'s runs, a failed one as its `Result` (for its error)."""
    _check_sensor(sensor, params_list)
    rate = _simulation_rate(measured)
    t_rel = measured.t_rel_s
    duration = float(t_rel[-1]) + 1.0 / rate
    return map_runs(
        backend, _sample_batch, list(params_list), duration, rate, t_rel, sensor,
        batch_size=batch_size,
    )  # fmt: skip


def _sample_batch(
    params_list: Sequence[Params],
    duration_s: float,
    rate_hz: float,
    t_rel_s: npt.NDArray[np.float64],
    sensor: str | None,
) -> list[dict[str, npt.NDArray[np.float64]] | Result]:
    """One batch of `simulate_at` (on any worker): X, Z and θ at `t_rel_s`, or the failed
    `Result`, so that only the measured instants travel back."""
    results = simulate_batch(list(params_list), duration_s, preset=None, rate_hz=rate_hz)
    out: list[dict[str, npt.NDArray[np.float64]] | Result] = []
    for result in results:
        if not result.ok:
            out.append(result)
            continue
        t = np.asarray(result["t_s"])
        out.append(
            {
                name: np.interp(
                    t_rel_s, t, np.asarray(result[name if sensor is None else f"{sensor}.{name}"])
                )
                for name in ("x_m", "z_m", "theta_rad")
            }
        )
    return out


def _offset(
    simulated: npt.NDArray[np.float64], measured: npt.NDArray[np.float64], align: str
) -> float:
    if align == "first":
        return float(measured[0] - simulated[0])
    return float(np.mean(measured - simulated))


@dataclass
class Comparison:
    """A measured trajectory against a simulation of the same conditions.

    Arrays are at the measured instants, time since the first sample. The simulated X, Z and
    θ are shifted onto the measurement (`align`); the velocities are the Fig. 4b filter's.

    Attributes:
        rmse_x_m: RMS of simulated minus measured X (m).
        final_error_x_m: simulated minus measured X at the last sample (m).
        mean_velocity_error_m_s: the mean over the record of simulated minus measured
            velocity (m/s): how much faster the model moves on average.
        rms_velocity_error_m_s: RMS of simulated minus measured velocity (m/s).
        rmse_z_m, rmse_theta_rad: as rmse_x_m for Z and θ when measured, else None.
        x_offset_m: the shift added to the simulated X (m).
        sensor: None when the true motion was compared, else the simulated sensor read
            ("mocap").
    """

    measured: Trajectory
    params: Params
    cutoff_hz: float
    align: str
    t_s: npt.NDArray[np.float64]
    x_measured_m: npt.NDArray[np.float64]
    x_simulated_m: npt.NDArray[np.float64]
    vx_measured_m_s: npt.NDArray[np.float64]
    vx_simulated_m_s: npt.NDArray[np.float64]
    z_measured_m: npt.NDArray[np.float64] | None
    z_simulated_m: npt.NDArray[np.float64]
    theta_measured_rad: npt.NDArray[np.float64] | None
    theta_simulated_rad: npt.NDArray[np.float64]
    x_offset_m: float
    rmse_x_m: float
    final_error_x_m: float
    mean_velocity_error_m_s: float
    rms_velocity_error_m_s: float
    rmse_z_m: float | None
    rmse_theta_rad: float | None
    sensor: str | None = None

    def metrics(self) -> dict[str, Any]:
        """The figures of merit, for JSON and tables."""
        out: dict[str, Any] = {
            "rmse_x_m": self.rmse_x_m,
            "final_error_x_m": self.final_error_x_m,
            "mean_velocity_error_m_s": self.mean_velocity_error_m_s,
            "rms_velocity_error_m_s": self.rms_velocity_error_m_s,
            "mean_velocity_measured_m_s": float(np.mean(self.vx_measured_m_s)),
            "mean_velocity_simulated_m_s": float(np.mean(self.vx_simulated_m_s)),
        }
        if self.rmse_z_m is not None:
            out["rmse_z_m"] = self.rmse_z_m
        if self.rmse_theta_rad is not None:
            out["rmse_theta_rad"] = self.rmse_theta_rad
        return out

    def as_dict(self) -> dict[str, Any]:
        """The report of `ciliahop compare --json`: the law, the metrics and the comparison's
        settings."""
        return {
            "contact_law": self.params.contact.law,
            **self.metrics(),
            "x_offset_m": self.x_offset_m,
            "duration_s": self.measured.duration_s,
            "samples": int(self.measured.t_s.shape[0]),
            "cutoff_hz": self.cutoff_hz,
            "align": self.align,
            "simulated": "true motion" if self.sensor is None else f"{self.sensor} readings",
        }

    def to_json(self) -> str:
        """`as_dict` as strict JSON (what `ciliahop compare --json` prints)."""
        return json_text(self.as_dict())

    def table(self) -> dict[str, npt.NDArray[np.float64]]:
        """The columns of the output table."""
        out = {
            "t_s": self.t_s,
            "x_measured_m": self.x_measured_m,
            "x_simulated_m": self.x_simulated_m,
            "vx_measured_m_s": self.vx_measured_m_s,
            "vx_simulated_m_s": self.vx_simulated_m_s,
        }
        if self.z_measured_m is not None:
            out["z_measured_m"] = self.z_measured_m
            out["z_simulated_m"] = self.z_simulated_m
        if self.theta_measured_rad is not None:
            out["theta_measured_rad"] = self.theta_measured_rad
            out["theta_simulated_rad"] = self.theta_simulated_rad
        return out


def _check_align(align: str) -> None:
    if align not in ALIGN_MODES:
        raise ConfigError(
            f'align "{align}": must be one of ' + ", ".join(f'"{m}"' for m in ALIGN_MODES),
            key="align",
            value=align,
        )


def compare_with_params(
    measured: Trajectory,
    params: Params,
    *,
    cutoff_hz: float = 2.0,
    align: str = "fit",
    simulated: Mapping[str, npt.NDArray[np.float64]] | None = None,
    sensor: str | None = None,
    backend: Backend | None = None,
) -> Comparison:
    """Compare `measured` with a run of `params` (or with `simulated`, the arrays of
    `simulate_at`, when already computed); with `sensor` ("mocap"), with what the run's
    configured motion capture reads (`simulate_at`). The run goes to `backend` (in this
    process when None).

    Raises:
        ConfigError: for a bad cutoff or alignment.
        SimulationError: when the run fails.
    """
    _check_align(align)
    t = measured.t_rel_s
    v_measured = butterworth_velocity(t, measured.x_m, cutoff_hz)
    if simulated is None:
        (run,) = _sampled_runs(measured, [params], sensor, backend)
        if isinstance(run, Result):
            raise run_failure(run, "the simulation failed")
        simulated = run
    x_offset = _offset(simulated["x_m"], measured.x_m, align)
    x_sim = simulated["x_m"] + x_offset
    v_sim = butterworth_velocity(t, x_sim, cutoff_hz)
    dx = x_sim - measured.x_m
    dv = v_sim - v_measured
    z_sim, rmse_z = simulated["z_m"], None
    if measured.z_m is not None:
        z_sim = z_sim + _offset(z_sim, measured.z_m, align)
        rmse_z = float(np.sqrt(np.mean((z_sim - measured.z_m) ** 2)))
    th_sim, rmse_th = simulated["theta_rad"], None
    if measured.theta_rad is not None:
        th_sim = th_sim + _offset(th_sim, measured.theta_rad, align)
        rmse_th = float(np.sqrt(np.mean((th_sim - measured.theta_rad) ** 2)))
    return Comparison(
        measured=measured,
        params=params,
        cutoff_hz=float(cutoff_hz),
        align=align,
        t_s=t,
        x_measured_m=measured.x_m,
        x_simulated_m=x_sim,
        vx_measured_m_s=v_measured,
        vx_simulated_m_s=v_sim,
        z_measured_m=measured.z_m,
        z_simulated_m=z_sim,
        theta_measured_rad=measured.theta_rad,
        theta_simulated_rad=th_sim,
        x_offset_m=x_offset,
        rmse_x_m=float(np.sqrt(np.mean(dx**2))),
        final_error_x_m=float(dx[-1]),
        mean_velocity_error_m_s=float(np.mean(dv)),
        rms_velocity_error_m_s=float(np.sqrt(np.mean(dv**2))),
        rmse_z_m=rmse_z,
        rmse_theta_rad=rmse_th,
        sensor=sensor,
    )


def compare_trajectory(
    measured: Trajectory | str | os.PathLike[str],
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    overrides: Mapping[str, Any] | None = None,
    cutoff_hz: float = 2.0,
    align: str = "fit",
    backend: Backend | None = None,
) -> Comparison:
    """Simulate the conditions of a measured trajectory and compare (Figs. 4b and 9).

    Args:
        measured: a `Trajectory` or a CSV file for `read_trajectory`.
        preset, config, overrides: the robot, as for `ciliahop.simulate`.
        cutoff_hz: the Butterworth cutoff for the velocities (Hz).
        align: "fit" or "first", see `ALIGN_MODES`.
        backend: where the run goes (`ciliahop.design.backends`); None: this process.
    """
    if not isinstance(measured, Trajectory):
        measured = read_trajectory(measured)
    params = load_params(preset, config, overrides)
    return compare_with_params(measured, params, cutoff_hz=cutoff_hz, align=align, backend=backend)


# ---------------------------------------------------------------------------------------------
# Fig. 9.


def plot_comparison(
    comparisons: Sequence[tuple[str, Comparison]],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
) -> Path:
    """Write the overlay of Fig. 9 as a PNG: X (mm) measured and simulated against time, the
    velocities of the Fig. 4b filter (mm/s), and simulated minus measured X (mm). Each entry
    of `comparisons` is a labelled simulation of the same measurement ("simulated", or
    "before" and "after" a fit)."""

    if not comparisons:
        raise ValueError("plot_comparison needs at least one comparison")
    first = comparisons[0][1]
    t = first.t_s
    figure = new_figure(8.0, 8.0, dpi=85)
    ax_x, ax_v, ax_r = figure.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.5]}
    )
    ax_x.plot(t, 1e3 * first.x_measured_m, ".", color="0.55", markersize=2.0, label="measured")
    ax_v.plot(t, 1e3 * first.vx_measured_m_s, color="0.35", linewidth=1.2, label="measured")
    styles = ("C0", "C3", "C2", "C1")
    for i, (label, comparison) in enumerate(comparisons):
        colour = styles[i % len(styles)]
        rmse = comparison.rmse_x_m * 1e3
        ax_x.plot(
            t,
            1e3 * comparison.x_simulated_m,
            color=colour,
            linewidth=1.2,
            label=f"{label} (RMSE {rmse:.3g} mm)",
        )
        ax_v.plot(t, 1e3 * comparison.vx_simulated_m_s, color=colour, linewidth=1.0, label=label)
        difference = comparison.x_simulated_m - comparison.x_measured_m
        ax_r.plot(t, 1e3 * difference, color=colour, linewidth=0.5, alpha=0.35)
        ax_r.plot(
            t,
            1e3 * lowpass(t, difference, comparison.cutoff_hz),
            color=colour,
            linewidth=1.4,
            label=f"{label}, low-passed",
        )
    ax_x.set_ylabel(r"$X_G$ (mm)")
    ax_x.legend(fontsize=8, loc="upper left")
    ax_v.set_ylabel(r"$\dot X_G$ (mm/s)")
    ax_v.legend(fontsize=8, loc="upper left")
    ax_v.set_title(
        f"velocity: zero-phase 3rd-order Butterworth low-pass at {first.cutoff_hz:g} Hz "
        "(Fig. 4b), measured and simulated alike",
        fontsize=8,
    )
    ax_r.axhline(0.0, color="k", linewidth=0.5)
    ax_r.set_ylabel("simulated −\nmeasured X (mm)")
    ax_r.legend(fontsize=7, loc="upper left")
    ax_r.set_xlabel("time since the first sample (s)")
    for ax in (ax_x, ax_v, ax_r):
        add_grid(ax)
    ax_r.set_xlim(float(t[0]), float(t[-1]))
    figure.suptitle(
        title
        if title is not None
        else f"{first.measured.name}: measured and simulated X(t) (Fig. 9)",
        fontsize=10,
    )
    return save_png(figure, path)

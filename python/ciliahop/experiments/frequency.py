"""Vibration frequency against PWM duty, the paper's Fig. 7.

The test bed's vibration sensor sits on the cilia base; its signal, transformed by FFT, gives
the frequency at which the eccentric motor shakes the robot. Here the sensor is emulated: the
body's acceleration (specific force, what an accelerometer reads) at a point fixed in the body,
in body axes, sampled once the motor has reached steady state. Its dominant frequency is found
by a Hann-windowed FFT with Grandke's interpolation between bins, and the frequencies over the
duties are fitted with a straight line, as in Fig. 7.

The motor model (eq. 11) reaches the steady speed ω = K_τ V_M / (K_τ K_E + ν_M R_M), which is
V_M / K_E for the paper's ν_M = 0, with V_M = duty × supply voltage: the frequency is linear in
duty and in supply voltage, through the origin. Measured frequencies therefore determine the
supply voltage by linear least squares.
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

from .._figures import add_grid, new_figure, save_png
from .._plain import json_text
from ..api import ConfigArg, Result, run_failure, simulate_batch
from ..config import DEFAULT_PRESET, Params, load_params
from ..design.backends import DEFAULT_BATCH_SIZE, Backend, map_runs
from ..errors import ConfigError
from ._io import MeasurementError, read_table

__all__ = [
    "DEFAULT_DUTIES",
    "FrequencyMeasurements",
    "FrequencySweep",
    "LineFit",
    "SpectralPeak",
    "VoltageEstimate",
    "dominant_frequency",
    "estimate_supply_voltage",
    "fit_line",
    "frequency_sweep",
    "motor_time_constant_s",
    "no_load_frequency_hz",
    "plot_frequency",
    "read_frequency_measurements",
    "sensor_signal",
]

DEFAULT_DUTIES: tuple[float, ...] = tuple(round(0.1 * k, 1) for k in range(1, 11))
"""0.1, 0.2, ..., 1.0: the duties of `ciliahop frequency` unless told."""

# Below this RMS (m/s²) a sensor signal is taken as no vibration at all: far below any
# accelerometer's noise, far above the rounding noise of a resting robot's acceleration.
_SILENT_RMS_M_S2 = 1e-9


@dataclass(frozen=True)
class SpectralPeak:
    """The dominant frequency of a sampled signal.

    Attributes:
        frequency_hz: the interpolated peak frequency (Hz); NaN when the signal is silent.
        resolution_hz: the bin width rate / samples (Hz).
        bin: the index of the largest bin.
    """

    frequency_hz: float
    resolution_hz: float
    bin: int


def dominant_frequency(signal: npt.ArrayLike, rate_hz: float) -> SpectralPeak:
    """The dominant frequency of `signal` sampled at `rate_hz`, between FFT bins.

    The mean is removed and a Hann window applied; the largest bin k above DC and the larger of
    its neighbours, in ratio α = |X_k±1| / |X_k|, give the offset δ = ±(2α − 1)/(α + 1) bins,
    which is exact for a single tone under the Hann window (Grandke, IEEE Trans. Instrum. Meas.
    32(2), 1983). A signal whose RMS is below 1e-9 (no vibration) has no dominant frequency: NaN.

    Args:
        signal: samples, shape (n,), n ≥ 8.
        rate_hz: sampling rate (Hz).
    """
    x = np.asarray(signal, dtype=np.float64)
    if x.ndim != 1 or x.shape[0] < 8:
        raise ValueError("dominant_frequency needs a one-dimensional signal of at least 8 samples")
    n = x.shape[0]
    resolution = rate_hz / n
    x = x - x.mean()
    if not math.sqrt(float(np.mean(x * x))) > _SILENT_RMS_M_S2:
        return SpectralPeak(math.nan, resolution, 0)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(n)))
    k = 1 + int(np.argmax(spectrum[1:]))
    if k >= spectrum.shape[0] - 1:
        return SpectralPeak(k * resolution, resolution, k)
    left, peak, right = spectrum[k - 1], spectrum[k], spectrum[k + 1]
    if right >= left:
        ratio = right / peak
        delta = (2.0 * ratio - 1.0) / (ratio + 1.0)
    else:
        ratio = left / peak
        delta = -(2.0 * ratio - 1.0) / (ratio + 1.0)
    return SpectralPeak((k + delta) * resolution, resolution, k)


def sensor_signal(
    result: Result, point_m: tuple[float, float], axis: str = "z"
) -> npt.NDArray[np.float64]:
    """What an accelerometer fixed to the body at `point_m` reads along a body axis (m/s²).

    The acceleration of a body point P at body-frame offset r = (x, z) from the centre of mass
    is a_G + θ̈ k×r − θ̇² r (rigid body, planar); the sensor reads the specific force a_P − g,
    with gravity g = (g sin α, −g cos α) in the surface frame, expressed in body axes (rotated
    by −θ).

    Args:
        result: a run with ``record_accelerations=True``.
        point_m: the sensor's (x, z) in the body frame (m).
        axis: "x" (along the cilia base) or "z" (normal to it).
    """
    if axis not in ("x", "z"):
        raise ConfigError(f'sensor axis "{axis}": must be "x" or "z"', key="axis", value=axis)
    theta = np.asarray(result["theta_rad"])
    rate = np.asarray(result["theta_dot_rad_s"])
    accel = np.asarray(result["theta_ddot_rad_s2"])
    env = result.params.environment
    slope = math.radians(env.slope_deg)
    # specific force of the centre of mass in the surface frame (eqs. 1-2 without gravity)
    fx = np.asarray(result["ax_m_s2"]) - env.gravity_m_s2 * math.sin(slope)
    fz = np.asarray(result["az_m_s2"]) + env.gravity_m_s2 * math.cos(slope)
    px, pz = point_m
    cos, sin = np.cos(theta), np.sin(theta)
    if axis == "x":
        return cos * fx + sin * fz - accel * pz - rate**2 * px
    return -sin * fx + cos * fz + accel * px - rate**2 * pz


def motor_time_constant_s(params: Params) -> float:
    """The motor's time constant (s): mechanical J_M R_M / (K_τ K_E + ν_M R_M) from eq. 11,
    plus the electrical L_M / R_M of eq. 10 when an inductance is given."""
    m = params.motor
    mechanical = (
        m.rotor_inertia_kg_m2
        * m.resistance_ohm
        / (
            m.torque_constant_n_m_a * m.back_emf_v_s_rad
            + m.viscous_damping_n_m_s_rad * m.resistance_ohm
        )
    )
    return mechanical + m.inductance_h / m.resistance_ohm


def _hz_per_volt(params: Params) -> float:
    # steady state of eq. 11 with ω̇ = 0: ω = K_τ V_M / (K_τ K_E + ν_M R_M)
    m = params.motor
    gain = m.torque_constant_n_m_a / (
        m.torque_constant_n_m_a * m.back_emf_v_s_rad
        + m.viscous_damping_n_m_s_rad * m.resistance_ohm
    )
    return gain / (2.0 * math.pi)


def no_load_frequency_hz(params: Params, duty: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The motor's steady frequency ω/2π at `duty` (Hz): duty·V·K_τ / (2π (K_τ K_E + ν_M R_M)),
    i.e. duty·V / (2π K_E) for ν_M = 0 (eq. 11 at ω̇ = 0, V_M = duty × supply voltage)."""
    return np.asarray(duty, dtype=np.float64) * params.motor.supply_voltage_v * _hz_per_volt(params)


@dataclass(frozen=True)
class LineFit:
    """frequency = slope·duty + intercept, by least squares, with standard errors (NaN when
    fewer than three points leave no residual degree of freedom)."""

    slope_hz: float
    intercept_hz: float
    slope_stderr_hz: float
    intercept_stderr_hz: float
    r2: float

    def as_dict(self) -> dict[str, float]:
        return {
            "slope_hz": self.slope_hz,
            "intercept_hz": self.intercept_hz,
            "slope_stderr_hz": self.slope_stderr_hz,
            "intercept_stderr_hz": self.intercept_stderr_hz,
            "r2": self.r2,
        }


def fit_line(duty: npt.ArrayLike, frequency_hz: npt.ArrayLike) -> LineFit:
    """Least-squares line through (duty, frequency). Points at duty 0 (the motor does not
    turn, so there is no motor vibration to fit) and points with a NaN frequency are left
    out."""
    d = np.asarray(duty, dtype=np.float64)
    f = np.asarray(frequency_hz, dtype=np.float64)
    keep = np.isfinite(f) & (d > 0.0)
    d, f = d[keep], f[keep]
    if d.shape[0] < 2 or np.ptp(d) == 0.0:
        nan = math.nan
        return LineFit(nan, nan, nan, nan, nan)
    design = np.column_stack([d, np.ones_like(d)])
    coef, *_ = np.linalg.lstsq(design, f, rcond=None)
    residual = f - design @ coef
    dof = d.shape[0] - 2
    if dof > 0:
        cov = float(residual @ residual) / dof * np.linalg.inv(design.T @ design)
        se = np.sqrt(np.diag(cov))
    else:
        se = np.array([math.nan, math.nan])
    total = float(np.sum((f - f.mean()) ** 2))
    r2 = 1.0 - float(residual @ residual) / total if total > 0 else math.nan
    return LineFit(float(coef[0]), float(coef[1]), float(se[0]), float(se[1]), r2)


@dataclass(frozen=True)
class VoltageEstimate:
    """The supply voltage that best explains measured frequencies under the motor model.

    Attributes:
        supply_voltage_v: the least-squares voltage (V).
        stderr_v: its standard error (V), from the residual scatter (NaN for one point).
        rms_residual_hz: RMS of measured minus model frequency at that voltage (Hz).
    """

    supply_voltage_v: float
    stderr_v: float
    rms_residual_hz: float


def estimate_supply_voltage(
    duty: npt.ArrayLike, frequency_hz: npt.ArrayLike, params: Params
) -> VoltageEstimate:
    """The supply voltage V minimising Σ (f_i − c·d_i·V)², with c = K_τ / (2π (K_τ K_E + ν_M R_M))
    the motor's hertz per volt (eq. 11 at steady state): V = Σ d_i f_i / (c Σ d_i²)."""
    d = np.asarray(duty, dtype=np.float64)
    f = np.asarray(frequency_hz, dtype=np.float64)
    c = _hz_per_volt(params)
    sxx = float(np.sum(d * d))
    if not sxx > 0.0:
        raise ConfigError(
            "the supply voltage cannot be estimated from measurements at duty 0 only",
            key="duty",
        )
    volts = float(np.sum(d * f)) / (c * sxx)
    residual = f - c * d * volts
    dof = d.shape[0] - 1
    stderr = math.sqrt(float(residual @ residual) / dof / (c * c * sxx)) if dof > 0 else math.nan
    rms = math.sqrt(float(np.mean(residual**2)))
    return VoltageEstimate(volts, stderr, rms)


@dataclass(frozen=True)
class FrequencyMeasurements:
    """Measured vibration frequencies: `duty` and `frequency_hz`, one per data row."""

    path: Path
    duty: npt.NDArray[np.float64]
    frequency_hz: npt.NDArray[np.float64]


def read_frequency_measurements(path: str | os.PathLike[str]) -> FrequencyMeasurements:
    """Read a CSV with the columns `duty` (in [0, 1]) and `frequency_hz` (≥ 0).

    Raises:
        MeasurementError: naming the file, line, column and value of the first problem.
    """
    table = read_table(path, ("duty", "frequency_hz"), what="frequency measurement file")
    duty = table.numbers("duty")
    freq = table.numbers(
        "frequency_hz", unit="Hz", low=0.0, high=1e5, reason="a motor's vibration frequency"
    )
    for row, d in enumerate(duty):
        if not 0.0 <= d <= 1.0:
            raise table.error(
                f"column `duty` = {float(d):.10g}: a PWM duty must be in [0, 1] "
                "(a fraction, not a percentage)",
                row=row,
                column="duty",
                value=float(d),
            )
    for row, f in enumerate(freq):
        if f < 0.0:
            raise table.error(
                f"column `frequency_hz` = {float(f):.10g}: must be ≥ 0 (Hz)",
                row=row,
                column="frequency_hz",
                value=float(f),
            )
    if not np.any(duty > 0.0):
        raise MeasurementError(
            "every measurement is at duty 0: no supply voltage can explain them",
            key="duty",
            file=table.path,
        )
    return FrequencyMeasurements(table.path, duty, freq)


@dataclass
class FrequencySweep:
    """The simulated vibration-sensor experiment over several duties.

    Attributes:
        duty: the duties (–).
        frequency_hz: the sensor's dominant frequency at each duty (Hz; NaN for no vibration).
        motor_frequency_hz: the motor's own mean ω/2π over the same window (Hz).
        no_load_frequency_hz: the steady-state motor model duty·V·K_τ/(2π(K_τK_E + ν_M R_M)).
        resolution_hz: the FFT's bin width 1 / window (Hz).
        fit: frequency = slope·duty + intercept over the simulated points.
        params: the parameters (duty aside) of the runs.
        settle_s, window_s, rate_hz: the recording: from settle_s to settle_s + window_s at
            rate_hz.
        sensor_point_m, axis: where and along which body axis the sensor reads.
    """

    duty: npt.NDArray[np.float64]
    frequency_hz: npt.NDArray[np.float64]
    motor_frequency_hz: npt.NDArray[np.float64]
    no_load_frequency_hz: npt.NDArray[np.float64]
    resolution_hz: float
    fit: LineFit
    params: Params
    settle_s: float
    window_s: float
    rate_hz: float
    sensor_point_m: tuple[float, float]
    axis: str

    def table(self) -> dict[str, npt.NDArray[np.float64]]:
        """The columns of the output table."""
        return {
            "duty": self.duty,
            "frequency_hz": self.frequency_hz,
            "motor_frequency_hz": self.motor_frequency_hz,
            "no_load_frequency_hz": self.no_load_frequency_hz,
        }

    def as_dict(
        self,
        measured: FrequencyMeasurements | None = None,
        voltage: VoltageEstimate | None = None,
    ) -> dict[str, Any]:
        """The report of `ciliahop frequency --json`: the table's columns, the line fit and
        the recording; with `measured`, its points and line fit and the supply voltage they
        give (`voltage`, estimated here when not given)."""
        report: dict[str, Any] = {
            **self.table(),
            "fit": self.fit.as_dict(),
            "no_load_slope_hz": float(no_load_frequency_hz(self.params, 1.0)),
            "supply_voltage_config_v": self.params.motor.supply_voltage_v,
            "resolution_hz": self.resolution_hz,
            "settle_s": self.settle_s,
            "window_s": self.window_s,
            "rate_hz": self.rate_hz,
            "sensor_point_m": list(self.sensor_point_m),
            "axis": self.axis,
        }
        if measured is not None:
            if voltage is None:
                voltage = estimate_supply_voltage(measured.duty, measured.frequency_hz, self.params)
            report["measured"] = {
                "duty": measured.duty,
                "frequency_hz": measured.frequency_hz,
                "fit": fit_line(measured.duty, measured.frequency_hz).as_dict(),
            }
            report["supply_voltage_v"] = voltage.supply_voltage_v
            report["supply_voltage_stderr_v"] = voltage.stderr_v
            report["measured_rms_residual_hz"] = voltage.rms_residual_hz
        return report

    def to_json(
        self,
        measured: FrequencyMeasurements | None = None,
        voltage: VoltageEstimate | None = None,
    ) -> str:
        """`as_dict` as strict JSON (what `ciliahop frequency --json` prints)."""
        return json_text(self.as_dict(measured, voltage))


def _check_duties(duties: Sequence[float]) -> npt.NDArray[np.float64]:
    values = np.asarray([float(d) for d in duties], dtype=np.float64)
    if values.shape[0] == 0:
        raise ConfigError("no duty given: give at least one duty in [0, 1]", key="duties")
    for d in values:
        if not (math.isfinite(d) and 0.0 <= d <= 1.0):
            raise ConfigError(
                f"duty {float(d):.10g}: a PWM duty must be in [0, 1]",
                key="duties",
                value=float(d),
            )
    return values


def frequency_sweep(
    duties: Sequence[float] = DEFAULT_DUTIES,
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    overrides: Mapping[str, Any] | None = None,
    settle_s: float | None = None,
    window_s: float = 2.0,
    rate_hz: float = 5000.0,
    sensor_point_m: tuple[float, float] | None = None,
    axis: str = "z",
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> FrequencySweep:
    """Simulate the vibration-sensor experiment of Fig. 7 at each duty.

    Each duty is one run of settle_s + window_s seconds at a constant duty (runs in parallel);
    the sensor is read over the last window_s seconds.

    Args:
        duties: PWM duties in [0, 1].
        preset, config, overrides: the robot, as for `ciliahop.simulate`; `motor.duty` is
            replaced by each duty.
        settle_s: time allowed for the motor to reach steady state before the window (s);
            default ten motor time constants (`motor_time_constant_s`), at least 0.2 s.
        window_s: length of the FFT window (s); the FFT's resolution is 1 / window_s.
        rate_hz: the sensor's sampling rate (Hz); must exceed 2.5 times the highest motor
            frequency, so that the peak is not an alias.
        sensor_point_m: the sensor's (x, z) in the body frame (m); default the middle of the
            cilia base, (mean r_ix, mean r_iz).
        axis: the sensor's axis in the body frame, "z" (normal to the base) or "x".
        backend: where the runs go (`ciliahop.design.backends`); None: this process. The
            sweep is the same on every back end.
        batch_size: runs per batch (one Dask task).

    Returns:
        The `FrequencySweep`.

    Raises:
        ConfigError: for a duty outside [0, 1], a bad window, or a rate too low.
        SimulationError: when a run fails.
    """
    values = _check_duties(duties)
    params = load_params(preset, config, overrides)
    if axis not in ("x", "z"):
        raise ConfigError(f'sensor axis "{axis}": must be "x" or "z"', key="axis", value=axis)
    for name, value in (("window_s", window_s), ("rate_hz", rate_hz)):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"`{name}` = {value!r}: must be a finite number > 0", key=name)
    if settle_s is None:
        settle_s = max(0.2, 10.0 * motor_time_constant_s(params))
    elif not (math.isfinite(settle_s) and settle_s >= 0.0):
        raise ConfigError(f"`settle_s` = {settle_s!r}: must be a finite number ≥ 0", key="settle_s")
    highest = float(np.max(np.abs(no_load_frequency_hz(params, values))))
    if highest * 2.5 > rate_hz:
        raise ConfigError(
            f"a sensor rate of {rate_hz:g} Hz is too low for the motor's {highest:.4g} Hz at duty "
            f"{values.max():g}: give a rate of at least {math.ceil(2.5 * highest):d} Hz",
            key="rate_hz",
            value=rate_hz,
        )
    if sensor_point_m is None:
        cilia = params.cilia
        sensor_point_m = (
            float(np.mean(cilia.values("root_x_m"))),
            float(np.mean(cilia.values("root_z_m"))),
        )

    samples = round(window_s * rate_hz)
    if samples < 8:
        raise ConfigError(
            f"a window of {window_s:g} s at {rate_hz:g} Hz holds {samples} samples; "
            "the FFT needs at least 8",
            key="window_s",
            value=window_s,
        )
    duration = settle_s + window_s
    runs = map_runs(
        backend,
        _duty_batch,
        [float(d) for d in values],
        params,
        duration,
        rate_hz,
        samples,
        sensor_point_m,
        axis,
        batch_size=batch_size,
    )
    freq = np.full(values.shape, math.nan)
    motor = np.full(values.shape, math.nan)
    resolution = math.nan
    for i, run in enumerate(runs):
        if isinstance(run, Result):
            raise run_failure(run, f"the run at duty {values[i]:g} failed")
        peak, motor[i] = run
        freq[i] = peak.frequency_hz
        resolution = peak.resolution_hz
    return FrequencySweep(
        duty=values,
        frequency_hz=freq,
        motor_frequency_hz=motor,
        no_load_frequency_hz=no_load_frequency_hz(params, values),
        resolution_hz=resolution,
        fit=fit_line(values, freq),
        params=params,
        settle_s=float(settle_s),
        window_s=float(window_s),
        rate_hz=float(rate_hz),
        sensor_point_m=(float(sensor_point_m[0]), float(sensor_point_m[1])),
        axis=axis,
    )


def _duty_batch(
    duties: Sequence[float],
    params: Params,
    duration_s: float,
    rate_hz: float,
    samples: int,
    sensor_point_m: tuple[float, float],
    axis: str,
) -> list[tuple[SpectralPeak, float] | Result]:
    """One batch of `frequency_sweep` (on any worker): per duty, the sensor's dominant
    frequency over the last `samples` and the mean motor frequency there (Hz), or the failed
    `Result`, so that only these figures travel back."""
    runs = simulate_batch(
        [{"motor.duty": d} for d in duties],
        duration_s,
        preset=None,
        config=params,
        rate_hz=rate_hz,
        record_accelerations=True,
    )
    out: list[tuple[SpectralPeak, float] | Result] = []
    for run in runs:
        if not run.ok:
            out.append(run)
            continue
        signal = sensor_signal(run, sensor_point_m, axis)[-samples:]
        speed_rad_s = np.asarray(run["motor_speed_rad_s"])[-samples:]
        out.append(
            (dominant_frequency(signal, rate_hz), float(np.mean(speed_rad_s)) / (2 * math.pi))
        )
    return out


def plot_frequency(
    sweep: FrequencySweep,
    path: str | os.PathLike[str],
    *,
    measured: FrequencyMeasurements | None = None,
    voltage: VoltageEstimate | None = None,
) -> Path:
    """Write Fig. 7 as a PNG: the simulated sensor frequencies against duty (%), their fitted
    line, the no-load line duty·V/(2πK_E) of the configured supply voltage, and, when given,
    the measurements with the model line at the estimated supply voltage."""

    figure = new_figure(6.4, 4.6, dpi=100)
    ax = figure.subplots()
    volts = sweep.params.motor.supply_voltage_v
    hi = max(1.0, float(np.max(sweep.duty)))
    if measured is not None:
        hi = max(hi, float(np.max(measured.duty)))
    line = np.linspace(0.0, hi, 50)
    # drawn wide and pale beneath: the simulated points and their fit usually lie on it
    ax.plot(
        100 * line,
        no_load_frequency_hz(sweep.params, line),
        color="0.6",
        linewidth=5.0,
        alpha=0.5,
        solid_capstyle="butt",
        label=f"motor model, no load: duty·V/(2π$K_E$) at V = {volts:g} V",
    )
    fit = sweep.fit
    if math.isfinite(fit.slope_hz):
        ax.plot(
            100 * line,
            fit.slope_hz * line + fit.intercept_hz,
            color="C0",
            linewidth=1.0,
            label=f"line fit to the simulated: {fit.slope_hz:.2f}·duty {fit.intercept_hz:+.2g} Hz",
        )
    ax.plot(
        100 * sweep.duty,
        sweep.frequency_hz,
        "o",
        color="C0",
        markersize=5,
        label=f"simulated sensor, FFT peak (V = {volts:g} V)",
    )
    if measured is not None:
        ax.plot(
            100 * measured.duty,
            measured.frequency_hz,
            "s",
            color="C3",
            markersize=5,
            markerfacecolor="none",
            label=f"measured ({measured.path.name})",
        )
        if voltage is not None:
            model = voltage.supply_voltage_v * _hz_per_volt(sweep.params) * line
            ax.plot(
                100 * line,
                model,
                color="C3",
                linewidth=1.0,
                label=f"model at the estimated V = {voltage.supply_voltage_v:.3f} V",
            )
    ax.set_xlabel("PWM duty (%)")
    ax.set_ylabel("vibration frequency (Hz)")
    ax.set_xlim(0.0, 100 * hi)
    ax.set_ylim(bottom=0.0)
    add_grid(ax)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(
        f"Vibration frequency vs PWM duty (Fig. 7): sensor at ({sweep.sensor_point_m[0] * 1e3:g}, "
        f"{sweep.sensor_point_m[1] * 1e3:g}) mm, axis {sweep.axis}, "
        f"{sweep.window_s:g} s window",
        fontsize=9,
    )
    return save_png(figure, path)

"""Sensors with noise, bias and delay, read off a run's sampled columns (docs/control.md).

Three kinds of sensor see the robot:

- ``"mocap"``: the body's position as a motion-capture system sees it: ``x_m``, ``z_m``,
  ``theta_rad`` (the paper's Fig. 4);
- ``"imu"``: an IMU on the body, in the body frame: the accelerometer's specific force
  R(θ)ᵀ(a − g⃗) (``accel_x_m_s2``, ``accel_z_m_s2``; g⃗ = (0, −g), R(θ) the body's rotation)
  and the gyro's pitch rate (``gyro_rad_s``);
- ``"motor"``: the rotor's speed (``motor_speed_rad_s``).

Each `Sensor` reads at t = k / `rate_hz` (independent of the integrator's steps: the truth is
interpolated linearly between the run's samples, exact where a reading falls on a sample, so
sample the run at a multiple of the sensor's rate), the value it reports at t being the truth
at t − `delay_s` (held at the run's start before it) plus `bias` plus white Gaussian noise of
standard deviation `sigma`, drawn from ``numpy.random.default_rng(seed)``: the same seed gives
the same readings. `bias` and `sigma` are one number or one per channel.

`read_sensors(result)` reads a whole run; a `SensorSuite` reads a run fed to it piece by piece
(resumed runs, as the Gymnasium environment does) and gives the same readings as one piece.
The IMU needs a run with ``record_accelerations=True``.

The config's `[sensors]` section (`configured_sensors`) makes every run record its sensors'
readings as columns ``sensor.channel`` beside the truth (`sensor_columns`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .errors import ConfigError

if TYPE_CHECKING:
    from .api import Result
    from .config import Params

__all__ = [
    "CHANNELS",
    "Sensor",
    "SensorRecorder",
    "SensorSuite",
    "configured_sensors",
    "default_sensors",
    "read_sensors",
    "sensor_columns",
]

CHANNELS: dict[str, tuple[str, ...]] = {
    "mocap": ("x_m", "z_m", "theta_rad"),
    "imu": ("accel_x_m_s2", "accel_z_m_s2", "gyro_rad_s"),
    "motor": ("motor_speed_rad_s",),
}
"""The channels of each kind of sensor, in the order of its readings."""

# the run's columns each kind needs
_COLUMNS: dict[str, tuple[str, ...]] = {
    "mocap": ("x_m", "z_m", "theta_rad"),
    "imu": ("theta_rad", "theta_dot_rad_s", "ax_m_s2", "az_m_s2"),
    "motor": ("motor_speed_rad_s",),
}


def _per_channel(name: str, value: float | Sequence[float], n: int) -> tuple[float, ...]:
    values = (value,) * n if isinstance(value, int | float) else tuple(value)
    if len(values) != n or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise ConfigError(f"`{name}` = {value!r}: must be a finite number or {n} of them")
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class Sensor:
    """One sensor: its kind (``"mocap"``, ``"imu"`` or ``"motor"``, see `CHANNELS`), rate
    (Hz), white-noise standard deviation and bias (one number or one per channel, in the
    channels' units), delay (s, ≥ 0) and seed."""

    kind: str
    rate_hz: float = 100.0
    sigma: float | Sequence[float] = 0.0
    bias: float | Sequence[float] = 0.0
    delay_s: float = 0.0
    seed: int = 0
    sigmas: tuple[float, ...] = field(init=False, repr=False)
    biases: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in CHANNELS:
            raise ConfigError(
                f"sensor kind {self.kind!r}: must be one of {', '.join(map(repr, CHANNELS))}"
            )
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ConfigError(f"sensor `rate_hz` = {self.rate_hz!r}: must be finite and > 0")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ConfigError(f"sensor `delay_s` = {self.delay_s!r}: must be finite and ≥ 0")
        n = len(self.channels)
        sigmas = _per_channel("sigma", self.sigma, n)
        if any(s < 0 for s in sigmas):
            raise ConfigError(f"sensor `sigma` = {self.sigma!r}: must be ≥ 0")
        object.__setattr__(self, "sigmas", sigmas)
        object.__setattr__(self, "biases", _per_channel("bias", self.bias, n))

    @property
    def channels(self) -> tuple[str, ...]:
        return CHANNELS[self.kind]


def default_sensors(seed: int = 0) -> dict[str, Sensor]:
    """A motion-capture system at 100 Hz (σ 0.1 mm, 1 mrad; 10 ms of delay), an IMU at
    1 kHz (σ 0.01 m/s², 1 mrad/s) and the motor's encoder at 1 kHz (σ 1 rad/s), seeded
    from `seed`."""
    return {
        "mocap": Sensor("mocap", 100.0, (1e-4, 1e-4, 1e-3), 0.0, 0.01, seed),
        "imu": Sensor("imu", 1000.0, (1e-2, 1e-2, 1e-3), 0.0, 0.0, seed + 1),
        "motor": Sensor("motor", 1000.0, 1.0, 0.0, 0.0, seed + 2),
    }


def configured_sensors(params: Params) -> dict[str, Sensor]:
    """The sensors the config's `[sensors]` section turns on (`rate_hz` > 0), by kind."""
    config = params.sensors
    sensors = {
        "mocap": Sensor(
            "mocap",
            config.mocap.rate_hz or 1.0,
            (config.mocap.sigma_x_m, config.mocap.sigma_z_m, config.mocap.sigma_theta_rad),
            (config.mocap.bias_x_m, config.mocap.bias_z_m, config.mocap.bias_theta_rad),
            config.mocap.delay_s,
            config.mocap.seed,
        ),
        "imu": Sensor(
            "imu",
            config.imu.rate_hz or 1.0,
            (config.imu.sigma_accel_m_s2, config.imu.sigma_accel_m_s2, config.imu.sigma_gyro_rad_s),
            (
                config.imu.bias_accel_x_m_s2,
                config.imu.bias_accel_z_m_s2,
                config.imu.bias_gyro_rad_s,
            ),
            config.imu.delay_s,
            config.imu.seed,
        ),
        "motor": Sensor(
            "motor",
            config.motor.rate_hz or 1.0,
            config.motor.sigma_rad_s,
            config.motor.bias_rad_s,
            config.motor.delay_s,
            config.motor.seed,
        ),
    }
    return {kind: sensor for kind, sensor in sensors.items() if getattr(config, kind).rate_hz > 0}


class SensorRecorder:
    """The configured sensors' columns of a run fed in consecutive chunks of its samples (a
    whole run is one chunk): at each sample, the latest reading taken at or before it
    (zero-order hold), NaN before the first. The chunks' columns are those of the run read
    whole."""

    def __init__(self, params: Params) -> None:
        self.sensors = configured_sensors(params)
        self._suite = (
            SensorSuite(self.sensors, gravity_m_s2=params.environment.gravity_m_s2)
            if self.sensors
            else None
        )
        self._held = {n: np.full(len(s.channels), np.nan) for n, s in self.sensors.items()}

    def columns(self, chunk: Mapping[str, npt.NDArray[np.float64]]) -> dict[str, np.ndarray]:
        """Columns ``sensor.channel`` at the chunk's samples (empty when no sensor is on)."""
        t = np.asarray(chunk["t_s"], dtype=float)
        if self._suite is None or t.size == 0:
            return {}
        out: dict[str, np.ndarray] = {}
        for name, readings in self._suite.update(chunk).items():
            latest = np.searchsorted(readings["t_s"], t, side="right") - 1
            for j, channel in enumerate(self.sensors[name].channels):
                values = readings[channel]
                held = np.full(t.shape, self._held[name][j])
                taken = latest >= 0
                held[taken] = values[latest[taken]]
                out[f"{name}.{channel}"] = held
                if values.size:
                    self._held[name][j] = values[-1]
        return out


def sensor_columns(
    columns: Mapping[str, npt.NDArray[np.float64]], params: Params
) -> dict[str, np.ndarray]:
    """The configured sensors' columns over a whole run's sampled `columns`
    (`SensorRecorder`); empty when no sensor is on."""
    return SensorRecorder(params).columns(columns)


def _truth(kind: str, columns: Mapping[str, npt.NDArray[np.float64]], g: float) -> np.ndarray:
    """What a perfect sensor of `kind` reads at each sample, (samples, channels)."""
    if kind == "mocap":
        return np.column_stack([columns["x_m"], columns["z_m"], columns["theta_rad"]])
    if kind == "motor":
        return np.asarray(columns["motor_speed_rad_s"], dtype=float)[:, None]
    theta = np.asarray(columns["theta_rad"])
    c, s = np.cos(theta), np.sin(theta)
    # specific force a − g⃗ with g⃗ = (0, −g), in the body frame: R(θ)ᵀ (a − g⃗)
    fx, fz = np.asarray(columns["ax_m_s2"]), np.asarray(columns["az_m_s2"]) + g
    return np.column_stack([c * fx + s * fz, -s * fx + c * fz, columns["theta_dot_rad_s"]])


class SensorSuite:
    """Sensors reading a run fed piece by piece (`update` with each resumed run's `Result`,
    in order): the readings are those of one run read whole."""

    def __init__(self, sensors: Mapping[str, Sensor] | None = None, *, gravity_m_s2: float):
        self.sensors: dict[str, Sensor] = dict(default_sensors() if sensors is None else sensors)
        if not self.sensors:
            raise ConfigError("`sensors` must hold at least one sensor")
        self.gravity_m_s2 = float(gravity_m_s2)
        self.reset()

    @property
    def columns(self) -> tuple[str, ...]:
        """The run columns the suite needs."""
        return tuple(dict.fromkeys(c for s in self.sensors.values() for c in _COLUMNS[s.kind]))

    @property
    def needs_accelerations(self) -> bool:
        return any(s.kind == "imu" for s in self.sensors.values())

    @property
    def labels(self) -> tuple[str, ...]:
        """``name.channel`` of every channel, in the order of `latest`."""
        return tuple(f"{n}.{c}" for n, s in self.sensors.items() for c in s.channels)

    def reset(self, seed: int | None = None) -> None:
        """Forget the run; reseed each sensor's noise from its own seed, or with `seed` from
        (`seed`, the sensor's place in the suite)."""
        self._rng = {
            name: np.random.default_rng(s.seed if seed is None else [seed, i])
            for i, (name, s) in enumerate(self.sensors.items())
        }
        self._next_k = dict.fromkeys(self.sensors, 0)
        self._t = np.zeros(0)
        self._start: float | None = None
        self._truth: dict[str, np.ndarray] = {}
        self._latest = {n: np.full(len(s.channels), np.nan) for n, s in self.sensors.items()}

    def update(
        self, result: Result | Mapping[str, npt.NDArray[np.float64]]
    ) -> dict[str, dict[str, np.ndarray]]:
        """Read the next piece of the run (the first, or a run resumed from the previous
        piece's final state): the readings taken over it, per sensor a dict of ``t_s`` and
        its channels."""
        t = np.asarray(result["t_s"], dtype=float)
        if t.size == 0:
            return {n: {"t_s": np.zeros(0)} for n in self.sensors}
        missing = [c for c in self.columns if c not in result]
        if missing:
            hint = " (simulate with record_accelerations=True)" if "ax_m_s2" in missing else ""
            raise ConfigError(f"the sensors need the columns {', '.join(missing)}{hint}")
        if self._start is None:
            self._start = float(t[0])
        buffer_t = np.concatenate([self._t, t])
        out: dict[str, dict[str, np.ndarray]] = {}
        for name, sensor in self.sensors.items():
            columns = {c: np.asarray(result[c], dtype=float) for c in _COLUMNS[sensor.kind]}
            truth = _truth(sensor.kind, columns, self.gravity_m_s2)
            buffer = np.concatenate([self._truth[name], truth]) if name in self._truth else truth
            rate = sensor.rate_hz
            # readings at k / rate up to the piece's last sample; the first at or after the
            # run's start (a resumed start is later than t = 0)
            k0 = max(self._next_k[name], math.ceil(self._start * rate))
            k1 = math.floor(t[-1] * rate) + 1
            while k1 >= k0 and k1 / rate > t[-1]:
                k1 -= 1
            times = np.arange(k0, k1 + 1) / rate
            at = np.maximum(times - sensor.delay_s, self._start)
            n = len(sensor.channels)
            values = np.empty((times.size, n))
            for j in range(n):
                values[:, j] = np.interp(at, buffer_t, buffer[:, j])
            noise = self._rng[name].standard_normal((times.size, n))
            values += np.asarray(sensor.biases) + noise * np.asarray(sensor.sigmas)
            self._next_k[name] = k1 + 1
            if times.size:
                self._latest[name] = values[-1].copy()
            out[name] = {"t_s": times, **{c: values[:, j] for j, c in enumerate(sensor.channels)}}
            self._truth[name] = buffer
        # keep what the next piece's delayed readings may interpolate in, one sample more
        keep_s = max(s.delay_s + 1.0 / s.rate_hz for s in self.sensors.values())
        first = max(int(np.searchsorted(buffer_t, buffer_t[-1] - keep_s)) - 1, 0)
        self._t = buffer_t[first:]
        for name in self._truth:
            self._truth[name] = self._truth[name][first:]
        return out

    def latest(self) -> np.ndarray:
        """The latest reading of every channel (NaN before the first), in `labels` order."""
        return np.concatenate([self._latest[n] for n in self.sensors])


def read_sensors(
    result: Result, sensors: Mapping[str, Sensor] | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """The readings of `sensors` (`default_sensors()` by default) over the run `result`: per
    sensor a dict of ``t_s`` (the reading times k / rate_hz) and its channels."""
    suite = SensorSuite(sensors, gravity_m_s2=result.params.environment.gravity_m_s2)
    return suite.update(result)

"""The Python entry points: `simulate`, `simulate_batch` and their `Result`.

Parameters are resolved and validated by `ciliahop.config.load_params` before the compiled core
(`ciliahop._core`) is called; the core releases the GIL while it integrates.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._io import atomic_path, partial_path, temporary_beside, write_error, written_in_place
from ._plain import jsonable
from .config import DEFAULT_PRESET, Params, load_params
from .errors import ConfigError, SimulationError
from .limits import check_memory, run_bytes, run_columns
from .sensors import SensorRecorder, configured_sensors, sensor_columns
from .state import METADATA_KEY as STATE_METADATA
from .state import HybridState, load_state

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

    from ._core import RawResult

__all__ = ["Result", "read_parquet", "simulate", "simulate_batch", "simulate_to_parquet"]

ConfigArg = str | os.PathLike[str] | Mapping[str, Any] | Params | None
StateArg = HybridState | Mapping[str, Any] | str | os.PathLike[str] | None

# what a Parquet file needs to be read back as a run
_REQUIRED_COLUMNS: tuple[str, ...] = ("t_s", "x_m", "z_m", "theta_rad", "motor_angle_rad")

# sample indices are 32-bit in the recorder; refuse before allocating rather than fail inside
_MAX_SAMPLES = 2**31 - 1


class Result:
    """The samples and statistics of one run.

    Columns are NumPy arrays (read-only) of equal length, one value per sample at `rate_hz`:
    ``result["x_m"]``; `columns` lists their names, whose suffix gives the unit. A per-cilium
    column may be two-dimensional, (samples, cilia.count).

    Attributes:
        summary: the core's summary of the run (final position, mean speed, energy, ...).
        stats: solver statistics (steps, right-hand-side evaluations, events, ...).
        params: the resolved `Params` of the run.
        status: "ok", or "failed" when the integration stopped early.
        error: None, or a dict with `kind`, `message` and `time_s` of the failure.
        events: the mode changes located during the run, a `pandas.DataFrame`-ready dict of
            arrays: ``t_s`` (s), ``cilium`` (index, -1 for the stick group's bounds) and
            ``kind`` (what crossed, docs/numerics.md: "contact", "load", "slip" or "stick"
            under the printed law; "touch_down", "lift_off", "slip_start", "slip_stop", "jam"
            or "unjam" under the anchored law).
        z0_m: the initial height actually used (m); the solved one for "equilibrium".
        contact_law: "anchored" or "printed", the law that ran.
        energy_audit: "system" (the coupled drive: energy enters as the electrical work drawn
            and `energy_created_j` is what the whole system's balance leaves) or "body"
            (eqs. 8 and 11: it enters as the eccentric force's work on the body).
        start: the start the core used: ``x_m``, ``z_m``, ``theta_rad``, ``touch_z_m`` (the
            COM height at first touch), ``anchors_m`` and ``modes`` per cilium (the rest's
            set: "stick", "slip_forward" or "slip_backward" at a cone edge, "air"), and
            ``residual`` (the solve's largest force imbalance, N).
        duration_s: the requested duration (s).
        rate_hz: the requested sampling rate (Hz).
        written_to: the Parquet file `simulate_to_parquet` wrote the samples to (then the
            result holds no columns), else None.
        samples_written: the number of samples in `written_to` (0 without it).
        final_state: the `HybridState` to resume from: ``simulate(d, initial_state=...)``
            goes on as if this run had not stopped (None for a run read from a file
            written before resumable runs).
    """

    def __init__(
        self,
        raw: Mapping[str, Any],
        params: Params,
        *,
        duration_s: float,
        rate_hz: float,
        record_sensors: bool = True,
    ) -> None:
        self._columns: dict[str, np.ndarray] = {}
        for name, values in raw["columns"].items():
            array = np.asarray(values)
            array.flags.writeable = False  # a result is a record, not a work buffer
            self._columns[str(name)] = array
        self.summary: dict[str, float | int] = dict(raw["summary"])
        self.stats: dict[str, int] = dict(raw["stats"])
        self.status: str = raw["status"]
        self.error: dict[str, Any] | None = None if raw["error"] is None else dict(raw["error"])
        self.z0_m: float = float(raw["z0_m"])
        self.contact_law: str = str(raw.get("contact_law", params.contact.law))
        # whose energy balance the audit is: "system" (coupled drive) or "body" (eqs. 8, 11)
        self.energy_audit: str = str(
            raw.get("energy_audit", "system" if params.motor.eccentric == "coupled" else "body")
        )
        self.start: dict[str, Any] = dict(raw.get("start") or {})
        self._mode_names: list[str] = list(raw.get("mode_names") or [])
        self._events = raw.get("events")
        self.params = params
        self.duration_s = duration_s
        self.rate_hz = rate_hz
        self.written_to: Path | None = None
        self.samples_written = 0
        if params.control.kind == "goto" and "x_m" in self._columns:
            self.summary.update(goto_figures(self._columns, params))
        if record_sensors and len(self._columns.get("t_s", ())):
            # the [sensors]' readings (a streamed run's: by its writer, chunk by chunk)
            for name, values in sensor_columns(self._columns, params).items():
                values.flags.writeable = False
                self._columns[name] = values
        state = raw.get("final_state")
        self.final_state: HybridState | None = None if state is None else HybridState(state, params)

    @property
    def events(self) -> dict[str, np.ndarray]:
        """The located mode changes: ``t_s`` (s), ``cilium`` (-1 for the stick group's bounds)
        and ``kind`` ("contact", "load", "slip" or "stick"), built on first access (a long
        run logs hundreds of thousands)."""
        log = self._events
        if log is None:
            return {"t_s": np.zeros(0), "cilium": np.zeros(0, np.int32), "kind": np.zeros(0, str)}
        names = np.asarray(log["kind_names"], dtype=str)
        return {
            "t_s": np.asarray(log["t_s"]),
            "cilium": np.asarray(log["cilium"]),
            "kind": names[np.asarray(log["kind_code"], dtype=np.intp)],
        }

    def modes(self) -> npt.NDArray[np.str_]:
        """Per-cilium contact modes as names, (samples, cilia.count); needs a run with
        ``record_forces=True``."""
        names = np.asarray(self._mode_names or _core.schema()["modes"])
        n = self.params.cilia.count
        codes = np.column_stack([self[f"mode_{i}"] for i in range(n)])
        return names[codes.astype(np.intp)]

    @property
    def columns(self) -> tuple[str, ...]:
        """The column names, in the core's order."""
        return tuple(self._columns)

    @property
    def ok(self) -> bool:
        """True when the run reached its end time."""
        return self.status == "ok"

    def __getitem__(self, name: str) -> npt.NDArray[Any]:
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(
                f"no column {name!r}; the columns are: {', '.join(self._columns)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name in self._columns

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        """The number of samples."""
        first = next(iter(self._columns.values()), None)
        return 0 if first is None else int(first.shape[0])

    def __repr__(self) -> str:
        tail = (
            f", error={self.error['kind']} at t = {self.error['time_s']:.6g} s"
            if self.error
            else ""
        )
        return (
            f"<Result {self.status}: {len(self)} samples at {self.rate_hz:g} Hz over "
            f"{self.duration_s:g} s, columns {list(self._columns)}{tail}>"
        )

    def flat_columns(self) -> dict[str, npt.NDArray[Any]]:
        """The columns with each two-dimensional (per-cilium) column split into one column per
        cilium, named ``name[i]``: the layout of `to_pandas`, `to_csv` and `to_parquet`."""
        flat: dict[str, npt.NDArray[Any]] = {}
        for name, array in self._columns.items():
            if array.ndim == 2:
                for i in range(array.shape[1]):
                    flat[f"{name}[{i}]"] = array[:, i]
            else:
                flat[name] = array
        return flat

    def to_pandas(self) -> pd.DataFrame:
        """The columns as a pandas DataFrame (per-cilium columns split, see `flat_columns`)."""
        import pandas as pd

        return pd.DataFrame({name: np.array(a) for name, a in self.flat_columns().items()})

    def to_csv(self, path: str | os.PathLike[str], *, comment: str | None = None) -> Path:
        """Write the columns as CSV with a header row, floats at full precision. The file is
        written under a temporary name and renamed, so a failure never leaves half a file.
        `comment` is written first as a ``# `` line (a partial run's mark)."""
        path = _file_argument("path", path)
        if comment is not None and not isinstance(comment, str):
            raise ConfigError(
                f"`comment` = {comment!r:.40}: must be a string or None",
                key="comment",
                value=comment,
            )
        frame = self.to_pandas()
        with atomic_path(Path(path)) as tmp:
            if comment:
                # one open for the comment and the table: a FIFO is opened once, as its reader
                # expects (a second open would wait for a reader that has gone)
                with tmp.open("w", encoding="utf-8", newline="") as out:
                    out.write("# " + " ".join(comment.split()) + "\n")
                    frame.to_csv(out, index=False, float_format=None)
            else:
                frame.to_csv(tmp, index=False, float_format=None)
        return Path(path)

    @staticmethod
    def from_parquet(path: str | os.PathLike[str]) -> Result:
        """The run saved at `path` by `to_parquet` (see `read_parquet`)."""
        return read_parquet(path)

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write the columns as Parquet (pyarrow), with the parameters (TOML), summary, stats,
        status and error as file metadata under ``ciliahop.*`` keys. Written atomically."""
        import pyarrow.parquet as pq

        path = _file_argument("path", path)
        table = _arrow_table(self.flat_columns()).replace_schema_metadata(self.metadata())
        with atomic_path(Path(path)) as tmp:
            pq.write_table(table, tmp)
        return Path(path)

    def metadata(self) -> dict[str, str]:
        """The run's description as strings: version, parameters (TOML), summary, stats,
        status and error (JSON)."""
        return {
            "ciliahop.version": _core.__version__,
            "ciliahop.params": self.params.to_toml(),
            "ciliahop.summary": json.dumps(jsonable(self.summary)),
            "ciliahop.stats": json.dumps(jsonable(self.stats)),
            "ciliahop.status": self.status,
            "ciliahop.error": json.dumps(jsonable(self.error)),
            "ciliahop.z0_m": repr(self.z0_m),
            "ciliahop.contact_law": self.contact_law,
            "ciliahop.start": json.dumps(jsonable(self.start)),
            "ciliahop.duration_s": repr(self.duration_s),
            "ciliahop.rate_hz": repr(self.rate_hz),
            **(
                {}
                if self.final_state is None
                else {STATE_METADATA: json.dumps(dict(self.final_state.raw), allow_nan=True)}
            ),
        }


def goto_figures(columns: Mapping[str, np.ndarray], params: Params) -> dict[str, float]:
    """The go-to controller's figures from the sampled X_G: `overshoot_m` (the largest X_G
    beyond `run.target_x_m`, 0 if none), `final_error_m` (X_G − target at the end) and
    `settling_time_s` (from which on X_G stays within `control.goto_band_m` of the target;
    NaN if it does not by the end)."""
    t, x = np.asarray(columns["t_s"]), np.asarray(columns["x_m"])
    target, band = params.run.target_x_m, params.control.goto_band_m
    if x.size == 0:
        return {"overshoot_m": math.nan, "final_error_m": math.nan, "settling_time_s": math.nan}
    outside = np.flatnonzero(np.abs(x - target) > band)
    if outside.size == 0:
        settling = float(t[0])
    elif outside[-1] == x.size - 1:
        settling = math.nan
    else:
        settling = float(t[outside[-1] + 1])
    return {
        "overshoot_m": max(float(np.max(x)) - target, 0.0),
        "final_error_m": float(x[-1]) - target,
        "settling_time_s": settling,
    }


def simulate(
    duration_s: float,
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    overrides: Mapping[str, Any] | None = None,
    rate_hz: float = 1000.0,
    record_forces: bool = False,
    record_accelerations: bool = False,
    progress: Callable[[float], object] | None = None,
    max_wall_s: float | None = None,
    initial_state: StateArg = None,
    controller: Callable[[float, Mapping[str, float]], float] | None = None,
) -> Result:
    """Simulate one robot for `duration_s` seconds.

    Args:
        duration_s: simulated time (s), finite and > 0.
        preset: parameter preset (see `ciliahop.config.PRESETS`), "table1" by default.
        config: a TOML file, a nested dict or a `Params`, applied over the preset.
        overrides: dotted keys applied last (``{"motor.duty": 0.5}``).
        rate_hz: sampling rate of the recorded columns (Hz), finite and > 0; samples are taken
            at t = k / rate_hz, including t = 0.
        record_forces: also record per-cilium columns: the contact forces
            (``normal_force_n_{i}``, ``tangential_force_n_{i}``, ``friction_force_n_{i}``, N),
            the mode (``mode_{i}``, see `Result.modes`), the anchor (``anchor_m_{i}``, NaN in
            the air) and the tip (``tip_x_m_{i}``, ``tip_z_m_{i}``, m).
        record_accelerations: also record the body's accelerations (``ax_m_s2``, ``az_m_s2``,
            ``theta_ddot_rad_s2``), evaluated from the model at each sample.
        progress: called with the simulated time t_s about ten times a second of wall time.
        max_wall_s: a wall-time budget (s): the run stops after it, as a `SimulationError`
            of kind "WallTimeBudget" holding what was computed. None: no budget. (The step
            budget is the config key `solver.max_steps`.)
        initial_state: go on from a saved state (`Result.final_state`, its dict, or a file
            `HybridState.save` or `simulate_to_parquet` wrote) for `duration_s` more: the
            samples after the saving run's end, the events and the final state are those of
            the uninterrupted run, bit for bit, when the parameters are the same. The summary
            covers this run alone. None: start afresh (the preset's start).
        controller: ``controller(t_s, observation) -> duty``, called at every update of
            `control.rate_hz` (t = k / rate) with the sensors' readings (a dict: ``x_m``,
            ``z_m``, ``theta_rad``, ``motor_speed_rad_s``); the duty in [−1, 1] is held until
            the next update (docs/control.md). It replaces `control.kind`. Its own state is
            its own: a resumed run resumes the core's state, not the callable's.

    Returns:
        The `Result`, with ``status == "ok"``.

    Raises:
        ConfigError: for an invalid parameter or argument, before any work.
        SimulationError: when the integration fails (non-finite state, step size too small,
            too many steps), is interrupted (Ctrl-C) or exceeds `max_wall_s`; its `.result`
            holds every sample recorded up to then.
    """
    _check_run_arguments(duration_s, rate_hz)
    _check_flags(record_forces=record_forces, record_accelerations=record_accelerations)
    return simulate_resolved(
        load_params(preset, config, overrides),
        duration_s,
        rate_hz=rate_hz,
        record_forces=record_forces,
        record_accelerations=record_accelerations,
        progress=progress,
        max_wall_s=max_wall_s,
        initial_state=initial_state,
        controller=controller,
    )


def simulate_resolved(
    params: Params,
    duration_s: float,
    *,
    rate_hz: float = 1000.0,
    record_forces: bool = False,
    record_accelerations: bool = False,
    progress: Callable[[float], object] | None = None,
    max_wall_s: float | None = None,
    initial_state: StateArg = None,
    controller: Callable[[float, Mapping[str, float]], float] | None = None,
    core_params: Mapping[str, Any] | None = None,
    held_duty: float | None = None,
) -> Result:
    """`simulate` of a resolved `Params` as it is, without resolving it again: it was
    validated when `load_params` made it and is immutable since. The form for many short runs
    of one robot (an environment's steps), with `core_params` its `to_core_dict()` kept by the
    caller. `held_duty` (in [−1, 1]) replaces the controller by one that holds it, as
    ``controller=lambda t_s, observation: held_duty`` would, bit for bit, without calling
    Python at each update. The other arguments are `simulate`'s."""
    if not isinstance(params, Params):
        raise ConfigError(
            f"`params` must be a Params (from `load_params`), not {type(params).__name__}",
            key="params",
        )
    duration_s, rate_hz = _check_run_arguments(duration_s, rate_hz)
    _check_flags(record_forces=record_forces, record_accelerations=record_accelerations)
    held_duty = _checked_duty("held_duty", held_duty)
    state = resolve_state(initial_state) or gait_start(params)
    _check_run_memory(params, duration_s, rate_hz, record_forces, record_accelerations)
    raw = _run(
        params,
        duration_s,
        rate_hz,
        record_forces,
        record_accelerations,
        progress,
        max_wall_s,
        initial_state=state,
        controller=controller,
        core_params=core_params,
        held_duty=held_duty,
    )
    result = Result(raw, params, duration_s=duration_s, rate_hz=rate_hz)
    if result.status != "ok":
        raise run_failure(result)
    return result


def simulate_to_parquet(
    path: str | os.PathLike[str],
    duration_s: float,
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    overrides: Mapping[str, Any] | None = None,
    rate_hz: float = 1000.0,
    record_forces: bool = False,
    record_accelerations: bool = False,
    progress: Callable[[float], object] | None = None,
    max_wall_s: float | None = None,
    partial: str | os.PathLike[str] | None = None,
    chunk_samples: int = 8_192,
    initial_state: StateArg = None,
    controller: Callable[[float, Mapping[str, float]], float] | None = None,
) -> Result:
    """Simulate one robot as `simulate` does, writing the samples to the Parquet file `path`
    while they are computed (a row group of `chunk_samples` at a time) and keeping none in
    memory: a run of any length in a few tens of MiB. The file is the one `Result.to_parquet`
    writes, metadata included.

    The file is written under a temporary name beside `path` and renamed onto it when the
    run ends well. A run that fails, is interrupted or exceeds `max_wall_s` writes what was
    computed to `partial` instead (by default ``NAME.partial.parquet`` beside `path`; status
    "failed" in its metadata) and raises `SimulationError`, so that a failed run never
    replaces an earlier result. A symlink is written through (its target replaced, the link
    kept); a device or a FIFO is written in place, as the samples come. A `controller` is
    called as in `simulate`.

    Returns:
        The `Result` with the summary, statistics, start and status, and no columns: read
        them with `read_parquet(path)` (or column by column with pyarrow).
        ``result.written_to`` is the file and ``result.samples_written`` the number of rows.
    """
    import pyarrow.parquet as pq

    duration_s, rate_hz = _check_run_arguments(duration_s, rate_hz)
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, int) or chunk_samples < 1:
        raise ConfigError(
            f"`chunk_samples` = {chunk_samples!r}: must be an integer ≥ 1",
            key="chunk_samples",
            value=chunk_samples,
        )
    _check_flags(record_forces=record_forces, record_accelerations=record_accelerations)
    target = _file_argument("path", path)
    failed_target = (
        _file_argument("partial", partial) if partial is not None else partial_path(target)
    )
    params = load_params(preset, config, overrides)
    state = resolve_state(initial_state) or gait_start(params)
    in_place = written_in_place(target)  # a device or a FIFO gets the samples as they come
    target, tmp = (target, target) if in_place else temporary_beside(target)
    writer: pq.ParquetWriter | None = None
    written = 0
    sensors = SensorRecorder(params)

    def write(columns: Mapping[str, Any]) -> None:
        nonlocal writer, written
        table = _arrow_table({**columns, **sensors.columns(columns)})
        if writer is None:
            # no dictionaries: sampled floats seldom repeat, and each column's would be buffered;
            # no stored Arrow schema, so that the metadata added at the end is the schema's
            writer = pq.ParquetWriter(tmp, table.schema, use_dictionary=False, store_schema=False)
        writer.write_table(table)
        written += table.num_rows

    try:
        raw = _run(
            params,
            duration_s,
            rate_hz,
            record_forces,
            record_accelerations,
            progress,
            max_wall_s,
            chunk_samples=chunk_samples,
            on_chunk=write,
            initial_state=state,
            controller=controller,
        )
        last = Result(raw, params, duration_s=duration_s, rate_hz=rate_hz, record_sensors=False)
        write(last.flat_columns())
        assert writer is not None
        writer.add_key_value_metadata(last.metadata())
        finished, writer = writer, None
        finished.close()
        destination = target if last.ok or in_place else failed_target
        if not in_place:
            os.replace(tmp, destination)
    except OSError as err:
        raise write_error(target, err) from None
    finally:
        if writer is not None:
            writer.close()
        if not in_place:
            tmp.unlink(missing_ok=True)
    result = Result({**raw, "columns": {}}, params, duration_s=duration_s, rate_hz=rate_hz)
    result.written_to, result.samples_written = destination, written
    if not result.ok:
        raise run_failure(result)
    return result


def _arrow_table(columns: Mapping[str, Any]) -> pa.Table:
    """NumPy columns as an Arrow table without a copy (and without `pa.array`, which imports
    pandas: 40 MiB for nothing here)."""
    import pyarrow as pa

    arrays, names = [], []
    for name, values in columns.items():
        array = np.ascontiguousarray(values)
        arrays.append(
            pa.Array.from_buffers(
                pa.from_numpy_dtype(array.dtype), len(array), [None, pa.py_buffer(array.data)]
            )
        )
        names.append(name)
    return pa.Table.from_arrays(arrays, names=names)


def resolve_state(initial_state: StateArg) -> HybridState | None:
    """The `initial_state` argument as a state: a HybridState, its dict, or a file."""
    if initial_state is None or isinstance(initial_state, HybridState):
        return initial_state
    if isinstance(initial_state, (str, os.PathLike)):
        return load_state(initial_state)
    return HybridState.from_dict(initial_state)


def gait_start(params: Params) -> HybridState | None:
    """Under ``body.start = "gait"``, the state on the robot's steady gait on flat ground, moved
    to X = `body.x0_m` (its anchors with it) at t = 0; None otherwise."""
    if params.body.start != "gait":
        return None
    from .gait import steady_gait

    flat = load_params(None, params, {"body.start": "rest"})
    flat = flat.model_copy(update={"terrain": type(flat.terrain)()})
    gait = steady_gait(preset=None, config=flat)
    if not gait.found or gait.orbit_state is None:
        raise ConfigError(
            f'`body.start` = "gait": {gait.reason or "no steady gait"}; start from "rest"',
            key="body.start",
            value="gait",
        )
    return gait.start_at(params.body.x0_m, params)


def _run(
    params: Params,
    duration_s: float,
    rate_hz: float,
    record_forces: bool,
    record_accelerations: bool,
    progress: Callable[[float], object] | None,
    max_wall_s: float | None,
    *,
    chunk_samples: int = 0,
    on_chunk: Callable[[Mapping[str, Any]], object] | None = None,
    initial_state: HybridState | None = None,
    controller: Callable[[float, Mapping[str, float]], float] | None = None,
    core_params: Mapping[str, Any] | None = None,
    held_duty: float | None = None,
) -> RawResult:
    """One call of the core: the raw result, with a wall-time budget and the callbacks' own
    exceptions re-raised (the core stops the run when a callback raises). `core_params`:
    `params.to_core_dict()` when the caller has it."""
    if progress is not None and not callable(progress):
        raise ConfigError("`progress` must be callable (it is called with t_s)", key="progress")
    if controller is not None and not callable(controller):
        raise ConfigError(
            f"`controller` = {controller!r}: must be callable as controller(t_s, observation) "
            "-> duty",
            key="controller",
        )
    budget = _wall_budget(max_wall_s)
    raised: list[BaseException] = []
    started = time.perf_counter()

    def report(t_s: float) -> None:
        if budget is not None and time.perf_counter() - started > budget:
            raised.append(_BudgetReached())
            raise raised[-1]
        if progress is None:
            return
        try:
            progress(t_s)
        except BaseException as err:
            raised.append(err)
            raise

    def chunk(columns: Mapping[str, Any]) -> None:
        assert on_chunk is not None
        try:
            on_chunk(columns)
        except BaseException as err:
            raised.append(err)
            raise

    with _core_errors():
        raw = _core.simulate(
            dict(params.to_core_dict() if core_params is None else core_params),
            duration_s,
            rate_hz,
            bool(record_forces),
            None if progress is None and budget is None else report,
            record_accelerations=bool(record_accelerations) or _imu_on(params),
            chunk_samples=chunk_samples,
            on_chunk=None if on_chunk is None else chunk,
            initial_state=None if initial_state is None else dict(initial_state.raw),
            controller=controller,
            held_duty=held_duty,
        )
    error = raw.get("error")
    if raised and isinstance(raised[0], _BudgetReached) and error:
        raw["error"] = {
            "kind": "WallTimeBudget",
            "message": f"wall-time budget of {budget:g} s reached at t = {error['time_s']:.9f} s",
            "time_s": error["time_s"],
        }
    elif raised:
        raise raised[0]
    return raw


def simulate_batch(
    overrides_list: Sequence[Mapping[str, Any] | Params],
    duration_s: float,
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    rate_hz: float = 1000.0,
    record_forces: bool = False,
    record_accelerations: bool = False,
    keep_samples: bool = True,
    max_wall_s: float | None = None,
    initial_states: Sequence[StateArg] | None = None,
    held_duties: Sequence[float | None] | None = None,
) -> list[Result]:
    """Simulate many variants of one robot in parallel (on the core's thread pool; set
    RAYON_NUM_THREADS to bound it).

    Each entry of `overrides_list` is a dict of dotted keys applied over `preset` and `config`
    (as `overrides` in `simulate`), or a complete `Params` used as it is. Every entry is
    validated before any run starts. Each result equals that of `simulate` with the same
    parameters, bit for bit.

    Unlike `simulate`, a run that fails numerically does not raise: its result is returned
    with ``status == "failed"``, its `error` set and the samples recorded up to the failure,
    so that one bad point does not discard a whole sweep. Check `Result.ok`.

    `max_wall_s` is a wall-time budget for each run (s): a run over it ends "failed" with the
    error kind "WallTimeBudget". Ctrl-C stops every run and raises KeyboardInterrupt.

    With ``keep_samples=False`` no columns and no event log are kept (each result has zero
    rows and no events) but the summary and statistics are those of a full run, sampled at
    `rate_hz`: the form for large sweeps.

    `initial_states`, one per run (None for the start), are the states the runs go on from,
    as `initial_state` in `simulate`. `held_duties`, one per run, each a duty in [−1, 1] or
    None: a duty replaces that run's controller by one that holds it, as `simulate` with
    ``controller=lambda t_s, observation: duty`` (bit for bit), but without calling Python.

    Raises:
        ConfigError: for an invalid entry (the message starts with its index, "overrides[3]:")
            or argument, before any run.
    """
    duration_s, rate_hz = _check_run_arguments(duration_s, rate_hz)
    _check_flags(
        record_forces=record_forces,
        record_accelerations=record_accelerations,
        keep_samples=keep_samples,
    )
    budget = _wall_budget(max_wall_s)
    entries = _per_run_list("overrides_list", overrides_list, "override dicts (or Params)")
    base = load_params(preset, config) if any(not isinstance(e, Params) for e in entries) else None
    params_list: list[Params] = []
    for i, entry in enumerate(entries):
        try:
            if isinstance(entry, Params):
                params_list.append(entry)
            elif entry is None or isinstance(entry, Mapping):
                assert base is not None
                params_list.append(base.with_overrides(entry or {}))
            else:
                raise ConfigError(
                    f"must be a dict of dotted keys or a Params, not {type(entry).__name__}",
                    key="overrides_list",
                )
        except ConfigError as err:
            raise err.prefixed(f"overrides[{i}]: ") from None
    states = _per_run_states(initial_states, len(params_list))
    duties = _per_run_duties(held_duties, len(params_list))
    if not params_list:
        return []
    if keep_samples:
        samples = (math.floor(duration_s * rate_hz) + 1) * len(params_list)
        cilia = max(p.cilia.count for p in params_list)
        columns = run_columns(
            cilia, record_forces=record_forces, record_accelerations=record_accelerations
        )
        check_memory(
            run_bytes(samples, columns),
            f"{len(params_list)} runs × {samples // len(params_list):,} samples × {columns} "
            "columns",
            key="rate_hz",
            hint="lower `rate_hz` or pass keep_samples=False",
        )
    return simulate_batch_resolved(
        params_list,
        duration_s,
        rate_hz=rate_hz,
        record_forces=record_forces,
        record_accelerations=record_accelerations,
        keep_samples=keep_samples,
        max_wall_s=budget,
        initial_states=[s or gait_start(p) for s, p in zip(states, params_list, strict=True)],
        held_duties=duties,
    )


def simulate_batch_resolved(
    params_list: Sequence[Params],
    duration_s: float,
    *,
    rate_hz: float,
    record_forces: bool = False,
    record_accelerations: bool = False,
    keep_samples: bool = True,
    max_wall_s: float | None = None,
    initial_states: Sequence[HybridState | None],
    held_duties: Sequence[float | None],
    core_params: Sequence[Mapping[str, Any]] | None = None,
    raise_on_failure: bool = False,
) -> list[Result]:
    """The core's batch of resolved, checked runs, as `simulate_batch` makes them: `Params`
    used as they are, states resolved (the start of ``body.start = "gait"`` found), duties
    finite in [−1, 1] or None, `core_params` their `to_core_dict()` when the caller keeps
    them. The form for the many short batches of an environment's steps. With
    `raise_on_failure`, the first run that failed raises, as `simulate` would."""
    if core_params is None:
        core_params = [p.to_core_dict() for p in params_list]
    with _core_errors():
        raws = _core.simulate_batch(
            [dict(d) for d in core_params],
            duration_s,
            rate_hz,
            bool(record_forces),
            keep_samples=bool(keep_samples),
            record_accelerations=bool(record_accelerations)
            or (keep_samples and any(_imu_on(p) for p in params_list)),
            max_wall_s=max_wall_s,
            initial_states=[None if s is None else dict(s.raw) for s in initial_states],
            held_duties=list(held_duties),
        )
    results = [
        Result(raw, params, duration_s=duration_s, rate_hz=rate_hz)
        for raw, params in zip(raws, params_list, strict=True)
    ]
    for i, result in enumerate(results):
        if result.error is not None and result.error.get("kind") == "InvalidParameter":
            raise ConfigError(
                f"overrides[{i}]: the core refused the parameters: {result.error['message']}"
            )
        if raise_on_failure and not result.ok:
            raise run_failure(result)
    return results


def _imu_on(params: Params) -> bool:
    """The configured IMU reads the run's accelerations, which it then records."""
    return "imu" in configured_sensors(params)


def _per_run_list(name: str, values: Any, what: str, runs: int | None = None) -> list[Any]:
    """A batch's per-run argument as a list (a dict or a string is not one); given `runs`, of
    one entry per run, and None for every run where the argument is not given."""
    if values is None and runs is not None:
        return [None] * runs
    if isinstance(values, (Mapping, str, bytes)) or not isinstance(values, Iterable):
        raise ConfigError(
            f"`{name}` = {values!r:.40}: must be a list of {what}, one per run, not "
            f"{type(values).__name__}",
            key=name,
            value=values,
        )
    given = list(values)
    if runs is not None and len(given) != runs:
        raise ConfigError(
            f"`{name}` has {len(given)} entries for {runs} runs: give one per run", key=name
        )
    return given


def _per_run_states(initial_states: Any, runs: int) -> list[HybridState | None]:
    given = _per_run_list("initial_states", initial_states, "states (or None)", runs)
    states: list[HybridState | None] = []
    for i, state in enumerate(given):
        try:
            states.append(resolve_state(state))
        except ConfigError as err:
            raise err.prefixed(f"initial_states[{i}]: ") from None
    return states


def _per_run_duties(held_duties: Any, runs: int) -> list[float | None]:
    duties = _per_run_list("held_duties", held_duties, "duties in [−1, 1] (or None)", runs)
    return [_checked_duty(f"held_duties[{i}]", duty) for i, duty in enumerate(duties)]


def _checked_duty(name: str, duty: Any) -> float | None:
    """A held duty: a number in [−1, 1], or None."""
    if duty is None:
        return None
    if (
        isinstance(duty, bool)
        or not isinstance(duty, (int, float))
        or not (math.isfinite(duty) and -1.0 <= duty <= 1.0)
    ):
        raise ConfigError(
            f"`{name}` = {duty!r}: must be a number in [−1, 1] or None", key=name, value=duty
        )
    return float(duty)


def _check_run_arguments(duration_s: Any, rate_hz: Any) -> tuple[float, float]:
    duration = _positive_finite("duration_s", duration_s, "s")
    rate = _positive_finite("rate_hz", rate_hz, "Hz")
    samples = math.floor(duration * rate) + 1
    if samples > _MAX_SAMPLES:
        raise ConfigError(
            f"`duration_s` × `rate_hz` = {duration:g} s × {rate:g} Hz would record {samples:.3g} "
            f"samples, more than {_MAX_SAMPLES}; lower `rate_hz`",
            key="rate_hz",
            value=rate_hz,
        )
    return duration, rate


class _BudgetReached(Exception):
    """Raised in the progress callback to stop a run at its wall-time budget."""


def _wall_budget(max_wall_s: Any) -> float | None:
    return None if max_wall_s is None else _positive_finite("max_wall_s", max_wall_s, "s")


def _check_run_memory(
    params: Params, duration_s: float, rate_hz: float, record_forces: bool, accelerations: bool
) -> None:
    samples = math.floor(duration_s * rate_hz) + 1
    columns = run_columns(
        params.cilia.count, record_forces=record_forces, record_accelerations=accelerations
    )
    check_memory(
        run_bytes(samples, columns),
        f"`duration_s` × `rate_hz` = {duration_s:g} s × {rate_hz:g} Hz: {samples:,} samples × "
        f"{columns} columns",
        key="rate_hz",
        hint="lower the rate",
    )


def _check_flags(**flags: Any) -> None:
    """Refuse a flag argument that is not True or False ("yes", 1), naming it."""
    for name, value in flags.items():
        if not isinstance(value, bool):
            raise ConfigError(
                f"`{name}` = {value!r:.40}: must be True or False", key=name, value=value
            )


def _file_argument(name: str, value: Any) -> Path:
    """A file name argument (str or os.PathLike, not empty) as a Path; anything else refused
    naming the argument."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str) or not value.strip():
        shown = "an empty name" if isinstance(value, str) else type(value).__name__
        raise ConfigError(
            f"`{name}` = {value!r:.40}: must be a file name (str or os.PathLike), not {shown}",
            key=name,
            value=value,
        )
    return Path(value)


def _positive_finite(name: str, value: Any, unit: str) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    if not (math.isfinite(x) and x > 0.0):
        raise ConfigError(
            f"`{name}` = {value!r}: must be a finite number > 0 ({unit})", key=name, value=value
        )
    return x


def run_failure(result: Result, what: str | None = None) -> SimulationError | ConfigError:
    """The exception for a failed run; the core's message names the time and the quantity.
    `what` ("the run at duty 0.5 failed") leads the message of a run inside a larger computation."""
    error = result.error or {}
    time_s = float(error.get("time_s", math.nan))
    kind = str(error.get("kind", "Unknown"))
    message = str(error.get("message", kind))
    if what is not None:
        return SimulationError(f"{what}: {message}", result=result, kind=kind, time_s=time_s)
    if kind == "InvalidParameter":
        # the core's own validation, behind ciliahop.config's: a config error, not a failure
        named = re.match(r"invalid parameter `([^`]+)`: (.*)", message, re.S)
        if named:
            return ConfigError(f"`{named[1]}` {named[2]}", key=named[1])
        return ConfigError(f"the core refused the parameters: {message}")
    if "t = " not in message:
        message += f" (at t = {time_s:.9g} s)"
    text = f"simulation {message}" if kind == "Interrupted" else f"simulation failed: {message}"
    return SimulationError(text, result=result, kind=kind, time_s=time_s)


@contextmanager
def _core_errors() -> Iterator[None]:
    # the core validates again and raises ValueError; keep the one exception hierarchy
    try:
        yield
    except ValueError as err:
        raise ConfigError(f"the core refused the parameters: {err}") from None


def read_parquet(path: str | os.PathLike[str]) -> Result:
    """Read a run written by `Result.to_parquet`: its columns, and its parameters, summary,
    statistics, status and error from the ``ciliahop.*`` metadata.

    Raises:
        ConfigError: naming the file, when it cannot be read, is not Parquet, or lacks the
            metadata or the columns of a ciliahop run.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(
            f"`path` must be a file name, not {type(path).__name__}", key="path", value=path
        )
    file = Path(path)
    if file.is_dir():
        raise ConfigError("is a directory, not a Parquet file", file=file)
    if not file.exists():
        raise ConfigError("no such file", file=file)
    try:
        schema = pq.read_schema(file)
    except (pa.ArrowException, OSError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ConfigError(f"cannot read it as Parquet ({first})", file=file) from None
    meta = {
        k.decode(errors="replace"): v.decode(errors="replace")
        for k, v in (schema.metadata or {}).items()
    }
    if "ciliahop.params" not in meta:
        raise ConfigError(
            "has no `ciliahop.params` metadata: not a run written by "
            "`ciliahop simulate --output FILE.parquet`",
            file=file,
        )
    missing = [name for name in _REQUIRED_COLUMNS if name not in schema.names]
    if missing:
        raise ConfigError(
            f"lacks the column(s) {', '.join(missing)} of a ciliahop run "
            f"(it has {', '.join(schema.names[:8])}{', ...' if len(schema.names) > 8 else ''})",
            file=file,
        )
    try:
        params = load_params(preset=None, config=tomllib.loads(meta["ciliahop.params"]))
    except (tomllib.TOMLDecodeError, ConfigError) as err:
        raise ConfigError(f"the parameters in its metadata are invalid: {err}", file=file) from None
    try:
        table = pq.read_table(file)
    except (pa.ArrowException, OSError) as err:
        raise ConfigError(f"cannot read its columns ({err})", file=file) from None

    columns: dict[str, np.ndarray] = {}
    per_cilium: dict[str, dict[int, np.ndarray]] = {}
    for name in table.column_names:
        try:
            array = table.column(name).to_numpy()
        except pa.ArrowException as err:
            raise ConfigError(f"cannot read its column {name} ({err})", file=file) from None
        if not np.issubdtype(array.dtype, np.number):
            raise ConfigError(f"column {name} is not numeric ({array.dtype})", file=file)
        base, bracket, index = name.partition("[")
        if bracket and index.endswith("]") and index[:-1].isdigit():
            # `flat_columns` split (samples, n) columns into name[i]
            per_cilium.setdefault(base, {})[int(index[:-1])] = array
        else:
            columns[name] = array
    for base, parts in per_cilium.items():
        columns[base] = np.column_stack([parts[i] for i in sorted(parts)])

    def loaded(key: str, default: Any) -> Any:
        try:
            return json.loads(meta[key]) if key in meta else default
        except json.JSONDecodeError:
            raise ConfigError(f"its `{key}` metadata is not JSON", file=file) from None

    t = columns["t_s"]
    rate = _metadata_float(meta, "ciliahop.rate_hz")
    if rate is None:
        rate = (len(t) - 1) / float(t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 1.0
    duration = _metadata_float(meta, "ciliahop.duration_s")
    if duration is None:
        duration = float(t[-1]) if len(t) else 0.0
    z0 = _metadata_float(meta, "ciliahop.z0_m")
    raw = {
        "columns": columns,
        # JSON holds no nan (a figure without a value, e.g. traverse_time_s): null, read back
        "summary": {
            k: math.nan if v is None else v
            for k, v in (loaded("ciliahop.summary", {}) or {}).items()
        },
        "stats": loaded("ciliahop.stats", {}) or {},
        "status": meta.get("ciliahop.status", "ok"),
        "error": loaded("ciliahop.error", None),
        "z0_m": z0 if z0 is not None else (float(columns["z_m"][0]) if len(t) else math.nan),
        "contact_law": meta.get("ciliahop.contact_law", params.contact.law),
        "start": loaded("ciliahop.start", {}) or {},
        "final_state": loaded(STATE_METADATA, None),
    }
    if raw["final_state"] is not None:
        try:
            raw["final_state"] = HybridState.from_dict(raw["final_state"], source=str(file)).raw
        except ConfigError as err:
            raise ConfigError(err.message, file=file) from None
    return Result(raw, params, duration_s=duration, rate_hz=rate)


def _metadata_float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None

"""Sweeps: every point of a spec simulated once, one row per run in a Parquet dataset.

The output directory holds `_sweep.json` (the spec's hash and what it describes) and parts
`part-NNNNNN.parquet`, one per completed batch, each written under a temporary name and renamed,
so that an interrupted sweep keeps every part it finished and `resume=True` runs only the run
ids no part holds. pyarrow and pandas read the directory as one dataset (they skip names
starting with "_" or "."): ``pandas.read_parquet(DIR)``, or `load_sweep` sorted by point.

A row: `run_id` (a hash of the complete parameters, duration and rate, so the same parameters
always give the same id), `point` (the position in the spec's order), one column per varied
key (dotted name), one per metric, `status` ("ok", "failed": the integration failed,
"invalid": the config refused the point, e.g. μ0·|tanφ| ≥ 1) and `error` (the message).
Metrics are null unless the status is "ok".
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import _core
from .._io import atomic_path
from .._plain import jsonable
from ..config import Params, format_value
from ..errors import ConfigError
from .backends import Backend, InProcessBackend, split_batches
from .sampling import check_sweep_spec, check_values, iter_points
from .spec import DesignSpec, canonical_value, digest

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "MANIFEST",
    "SweepReport",
    "load_sweep",
    "read_manifest",
    "run_id",
    "run_sweep",
]

MANIFEST = "_sweep.json"
LOCK = ".sweep.lock"
"""The lock a running sweep holds on its directory (filelock; released when it ends, also by
a crash). Beside it, `.sweep.lock.json` names the holder."""
HOLDER = ".sweep.lock.json"
FORMAT = "ciliahop-sweep/1"
_PART = re.compile(r"^part-(\d{6,})\.parquet$")
DEFAULT_BATCH_SIZE = 256


class SweepDirectoryError(ConfigError):
    """The output directory cannot take this sweep."""


class SweepLockedError(SweepDirectoryError):
    """Another sweep is writing to the directory."""


class SweepLock:
    """An exclusive lock on a sweep directory (`filelock`): a second sweep, or a --resume of
    this one, is refused while the first runs, with the holder named."""

    def __init__(self, out: Path) -> None:
        from filelock import FileLock

        self.out = out
        self._lock = FileLock(str(out / LOCK), timeout=0)

    def acquire(self) -> None:
        from filelock import Timeout

        try:
            self._lock.acquire()
        except Timeout:
            raise SweepLockedError(
                f"--out {self.out}: another sweep is writing to it ({self._holder()}); wait "
                "for it to finish, or choose another --out",
                key="out",
            ) from None
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "command": " ".join(sys.argv[:1] + sys.argv[1:8]),
        }
        with contextlib.suppress(OSError):
            (self.out / HOLDER).write_text(json.dumps(holder) + "\n", encoding="utf-8")

    def _holder(self) -> str:
        try:
            h = json.loads((self.out / HOLDER).read_text(encoding="utf-8"))
            return (
                f"process {h.get('pid')} on {h.get('host')}, started {h.get('started')}: "
                f"{h.get('command')}"
            )
        except (OSError, ValueError):
            return "its holder is not recorded"

    def release(self) -> None:
        with contextlib.suppress(OSError):
            (self.out / HOLDER).unlink(missing_ok=True)
        self._lock.release()

    def __enter__(self) -> SweepLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def flat_params(params: Params) -> dict[str, Any]:
    """Every key of `params` as given, dotted and canonical (for run ids)."""
    return {key: canonical_value(key, value) for key, value in params.flat().items()}


def run_id(
    base_flat: Mapping[str, Any], point: Mapping[str, Any], duration_s: float | None, rate_hz: float
) -> str:
    """A 16-hex-digit id of one run: the SHA-256 of its complete parameters (base with the
    point applied, sorted, canonical numbers), duration and rate."""
    merged = {**base_flat, **point}
    return digest({"params": merged, "duration_s": duration_s, "rate_hz": rate_hz}, 16)


@dataclass
class SweepReport:
    """What a call of `run_sweep` did."""

    out: Path
    points: int
    """Distinct points in the spec."""
    skipped: int
    """Points already in the dataset (resumed)."""
    ran: int = 0
    ok: int = 0
    failed: int = 0
    invalid: int = 0
    parts: int = 0
    wall_s: float = 0.0
    duplicates: int = 0
    """Points of the spec equal to an earlier one (same run id), run once."""
    backend: str = ""
    unreadable: list[str] = field(default_factory=list)
    """Parts found unreadable (truncated, corrupt) and set aside; their points ran again."""
    budget_reached: bool = False
    """The sweep's wall-time budget stopped it before every point ran (--resume continues)."""

    @property
    def runs_per_s(self) -> float:
        """Runs completed per second of wall time (NaN when no time passed)."""
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


# ---------------------------------------------------------------------------------------------
# Columns.


@dataclass
class _Schema:
    params: list[str]
    metrics: list[str]
    param_types: dict[str, str]  # "float64", "int64", "bool", "string", "json"
    metric_types: dict[str, str] = field(default_factory=dict)

    def arrow(self) -> pa.Schema:
        import pyarrow as pa

        types: dict[str, pa.DataType] = {
            "float64": pa.float64(),
            "int64": pa.int64(),
            "bool": pa.bool_(),
        }
        fields: list[pa.Field] = [
            pa.field("run_id", pa.string(), nullable=False),
            pa.field("point", pa.int64()),
        ]
        for key in self.params:
            fields.append(pa.field(key, types.get(self.param_types[key], pa.string())))
        for name in self.metrics:
            fields.append(pa.field(name, types[self.metric_types[name]]))
        fields += [pa.field("status", pa.string()), pa.field("error", pa.string())]
        return pa.schema(fields)

    def cell(self, key: str, value: Any) -> Any:
        return json.dumps(value) if self.param_types[key] == "json" else value


def _schema(spec: DesignSpec) -> _Schema:
    types: dict[str, str] = {}
    for key, axis in spec.parameters.items():
        if axis.bounded:
            kinds = {type(canonical_value(key, axis.low))}
        else:
            kinds = {type(canonical_value(key, v)) for v in axis.values or []}
        if kinds == {float}:
            types[key] = "float64"
        elif kinds == {int}:
            types[key] = "int64"
        elif kinds == {bool}:
            types[key] = "bool"
        elif kinds == {str}:
            types[key] = "string"
        else:
            types[key] = "json"  # lists, schedules, mixed: the value as JSON text
    known = spec.metric_types()
    metrics = spec.recorded_metrics
    metric_types = {m: "int64" if known[m] is int else "float64" for m in metrics}
    return _Schema(list(spec.parameters), metrics, types, metric_types)


# ---------------------------------------------------------------------------------------------
# The dataset directory.


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The `_sweep.json` of a sweep directory (ConfigError when there is none)."""
    path = Path(out) / MANIFEST
    if not Path(out).is_dir():
        raise SweepDirectoryError(f"{out}: no such sweep directory", key="out")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SweepDirectoryError(
            f"{out}: not a sweep directory (it has no {MANIFEST})", key="out"
        ) from None
    except (OSError, ValueError) as err:
        raise SweepDirectoryError(f"{path}: unreadable sweep manifest ({err})", key="out") from None
    if manifest.get("format") != FORMAT:
        raise SweepDirectoryError(
            f"{path}: format {manifest.get('format')!r} is not {FORMAT!r}", key="out"
        )
    return manifest


def _parts(out: Path) -> list[Path]:
    return sorted(p for p in out.iterdir() if _PART.match(p.name))


def _part_number(path: Path) -> int:
    match = _PART.match(path.name)
    return int(match.group(1)) if match else -1


def _read_part(part: Path, columns: list[str] | None = None) -> pa.Table:
    """A part's table; SweepPartError for a truncated, corrupt or foreign file."""
    import pyarrow.parquet as pq

    try:
        return pq.read_table(part, columns=columns)
    except Exception as err:  # pyarrow raises ArrowInvalid, OSError, KeyError, ...
        first = (str(err).splitlines() or [type(err).__name__])[0]
        raise SweepPartError(part, first) from None


class SweepPartError(Exception):
    def __init__(self, part: Path, reason: str) -> None:
        super().__init__(f"{part.name}: {reason}")
        self.part = part
        self.reason = reason


def _done_ids(out: Path, bad: list[SweepPartError] | None = None) -> set[str]:
    """The run ids the readable parts hold; unreadable parts go to `bad` (or raise)."""
    done: set[str] = set()
    for part in _parts(out):
        try:
            ids = _read_part(part, ["run_id"]).column("run_id").to_pylist()
        except SweepPartError as err:
            if bad is None:
                raise SweepDirectoryError(
                    f"{part}: not a readable sweep part ({err.reason}); --resume sets it aside "
                    "and runs its points again",
                    key="out",
                ) from None
            bad.append(err)
            continue
        done.update(i for i in ids if isinstance(i, str))  # run_id is a non-null string
    return done


def set_aside(err: SweepPartError) -> Path:
    """Rename an unreadable part to a hidden name that readers skip (kept for inspection)."""
    target = err.part.with_name(f".unreadable-{err.part.name}")
    os.replace(err.part, target)
    return target


def check_directory(
    out: Path,
    manifest: Mapping[str, Any],
    *,
    resume: bool,
    bad: list[SweepPartError] | None = None,
) -> set[str]:
    """Check, without writing, that `out` can take the sweep `manifest` describes; returns the
    run ids its parts already hold. With `resume`, unreadable parts are collected in `bad`
    (their points count as not done); without it they are refused."""
    if out.exists() and not out.is_dir():
        raise SweepDirectoryError(f"--out {out}: is a file, not a directory", key="out")
    if out.is_dir() and (out / MANIFEST).exists():
        existing = read_manifest(out)
        if existing.get("sweep_hash") != manifest["sweep_hash"]:
            raise SweepDirectoryError(
                f"--out {out}: holds another sweep's data (spec hash "
                f"{str(existing.get('sweep_hash'))[:12]}, this spec {manifest['sweep_hash'][:12]}; "
                "the spec, duration, metrics or base parameters differ): choose another --out",
                key="out",
            )
        done = _done_ids(out, bad if resume else None)
        if done and not resume:
            raise SweepDirectoryError(
                f"--out {out}: already holds {len(done)} of this sweep's runs: add --resume "
                "to run the rest, or choose another --out",
                key="out",
            )
        return done
    if out.is_dir():
        visible = [p.name for p in out.iterdir() if not p.name.startswith(".")]
        if visible:
            raise SweepDirectoryError(
                f"--out {out}: is not empty and holds no sweep (no {MANIFEST}; it has "
                f"{visible[0]!r}): choose a new or empty directory",
                key="out",
            )
    return set()


def _prepare_directory(
    out: Path, manifest: Mapping[str, Any], *, resume: bool, bad: list[SweepPartError]
) -> set[str]:
    """`check_directory`, then create the manifest if new and set unreadable parts aside."""
    done = check_directory(out, manifest, resume=resume, bad=bad)
    for err in bad:
        set_aside(err)
    if not (out / MANIFEST).exists():
        with atomic_path(out / MANIFEST) as tmp:
            tmp.write_text(json.dumps(jsonable(manifest), indent=2) + "\n", encoding="utf-8")
    return done


def _write_part(out: Path, index: int, table: pa.Table) -> Path:
    import pyarrow.parquet as pq

    path = out / f"part-{index:06d}.parquet"
    while path.exists():  # never replace a part an earlier run wrote
        index += 1
        path = out / f"part-{index:06d}.parquet"
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


# ---------------------------------------------------------------------------------------------
# The sweep.


@dataclass
class SweepPlan:
    """A validated sweep: the spec, its base parameters and what identifies its rows."""

    spec: DesignSpec
    base: Params
    sweep_hash: str
    base_flat: dict[str, Any]

    @classmethod
    def make(cls, spec: DesignSpec, base: Params) -> SweepPlan:
        """Apply the spec's [fixed] over `base` and check every value, the duration and rate
        and the memory the points need, before any work."""
        check_sweep_spec(spec)
        check_run_arguments(spec)
        check_sweep_memory(spec)
        base = apply_fixed(spec, base)
        check_values(spec, base)
        return cls(spec, base, spec.sweep_hash(base), flat_params(base))

    def points(self) -> Iterator[tuple[int, str, dict[str, Any]]]:
        """(point index, run id, overrides) in the spec's order."""
        d, r = self.spec.duration_s, self.spec.rate_hz
        for i, point in enumerate(iter_points(self.spec)):
            yield i, run_id(self.base_flat, point, d, r), point

    def manifest(self) -> dict[str, Any]:
        spec = self.spec
        return {
            "format": FORMAT,
            "sweep_hash": self.sweep_hash,
            "ciliahop_version": _core.__version__,
            "spec_file": Path(spec.file).name if spec.file else None,
            "duration_s": spec.duration_s,
            "rate_hz": spec.rate_hz,
            "parameters": list(spec.parameters),
            "metrics": spec.recorded_metrics,
            "points": spec.sweep_size(),
            "spec": spec.hash_payload(self.base),
            "spec_text": spec.text,
            "base_params_toml": self.base.to_toml(),
        }


def check_run_arguments(spec: DesignSpec) -> None:
    """A duration and rate every run can take (the checks of `simulate`), at the spec's line."""
    from ..api import _check_run_arguments

    if spec.steady:
        return  # a gait's search has no duration to check
    try:
        _check_run_arguments(spec.duration_s, spec.rate_hz)
    except ConfigError as err:
        field = err.key if err.key in ("duration_s", "rate_hz") else "duration_s"
        if "samples" in err.message and spec.run_duration_s * 1000.0 > 2**31:
            field = "duration_s"  # too long at any usual rate
        raise spec.error(err.message, field, key=field, value=err.value) from None


def check_sweep_memory(spec: DesignSpec) -> None:
    """Refuse a sweep whose points would not fit in memory (ids kept per point, and the
    (n, d) sample matrix of a sampled method) before enumerating them."""
    from ..limits import BYTES_PER_SWEEP_POINT, check_memory

    points = spec.sweep_size()
    estimate = float(points) * BYTES_PER_SWEEP_POINT
    if spec.bounded_keys and spec.sampling.method != "grid":
        estimate += float(spec.sampling.n or 0) * len(spec.bounded_keys) * 8.0 * 4
    # named by the key that multiplies the points: the samples, or else the grid values
    if spec.bounded_keys and spec.sampling.n is not None:
        key, named = "sampling.n", f"`sampling.n` = {format_value(spec.sampling.n)}"
    else:
        key, named = "parameters", "the grid values and points of [parameters]"
    try:
        check_memory(
            estimate,
            f"{named}: {points:.3g} sweep points",
            key=key,
            hint="fewer samples or grid values, or split the sweep",
        )
    except ConfigError as err:
        where = "sampling" if spec.bounded_keys else "parameters"
        raise spec.error(err.message, where, key=err.key) from None


def apply_fixed(spec: DesignSpec, base: Params) -> Params:
    """`base` with the spec's [fixed] applied; a refused value names the spec's line."""
    try:
        return base.with_overrides(spec.fixed) if spec.fixed else base
    except ConfigError as err:
        key = (err.key or "").split("[")[0]
        raise spec.error(
            f"[fixed] {err.message}", "fixed", key, key=err.key, value=err.value
        ) from None


def run_sweep(
    spec: DesignSpec,
    base: Params,
    out: str | os.PathLike[str],
    *,
    backend: Backend | None = None,
    resume: bool = False,
    batch_size: int = DEFAULT_BATCH_SIZE,
    progress: Callable[[int, int], object] | None = None,
    on_part: Callable[[Path, int], object] | None = None,
    run_wall_s: float | None = None,
    max_wall_s: float | None = None,
) -> SweepReport:
    """Run every point of `spec` over `base` not yet in `out`, writing a part per batch.

    Args:
        spec: a validated spec (`load_spec`).
        base: the robot the points vary (the spec's [fixed] is applied on top).
        out: the dataset directory: new, empty, or (with `resume`) holding this sweep.
        backend: where batches run; in-process when None.
        resume: continue a sweep in `out`, skipping the run ids its parts hold.
        batch_size: runs per batch (per task on Dask); smaller when there are few runs.
        progress: called with (runs completed, runs to do) at the start and after each part.
        on_part: called with (part path, runs in it) after each part is written.
        run_wall_s: wall-time budget of each run (s): a run over it is a "failed" row
            (WallTimeBudget). The step budget is the config key `solver.max_steps`.
        max_wall_s: wall-time budget of the whole sweep (s): no batch starts after it, the
            batches in flight are stopped and not written, and `report.budget_reached` is set
            (--resume continues).

    Returns:
        A `SweepReport`. Raises ConfigError before any run for a bad spec or directory, and
        SweepLockedError while another sweep writes to `out`.
    """
    if batch_size < 1:
        raise ConfigError(f"`batch_size` = {batch_size}: must be ≥ 1", key="batch_size")
    started = time.perf_counter()
    plan = SweepPlan.make(spec, base)
    out = Path(out)
    check_directory(out, plan.manifest(), resume=True, bad=[])  # before creating anything
    out.mkdir(parents=True, exist_ok=True)
    lock = SweepLock(out)
    lock.acquire()
    try:
        return _run_locked(
            plan,
            out,
            backend,
            resume,
            batch_size,
            progress,
            on_part,
            run_wall_s,
            max_wall_s,
            started,
        )
    finally:
        lock.release()


def _run_locked(
    plan: SweepPlan,
    out: Path,
    backend: Backend | None,
    resume: bool,
    batch_size: int,
    progress: Callable[[int, int], object] | None,
    on_part: Callable[[Path, int], object] | None,
    run_wall_s: float | None,
    max_wall_s: float | None,
    started: float,
) -> SweepReport:
    spec = plan.spec
    bad: list[SweepPartError] = []
    done = _prepare_directory(out, plan.manifest(), resume=resume, bad=bad)

    seen: set[str] = set()
    todo: set[int] = set()
    duplicates = 0
    for index, rid, _ in plan.points():
        if rid in seen:
            duplicates += 1
            continue
        seen.add(rid)
        if rid not in done:
            todo.add(index)
    report = SweepReport(out, len(seen), len(seen) - len(todo), duplicates=duplicates)
    report.unreadable = [f"{e.part.name} ({e.reason})" for e in bad]
    if progress is not None:
        progress(0, len(todo))
    if not todo:
        report.wall_s = time.perf_counter() - started
        return report

    own_backend = backend is None
    backend = backend or InProcessBackend()
    report.backend = backend.describe()
    schema = _schema(spec)
    arrow_schema = schema.arrow().with_metadata({"ciliahop.sweep_hash": plan.sweep_hash})
    size = split_batches(len(todo), batch_size, backend.parallel_batches)
    base_dict = plan.base.to_dict()
    metrics = schema.metrics
    batches: dict[str, list[tuple[int, str, dict[str, Any]]]] = {}

    def tasks() -> Iterator[tuple[str, tuple[Any, ...]]]:
        batch: list[tuple[int, str, dict[str, Any]]] = []
        for index, rid, point in plan.points():
            if index not in todo:  # done, or a duplicate of an earlier point
                continue
            batch.append((index, rid, point))
            if len(batch) == size:
                yield _task(batch)
                batch = []
        if batch:
            yield _task(batch)

    def _task(batch: list[tuple[int, str, dict[str, Any]]]) -> tuple[str, tuple[Any, ...]]:
        tag = f"sweep-{digest([rid for _, rid, _ in batch], 20)}"
        batches[tag] = batch
        overrides = [point for _, _, point in batch]
        return tag, (base_dict, overrides, spec.duration_s, spec.rate_hz, metrics, run_wall_s)

    import pyarrow as pa

    part_index = 1 + max((_part_number(p) for p in _parts(out)), default=-1)
    try:
        for tag, outcomes in backend.imap_unordered(spec.batch_function, tasks()):
            batch = batches.pop(tag)
            columns: dict[str, list[Any]] = {name: [] for name in arrow_schema.names}
            for (index, rid, point), (status, error, values) in zip(batch, outcomes, strict=True):
                columns["run_id"].append(rid)
                columns["point"].append(index)
                for key in schema.params:
                    columns[key].append(schema.cell(key, point[key]))
                for name, value in zip(metrics, values, strict=True):
                    columns[name].append(value)
                columns["status"].append(status)
                columns["error"].append(error)
                report.ok += status == "ok"
                report.failed += status == "failed"
                report.invalid += status == "invalid"
            table = pa.table(columns, schema=arrow_schema)
            path = _write_part(out, part_index, table)
            part_index = _part_number(path) + 1
            report.parts += 1
            report.ran += len(batch)
            if progress is not None:
                progress(report.ran, len(todo))
            if on_part is not None:
                on_part(path, len(batch))
            over = max_wall_s is not None and time.perf_counter() - started > max_wall_s
            if over and report.ran < len(todo):
                report.budget_reached = True
                _core.cancel()  # the batches in flight: stopped, not written
                break
    except KeyboardInterrupt:
        _core.cancel()  # stop the batches in flight at once; they are not written
        raise
    finally:
        report.wall_s = time.perf_counter() - started
        if own_backend:
            backend.close()
    return report


def load_sweep(out: str | os.PathLike[str], *, unreadable: list[str] | None = None) -> pd.DataFrame:
    """The rows of a sweep directory as a DataFrame, sorted by point (then run id), each run
    id once. A part that cannot be read (truncated, corrupt) is skipped and named in
    `unreadable` when given, else in a `SweepDataWarning`; ``frame.attrs["unreadable_parts"]``
    lists them too (`run_sweep(..., resume=True)` runs their points again)."""
    import warnings

    import pandas as pd
    import pyarrow as pa

    out = Path(out)
    read_manifest(out)
    tables, skipped = [], []
    for part in _parts(out):
        try:
            tables.append(_read_part(part))
        except SweepPartError as err:
            skipped.append(f"{part.name} ({err.reason})")
    if skipped:
        if unreadable is not None:
            unreadable.extend(skipped)
        else:
            warnings.warn(
                f"{out}: skipped {len(skipped)} unreadable part(s): {'; '.join(skipped)}",
                SweepDataWarning,
                stacklevel=2,
            )
    if not tables:
        frame = pd.DataFrame()
    else:
        frame = pa.concat_tables(tables, promote_options="default").to_pandas()
        frame = frame.drop_duplicates("run_id", keep="first")
        frame = frame.sort_values(["point", "run_id"], kind="stable").reset_index(drop=True)
    frame.attrs["unreadable_parts"] = skipped
    return frame


class SweepDataWarning(UserWarning):
    """A sweep directory holds parts that could not be read."""


def sweep_columns(out: str | os.PathLike[str]) -> tuple[list[str], list[str]]:
    """(parameter columns, metric columns) of a sweep directory."""
    manifest = read_manifest(out)
    return list(manifest.get("parameters", [])), list(manifest.get("metrics", []))


def describe_counts(report: SweepReport) -> str:
    parts = [f"{report.ok} ok"]
    if report.failed:
        parts.append(f"{report.failed} failed")
    if report.invalid:
        parts.append(f"{report.invalid} invalid")
    return ", ".join(parts)

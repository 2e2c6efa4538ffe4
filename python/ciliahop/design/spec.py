"""The design spec: a TOML file naming the parameters to vary, how to sample them, what a point
is (its steady gait, or a run of `duration_s`) and the metrics to record, with optional
[optimize] and [sensitivity] sections.

    metrics = ["steady_speed_m_s", "energy_per_metre_j_m"]     # steady gaits (the default)
    [fixed]
    "motor.duty" = 1.0
    [parameters]
    "cilia.angle_deg" = { values = [50, 60, 70] }          # a grid axis
    "motor.supply_voltage_v" = { low = 2.0, high = 4.0 }   # sampled
    [sampling]
    method = "sobol"
    n = 64
    seed = 1

`load_spec` validates the whole file before any work; every refusal is a `ConfigError` naming
the file, the line, the key, the value and what would be valid. docs/design.md is the reference.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .. import _toml
from .._io import read_text_file
from ..config import KEYS, Params, format_value, key_info, unknown_key_message
from ..errors import ConfigError

__all__ = [
    "Axis",
    "Constraint",
    "DesignSpec",
    "Objective",
    "OptimizeSection",
    "SamplingSection",
    "SensitivitySection",
    "canonical_value",
    "load_spec",
    "metrics_text",
    "parse_spec",
    "summary_metrics",
]

SAMPLING_METHODS = ("grid", "random", "lhs", "sobol")

# the config keys eq. 7 couples: μ0·|tanφ| < 1 (docs/model.md)
ANGLE_KEY = "cilia.angle_deg"
MU0_KEY = "cilia.friction_mu0"


@functools.cache
def summary_metrics() -> dict[str, type]:
    """The names of the run summary (the metrics a spec may record) and their types, as the
    core declares them (`_core.schema()`)."""
    from .. import _core

    return {name: int if kind == "int" else float for name, kind in _core.schema()["summary"]}


def canonical_value(key: str, value: Any) -> Any:
    """A parameter value in the one form used for run ids and columns: numbers as float, except
    for integer keys (`cilia.count`, `solver.max_steps`); lists element by element."""
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [canonical_value(key, v) for v in value]
    if type(value).__module__ == "numpy" and hasattr(value, "item"):
        value = value.item()
    if isinstance(value, (int, float)):
        default = key_info(key).default
        if isinstance(default, int) and not isinstance(default, bool):
            return round(value)
        return float(value)
    return value


LIST_METRICS = "ciliahop sweep --list-metrics"


def metrics_text(names: Sequence[str], given: str | None = None, *, shown: int = 4) -> str:
    """Valid metric names for a message, cut to one short line: the closest to `given` (or
    the first few) and the count, "valid: a, b, c, d, ... (23 in all, `ciliahop sweep
    --list-metrics`)"."""
    close = difflib.get_close_matches(given, names, n=shown, cutoff=0.5) if given else []
    first = close + [n for n in names if n not in close][: max(0, shown - len(close))]
    if len(names) <= shown:
        return "valid: " + ", ".join(names)
    return f"valid: {', '.join(first)}, ... ({len(names)} in all, `{LIST_METRICS}`)"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"`{name}` = {format_value(value)}: must be a finite number")
    return value


class Axis(_Strict):
    """One varied parameter: a list of `values` (a grid axis, crossed with everything else) or
    bounds `low` < `high` (sampled by [sampling], or mapped by the optimiser and SALib)."""

    values: list[Any] | None = None
    """The values of a grid axis: numbers, or any value the key takes (lists, schedules)."""
    low: float | None = None
    """Lower bound (the key's unit)."""
    high: float | None = None
    """Upper bound (the key's unit)."""
    scale: Literal["linear", "log"] = "linear"
    """How the unit interval maps onto [low, high]: "log" samples the logarithm uniformly."""
    integer: bool = False
    """Round to whole numbers (`cilia.count` always is)."""
    points: int | None = Field(None, ge=2)
    """Grid points of a bounded axis under `method = "grid"` (default: `sampling.n`)."""

    @model_validator(mode="after")
    def _shape(self) -> Axis:
        bounded = self.low is not None or self.high is not None
        if self.values is not None and bounded:
            raise ValueError("give either `values` or `low` and `high`, not both")
        if self.values is None and not bounded:
            raise ValueError("give `values = [...]` (a grid axis) or `low` and `high` (sampled)")
        if self.values is not None:
            if not self.values:
                raise ValueError("`values` is empty: give at least one value")
            for name in ("scale", "integer", "points"):
                if name in self.model_fields_set:
                    raise ValueError(f"`{name}` applies to `low`/`high` bounds, not to `values`")
            return self
        if self.low is None or self.high is None:
            missing = "low" if self.low is None else "high"
            raise ValueError(f"`{missing}` is missing: a sampled parameter needs both bounds")
        _finite("low", self.low)
        _finite("high", self.high)
        if not self.low < self.high:
            raise ValueError(
                f"`low` = {format_value(self.low)} is not below `high` = "
                f"{format_value(self.high)}: the bounds are the wrong way round"
                if self.low > self.high
                else f"`low` = `high` = {format_value(self.low)}: put a constant in [fixed]"
            )
        if self.scale == "log" and not self.low > 0.0:
            raise ValueError(f'`scale = "log"` needs `low` > 0, not {format_value(self.low)}')
        return self

    @property
    def bounded(self) -> bool:
        return self.values is None


class SamplingSection(_Strict):
    """How the bounded parameters are sampled (grid axes are crossed with every sample)."""

    method: str = "sobol"
    """"grid", "random" (uniform), "lhs" (Latin hypercube) or "sobol" (scrambled)."""
    n: int | None = Field(None, ge=1)
    """Number of samples; with "grid", points per bounded axis."""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    """Seed of the random, LHS and Sobol generators: the same seed gives the same points."""

    @field_validator("method")
    @classmethod
    def _method(cls, value: str) -> str:
        if value not in SAMPLING_METHODS:
            valid = ", ".join(f'"{m}"' for m in SAMPLING_METHODS)
            raise ValueError(f'unknown sampling method "{value}"; valid: {valid}')
        return value


class Objective(_Strict):
    """A metric to maximise or minimise."""

    metric: str
    goal: Literal["max", "min"]


class Constraint(_Strict):
    """A metric kept at or below `max` and/or at or above `min`."""

    metric: str
    max: float | None = None
    min: float | None = None

    @model_validator(mode="after")
    def _bound(self) -> Constraint:
        if self.max is None and self.min is None:
            raise ValueError("a constraint needs `max` or `min` (or both)")
        if self.max is not None and self.min is not None and not self.min <= self.max:
            raise ValueError(
                f"`min` = {format_value(self.min)} is above `max` = {format_value(self.max)}"
            )
        return self


class OptimizeSection(_Strict):
    """CMA-ES for one objective, NSGA-II for several."""

    objectives: list[Objective] = Field(min_length=1)
    constraints: list[Constraint] = []
    algorithm: Literal["auto", "cmaes", "nsga2", "random"] = "auto"
    """"auto" chooses CMA-ES for one objective and NSGA-II for more; "random" is uniform
    random search (a baseline)."""
    evaluations: int = Field(200, ge=2, le=10**7)
    """Budget of simulations, rounded down to whole generations."""
    population: int = Field(16, ge=2, le=10**5)
    """Simulations per generation (CMA-ES's λ, NSGA-II's population)."""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    sigma0: float = Field(0.25, gt=0.0, le=1.0)
    """CMA-ES initial step, as a fraction of each parameter's range."""

    @model_validator(mode="after")
    def _algorithm(self) -> OptimizeSection:
        if self.algorithm == "cmaes" and len(self.objectives) != 1:
            raise ValueError(
                f'`algorithm = "cmaes"` optimises one objective, not {len(self.objectives)}: '
                'use "nsga2" (or "auto")'
            )
        if self.evaluations < self.population:
            raise ValueError(
                f"`evaluations` = {self.evaluations} is below `population` = "
                f"{self.population}: the budget must cover one generation"
            )
        return self

    @property
    def method(self) -> str:
        if self.algorithm != "auto":
            return self.algorithm
        return "cmaes" if len(self.objectives) == 1 else "nsga2"


class SensitivitySection(_Strict):
    """Sobol indices by Saltelli's scheme (SALib): n × (d + 2) runs for d parameters."""

    n: int = Field(256, ge=2, le=2**20)
    """Base sample size N, a power of 2 (at most 2^20)."""
    seed: int = Field(0, ge=0, le=2**63 - 1)
    confidence: float = Field(0.95, gt=0.0, lt=1.0)
    """Level of the bootstrap confidence intervals."""
    resamples: int = Field(200, ge=10)
    """Bootstrap resamples of the confidence intervals."""
    metrics: list[str] | None = None
    """The metrics to analyse (default: the top-level `metrics`)."""

    @field_validator("n")
    @classmethod
    def _power_of_two(cls, value: int) -> int:
        if value & (value - 1):
            lower = 1 << (value.bit_length() - 1)
            raise ValueError(
                f"`n` = {value}: must be a power of 2 for Sobol' sequences "
                f"(e.g. {lower} or {lower * 2})"
            )
        return value


class DesignSpec(_Strict):
    """A validated spec. `file` and `text` locate errors found after parsing."""

    mode: Literal["steady", "transient"] | None = None
    """What a point is: "steady", its steady gait (`ciliahop gait`: period, speed, stability,
    energy per metre), the default when `duration_s` is not given; "transient", a run of
    `duration_s` from rest (terrain studies), the meaning of a spec that gives `duration_s`."""
    duration_s: float | None = Field(None, gt=0.0)
    """Simulated time of every run (s), under mode = "transient"."""
    rate_hz: float = Field(1000.0, gt=0.0)
    """Sampling rate the summary is computed at (Hz), as in `simulate`."""
    metrics: list[str] | None = None
    """Summary names to record (default: all of them)."""
    fixed: dict[str, Any] = {}
    """Config keys held at one value, applied over --preset/--config/--set."""
    parameters: dict[str, Axis] = {}
    sampling: SamplingSection = SamplingSection()
    optimize: OptimizeSection | None = None
    sensitivity: SensitivitySection | None = None

    file: str | None = Field(None, exclude=True)
    text: str | None = Field(None, exclude=True, repr=False)

    @field_validator("duration_s", "rate_hz")
    @classmethod
    def _finite_number(cls, value: float | None, info: Any) -> float | None:
        return None if value is None else _finite(info.field_name, value)

    @model_validator(mode="after")
    def _mode_and_duration(self) -> DesignSpec:
        if self.mode == "transient" and self.duration_s is None:
            raise ValueError('mode = "transient" needs `duration_s` (s), the length of each run')
        if self.mode == "steady" and self.duration_s is not None:
            raise ValueError(
                f'`duration_s` = {self.duration_s:g} has no meaning under mode = "steady" (each '
                "point is its steady gait, its period found): remove it, or set mode = "
                '"transient" to rank runs of that length'
            )
        return self

    @property
    def steady(self) -> bool:
        """Each point is a steady gait (mode "steady", or neither mode nor duration given)."""
        return self.mode == "steady" or (self.mode is None and self.duration_s is None)

    @property
    def run_duration_s(self) -> float:
        """The transient runs' duration (s); NaN for steady gaits."""
        return math.nan if self.duration_s is None else self.duration_s

    def describe_points(self) -> str:
        return "steady gaits" if self.steady else f"{self.duration_s:g} s runs"

    @property
    def batch_function(self) -> Any:
        """What evaluates a batch of points on a back end: `run_batch` or `gait_batch`."""
        from .backends import gait_batch, run_batch

        return gait_batch if self.steady else run_batch

    def metric_types(self) -> dict[str, type]:
        """The metrics this spec's points have, with their types."""
        if self.steady:
            from ..gait import GAIT_METRICS

            return dict(GAIT_METRICS)
        return summary_metrics()

    # ---- derived views --------------------------------------------------------------------

    @property
    def recorded_metrics(self) -> list[str]:
        return list(self.metrics) if self.metrics is not None else list(self.metric_types())

    @property
    def grid_keys(self) -> list[str]:
        return [k for k, a in self.parameters.items() if not a.bounded]

    @property
    def bounded_keys(self) -> list[str]:
        return [k for k, a in self.parameters.items() if a.bounded]

    def sweep_size(self) -> int:
        """Points before removing duplicates: samples × the product of the grid axes."""
        size = 1
        for axis in self.parameters.values():
            if axis.values is not None:
                size *= len(axis.values)
        if self.bounded_keys:
            n = self.sampling.n or 0
            if self.sampling.method == "grid":
                for key in self.bounded_keys:
                    size *= self.parameters[key].points or n
            else:
                size *= n
        return size

    def error(
        self, message: str, *path: str, key: str | None = None, value: Any = None
    ) -> ConfigError:
        """A ConfigError at the line of `path` (TOML keys from the top) in the spec file."""
        line = find_line(self.text, path) if self.text is not None else None
        return ConfigError(
            message, key=key or ".".join(path), value=value, file=self.file, line=line
        )

    def hash_payload(self, base: Params) -> dict[str, Any]:
        """What determines a sweep's rows: the base robot, duration, rate, metrics, parameters
        and sampling (comments and key order do not)."""
        return {
            "format": 1,
            "base": base.to_dict(),
            "duration_s": self.duration_s,
            **({"mode": "steady"} if self.steady else {}),
            "rate_hz": self.rate_hz,
            "metrics": self.recorded_metrics,
            "parameters": {
                k: a.model_dump(exclude_defaults=True) for k, a in sorted(self.parameters.items())
            },
            "sampling": self.sampling.model_dump() if self.bounded_keys else None,
        }

    def sweep_hash(self, base: Params) -> str:
        return digest(self.hash_payload(base))


def digest(payload: Any, length: int = 64) -> str:
    """SHA-256 of the canonical JSON of `payload` (sorted keys, shortest float repr)."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


# ---------------------------------------------------------------------------------------------
# Parsing.


def load_spec(path: str | Path) -> DesignSpec:
    """Read and validate a spec file (TOML). Raises ConfigError naming the file and line."""
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(
            f"`path` must be a file name, not {type(path).__name__}", key="path", value=path
        )
    path = Path(path)
    text = read_text_file(path, "spec file")
    return parse_spec(text, file=str(path))


def parse_spec(text: str, *, file: str | None = None) -> DesignSpec:
    """Validate spec `text` (TOML); `file` names it in error messages."""
    try:
        data = _toml.loads(text)
    except tomllib.TOMLDecodeError as err:
        what, line, _ = _toml.position(err)
        raise ConfigError(f"invalid TOML: {what}", file=file, line=line) from None
    try:
        spec = DesignSpec.model_validate({**data, "file": None, "text": None})
    except ValidationError as exc:
        raise _translate(exc, data, text, file) from None
    spec = spec.model_copy(update={"file": file, "text": text})
    _check_names(spec)
    return spec


_SECTION_HELP = {
    (): "mode, duration_s, rate_hz, metrics, [fixed], [parameters], [sampling], [optimize], "
    "[sensitivity]",
    ("sampling",): "method, n, seed",
    ("optimize",): "objectives, constraints, algorithm, evaluations, population, seed, sigma0",
    ("sensitivity",): "n, seed, confidence, resamples, metrics",
}


def _translate(
    exc: ValidationError, data: Mapping[str, Any], text: str, file: str | None
) -> ConfigError:
    """The first pydantic error as one sentence at the line of the key."""
    error = exc.errors()[0]
    loc = tuple(str(p) for p in error["loc"])
    if loc and loc[0] in ("file", "text"):
        loc = loc[1:]
    where = _shown(loc)
    value = error.get("input")
    kind = error["type"]
    if kind == "extra_forbidden":
        parent = loc[:-1]
        if len(parent) == 2 and parent[0] == "parameters":
            valid = "values, low, high, scale, integer, points"
        elif parent[:1] == ("optimize",) and len(parent) == 3:
            valid = "metric, goal" if parent[1] == "objectives" else "metric, max, min"
        else:
            valid = _SECTION_HELP.get(parent, "")
        message = f"unknown key `{where}`" + (f" (valid: {valid})" if valid else "")
    elif kind == "missing":
        message = f"`{where}` is missing"
    elif kind == "value_error":
        cause = str(error.get("ctx", {}).get("error", error["msg"]))
        message = f"`{where}`: {cause}" if where else cause
    elif kind == "literal_error":
        expected = error.get("ctx", {}).get("expected", "")
        message = f"`{where}` = {format_value(value)}: must be {expected}"
    else:
        message = f"`{where}` = {format_value(value)}: {error['msg'].lower()}"
    line = find_line(text, loc)
    return ConfigError(message, key=where or None, value=value, file=file, line=line)


def _shown(loc: Sequence[str]) -> str:
    """A location as the user wrote it: parameters."cilia.angle_deg".low, optimize.objectives[0]."""
    parts: list[str] = []
    for part in loc:
        if part.isdigit() and parts:
            parts[-1] += f"[{part}]"
        elif "." in part:
            parts.append(f'"{part}"')
        else:
            parts.append(part)
    return ".".join(parts)


def _check_names(spec: DesignSpec) -> None:
    """Config keys and metric names, which need the model to check."""
    for section in ("fixed", "parameters"):
        for key in getattr(spec, section):
            if key not in KEYS:
                raise spec.error(f"[{section}] {unknown_key_message(key)}", section, key, key=key)
    for key in spec.parameters:
        if key in spec.fixed:
            raise spec.error(
                f"`{key}` is both in [fixed] and in [parameters]: keep one",
                "parameters",
                key,
                key=key,
            )
    known = spec.metric_types()

    def check_metric(name: str, *path: str) -> None:
        if name not in known:
            raise spec.error(
                f'unknown metric "{name}" ({metrics_text(list(known), name)})',
                *path,
                key=".".join(path),
                value=name,
            )

    for i, name in enumerate(spec.metrics or []):
        check_metric(name, "metrics", str(i))
    if spec.metrics is not None and len(set(spec.metrics)) != len(spec.metrics):
        raise spec.error("`metrics` lists a name twice", "metrics")
    if spec.optimize is not None:
        for i, objective in enumerate(spec.optimize.objectives):
            check_metric(objective.metric, "optimize", "objectives", str(i), "metric")
        for i, constraint in enumerate(spec.optimize.constraints):
            check_metric(constraint.metric, "optimize", "constraints", str(i), "metric")
    if spec.sensitivity is not None:
        for i, name in enumerate(spec.sensitivity.metrics or []):
            check_metric(name, "sensitivity", "metrics", str(i))
    for key, axis in spec.parameters.items():
        if axis.bounded and not _numeric_key(key):
            raise spec.error(
                f"`{key}` takes {_kind(key)}, so it cannot be sampled between bounds: "
                "give it `values = [...]`",
                "parameters",
                key,
                key=key,
            )


def _numeric_key(key: str) -> bool:
    default = key_info(key).default
    if key in ("cilia.root_x_m", "motor.duty"):
        return True  # a number stands for every cilium, or for a constant duty
    return isinstance(default, (int, float)) and not isinstance(default, bool)


def _kind(key: str) -> str:
    default = key_info(key).default
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, str):
        return "a name"
    return "a value that is not a number"


# ---------------------------------------------------------------------------------------------
# Locating keys in the TOML text.

_KEY_PART = r'"(?:[^"\\]|\\.)*"|\'[^\']*\'|[A-Za-z0-9_-]+'
_DOTTED = re.compile(rf"\s*((?:{_KEY_PART})(?:\s*\.\s*(?:{_KEY_PART}))*)\s*")
_PART = re.compile(_KEY_PART)


def _split_key(dotted: str) -> tuple[str, ...]:
    parts = []
    for token in _PART.findall(dotted):
        if token[:1] in "\"'":
            token = token[1:-1]
        parts.append(token)
    return tuple(parts)


def find_line(text: str | None, path: Sequence[str]) -> int | None:
    """The 1-based line where the key at `path` (TOML keys from the top; list indices ignored)
    is written: the assignment itself, or the longest enclosing one (an inline table), or the
    [table] header."""
    if text is None:
        return None
    target = tuple(p for p in path if not p.isdigit())
    best: tuple[int, int] | None = None  # (matched length, line)
    current: tuple[str, ...] = ()
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if stripped.startswith("["):
            inner = stripped.lstrip("[").split("]")[0]
            current = _split_key(inner)
            full = current
        else:
            m = _DOTTED.match(line)
            if not m or "=" not in line[m.end() :][:1]:
                continue
            full = current + _split_key(m.group(1))
        matched = 0
        for a, b in zip(full, target, strict=False):
            if a != b:
                break
            matched += 1
        if matched == len(full) and matched and (best is None or matched > best[0]):
            best = (matched, number)
            if matched == len(target):
                break
    return best[1] if best else None

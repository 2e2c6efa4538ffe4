"""The value checks of the config keys and the field constructors the sections are written with.

Each check runs before pydantic's own type check, so that every refusal carries one sentence
saying what is valid; the caller adds the key, the value and the unit."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from .ranges import MAX_ENTRIES

_UNIT = "{unit}"  # where the caller puts the key's unit, e.g. " (kg)"


class _Invalid(ValueError):
    """A refused value: `requirement` says what would be valid. For a list, `index` and
    `value` point at the offending element, and `suffix` (".radius_m") at a key inside it when
    the element is a table."""

    def __init__(
        self, requirement: str, *, index: int | None = None, value: Any = None, suffix: str = ""
    ) -> None:
        super().__init__(requirement)
        self.requirement = requirement
        self.index = index
        self.value = value
        self.suffix = suffix


def _check_entries(key: str, value: Sequence[Any]) -> None:
    """Refuse a list longer than the size bound of its key (`ciliahop.ranges.MAX_ENTRIES`)."""
    most, what, why = MAX_ENTRIES[key]
    if len(value) > most:
        raise _Invalid(f"{len(value):,} {what}, more than the {most:,} it takes ({why})")


def _is_number(value: Any) -> bool:
    # bool is an int subclass, but `true` for a mass is a mistake, not 1 kg
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Real:
    """A float within bounds; non-finite values are refused unless `allow_inf` (+inf only)."""

    def __init__(
        self,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        lt: float | None = None,
        allow_inf: bool = False,
    ) -> None:
        self.gt, self.ge, self.le, self.lt, self.allow_inf = gt, ge, le, lt, allow_inf
        if gt is not None and lt is not None:
            bounds = f" strictly between {gt:g} and {lt:g}"
        elif ge is not None and le is not None:
            bounds = f" in [{ge:g}, {le:g}]"
        elif gt is not None:
            bounds = f" > {gt:g}"
        elif ge is not None:
            bounds = f" ≥ {ge:g}"
        else:
            bounds = ""
        kind, tail = ("a number", ", or inf") if allow_inf else ("a finite number", "")
        self.requirement = f"must be {kind}{bounds}{_UNIT}{tail}"

    def __call__(self, value: Any) -> float:
        if not _is_number(value):
            raise _Invalid(self.requirement)
        try:
            x = float(value)
        except OverflowError:
            raise _Invalid(self.requirement) from None
        finite = math.isfinite(x) or (self.allow_inf and x == math.inf)
        in_bounds = (
            (self.gt is None or x > self.gt)
            and (self.ge is None or x >= self.ge)
            and (self.le is None or x <= self.le)
            and (self.lt is None or x < self.lt)
        )
        if not (finite and in_bounds):
            raise _Invalid(self.requirement)
        return x


class _Integer:
    def __init__(self, *, ge: int) -> None:
        self.ge = ge
        self.requirement = f"must be an integer ≥ {ge}"

    def __call__(self, value: Any) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or value < self.ge:
            raise _Invalid(self.requirement)
        return value


class _Boolean:
    requirement = "must be true or false"

    def __call__(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise _Invalid(self.requirement)
        return value


class _Choice:
    def __init__(self, *choices: str) -> None:
        self.choices = choices
        self.requirement = "must be one of " + ", ".join(f'"{c}"' for c in choices)

    def __call__(self, value: Any) -> str:
        if value not in self.choices or not isinstance(value, str):
            raise _Invalid(self.requirement)
        return value


class _PerCilium:
    """A scalar applied to every cilium, or a list with one value per cilium (its length is
    checked against `cilia.count` once the whole section is known)."""

    def __init__(self, item: _Real) -> None:
        self.item = item
        self.requirement = f"{item.requirement}, or a list of such numbers (one per cilium)"
        self.empty = "must be a number or a non-empty list (one value per cilium)"

    def __call__(self, value: Any) -> float | tuple[float, ...]:
        if isinstance(value, (list, tuple)):
            if not value:
                raise _Invalid(self.empty)
            checked = []
            for i, element in enumerate(value):
                try:
                    checked.append(self.item(element))
                except _Invalid as err:
                    raise _Invalid(err.requirement, index=i, value=element) from None
            return tuple(checked)
        try:
            return self.item(value)
        except _Invalid:
            raise _Invalid(self.requirement) from None


class _StartHeight:
    requirement = 'must be "equilibrium" or a finite number{unit}'

    def __call__(self, value: Any) -> float | str:
        if value == "equilibrium" and isinstance(value, str):
            return value
        if _is_number(value) and math.isfinite(float(value)):
            return float(value)
        raise _Invalid(self.requirement)


class _Duty:
    """A constant duty in [0, 1] or a schedule of [t_s, duty] points."""

    requirement = (
        "must be a number in [0, 1] or a schedule [[t_s, duty], ...] "
        "with times ≥ 0 s strictly increasing and duties in [0, 1]"
    )

    def __call__(self, value: Any) -> float | tuple[tuple[float, float], ...]:
        if _is_number(value):
            d = float(value)
            if not (math.isfinite(d) and 0.0 <= d <= 1.0):
                raise _Invalid("must be in [0, 1] (or a schedule [[t_s, duty], ...])")
            return d
        if not isinstance(value, (list, tuple)) or not value:
            raise _Invalid(self.requirement)
        _check_entries("motor.duty", value)
        points: list[tuple[float, float]] = []
        for i, point in enumerate(value):
            if (
                not isinstance(point, (list, tuple))
                or len(point) != 2
                or not all(_is_number(p) for p in point)
            ):
                raise _Invalid(
                    "each schedule point must be a pair [t_s, duty]", index=i, value=point
                )
            t, d = float(point[0]), float(point[1])
            if not (math.isfinite(t) and t >= 0.0):
                raise _Invalid("a schedule time must be finite and ≥ 0 s", index=i, value=point)
            if points and not t > points[-1][0]:
                raise _Invalid(
                    f"schedule times must increase strictly (the previous point is at "
                    f"{points[-1][0]:g} s)",
                    index=i,
                    value=point,
                )
            if not (math.isfinite(d) and 0.0 <= d <= 1.0):
                raise _Invalid("a scheduled duty must be in [0, 1]", index=i, value=point)
            points.append((t, d))
        return tuple(points)


class _OptionalChoice(_Choice):
    """One of `choices`, or unset (None)."""

    def __init__(self, *choices: str) -> None:
        super().__init__(*choices)
        self.requirement += " (or left unset)"

    def __call__(self, value: Any) -> str | None:  # type: ignore[override]
        return None if value is None else super().__call__(value)


class _Text:
    requirement = "must be a string (a file name)"

    def __call__(self, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise _Invalid("must be a non-empty string (a file name)")
        return value


class _Points:
    """A list of [x, z] pairs of finite numbers (m): with `increasing`, x strictly increasing
    (a ground profile: no overhangs); otherwise at least `min_count` points (an outline)."""

    def __init__(self, *, increasing: bool, key: str, min_count: int = 0) -> None:
        self.increasing, self.min_count, self.key = increasing, min_count, key
        self.requirement = "must be a list of [x, z] pairs of finite numbers (m)"

    def __call__(self, value: Any) -> tuple[tuple[float, float], ...] | None:
        if value is None or (isinstance(value, (list, tuple)) and not value):
            return None  # unset (an empty list too: the core's default)
        if not isinstance(value, (list, tuple)):
            raise _Invalid(self.requirement)
        if len(value) < self.min_count:
            raise _Invalid(f"{self.requirement}, at least {self.min_count} of them")
        _check_entries(self.key, value)
        points: list[tuple[float, float]] = []
        for i, point in enumerate(value):
            if (
                not isinstance(point, (list, tuple))
                or len(point) != 2
                or not all(_is_number(p) and math.isfinite(float(p)) for p in point)
            ):
                raise _Invalid(
                    "each point must be a pair [x, z] of finite numbers (m)", index=i, value=point
                )
            x, z = float(point[0]), float(point[1])
            if self.increasing and points and not x > points[-1][0]:
                before = points[-1][0]
                what = "a duplicate x" if x == before else "an overhang (x goes back)"
                raise _Invalid(
                    f"x = {x:g} m after x = {before:g} m is {what}: x must increase strictly "
                    "(the ground is a height field)",
                    index=i,
                    value=point,
                )
            points.append((x, z))
        return tuple(points)


class _Tables:
    """A list of tables of one kind (`[[terrain.rocks]]`, or `rocks = [{x_m = ...}, ...]`),
    each checked by `model`; a refusal names the entry and the key inside it."""

    def __init__(self, model: type[BaseModel], key: str) -> None:
        self.model, self.key = model, key
        self.names = ", ".join(model.model_fields)
        self.requirement = f"must be a list of tables with keys {self.names}"

    def __call__(self, value: Any) -> tuple[BaseModel, ...]:
        if not isinstance(value, (list, tuple)):
            raise _Invalid(self.requirement)
        _check_entries(self.key, value)
        tables = []
        for i, entry in enumerate(value):
            if isinstance(entry, self.model):
                tables.append(entry)
                continue
            fields = list(self.model.model_fields)
            if isinstance(entry, (list, tuple)) and len(entry) == len(fields):
                entry = dict(zip(fields, entry, strict=True))  # a row, as the core takes it
            if not isinstance(entry, Mapping):
                raise _Invalid(
                    f"each entry must be a table of {self.names} (or a row of {len(fields)} "
                    "numbers in that order)",
                    index=i,
                    value=entry,
                )
            try:
                tables.append(self.model.model_validate(dict(entry)))
            except ValidationError as exc:
                raise self._refusal(exc, i, entry) from None
        return tuple(tables)

    def _refusal(self, exc: ValidationError, index: int, entry: Any) -> _Invalid:
        error = exc.errors()[0]
        name = str(error["loc"][0]) if error["loc"] else ""
        if error["type"] == "missing":
            return _Invalid(f"needs `{name}` (keys: {self.names})", index=index, value=entry)
        if error["type"] == "extra_forbidden":
            return _Invalid(
                f"`{name}` is not a key of this table (keys: {self.names})",
                index=index,
                value=entry,
            )
        cause = (error.get("ctx") or {}).get("error")
        requirement = cause.requirement if isinstance(cause, _Invalid) else error["msg"]
        unit = _field_unit(self.model.model_fields[name])
        shown = f" ({unit})" if unit and unit != "–" else ""
        return _Invalid(
            requirement.replace(_UNIT, shown),
            index=index,
            value=error.get("input"),
            suffix=f".{name}",
        )


def _check(check: Any) -> BeforeValidator:
    return BeforeValidator(check)


def _field(default: Any, unit: str, symbol: str = "") -> Any:
    return Field(default, json_schema_extra={"unit": unit, "symbol": symbol})


def _required(unit: str) -> Any:
    """A key a table must give (no default)."""
    return Field(json_schema_extra={"unit": unit, "symbol": ""})


def _field_unit(field: Any) -> str:
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    return str(extra.get("unit", ""))


Positive = Annotated[float, _check(_Real(gt=0.0))]


NonNegative = Annotated[float, _check(_Real(ge=0.0))]


Finite = Annotated[float, _check(_Real())]


PerCiliumPositive = Annotated[float | tuple[float, ...], _check(_PerCilium(_Real(gt=0.0)))]


PerCiliumNonNegative = Annotated[float | tuple[float, ...], _check(_PerCilium(_Real(ge=0.0)))]


PerCiliumFinite = Annotated[float | tuple[float, ...], _check(_PerCilium(_Real()))]


DutySchedule = tuple[tuple[float, float], ...]


Points = tuple[tuple[float, float], ...]


class _Section(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True
    )

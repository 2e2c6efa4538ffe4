"""Parameters of the robot and the solver: presets, TOML config files, overrides and validation.

The key names, units and defaults are those of the config table in docs/model.md (Table I of
Nagaoka & Yoshida, IROS 2013, with its errata resolved). Values are resolved in layers, each
replacing the keys it names:

    model defaults < preset (``"table1"`` unless told) < config file or dict < overrides

and the result is validated as a whole before any work is done. Every refusal is a
`ConfigError` naming the key, the value and what would be valid, with the file and line when
the value came from a TOML file.

Example::

    params = load_params(overrides={"cilia.angle_deg": 60, "motor.duty": 0.5})
    params.cilia.angle_deg                 # 60.0
    params.to_core_dict()["cilia"]["root_x_m"]   # [0.035, 0.025, ..., -0.035]
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import textwrap
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, ValidationError

from . import _toml
from .errors import ConfigError
from .limits import MAX_TEXT_FILE_BYTES, not_a_regular_file
from .ranges import MAX_ENTRIES, RANGES, check_ranges, range_text
from .sites import SITES

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS",
    "PRESET_DESCRIPTIONS",
    "BodySection",
    "CiliaSection",
    "ContactSection",
    "EnvironmentSection",
    "MotorSection",
    "Params",
    "SolverSection",
    "load_params",
    "parse_assignment",
    "parse_assignments",
    "preset_path",
    "unknown_key_message",
]

PRESET_DESCRIPTIONS: dict[str, str] = {
    "table1": "Table I with the anchored contact law, from the quasi-static rest",
    "paper": "Table I with the printed law (eqs. 1-7), from Σ F_iz = M g",
    "paper-literal": "the printed law from the printed Z_G0 = 0.0345 m (cilia pressed in)",
}
"""What each preset is (the help of --preset is made from it)."""

PRESETS: tuple[str, ...] = tuple(PRESET_DESCRIPTIONS)
"""Preset names: Table I with the anchored law and its rest start, Table I with the printed
law, and the printed law from the printed start height (``body.z0_m = 0.0345``)."""

DEFAULT_PRESET = "table1"


_SHOWN_ITEMS = 2
_SHOWN_CHARS = 160


def format_value(value: Any, *, full: bool = False) -> str:
    """A value as it would be written in TOML, numbers short (for messages and tables). For a
    message (not `full`) a list of more than eight entries is cut with a count ("[a, b, ...
    and 990 more]") and a long string with an ellipsis, so that it stays one short line."""
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        # str() of an integer beyond 4300 digits raises; a huge one is named by its size
        return str(value) if abs(value) < 10**21 else f"an integer of {value.bit_length()} bits"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if len(text) <= 12 else f"{value:.10g}"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        return text if full or len(text) <= _SHOWN_CHARS else f'{text[: _SHOWN_CHARS - 5]}..."'
    if isinstance(value, (list, tuple)):
        cut = not full and len(value) > 8
        shown = [format_value(v, full=full) for v in (value[:_SHOWN_ITEMS] if cut else value)]
        if cut:
            shown.append(f"... and {len(value) - _SHOWN_ITEMS:,} more")
        return "[" + ", ".join(shown) + "]"
    if isinstance(value, Mapping):
        return (
            "{" + ", ".join(f"{k} = {format_value(v, full=full)}" for k, v in value.items()) + "}"
        )
    if isinstance(value, BaseModel):
        return format_value(_plain(value), full=full)
    return repr(value)


# ---------------------------------------------------------------------------------------------
# Value checks. Each runs before pydantic's own type check, so that every refusal carries one
# sentence saying what is valid; the caller adds the key, the value and the unit.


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


# ---------------------------------------------------------------------------------------------
# The sections of the model page's config table.


class BodySection(_Section):
    """The rigid body and its initial state (paper eqs. 1-3)."""

    mass_kg: Positive = _field(1.4, "kg", "M")
    """Robot mass M (kg). Table I: 1.4 kg."""

    inertia_kg_m2: Positive = _field(0.02, "kg·m²", "J")
    """Moment of inertia J about the centre of mass (kg·m²). Table I: 0.02."""

    x0_m: Finite = _field(0.05, "m", "X_G0")
    """Initial horizontal position X_G0 of the centre of mass (m). Table I: 0.05 m."""

    z0_m: Annotated[float | Literal["equilibrium"], _check(_StartHeight())] = _field(
        "equilibrium", "m", "Z_G0"
    )
    """Initial height Z_G0 of the centre of mass (m), or "equilibrium": the contact law's rest
    at θ = θ0 (anchored law: the quasi-static rest reached by lowering the robot until the tips
    touch and ramping the weight onto the anchored tips; printed law: Σ F_iz = M g). Under the
    anchored law a number places undeformed cilia that have never touched and must not put a
    tip below the surface. Table I prints 0.0345 m, which presses every cilium 0.5 mm into the
    surface and throws the robot off it (preset "paper-literal", printed law)."""

    theta0_rad: Finite = _field(0.0, "rad", "θ0")
    """Initial pitch θ0, counter-clockwise positive (rad). Table I: 0."""

    vx0_m_s: Finite = _field(0.0, "m/s", "Ẋ_G0")
    """Initial horizontal velocity of the centre of mass (m/s): 0 starts at rest; a launch
    (with `environment.stop_at_escape`) tests the escape speed."""

    vz0_m_s: Finite = _field(0.0, "m/s", "Ż_G0")
    """Initial vertical velocity of the centre of mass (m/s), away from the ground positive."""

    start: Annotated[Literal["rest", "gait"], _check(_Choice("rest", "gait"))] = _field(
        "rest", "–", ""
    )
    """How a run starts: "rest" (the start of z0_m, x0_m, θ0 and the velocities above) or
    "gait" (on the robot's steady gait on flat ground at x0_m, found first by `ciliahop gait`:
    a run before a rock field that does not spend its first minutes reaching its speed)."""

    outline_m: Annotated[
        Points | None, _check(_Points(increasing=False, key="body.outline_m", min_count=3))
    ] = _field(None, "m", "")
    """The body's outline for its collisions with the terrain: [x, z] vertices in the body
    frame (m), counter-clockwise, at least 3 and at most 16 (the core tests every vertex
    against the terrain at every evaluation). Unset: the rectangle x from the smallest to the
    largest root x (and 0), z from the lowest root z to as far above the centre of mass."""

    contact_stiffness_n_m: NonNegative = _field(1.0e3, "N/m", "k_b")
    """Stiffness k_b of the body's penalty contact with the terrain (N/m): a vertex pressed
    1 mm into the ground feels 1 N at the default, ~140 times the robot's weight at g = 5e-4."""

    contact_damping_s_m: NonNegative = _field(50.0, "s/m", "β")
    """Hunt–Crossley damping β of the body's contact (s/m): the normal force is
    k_b d (1 + β ḋ) for a penetration d, so that it vanishes at touch and at release."""

    contact_friction_mu: NonNegative = _field(0.5, "–", "μ_b")
    """Coulomb friction coefficient μ_b between the body and the terrain."""

    contact_slip_speed_m_s: Positive = _field(1.0e-4, "m/s", "v_b")
    """Slip speed v_b of the body's friction (m/s): F_t = −μ_b F_n tanh(v_t / v_b)."""


class EnvironmentSection(_Section):
    """The surface's gravity field and the body it belongs to."""

    site: Annotated[str | None, _check(_OptionalChoice(*SITES))] = _field(None, "–", "")
    """The body the robot works on (docs/sites.md): "testbed" (the paper's, g = 5e-4 m/s²),
    "ryugu", "bennu", "itokawa", "didymos", "dimorphos", "eros" or "phobos". It sets
    `gravity_m_s2` and `escape_speed_m_s` from the body's published mass and mean radius
    (g = GM/R², v_esc = √(2GM/R)) unless they are given beside it or in a later layer (a config
    file after the preset, --set after both). Unset: the test bed's values."""

    gravity_m_s2: NonNegative = _field(5.0e-4, "m/s²", "g")
    """Gravitational acceleration g towards the surface (m/s²). Table I: 5.0e-4, the in-plane
    component of the tilted air-floating test bed."""

    escape_speed_m_s: Annotated[float, _check(_Real(gt=0.0, allow_inf=True))] = _field(
        math.inf, "m/s", "v_esc"
    )
    """Escape speed of the body (m/s): the summary's `escape_speed_ratio` is the largest body
    speed over it. inf (the test bed): nothing escapes."""

    stop_at_escape: Annotated[bool, _check(_Boolean())] = _field(False, "–", "")
    """Stop the run with the reason "escaped" once every tip is off the ground and the centre
    of mass moves faster than `escape_speed_m_s`."""

    slope_deg: Annotated[float, _check(_Real(gt=-90.0, lt=90.0))] = _field(0.0, "deg", "α")
    """Tilt α of the surface (deg): gravity is (g sin α, −g cos α) in the surface frame, so a
    positive slope runs downhill toward +X. 0 is the paper's flat surface; the slope test of
    Fig. 8 raises it."""

    drag_n_s_m: NonNegative = _field(0.0, "N·s/m", "c_d")
    """Linear viscous drag c_d at the centre of mass (N·s/m), no torque: the air bearing of the
    test bed. Its dissipation is `dissipated_drag_j` in the energy audit. 0: none."""


class CiliaSection(_Section):
    """The cilia bundles (eqs. 4-7). Every key but `count` takes a single number for all
    bundles or a list with one value per bundle."""

    count: Annotated[int, _check(_Integer(ge=1))] = _field(8, "–", "n")
    """Number of cilia bundles n. Table I: 8."""

    length_m: PerCiliumPositive = _field(0.01596, "m", "h_i")
    """Free length h_i of a bundle (m). Table I: 0.01596 m."""

    angle_deg: PerCiliumFinite = _field(70.0, "deg", "φ_i")
    """Cilia angle φ_i from the body's x axis (degrees). Table I: 70°. Eq. 7 needs
    μ0·|tan φ_i| < 1 (|φ_i| below 77.0° or above 103.0° at μ0 = 0.23)."""

    root_x_m: PerCiliumFinite | None = _field(None, "m", "r_ix")
    """x offset r_ix of each root from the centre of mass, body frame (m). Default (unset):
    0.035 − 0.01 i for i = 0…count−1, i.e. 0.035, 0.025, …, −0.035 m for 8 bundles."""

    root_z_m: PerCiliumFinite = _field(-0.02, "m", "r_iz")
    """z offset r_iz of the roots from the centre of mass, body frame (m). −0.02 m: Table I
    prints +0.02, with which no cilium could reach the surface."""

    stiffness_n_m: PerCiliumNonNegative = _field(2.0e3, "N/m", "k_h")
    """Axial stiffness k_h of a bundle (N/m). Table I: 2e3."""

    damping_n_s_m: PerCiliumNonNegative = _field(0.1, "N·s/m", "c_h")
    """Axial damping c_h of a bundle (N·s/m). Table I: 0.1."""

    rot_stiffness_n_m_rad: PerCiliumNonNegative = _field(1.0e-5, "N·m/rad", "k_φ")
    """Rotational stiffness k_φ of a bundle (N·m/rad). Table I: 1e-5."""

    rot_damping_n_m_s_rad: PerCiliumNonNegative = _field(1.0e-5, "N·m·s/rad", "c_φ")
    """Rotational damping c_φ of a bundle (N·m·s/rad). Table I: 1e-5."""

    friction_mu0: PerCiliumNonNegative = _field(0.23, "–", "μ0")
    """Friction coefficient μ0 of the anisotropic friction law, eq. 7. Table I: 0.23."""

    def values(self, name: str) -> list[float]:
        """The per-cilium field `name` expanded to `count` values (root_x_m with its default)."""
        value = getattr(self, name)
        if name == "root_x_m" and value is None:
            return default_root_x_m(self.count)
        if isinstance(value, tuple):
            return list(value)
        return [value] * self.count


PER_CILIUM_FIELDS: tuple[str, ...] = tuple(f for f in CiliaSection.model_fields if f != "count")


class MotorSection(_Section):
    """The DC motor with its eccentric mass (eqs. 8-12) and its feed-forward PWM drive."""

    eccentric_mass_kg: NonNegative = _field(0.0012, "kg", "m")
    """Eccentric mass m (kg). Table I: 0.0012 kg. 0 switches the centrifugal force off."""

    eccentric_radius_m: NonNegative = _field(0.003, "m", "r_e")
    """Eccentricity r_e of the mass (m). Not in Table I: 3 mm assumed (docs/model.md)."""

    shaft_offset_m: NonNegative = _field(0.003, "m", "r_m")
    """Distance r_m from the centre of mass to the motor shaft (m). Table I: 0.003 m. Used only
    by reaction_torque = "paper", which needs it > 0."""

    force_point_x_m: Finite = _field(0.0, "m", "g_mx")
    """x of the point where the centrifugal force acts, body frame (m). Table I: 0."""

    force_point_z_m: Finite = _field(0.0, "m", "g_mz")
    """z of the point where the centrifugal force acts, body frame (m). Table I: 0."""

    back_emf_v_s_rad: NonNegative = _field(3.39e-3, "V·s/rad", "K_E")
    """Back-EMF constant K_E (V·s/rad). Table I: 3.39e-3."""

    torque_constant_n_m_a: NonNegative = _field(3.39e-3, "N·m/A", "K_τ")
    """Torque constant K_τ (N·m/A). Not in Table I: equal to K_E in SI units."""

    resistance_ohm: Positive = _field(11.0, "Ω", "R_M")
    """Armature resistance R_M (Ω). Table I: 11 Ω."""

    inductance_h: NonNegative = _field(0.0, "H", "L_M")
    """Armature inductance L_M (H). 0: the first-order motor model (current algebraic);
    > 0 makes the current a state."""

    rotor_inertia_kg_m2: Positive = _field(3.06e-8, "kg·m²", "J_M")
    """Rotor moment of inertia J_M (kg·m²). Table I: 3.06e-8."""

    viscous_damping_n_m_s_rad: NonNegative = _field(0.0, "N·m·s/rad", "ν_M")
    """Viscous friction ν_M of the rotor (N·m·s/rad). 0 as in the paper."""

    initial_angle_rad: Finite = _field(0.0, "rad", "Ω0")
    """Initial motor angle Ω0 (rad). 0: the eccentric mass along +X."""

    supply_voltage_v: Finite = _field(3.0, "V", "")
    """Supply voltage (V); the motor sees V_M = duty × supply. Not in the paper: 3 V assumed.
    Positive turns the rotor counter-clockwise; negative reverses the motor."""

    duty: Annotated[float | DutySchedule, _check(_Duty())] = _field(1.0, "–", "")
    """PWM duty cycle in [0, 1]: a constant, or a schedule [[t_s, duty], ...] of points with
    times ≥ 0 s strictly increasing, linear between points and held at the first and last
    duty outside them. Default 1.0 (the paper's experiment)."""

    reaction_torque: Annotated[
        Literal["physical", "paper", "off"], _check(_Choice("physical", "paper", "off"))
    ] = _field("physical", "–", "τ_m")
    """Motor reaction torque on the body: "physical" applies τ_m = K_τ I − ν_M ω, "paper" the
    printed τ / r_m, "off" none."""

    gravity_load_torque: Annotated[bool, _check(_Boolean())] = _field(False, "–", "τ_r")
    """Load the rotor with the eccentric mass's gravity torque τ_r = m g r_e cos(Ω+θ).
    Off in the paper (τ_r = 0). Only with eccentric = "centrifugal": the coupled drive has the
    mass's weight in it."""

    eccentric: Annotated[
        Literal["coupled", "centrifugal"], _check(_Choice("coupled", "centrifugal"))
    ] = _field("coupled", "–", "")
    """How the eccentric mass drives the body: "coupled" (carrier, rotor and eccentric mass as
    one system with the mass matrix of their kinetic energy: momentum and energy conserved from
    the supply to the ground; the default) or "centrifugal" (eqs. 8 and 11 as printed: the
    centrifugal force alone, the rotor spun as if the body did not move; the paper presets)."""

    pwm_hz: NonNegative = _field(0.0, "Hz", "")
    """PWM carrier frequency (Hz). 0: the averaged, "pseudo-constant" voltage duty × supply
    (the paper's drive). A frequency switches the supply on for the fraction |duty| of each
    period (latched at the period's start; the sign of the duty is the direction) and off
    otherwise; each edge ends a step (docs/control.md)."""


class ControlSection(_Section):
    """Who sets the duty: the feed-forward `motor.duty`, or a controller updated at `rate_hz`
    whose duty is held between updates (docs/control.md). A Python callable
    ``controller(t_s, observation) -> duty`` passed to `simulate` replaces `kind`."""

    kind: Annotated[
        Literal["feedforward", "speed", "goto"], _check(_Choice("feedforward", "speed", "goto"))
    ] = _field("feedforward", "–", "")
    """"feedforward" (`motor.duty` and its schedule, the default), "speed" (PI on the sensed
    forward speed to target_speed_m_s) or "goto" (a speed profile to `run.target_x_m`, then the
    motor off; the run goes on to its duration)."""

    rate_hz: Positive = _field(1000.0, "Hz", "")
    """Controller updates per second (each a time event; zero-order hold between them)."""

    target_speed_m_s: Finite = _field(1.0e-3, "m/s", "")
    """The forward speed the "speed" controller holds (m/s)."""

    kp_s_m: NonNegative = _field(200.0, "1/(m/s)", "K_p")
    """Proportional gain: duty per m/s of speed error."""

    ki_1_m: NonNegative = _field(40.0, "1/m", "K_i")
    """Integral gain: duty per metre of integrated speed error."""

    duty_min: Annotated[float, _check(_Real(ge=-1.0, le=1.0))] = _field(0.0, "–", "")
    """Least duty a controller commands, in [−1, 1] (negative: the motor reversed)."""

    duty_max: Annotated[float, _check(_Real(ge=-1.0, le=1.0))] = _field(1.0, "–", "")
    """Largest duty a controller commands, in [−1, 1]; the integrator stops at the limits
    (anti-windup)."""

    speed_filter_s: Positive = _field(0.2, "s", "")
    """Time constant of the low-pass filter on the differenced sensed position (s): the
    forward speed oscillates at the rotor's frequency by more than its mean."""

    goto_speed_m_s: Positive = _field(1.0e-3, "m/s", "")
    """Cruise speed of the "goto" profile (m/s)."""

    goto_decel_m_s2: Positive = _field(1.1e-4, "m/s²", "")
    """Deceleration of the coast with the motor off (m/s²): about μ0 g on the flat (1.1e-4
    stops Table I within 0.5 mm of targets 10 and 20 mm away, docs/control.md). "goto"
    switches the motor off for good where the predicted coast v̂²/(2 goto_decel_m_s2)
    reaches the target less goto_stop_short_m."""

    goto_stop_short_m: NonNegative = _field(0.0, "m", "")
    """A margin short of the target for the "goto" cut-off (m)."""

    goto_band_m: Positive = _field(5.0e-4, "m", "")
    """The band around the target of the "goto" summary's settling time (m)."""


class ContactSection(_Section):
    """Contact and friction options (eqs. 5-7; docs/model.md explains both laws)."""

    law: Annotated[Literal["anchored", "printed"], _check(_Choice("anchored", "printed"))] = _field(
        "anchored", "–", ""
    )
    """Contact law: "anchored" (massless cilia whose tips stick to the surface or slide on it;
    energy-consistent, the default) or "printed" (eqs. 1-7 as printed: the tip projected from a
    vertical penetration; its F_ix creates energy)."""

    tip_friction: Annotated[Literal["isotropic", "eq7"], _check(_Choice("isotropic", "eq7"))] = (
        _field("isotropic", "–", "")
    )
    """Friction at an anchored tip: "isotropic" (μ0 both ways; the slanted cilium supplies the
    anisotropy) or "eq7" (eq. 7's μ+ and μ− at the tip). Anchored law only."""

    friction_law: Annotated[Literal["coulomb", "smooth"], _check(_Choice("coulomb", "smooth"))] = (
        _field("coulomb", "–", "")
    )
    """Friction law of the printed law: "coulomb" uses sgn(ṗ_ix) as printed (with stick at zero
    slip), "smooth" uses tanh(ṗ_ix / smooth_velocity_m_s). The anchored law is Coulomb only."""

    smooth_velocity_m_s: Positive = _field(1.0e-4, "m/s", "v_s")
    """Slip velocity scale v_s of the smooth friction law (m/s)."""

    unilateral: Annotated[bool, _check(_Boolean())] = _field(True, "–", "")
    """A cilium in contact transmits no force while eq. 6 gives F_iz < 0 (it cannot pull on the
    surface). false applies eq. 6 as printed (printed law only; an anchored tip only pushes)."""


class SolverSection(_Section):
    """The integrator (docs/numerics.md)."""

    method: Annotated[
        Literal["dopri5", "dop853", "rk4"], _check(_Choice("dopri5", "dop853", "rk4"))
    ] = _field("dop853", "–", "")
    """Integrator: "dop853" (Dormand-Prince 8(5,3), adaptive, 7th-order dense output; the
    default), "dopri5" (Dormand-Prince 5(4), adaptive) or "rk4" (classical, fixed step of
    fixed_step_s, a reference)."""

    rtol: Positive = _field(1.0e-10, "–", "")
    """Relative tolerance of the adaptive step control. 1e-10 by default, where the anchored
    law's energy balance closes to about 1e-7 of the work done (docs/numerics.md); the presets
    "paper" and "paper-literal" keep the earlier 1e-8."""

    atol: NonNegative = _field(1.0e-13, "state units", "")
    """Absolute tolerance of the adaptive step control (in each state's unit: m, rad, m/s,
    rad/s, A)."""

    max_step_s: Annotated[float, _check(_Real(gt=0.0, allow_inf=True))] = _field(math.inf, "s", "")
    """Largest step (s); inf for no bound. Bounds the step where two crossings of one event
    within a step would go unseen."""

    first_step_s: NonNegative = _field(0.0, "s", "")
    """First step (s); 0 chooses it automatically."""

    max_steps: Annotated[int, _check(_Integer(ge=1))] = _field(100_000_000, "–", "")
    """Number of steps after which the run fails (a guard against a stalled integration)."""

    fixed_step_s: Positive = _field(1.0e-5, "s", "")
    """Step of the rk4 method (s)."""

    event_tolerance_s: Positive = _field(1.0e-12, "s", "")
    """Width to which the time of a contact or slip event is located (s)."""


class StepTable(_Section):
    """A step: a ramp that raises (or, negative, lowers) all the ground beyond it."""

    x_m: Finite = _required("m")
    """Where the ramp starts (m)."""

    height_m: Finite = _required("m")
    """The rise (m); negative: a step down."""

    width_m: Positive = _field(1.0e-4, "m", "")
    """The ramp's horizontal length (m); the ground rises linearly from x_m to x_m + width_m."""


class RockTable(_Section):
    """A rock: a circular cap of a sphere standing out of the ground."""

    x_m: Finite = _required("m")
    """The x of the cap's centre (m)."""

    radius_m: Positive = _required("m")
    """The radius of the cap's circle (m)."""

    height_m: Positive = _required("m")
    """How far the top stands above the ground under the centre (m), less than radius_m."""


class FrictionPatchTable(_Section):
    """A stretch of ground with its own tip friction coefficient."""

    x_from_m: Finite = _required("m")
    """Where the patch begins (m)."""

    x_to_m: Finite = _required("m")
    """Where it ends (m), beyond x_from_m."""

    mu0: NonNegative = _required("–")
    """The friction coefficient μ0 of the cilia tips on the patch, in place of
    `cilia.friction_mu0`."""


class RockFieldSection(_Section):
    """Rocks sampled along the track (`terrain.x_min_m` to `terrain.x_max_m`): a Poisson
    number of them at uniform positions, diameters D from the cumulative power law
    N(>D) ∝ D^−α truncated to [d_min_m, d_max_m]. Published exponents of boulders: α ≈ 2.65
    on Ryugu, 3.05 on Itokawa, 3.25 on Eros (Michikami & Hagermann 2021, Icarus 357:114282).
    Each rock is a cap of radius D/2 standing out `height_ratio`·D."""

    per_metre: NonNegative = _field(0.0, "1/m", "N₀")
    """Rocks larger than d_min_m per metre of track, N(>d_min); 0: no rock field."""

    alpha: Annotated[float, _check(_Real(gt=1.0))] = _field(2.65, "–", "α")
    """Exponent α of the cumulative size law N(>D) ∝ D^−α; 2.65 is Ryugu's. It must exceed 1:
    below, the length of track the rocks cover grows with the largest size (∫ D dN diverges),
    so the field would be set by d_max_m rather than by the law."""

    d_min_m: Positive = _field(0.005, "m", "D_min")
    """Smallest rock diameter sampled (m)."""

    d_max_m: Positive = _field(0.05, "m", "D_max")
    """Largest rock diameter sampled (m), above d_min_m."""

    height_ratio: Annotated[float, _check(_Real(gt=0.0, lt=0.5))] = _field(0.25, "–", "h/D")
    """Height a rock stands out over its diameter, h/D in (0, 0.5): 0.25 is a boulder half
    buried, its cap of radius D/2 standing out D/4 (boulders on Itokawa and Ryugu are about
    half as high as they are long: Michikami et al. 2019, Icarus 331:179)."""

    seed: Annotated[int, _check(_Integer(ge=0))] = _field(0, "–", "")
    """Seed of the rock field's random numbers: equal seeds give equal rocks."""


class RoughnessSection(_Section):
    """A self-affine rough profile added to the ground between `terrain.x_min_m` and
    `terrain.x_max_m`: spectral synthesis with a power spectrum ∝ k^−(1+2H) between the
    wavelengths, sampled every wavelength_min_m / 8, scaled to rms_m and tapered to zero over
    4 shortest wavelengths (at most a tenth of the track) at both ends."""

    rms_m: NonNegative = _field(0.0, "m", "σ")
    """RMS height of the profile (m); 0: no roughness."""

    hurst: Annotated[float, _check(_Real(gt=0.0, lt=1.0))] = _field(0.8, "–", "H")
    """Hurst exponent H in (0, 1): the profile's RMS height difference grows as (Δx)^H. 0.8 is
    typical of natural rocky ground (Shepard et al. 2001, JGR 106:32777)."""

    wavelength_min_m: Positive = _field(0.002, "m", "λ_min")
    """Shortest wavelength of the profile (m)."""

    wavelength_max_m: Positive = _field(0.2, "m", "λ_max")
    """Longest wavelength of the profile (m), above wavelength_min_m."""

    seed: Annotated[int, _check(_Integer(ge=0))] = _field(0, "–", "")
    """Seed of the profile's random phases and amplitudes."""


class TerrainSection(_Section):
    """The ground under the robot (flat by default), composed by `ciliahop.terrain`: a base
    profile (points_m or points_file) plus the steps plus the roughness, summed into one
    polyline level beyond its ends; the rocks (explicit and sampled) on it; the upper envelope
    of all, a height field, evaluated by the core (docs/model.md, "Terrain"). The sampled
    features lie between x_min_m and x_max_m, clear of the default robot's start at
    `body.x0_m` = 0.05 m (the equilibrium start needs level ground under every tip)."""

    points_m: Annotated[Points | None, _check(_Points(increasing=True, key="terrain.points_m"))] = (
        _field(None, "m", "")
    )
    """A base profile: [x, z] points (m) with x strictly increasing, linear between them and
    level beyond the first and the last. Unset: level at z = 0."""

    points_file: Annotated[str | None, _check(_Text())] = _field(None, "–", "")
    """The base profile from a CSV file of x, z in metres (a header line is optional; # starts a
    comment; a UTF-8 byte-order mark is skipped), relative to the config file that names it;
    instead of points_m. A regular file of at most 1 GiB (a FIFO, a device or a directory is
    refused before it is opened), read once by pandas' compiled reader: 1e7 lines take about
    7 s and 2 GiB (docs/performance.md)."""

    steps: Annotated[tuple[StepTable, ...], _check(_Tables(StepTable, "terrain.steps"))] = _field(
        (), "m", ""
    )
    """Steps, a list of at most 10,000 tables."""

    rocks: Annotated[tuple[RockTable, ...], _check(_Tables(RockTable, "terrain.rocks"))] = _field(
        (), "m", ""
    )
    """Rocks placed explicitly, a list of at most 100,000 tables (each is read and checked in
    Python, about 3 s at the bound; a denser field: `terrain.rock_field`, up to 1e6 rocks)."""

    friction_patches: Annotated[
        tuple[FrictionPatchTable, ...],
        _check(_Tables(FrictionPatchTable, "terrain.friction_patches")),
    ] = _field((), "m", "")
    """Friction patches, a list of at most 10,000 disjoint tables."""

    x_min_m: Finite = _field(0.15, "m", "")
    """Where the sampled features (rock_field, roughness) begin (m)."""

    x_max_m: Finite = _field(1.15, "m", "")
    """Where they end (m), beyond x_min_m: by default a metre of track."""

    rock_field: RockFieldSection = Field(default_factory=RockFieldSection)
    roughness: RoughnessSection = Field(default_factory=RoughnessSection)


class RunSection(_Section):
    """When a run stops before its duration; the reason is `stats["stop_reason"]`
    ("duration", "target reached", "stuck", "flipped" at |θ| > 90°, "escaped")."""

    target_x_m: Annotated[float, _check(_Real(allow_inf=True))] = _field(math.inf, "m", "X_target")
    """Stop with "target reached" once X_G ≥ this (m); the summary's `traverse_time_s` is the
    time it took. inf: no target."""

    stuck_window_s: NonNegative = _field(30.0, "s", "")
    """With a target: stop with "stuck" when X_G gains less than stuck_progress_m over this
    window (s). 0: never stuck."""

    stuck_progress_m: NonNegative = _field(1.0e-3, "m", "")
    """The progress (m) that counts as not stuck within stuck_window_s."""


SECTIONS: dict[str, type[_Section]] = {
    "body": BodySection,
    "environment": EnvironmentSection,
    "cilia": CiliaSection,
    "motor": MotorSection,
    "contact": ContactSection,
    "terrain": TerrainSection,
    "run": RunSection,
    "control": ControlSection,
    "solver": SolverSection,
}


def _subsection(field: Any) -> type[_Section] | None:
    """The model of a field that is a table of keys itself (`terrain.rock_field`), or None."""
    annotation = field.annotation
    if isinstance(annotation, type) and issubclass(annotation, _Section):
        return annotation
    return None


def _leaf_keys(model: type[_Section], prefix: str) -> Iterator[str]:
    for name, field in model.model_fields.items():
        sub = _subsection(field)
        if sub is None:
            yield f"{prefix}.{name}"
        else:
            yield from _leaf_keys(sub, f"{prefix}.{name}")


KEYS: tuple[str, ...] = tuple(
    key for section, model in SECTIONS.items() for key in _leaf_keys(model, section)
)
"""Every config key, dotted, in table order (sub-tables give three parts:
``terrain.rock_field.seed``)."""

SUBSECTIONS: tuple[str, ...] = tuple(
    f"{section}.{name}"
    for section, model in SECTIONS.items()
    for name, field in model.model_fields.items()
    if _subsection(field) is not None
)
"""The tables inside sections (``terrain.rock_field``, ``terrain.roughness``)."""


RESOLVED_KEYS: frozenset[str] = frozenset(
    k
    for k in KEYS
    if k in ("environment.site", "body.start")
    or (
        k.startswith("terrain.")
        and k not in ("terrain.points_m", "terrain.rocks", "terrain.friction_patches")
    )
)
"""The keys resolved before the core sees them: the site into gravity and escape speed, the
terrain's parts into the one polyline (`terrain.points_m`), the rocks and the patches the core
takes (`ciliahop.terrain.compose`)."""


def _tables_in_order() -> list[str]:
    """Every section, each followed by its sub-tables: [terrain], [terrain.rock_field], ..."""
    return [
        table
        for section in SECTIONS
        for table in (section, *(t for t in SUBSECTIONS if t.startswith(f"{section}.")))
    ]


def _model_at(path: str) -> type[_Section] | None:
    """The model of a section or sub-table ("terrain", "terrain.rock_field"), or None."""
    head, *rest = path.split(".")
    model: type[_Section] | None = SECTIONS.get(head)
    for part in rest:
        if model is None or part not in model.model_fields:
            return None
        model = _subsection(model.model_fields[part])
    return model


def default_root_x_m(count: int) -> list[float]:
    """r_ix = 0.035 − 0.01 i m for i = 0…count−1 (docs/model.md: symmetric about the centre of mass
    for 8 bundles). Computed in millimetres so that each value is the double nearest to its
    decimal (0.025, not 0.025000000000000001)."""
    return [(35 - 10 * i) / 1000 for i in range(count)]


@dataclass(frozen=True)
class KeyInfo:
    """What a config key means: for tables, help texts and error messages."""

    key: str
    unit: str
    symbol: str
    doc: str
    default: Any


def key_info(key: str) -> KeyInfo:
    """The unit, symbol, doc and default of a dotted config key (KeyError for another)."""
    parent, _, name = key.rpartition(".")
    model = _model_at(parent)
    if model is None or name not in model.model_fields or key not in KEYS:
        raise KeyError(key)
    field = model.model_fields[name]
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    doc = " ".join((field.description or "").split())
    return KeyInfo(
        key, str(extra.get("unit", "")), str(extra.get("symbol", "")), doc, field.default
    )


# ---------------------------------------------------------------------------------------------
# The resolved parameters.


class Params(BaseModel):
    """A resolved, validated, immutable parameter set. Build it with `load_params`.

    Values are kept as they were given (a per-cilium scalar stays a scalar, an unset
    `cilia.root_x_m` stays None); `to_core_dict` expands them for the core.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    body: BodySection = Field(default_factory=BodySection)
    environment: EnvironmentSection = Field(default_factory=EnvironmentSection)
    cilia: CiliaSection = Field(default_factory=CiliaSection)
    motor: MotorSection = Field(default_factory=MotorSection)
    contact: ContactSection = Field(default_factory=ContactSection)
    terrain: TerrainSection = Field(default_factory=TerrainSection)
    run: RunSection = Field(default_factory=RunSection)
    control: ControlSection = Field(default_factory=ControlSection)
    solver: SolverSection = Field(default_factory=SolverSection)

    # the keys `environment.site` set (not given): left out of `to_dict`, so that a later
    # layer naming another site sets them again
    _from_site: frozenset[str] = PrivateAttr(default=frozenset())

    def get(self, key: str) -> Any:
        """The value of a dotted key as given (``params.get("cilia.angle_deg")``)."""
        if key not in KEYS:
            raise ConfigError(unknown_key_message(key), key=key)
        value: Any = self
        for part in key.split("."):
            value = getattr(value, part)
        return value

    def with_overrides(self, overrides: Mapping[str, Any]) -> Params:
        """A new parameter set: these values with `overrides` (dotted keys) applied on top."""
        return load_params(preset=None, config=self, overrides=overrides)

    def duty_schedule(self) -> list[list[float]]:
        """The duty as [t_s, duty] points; a constant duty d is [[0.0, d]]."""
        duty = self.motor.duty
        if isinstance(duty, tuple):
            return [[t, d] for t, d in duty]
        return [[0.0, duty]]

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict of the values as given, in config-file layout (lists, not tuples;
        unset keys and the values `environment.site` set are left out; sub-tables nested).
        `load_params(config=d)` reads it back."""
        out: dict[str, dict[str, Any]] = {}
        for section in SECTIONS:
            values = _plain(getattr(self, section))
            for key in self._from_site:
                if key.startswith(f"{section}."):
                    values.pop(key.partition(".")[2], None)
            out[section] = values
        return out

    def flat(self) -> dict[str, Any]:
        """Every key that is set, dotted, with its value as `to_dict` gives it."""
        flat: dict[str, Any] = {}

        def walk(prefix: str, values: Mapping[str, Any]) -> None:
            for name, value in values.items():
                key = f"{prefix}.{name}"
                if key in SUBSECTIONS:
                    walk(key, value)
                else:
                    flat[key] = value

        for section, values in self.to_dict().items():
            walk(section, values)
        return flat

    def to_core_dict(self) -> dict[str, dict[str, Any]]:
        """The nested dict `ciliahop._core` takes: every section, every per-cilium field a list
        of length `cilia.count`, the duty a list of [t_s, duty] points, the terrain composed
        (`ciliahop.terrain.compose`; the points and rocks as arrays), the site resolved into
        gravity and escape speed."""
        from .terrain import composed_arrays

        # the terrain section is replaced by its composition below (not walked: 1e5 rock
        # tables take seconds to copy)
        out = {name: {} if name == "terrain" else _plain(section) for name, section in self}
        out["environment"].pop("site", None)
        out["body"].pop("start", None)  # resolved in Python: a state handed to the core
        out["body"]["outline_m"] = _plain(self.body.outline_m) or []  # []: the core's default
        out["cilia"] = {"count": self.cilia.count}
        for name in PER_CILIUM_FIELDS:
            out["cilia"][name] = self.cilia.values(name)
        out["motor"]["duty"] = self.duty_schedule()
        points, rocks, patches = composed_arrays(self)
        out["terrain"] = {"points_m": points, "rocks": rocks, "friction_patches": patches}
        return out

    def to_toml(self) -> str:
        """A TOML config with every key, its unit and meaning as comments; loading it with
        ``load_params(config=path)`` gives back identical parameters."""
        lines = [
            "# ciliahop parameters (SI units; angles in degrees only where a key ends in _deg).",
            "# Load with `ciliahop simulate --config FILE` or `ciliahop.load_params(config=FILE)`.",
        ]
        for table in _tables_in_order():
            model = _model_at(table)
            assert model is not None
            lines += ["", f"[{table}]"]
            if model.__doc__ and "." in table:
                lines += _comment(" ".join(model.__doc__.split()))
            for name, field in model.model_fields.items():
                key = f"{table}.{name}"
                if _subsection(field) is not None:
                    continue  # its own [table] below: TOML puts sub-tables after the keys
                info = key_info(key)
                lines += _comment(info.doc)
                value = self.get(key)
                if key in self._from_site:
                    lines.append(f"# {name} = {_toml_value(value)}  (from environment.site)")
                elif key == "cilia.root_x_m" and value is None:
                    # left to its default: a commented line keeps the round trip exact
                    lines.append(f"# {name} = {_toml_value(self.cilia.values(name))}")
                elif value is None:
                    lines.append(f"# {name} = (unset)")
                else:
                    lines.append(f"{name} = {_toml_value(_plain(value))}")
        return "\n".join(lines) + "\n"

    def rows(self) -> Iterator[tuple[str, Any, KeyInfo]]:
        """(dotted key, value as given, KeyInfo) for every key in table order."""
        for key in KEYS:
            yield key, self.get(key), key_info(key)


# ---------------------------------------------------------------------------------------------
# Loading.


@dataclass
class _Layer:
    """One source of values: where it came from (for error messages) and its nested dict."""

    label: str
    data: dict[str, Any]
    file: Path | None = None
    text: str | None = None
    rank: int = 0

    def locate(self, err: ConfigError) -> ConfigError:
        if self.file is None or err.file is not None:
            return err  # an error in a file the config names (a CSV) points there already
        line = _find_line(self.text or "", err.key) if err.key else None
        return err.located(self.file, line)


def preset_path(name: str) -> Path:
    """The TOML file of preset `name` (one of `PRESETS`)."""
    if name not in PRESETS:
        close = difflib.get_close_matches(str(name), PRESETS, n=1)
        hint = f'; did you mean "{close[0]}"?' if close else ""
        valid = ", ".join(f'"{p}"' for p in PRESETS)
        raise ConfigError(
            f'unknown preset "{name}" (valid: {valid}){hint}', key="preset", value=name
        )
    return Path(str(resources.files("ciliahop") / "presets" / f"{name}.toml"))


def load_params(
    preset: str | None = DEFAULT_PRESET,
    config: str | os.PathLike[str] | Mapping[str, Any] | Params | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Params:
    """Resolve and validate a parameter set.

    Args:
        preset: a name from `PRESETS` ("table1" by default), or None for the model defaults
            alone (which equal "table1").
        config: a TOML file (path), a nested dict in the same layout, or a `Params`; its keys
            replace the preset's.
        overrides: a dict of dotted keys (``{"cilia.angle_deg": 60}``) or sections
            (``{"cilia": {"angle_deg": 60}}``) replacing both. NumPy scalars and arrays are
            accepted as numbers and lists.

    Returns:
        The resolved `Params`.

    Raises:
        ConfigError: for the first invalid key or value, naming it, its value and what would be
            valid, with the file and line when it came from a TOML file.
    """
    layers: list[_Layer] = []
    if preset is not None:
        path = preset_path(preset)
        layers.append(_read_toml(path, label=f'preset "{preset}"', file=None))
    if isinstance(config, Params):
        layers.append(_Layer("config", config.to_dict()))
    elif isinstance(config, Mapping):
        layers.append(_Layer("config", _plain(dict(config))))
    elif isinstance(config, (str, os.PathLike)):
        path = Path(config)
        layers.append(_read_toml(path, label=str(path), file=path))
    elif config is not None:
        raise ConfigError(
            f"`config` = {config!r:.40}: must be a TOML file name, a dict of sections or a "
            f"Params, not {type(config).__name__}",
            key="config",
            value=config,
        )
    if overrides:
        if not isinstance(overrides, Mapping):
            raise ConfigError(
                f"overrides must be a dict of dotted keys, not {type(overrides).__name__}",
                key="overrides",
            )
        layers.append(_Layer("overrides", _nest(overrides)))
    for rank, layer in enumerate(layers):
        layer.rank = rank
    return _resolve(layers)


def _read_toml(path: Path, *, label: str, file: Path | None) -> _Layer:
    shown = file if file is not None else path
    problem = not_a_regular_file(path, "a config file", MAX_TEXT_FILE_BYTES)
    if problem is not None:
        raise ConfigError(problem, file=shown)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("no such config file", file=shown) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a config file", file=shown) from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"not UTF-8 text ({err.reason})", file=shown) from None
    except OSError as err:
        raise ConfigError(f"cannot read the config file: {err.strerror}", file=shown) from None
    try:
        data = _toml.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = str(err)
        # tomllib (3.11) puts the position only in the message: "... (at line 3, column 7)"
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line = int(m.group(1)) if m else None
        what = msg[: m.start()].strip() if m else msg
        col = f" at column {m.group(2)}" if m else ""
        raise ConfigError(f"invalid TOML{col}: {what}", file=shown, line=line) from None
    return _Layer(label, data, file=file, text=text)


def _resolve(layers: list[_Layer]) -> Params:
    merged: dict[str, dict[str, Any]] = {}
    origin: dict[str, _Layer] = {}
    for layer in layers:
        for section, values in layer.data.items():
            if section not in SECTIONS:
                kind = "section" if isinstance(values, Mapping) else "key"
                raise layer.locate(
                    ConfigError(unknown_key_message(section, kind), key=section, value=values)
                )
            if not isinstance(values, Mapping):
                raise layer.locate(_not_a_table(section, values, SECTIONS[section]))
            _merge(
                SECTIONS[section], section, values, merged.setdefault(section, {}), layer, origin
            )

    def locate(err: ConfigError) -> ConfigError:
        base = (err.key or "").split("[")[0]
        layer = origin.get(base)
        return layer.locate(err) if layer is not None else err

    from_site = _apply_site(merged, origin)
    _resolve_points_file(merged, origin)
    try:
        params = Params.model_validate(merged)
    except ValidationError as exc:
        raise locate(_translate(exc)) from None
    params._from_site = from_site
    try:
        _check_consistency(params, origin)
        check_ranges(params)
        _check_anchored_placement(params)
    except ConfigError as err:
        raise locate(err) from None
    return params


def _not_a_table(key: str, value: Any, model: type[_Section]) -> ConfigError:
    """A section or sub-table given as a value."""
    return ConfigError(
        f"`{key}` = {format_value(value)}: must be a table of keys "
        f"(e.g. `{key}.{next(iter(model.model_fields))}`)",
        key=key,
        value=value,
    )


def _merge(
    model: type[_Section],
    prefix: str,
    values: Mapping[str, Any],
    target: dict[str, Any],
    layer: _Layer,
    origin: dict[str, _Layer],
) -> None:
    """Merge one layer's `values` of the table `prefix` into `target`, key by key (a sub-table
    key by key too), recording which layer gave each key."""
    for name, value in values.items():
        key = f"{prefix}.{name}"
        if name not in model.model_fields:
            raise layer.locate(ConfigError(unknown_key_message(key), key=key, value=value))
        sub = _subsection(model.model_fields[name])
        if sub is None:
            target[name] = value
            origin[key] = layer
            continue
        if not isinstance(value, Mapping):
            raise layer.locate(_not_a_table(key, value, sub))
        _merge(sub, key, value, target.setdefault(name, {}), layer, origin)


def _apply_site(merged: dict[str, Any], origin: Mapping[str, _Layer]) -> frozenset[str]:
    """Set gravity and escape speed from `environment.site`, each unless given in the site's
    layer or a later one; returns the keys set. An unknown site is left to the validation."""
    env = merged.get("environment")
    if not isinstance(env, dict) or not isinstance(env.get("site"), str):
        return frozenset()
    site = SITES.get(env["site"])
    if site is None:
        return frozenset()
    rank = origin["environment.site"].rank
    values = {"gravity_m_s2": site.gravity_m_s2, "escape_speed_m_s": site.escape_speed_m_s}
    set_here = set()
    for name, value in values.items():
        given = origin.get(f"environment.{name}")
        if given is None or given.rank < rank:
            env[name] = value
            set_here.add(f"environment.{name}")
    return frozenset(set_here)


def _resolve_points_file(merged: dict[str, Any], origin: Mapping[str, _Layer]) -> None:
    """`terrain.points_file` relative to the config file that names it."""
    terrain = merged.get("terrain")
    if not isinstance(terrain, dict):
        return
    name = terrain.get("points_file")
    layer = origin.get("terrain.points_file")
    if isinstance(name, str) and name and layer is not None and layer.file is not None:
        path = Path(name)
        if not path.is_absolute():
            terrain["points_file"] = str(layer.file.parent / path)


def _translate(exc: ValidationError) -> ConfigError:
    """The first pydantic error as one sentence: key, value, what is valid, unit."""
    error = exc.errors()[0]
    loc = [str(p) for p in error["loc"]]
    # the longest prefix of the location that is a key (sub-tables give three parts)
    key = next(
        (".".join(loc[:n]) for n in range(len(loc), 1, -1) if ".".join(loc[:n]) in KEYS),
        ".".join(loc[:2]),
    )
    value = error.get("input")
    cause = (error.get("ctx") or {}).get("error")
    if isinstance(cause, _Invalid):
        requirement = cause.requirement
        if cause.index is not None:
            shown_key, value = f"{key}[{cause.index}]{cause.suffix}", cause.value
        else:
            shown_key = key
    else:
        shown_key, requirement = key, error["msg"]
    return ConfigError(
        f"`{shown_key}` = {format_value(value)}: {requirement.replace(_UNIT, _unit_suffix(key))}",
        key=shown_key,
        value=value,
    )


def _check_consistency(params: Params, origin: Mapping[str, _Layer]) -> None:
    """Checks across keys: per-cilium list lengths, r_m > 0 for the paper's reaction torque,
    and eq. 7's μ0·|tan φ| < 1."""
    cilia = params.cilia
    n = cilia.count
    for name in PER_CILIUM_FIELDS:
        value = getattr(cilia, name)
        if isinstance(value, tuple) and len(value) != n:
            key = f"cilia.{name}"
            raise ConfigError(
                f"`{key}` = {format_value(value)} has {len(value)} values but `cilia.count` = {n}: "
                f"give {n} values (one per cilium) or a single number",
                key=key,
                value=list(value),
            )

    if params.contact.law == "anchored":
        _check_anchored(params, origin)
    _check_outline(params)
    _check_terrain(params)

    _check_drive(params)
    if params.motor.reaction_torque == "paper" and not params.motor.shaft_offset_m > 0.0:
        raise ConfigError(
            f"`motor.shaft_offset_m` = {format_value(params.motor.shaft_offset_m)}: must be > 0 "
            'with `motor.reaction_torque` = "paper", which divides the torque by it (m)',
            key="motor.shaft_offset_m",
            value=params.motor.shaft_offset_m,
        )

    def rank(key: str) -> int:
        layer = origin.get(key)
        return -1 if layer is None else layer.rank

    if params.contact.law == "anchored" and params.contact.tip_friction == "isotropic":
        return  # eq. 7 is not used
    angles, mus = cilia.values("angle_deg"), cilia.values("friction_mu0")
    per_angle = isinstance(cilia.angle_deg, tuple)
    per_mu = isinstance(cilia.friction_mu0, tuple)
    for i, (phi, mu0) in enumerate(zip(angles, mus, strict=True)):
        product = mu0 * abs(math.tan(math.radians(phi)))
        if product < 1.0:
            continue
        shown = f"{product:.2f}" if product < 100 else f"{product:.3g}"
        limit = math.degrees(math.atan(1.0 / mu0))
        phi_text, mu_text = f"{phi:.10g}", f"{mu0:.10g}"
        if rank("cilia.friction_mu0") > rank("cilia.angle_deg"):
            key = f"cilia.friction_mu0[{i}]" if per_mu else "cilia.friction_mu0"
            angle_key = f"cilia.angle_deg[{i}]" if per_angle else "cilia.angle_deg"
            mu_max = 1.0 / abs(math.tan(math.radians(phi)))
            raise ConfigError(
                f"`{key}` = {mu_text} makes μ0·|tanφ| = {shown} ≥ 1 at `{angle_key}` = "
                f"{phi_text} (eq. 7 needs μ0 < {mu_max:.3g} at {phi_text}°)",
                key=key,
                value=mu0,
            )
        key = f"cilia.angle_deg[{i}]" if per_angle else "cilia.angle_deg"
        modulo = "" if abs(phi) <= 180.0 else " modulo 180°"
        raise ConfigError(
            f"`{key}` = {phi_text} makes μ0·|tanφ| = {shown} ≥ 1 (eq. 7 undefined for |φ| "
            f"between {limit:.1f}° and {180.0 - limit:.1f}°{modulo} at μ0 = {mu_text})",
            key=key,
            value=phi,
        )


def _check_drive(params: Params) -> None:
    """The coupled drive's own requirements: a rotor with inertia of its own, no separate
    reaction or load torque (both are part of the coupling)."""
    m = params.motor
    if m.eccentric != "coupled":
        return
    centrifugal = 'or set `motor.eccentric` = "centrifugal" (eqs. 8 and 11 as printed)'
    rotor = m.rotor_inertia_kg_m2 - m.eccentric_mass_kg * m.eccentric_radius_m**2
    if not rotor > 0.0:
        raise ConfigError(
            f"`motor.rotor_inertia_kg_m2` = {format_value(m.rotor_inertia_kg_m2)} is not more than "
            f"`motor.eccentric_mass_kg` · `motor.eccentric_radius_m`² = "
            f"{format_value(m.eccentric_mass_kg * m.eccentric_radius_m**2)}: the coupled drive "
            f"needs J_r = J_M − m r_e² > 0 (J_M includes the eccentric mass) {centrifugal}",
            key="motor.rotor_inertia_kg_m2",
            value=m.rotor_inertia_kg_m2,
        )
    if m.reaction_torque != "physical":
        raise ConfigError(
            f'`motor.reaction_torque` = "{m.reaction_torque}": the coupled drive applies the '
            f'physical reaction as part of the coupling; use "physical" {centrifugal}',
            key="motor.reaction_torque",
            value=m.reaction_torque,
        )
    if m.gravity_load_torque:
        raise ConfigError(
            "`motor.gravity_load_torque` = true: the coupled drive has the eccentric mass's "
            f"weight in it already; use false {centrifugal}",
            key="motor.gravity_load_torque",
            value=True,
        )


def _check_anchored(params: Params, origin: Mapping[str, _Layer]) -> None:
    """The anchored law's own requirements: axial damping, Coulomb friction, unilateral contact."""
    del origin
    printed = 'or set `contact.law` = "printed"'
    for i, c_h in enumerate(params.cilia.values("damping_n_s_m")):
        if not c_h > 0.0:
            per = isinstance(params.cilia.damping_n_s_m, tuple)
            key = f"cilia.damping_n_s_m[{i}]" if per else "cilia.damping_n_s_m"
            raise ConfigError(
                f"`{key}` = {format_value(c_h)}: the anchored law needs an axial damping > 0 "
                f"(a massless tip slides at the rate its damper allows); give a value > 0 (N·s/m) "
                f"{printed}",
                key=key,
                value=c_h,
            )
    if params.contact.friction_law != "coulomb":
        raise ConfigError(
            f'`contact.friction_law` = "{params.contact.friction_law}" is a printed-law option: '
            f'the anchored law has Coulomb friction; use "coulomb" {printed}',
            key="contact.friction_law",
            value=params.contact.friction_law,
        )
    if not params.contact.unilateral:
        raise ConfigError(
            "`contact.unilateral` = false is a printed-law option: an anchored tip can only push; "
            f"use true {printed}",
            key="contact.unilateral",
            value=False,
        )


def _check_outline(params: Params) -> None:
    """The body outline runs counter-clockwise (a positive area), as the core's contact needs."""
    outline = params.body.outline_m
    if not outline:
        return
    area = 0.5 * sum(
        x0 * z1 - x1 * z0
        for (x0, z0), (x1, z1) in zip(outline, (*outline[1:], outline[0]), strict=True)
    )
    if not area > 0.0:
        turn = "clockwise" if area < 0 else "without area"
        raise ConfigError(
            f"`body.outline_m` = {format_value(outline)}: the vertices run {turn}; give them "
            "counter-clockwise in the body frame (x forward, z up)",
            key="body.outline_m",
            value=_plain(outline),
        )


def _check_terrain(params: Params) -> None:
    """Compose the terrain (every part's checks), then the core's own checks of it and of the
    start on it: the equilibrium start needs level ground under every tip."""
    from . import _core
    from .terrain import composed_arrays, is_flat

    composed_arrays(params)
    if is_flat(params):
        return
    core = params.to_core_dict()
    try:
        _core.validate(core)
    except ValueError as err:
        raise _core_refusal(str(err)) from None
    if params.body.z0_m != "equilibrium":
        return  # placed by `_check_anchored_placement`
    try:
        _core.start_state(core)
    except ValueError as err:
        text = str(err).removeprefix("invalid parameter ")
        raise ConfigError(
            f"`body.x0_m` = {format_value(params.body.x0_m)}: no start on this terrain ({text}); "
            "start the robot on level ground, or move the terrain's features "
            "(`terrain.x_min_m`)",
            key="body.x0_m",
            value=params.body.x0_m,
        ) from None


def _core_refusal(text: str) -> ConfigError:
    """The core's "invalid parameter `key`: ..." as a ConfigError naming the key."""
    named = re.match(r"(?:invalid parameter )?`([^`]+)`:? ?(.*)", text, re.S)
    if named:
        return ConfigError(f"`{named[1]}` {named[2]}", key=named[1])
    return ConfigError(f"the core refused the parameters: {text}")


def _check_anchored_placement(params: Params) -> None:
    """A numeric start under the anchored law must not put a tip below the surface: the core's
    own placement check (the equilibrium is solved per run)."""
    if params.contact.law != "anchored" or params.body.z0_m == "equilibrium":
        return
    from . import _core

    try:
        _core.start_state(params.to_core_dict())
    except ValueError as err:
        text = str(err).removeprefix("invalid parameter ").removeprefix("`body.z0_m`: ")
        raise ConfigError(f"`body.z0_m` {text}", key="body.z0_m", value=params.body.z0_m) from None


# ---------------------------------------------------------------------------------------------
# Overrides: dotted keys from Python, "key=value" strings from the command line.


def _nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """{"cilia.angle_deg": 60} → {"cilia": {"angle_deg": 60}}; nested sections pass through."""
    nested: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ConfigError(f"override key {key!r} is not a string", key=str(key))
        value = _plain(value)
        table = _model_at(key)
        if table is not None:  # a whole section or sub-table: {"terrain.rock_field": {...}}
            if not isinstance(value, Mapping):
                raise ConfigError(
                    f"`{key}` is a section: give a key inside it, e.g. "
                    f"`{key}.{next(iter(table.model_fields))}`",
                    key=key,
                    value=value,
                )
            _nested_table(nested, key).update(value)
            continue
        if key not in KEYS:
            what = "key" if "." not in key else None
            raise ConfigError(unknown_key_message(key, what), key=key, value=value)
        parent, _, name = key.rpartition(".")
        _nested_table(nested, parent)[name] = value
    return nested


def _nested_table(nested: dict[str, Any], path: str) -> dict[str, Any]:
    """The dict of the table at dotted `path` in `nested`, created on the way."""
    target = nested
    for part in path.split("."):
        target = target.setdefault(part, {})
        if not isinstance(target, dict):
            raise ConfigError(f"`{path}` is given both as a value and as a section", key=path)
    return target


_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.+-]*")


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a command-line "key=value": the value is read as a TOML value (``0.5``, ``true``,
    ``[0.03, 0.01]``, ``"smooth"``), and a bare word that is not TOML is taken as a string
    (``contact.friction_law=smooth``)."""
    if any(ord(ch) < 32 and ch != "\t" for ch in text):
        bad = text.partition("=")[0].strip()
        raise ConfigError(
            f"`{bad}`: the value {text.partition('=')[2]!r} holds a newline or control "
            "character; give one value on one line",
            key=bad or None,
            value=text,
        )
    key, eq, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not eq or not key:
        raise ConfigError(
            f'"{text}" is not of the form key=value (e.g. motor.duty=0.5)', key=key or None
        )
    try:
        value = _toml.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError as err:
        if _toml.is_limit_error(err):
            raise ConfigError(f"`{key}`: {_toml.reason(err)}", key=key) from None
        if not _BARE_WORD.fullmatch(raw):
            shown = raw if len(raw) <= 60 else raw[:40] + "…"
            raise ConfigError(
                f'`{key}`: the value "{shown}" is not a TOML value '
                '(numbers: 0.5, 1e-3; lists: [0.03, 0.01]; strings: "smooth" or smooth)',
                key=key,
                value=raw,
            ) from None
        value = raw
    return key, value


def parse_assignments(texts: Sequence[str]) -> dict[str, Any]:
    """Parse several "key=value" strings into an overrides dict; a later one wins."""
    overrides: dict[str, Any] = {}
    for text in texts:
        key, value = parse_assignment(text)
        overrides[key] = value
    return overrides


# ---------------------------------------------------------------------------------------------
# Helpers.


def unknown_key_message(key: str, what: str | None = None) -> str:
    candidates = list(SECTIONS) if "." not in key else list(KEYS)
    close = difflib.get_close_matches(key, candidates, n=1, cutoff=0.6)
    if not close:
        # a key given without its section, or in the wrong one: match on the last part
        name = key.rsplit(".", 1)[-1]
        by_name = {k.rsplit(".", 1)[-1]: k for k in KEYS}
        match = difflib.get_close_matches(name, list(by_name), n=1, cutoff=0.75)
        close = [by_name[match[0]]] if match else []
    what = what or ("section" if "." not in key else "key")
    hint = f"; did you mean `{close[0]}`?" if close else ""
    return f"unknown {what} `{key}`{hint} (`ciliahop params` lists every key)"


def _unit_suffix(key: str) -> str:
    try:
        unit = key_info(key).unit
    except KeyError:
        return ""
    return f" ({unit})" if unit and unit not in ("–", "state units") else ""


def _toml_value(value: Any) -> str:
    """A value in TOML syntax that reads back to the identical Python value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # the shortest repr reads back bit for bit
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML form for {value!r}")


def _comment(doc: str, width: int = 96) -> list[str]:
    return ["# " + line for line in textwrap.wrap(doc, width - 2)]


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays to Python numbers and lists, tuples to lists, tables (models)
    to dicts without their unset keys, recursively."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, BaseModel):
        return {name: _plain(v) for name, v in value if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\s*(#.*)?$")
_ARRAY_HEADER = re.compile(r"^\s*\[\[\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]\s*(#.*)?$")
_ASSIGN = re.compile(r"^\s*([A-Za-z0-9_.\-\"' ]+?)\s*=")


def _find_line(text: str, key: str) -> int | None:
    """The 1-based line of `key` (dotted; an index suffix is ignored) in TOML `text`: under its
    [section] header, as a dotted key, or inside an inline table; the header itself for a
    section-level key."""
    base = key.split("[")[0]
    section, _, name = base.partition(".")
    current = ""
    inline_line = None
    tables: dict[str, int] = {}  # [[array.of.tables]] seen so far, by name
    for number, line in enumerate(text.splitlines(), start=1):
        array = _ARRAY_HEADER.match(line)
        if array:
            table = _unquote(array.group(1))
            tables[table] = tables.get(table, -1) + 1
            current = f"{table}[{tables[table]}]"  # `terrain.rocks[2]`: keys inside it follow
            if key == current or (base == table and tables[table] == 0 and inline_line is None):
                inline_line = number
            continue
        header = _HEADER.match(line)
        if header:
            current = _unquote(header.group(1))
            if not name and current == section:
                return number
            continue
        assign = _ASSIGN.match(line)
        if not assign:
            continue
        lhs = _unquote(assign.group(1))
        full = f"{current}.{lhs}" if current else lhs
        if full in (key, base):
            return number
        if not name and full.split(".")[0] == section:
            return number
        if base.startswith(f"{full}.") and inline_line is None:
            inline_line = number  # `cilia = { angle_deg = 80 }`, `rock_field = { seed = 3 }`
    return inline_line


def _unquote(dotted: str) -> str:
    return ".".join(part.strip().strip("\"'") for part in dotted.split("."))


def _table_keys_doc(field: Any) -> str:
    """For a list of tables (`terrain.rocks`), the keys of one table with their units."""
    check = next((m.func for m in field.metadata if isinstance(m, BeforeValidator)), None)
    if not isinstance(check, _Tables):
        return ""
    parts = []
    for name, sub in check.model.model_fields.items():
        unit = _field_unit(sub)
        default = "" if sub.is_required() else f", default {format_value(sub.default)}"
        allowed = RANGES.get(f"{check.key}.{name}")
        default += f", in {allowed.text()}" if allowed is not None else ""
        shown = f" ({unit}{default})" if unit != "–" else f" ({default.lstrip(', ')})"
        doc = " ".join((sub.description or "").split())
        parts.append(f"`{name}`{shown.replace(' ()', '')}: {doc}")
    return " Each table: " + "; ".join(parts)


def reference_markdown() -> str:
    """The config reference of docs/config.md: every key with its symbol, default, unit and
    meaning, generated from the models above so that the document cannot drift."""
    lines = [
        "# Config reference",
        "",
        "Every key of a TOML config (`[section]` then `key = value`) and of",
        "`--set section.key=value`. Values are SI; an angle is in degrees only where its key ends",
        "in `_deg`. Per-cilium keys take one number for all bundles or a list of `cilia.count`",
        "numbers. This page is generated from `ciliahop.config`",
        "(`ciliahop.config.reference_markdown()`); a test keeps it current.",
        "",
        "Each numeric key is checked against its plausible range (`ciliahop.ranges`) before any",
        "work, and so are the time scales of the dynamics (contact period, damper, motor time",
        "constants, no-load revolution: each ≥ 1e-6 s, and rk4's fixed step ≤ 1/10 of the",
        "shortest), a numeric `body.z0_m` (the centre of mass and every cilium root at z ≥ 0, no",
        "tip pressed in by more than half its length) and `motor.eccentric_mass_kg` <",
        "`body.mass_kg`. TOML integers must fit in 64 bits and tables and arrays may nest 32 deep.",
        "",
        "An integer key is checked as an integer (a seed of 2^63 - 1 is inside its range). Every",
        "list-valued key has a size bound, checked before its entries, and the numbers inside it",
        "a range: the points and outline vertices in the range column, the keys of each table",
        "(steps, rocks, friction patches) beside their meaning. The bounds hold what can be read",
        "and built in seconds: explicit rocks are read and checked table by table in Python",
        "(100,000 take about 3 s, a million would take a minute), so a denser field is",
        "`terrain.rock_field` (up to 1e6 rocks, 1.4 s); a profile longer than 100,000 points is",
        "a `terrain.points_file` (1e7 lines in about 7 s). Before a terrain is built its memory",
        "is estimated (about 220 B a profile point and 200 B a rock) and checked against the",
        "limit of `ciliahop.limits` (docs/performance.md).",
        "",
    ]
    for section in _tables_in_order():
        model = _model_at(section)
        assert model is not None
        lines += [f"## [{section}]", "", " ".join((model.__doc__ or "").split()), ""]
        lines += [
            "| key | symbol | default | unit | plausible range | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for name, field in model.model_fields.items():
            if _subsection(field) is not None:
                continue  # its own table below
            info = key_info(f"{section}.{name}")
            if info.default is None:
                default = "computed" if info.key == "cilia.root_x_m" else "unset"
            else:
                default = format_value(info.default, full=True)
            doc = (info.doc + _table_keys_doc(field)).replace("|", "\\|")
            lines.append(
                f"| `{section}.{name}` | {info.symbol} | `{default}` | {info.unit} | "
                f"{range_text(info.key, info.unit)} | {doc} |"
            )
        lines.append("")
    return "\n".join(lines)

"""Points of a design space: unit-cube samples (grid, random, Latin hypercube, Sobol) mapped
onto each parameter's bounds, crossed with the grid axes; and eq. 7's admissible angle range.

Samples are drawn in [0, 1)^d and mapped per axis (`to_value`), so that the sweep, the
optimiser and the sensitivity analysis share one mapping (linear, log, integer).
"""

from __future__ import annotations

import itertools
import math
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.stats import qmc

from ..config import Params, format_value
from ..errors import ConfigError
from .spec import ANGLE_KEY, MU0_KEY, Axis, DesignSpec, canonical_value

__all__ = [
    "EQ7_MARGIN",
    "admissible_angle_interval",
    "iter_points",
    "sample_unit",
    "to_value",
]

# the optimiser keeps μ0·|tanφ| at or below this, not at 1 where eq. 7's μ⁻ is infinite
EQ7_MARGIN = 0.999


def sample_unit(method: str, n: int, d: int, seed: int) -> npt.NDArray[np.float64]:
    """`n` points in [0, 1)^d, shape (n, d). "random" is uniform, "lhs" a Latin hypercube (one
    point in each of n strata of every axis), "sobol" a scrambled Sobol' sequence (balanced
    when n is a power of 2). The same seed gives the same points."""
    if d == 0:
        return np.empty((n, 0))
    rng = np.random.default_rng(seed)
    if method == "random":
        return rng.random((n, d))
    if method == "lhs":
        return qmc.LatinHypercube(d, seed=rng).random(n)
    if method == "sobol":
        engine = qmc.Sobol(d, scramble=True, seed=rng)
        if n & (n - 1) == 0:
            return engine.random_base2(int(math.log2(n)))
        with warnings.catch_warnings():
            # documented: balance needs a power of 2; any n still gives valid points
            warnings.simplefilter("ignore", UserWarning)
            return engine.random(n)
    raise ValueError(f"unknown sampling method {method!r}")


def to_value(key: str, axis: Axis, u: npt.ArrayLike) -> npt.NDArray[Any]:
    """Map unit values `u` in [0, 1] onto the bounds of `axis` (linear or log; rounded for an
    integer axis or key, each integer in [low, high] taking an equal share of the interval)."""
    assert axis.low is not None and axis.high is not None
    unit = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    if _is_integer(key, axis):
        lo, hi = math.ceil(axis.low), math.floor(axis.high)
        return np.minimum(np.floor(lo + unit * (hi - lo + 1)), hi)
    if axis.scale == "log":
        return np.exp(np.log(axis.low) + unit * (np.log(axis.high) - np.log(axis.low)))
    return axis.low + unit * (axis.high - axis.low)


def grid_values(key: str, axis: Axis, points: int) -> list[Any]:
    """Evenly spaced values over a bounded axis (geometric for log), ends included."""
    assert axis.low is not None and axis.high is not None
    if _is_integer(key, axis):
        values = np.unique(np.round(np.linspace(axis.low, axis.high, points)))
    elif axis.scale == "log":
        values = np.geomspace(axis.low, axis.high, points)
    else:
        values = np.linspace(axis.low, axis.high, points)
    return [canonical_value(key, v) for v in values]


def _is_integer(key: str, axis: Axis) -> bool:
    return axis.integer or isinstance(canonical_value(key, 1.5), int)


def iter_points(spec: DesignSpec) -> Iterator[dict[str, Any]]:
    """The sweep's points in a fixed order, each a dict of dotted keys: every sample of the
    bounded parameters (outer) crossed with every combination of the grid axes (inner)."""
    grid_keys = spec.grid_keys
    bounded = spec.bounded_keys
    axes = spec.parameters
    grid = [[canonical_value(k, v) for v in axes[k].values or []] for k in grid_keys]

    samples: Sequence[dict[str, Any]]
    if not bounded:
        samples = [{}]
    elif spec.sampling.method == "grid":
        n = spec.sampling.n or 0
        lists = [grid_values(k, axes[k], axes[k].points or n) for k in bounded]
        samples = [dict(zip(bounded, combo, strict=True)) for combo in itertools.product(*lists)]
    else:
        unit = sample_unit(
            spec.sampling.method, spec.sampling.n or 0, len(bounded), spec.sampling.seed
        )
        columns = [to_value(k, axes[k], unit[:, j]) for j, k in enumerate(bounded)]
        samples = [
            {k: canonical_value(k, columns[j][i]) for j, k in enumerate(bounded)}
            for i in range(unit.shape[0])
        ]
    for sample in samples:
        for combo in itertools.product(*grid):
            yield {**sample, **dict(zip(grid_keys, combo, strict=True))}


def check_sweep_spec(spec: DesignSpec) -> None:
    """Refuse, before any work, a sweep whose bounded parameters have no sample count."""
    if spec.bounded_keys and spec.sampling.n is None:
        if spec.sampling.method == "grid" and all(
            spec.parameters[k].points for k in spec.bounded_keys
        ):
            return
        raise spec.error(
            f"`sampling.n` is missing: the bounded parameters "
            f"({', '.join(spec.bounded_keys)}) need a number of samples",
            "sampling",
            key="sampling.n",
        )


def check_values(spec: DesignSpec, base: Params) -> None:
    """Validate every grid value and both bounds of every parameter over `base`, alone: a value
    no point could take is refused with the spec's file and line.

    Eq. 7's μ0·|tanφ| < 1 couples two keys, so a value that breaks it only with the base's
    other key is let through: the sweep records those points as "invalid" rows."""
    for key, axis in spec.parameters.items():
        if axis.values is not None:
            checks = [(f"values[{i}]", v) for i, v in enumerate(axis.values)]
        else:
            checks = [("low", axis.low), ("high", axis.high)]
        for where, value in checks:
            if (
                axis.values is not None
                and isinstance(value, float)
                and not value.is_integer()
                and _is_integer(key, axis)
            ):
                raise spec.error(
                    f'parameters."{key}".{where} = {format_value(value)}: `{key}` takes whole '
                    "numbers; give an integer (it is not rounded for you)",
                    "parameters",
                    key,
                    "values",
                    key=key,
                    value=value,
                )
            value = canonical_value(key, value)
            try:
                base.with_overrides({key: value})
            except ConfigError as err:
                if key in (ANGLE_KEY, MU0_KEY) and _only_eq7(base, key, value):
                    continue
                field = where.split("[")[0]
                # "`key` = value: requirement" → the requirement, after the spec's own name
                requirement = re.sub(r"^`[^`]+` = .*?: ", "", err.message, count=1)
                raise spec.error(
                    f'parameters."{key}".{where} = {format_value(value)}: {requirement}',
                    "parameters",
                    key,
                    field,
                    key=key,
                    value=value,
                ) from None


def _only_eq7(base: Params, key: str, value: Any) -> bool:
    # the value is fine for eq. 7 with the other key at zero: then only the coupling refused it
    other = MU0_KEY if key == ANGLE_KEY else ANGLE_KEY
    try:
        base.with_overrides({key: value, other: 0.0})
    except ConfigError:
        return False
    return True


# ---------------------------------------------------------------------------------------------
# Eq. 7: μ0·|tanφ| < 1.


def admissible_angle_interval(
    low_deg: float, high_deg: float, mu0: float, *, margin: float = EQ7_MARGIN
) -> tuple[float, float]:
    """The part of [low_deg, high_deg] where μ0·|tanφ| ≤ margin: one interval, or ConfigError
    when the bounds hold none or straddle the band where eq. 7 is undefined."""
    if mu0 <= 0.0:
        return low_deg, high_deg
    limit = math.degrees(math.atan(margin / mu0))
    # admissible: within `limit` of a multiple of 180°
    pieces = []
    for k in range(
        math.floor((low_deg - limit) / 180.0), math.ceil((high_deg + limit) / 180.0) + 1
    ):
        lo, hi = max(low_deg, 180.0 * k - limit), min(high_deg, 180.0 * k + limit)
        if lo <= hi:
            pieces.append((lo, hi))
    band = f"{limit:.1f}° to {180.0 - limit:.1f}° (modulo 180°) at μ0 = {mu0:.6g}"
    if not pieces:
        raise ConfigError(
            f"`{ANGLE_KEY}` bounds [{low_deg:g}, {high_deg:g}] lie wholly where μ0·|tanφ| > "
            f"{margin:g}, from {band}; eq. 7 is undefined there",
            key=ANGLE_KEY,
        )
    if len(pieces) > 1:
        raise ConfigError(
            f"`{ANGLE_KEY}` bounds [{low_deg:g}, {high_deg:g}] straddle the band from {band} "
            "where eq. 7 is undefined; choose bounds on one side of it",
            key=ANGLE_KEY,
        )
    return pieces[0]


def max_abs_tan(angles_deg: Sequence[float]) -> float:
    return max(abs(math.tan(math.radians(a))) for a in angles_deg)


def base_values(base: Params, key: str) -> list[float]:
    """A per-cilium key of `base` as its list of values."""
    return base.cilia.values(key.split(".", 1)[1])


def coupled_overrides(
    keys: Sequence[str],
    axes: Mapping[str, Axis],
    base: Params,
    unit: npt.NDArray[np.float64],
    *,
    strict: bool,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Map unit points (n, d) onto override dicts with eq. 7 respected by construction.

    With the angle varied, its bounds are cut to where μ0·|tanφ| ≤ EQ7_MARGIN at the smallest
    μ0 the space holds; with μ0 varied as well, μ0's upper bound then follows each point's
    angle. With `strict` (the sensitivity analysis, whose inputs must stay independent) a box
    that needs any cut is refused instead.

    Eq. 7 binds only where the law uses it (the printed law, or anchored tips with
    `contact.tip_friction = "eq7"`): the isotropic anchored law maps the box as it is.

    Returns the overrides and notes describing each cut."""
    notes: list[str] = []
    if not base.contact.uses_eq7:
        return [
            {
                key: canonical_value(key, _mapped(key, axes[key], row[j]))
                for j, key in enumerate(keys)
            }
            for row in np.atleast_2d(unit)
        ], notes
    angle_axis = axes.get(ANGLE_KEY) if ANGLE_KEY in keys else None
    mu_axis = axes.get(MU0_KEY) if MU0_KEY in keys else None
    mu_low = mu_axis.low if mu_axis is not None else max(base_values(base, MU0_KEY))
    assert mu_low is not None

    angle_bounds: tuple[float, float] | None = None
    if angle_axis is not None:
        assert angle_axis.low is not None and angle_axis.high is not None
        mu_for_cut = mu_low if mu_axis is not None else max(base_values(base, MU0_KEY))
        if mu_axis is not None and strict:
            mu_for_cut = mu_axis.high or mu_for_cut
        lo, hi = admissible_angle_interval(angle_axis.low, angle_axis.high, mu_for_cut)
        if (lo, hi) != (angle_axis.low, angle_axis.high):
            if strict:
                raise ConfigError(
                    f"`{ANGLE_KEY}` bounds [{angle_axis.low:g}, {angle_axis.high:g}] reach "
                    f"μ0·|tanφ| ≥ 1 at μ0 = {mu_for_cut:g} (eq. 7 undefined); Sobol indices need "
                    f"every point valid: use bounds within [{lo:.6g}, {hi:.6g}]",
                    key=ANGLE_KEY,
                )
            notes.append(
                f"`{ANGLE_KEY}` bounds cut to [{lo:.6g}, {hi:.6g}] so that μ0·|tanφ| ≤ "
                f"{EQ7_MARGIN:g} at μ0 = {mu_for_cut:g} (eq. 7)"
            )
        angle_bounds = (lo, hi)
    if mu_axis is not None and angle_axis is None:
        assert mu_axis.low is not None and mu_axis.high is not None
        tan_max = max_abs_tan(base_values(base, ANGLE_KEY))
        mu_max = EQ7_MARGIN / tan_max if tan_max > 0 else math.inf
        if mu_axis.low >= mu_max:
            raise ConfigError(
                f"`{MU0_KEY}` bounds [{mu_axis.low:g}, {mu_axis.high:g}] give μ0·|tanφ| ≥ 1 at "
                f"the cilia angles of the base robot (eq. 7 needs μ0 < {1 / tan_max:.6g})",
                key=MU0_KEY,
            )
        if mu_axis.high > mu_max:
            if strict:
                raise ConfigError(
                    f"`{MU0_KEY}` bounds [{mu_axis.low:g}, {mu_axis.high:g}] reach μ0·|tanφ| ≥ 1 "
                    f"(eq. 7 undefined); Sobol indices need every point valid: keep `high` "
                    f"below {mu_max:.6g}",
                    key=MU0_KEY,
                )
            notes.append(
                f"`{MU0_KEY}` upper bound cut to {mu_max:.6g} so that μ0·|tanφ| ≤ {EQ7_MARGIN:g} "
                "(eq. 7)"
            )

    angle_j = list(keys).index(ANGLE_KEY) if angle_axis is not None else None
    base_tan = max_abs_tan(base_values(base, ANGLE_KEY))
    points: list[dict[str, Any]] = []
    for row in np.atleast_2d(unit):
        point: dict[str, Any] = {}
        tan_max = base_tan
        if angle_j is not None and angle_axis is not None and angle_bounds is not None:
            # the angle first, so that μ0's bound can follow it
            cut = angle_axis.model_copy(update={"low": angle_bounds[0], "high": angle_bounds[1]})
            angle = canonical_value(ANGLE_KEY, _mapped(ANGLE_KEY, cut, row[angle_j]))
            point[ANGLE_KEY] = angle
            tan_max = abs(math.tan(math.radians(angle)))
        for j, key in enumerate(keys):
            if j == angle_j:
                continue
            axis = axes[key]
            if key == MU0_KEY and tan_max > 0.0:
                assert axis.low is not None and axis.high is not None
                high = max(axis.low, min(axis.high, EQ7_MARGIN / tan_max))
                axis = axis.model_copy(update={"high": high})
            point[key] = canonical_value(key, _mapped(key, axis, row[j]))
        points.append({key: point[key] for key in keys})
    return points, notes


def _mapped(key: str, axis: Axis, u: float) -> float:
    if axis.low == axis.high:
        return float(axis.low)  # type: ignore[arg-type]
    return float(to_value(key, axis, u))

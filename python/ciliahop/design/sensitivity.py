"""Variance-based sensitivity: Sobol first-order (S1) and total (ST) indices of metrics over
bounded parameters, by Saltelli's scheme with Jansen's estimators (SALib; Saltelli et al.
2010), bootstrap confidence intervals.

Inputs are independent and uniform on each axis's scale (linear or log). A box that reaches
μ0·|tanφ| ≥ 1 is refused rather than cut: a cut would make the inputs dependent, which the
estimators do not allow.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..config import Params
from ..errors import CiliahopError, ConfigError
from .backends import Backend, InProcessBackend
from .optimize import run_points
from .sampling import coupled_overrides
from .spec import DesignSpec, SensitivitySection
from .sweep import DEFAULT_BATCH_SIZE, apply_fixed, flat_params, run_id

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SensitivityError", "SobolResult", "analyse_spec", "saltelli_points", "sobol_indices"]

Array = npt.NDArray[np.float64]


class SensitivityError(CiliahopError):
    """Runs failed or gave non-finite metrics, so the indices cannot be estimated. `samples`
    holds every run."""

    def __init__(self, message: str, samples: pd.DataFrame) -> None:
        super().__init__(message)
        self.samples = samples


@dataclass
class SobolResult:
    """The Sobol indices of `analyse_spec` or `analyse_function`, with the runs behind them."""

    indices: pd.DataFrame
    """metric, parameter, S1, S1_conf, ST, ST_conf (conf: half-width of the interval)."""
    samples: pd.DataFrame | None
    """The runs (robot analyses only)."""
    confidence: float
    n: int
    """Base sample size N; N × (d + 2) evaluations."""


def saltelli_points(d: int, n: int, seed: int) -> Array:
    """Saltelli's N × (d + 2) points in [0, 1]^d (first and total orders only)."""
    from SALib.sample import sobol as sobol_sample

    problem = {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}
    return np.asarray(
        sobol_sample.sample(problem, n, calc_second_order=False, seed=seed), dtype=float
    )


def sobol_indices(
    Y: Array,
    names: Sequence[str],
    metrics: Sequence[str],
    *,
    n: int,
    confidence: float = 0.95,
    resamples: int = 200,
    seed: int = 0,
) -> pd.DataFrame:
    """S1 and ST of each column of `Y` (N × (d + 2) rows, in `saltelli_points` order)."""
    import pandas as pd
    from SALib.analyze import sobol as sobol_analyze

    d = len(names)
    problem = {"num_vars": d, "names": list(names), "bounds": [[0.0, 1.0]] * d}
    Y = np.asarray(Y, dtype=float).reshape(len(Y), -1)
    rows: list[dict[str, Any]] = []
    for j, metric in enumerate(metrics):
        y = Y[:, j]
        if not np.all(np.isfinite(y)) or np.ptp(y) == 0.0:
            # a constant metric has no variance to share out
            values = {
                "S1": np.full(d, np.nan),
                "S1_conf": np.full(d, np.nan),
                "ST": np.full(d, np.nan),
                "ST_conf": np.full(d, np.nan),
            }
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                values = sobol_analyze.analyze(
                    problem,
                    y,
                    calc_second_order=False,
                    num_resamples=resamples,
                    conf_level=confidence,
                    seed=seed,
                )
        for i, name in enumerate(names):
            rows.append(
                {
                    "metric": metric,
                    "parameter": name,
                    "S1": float(values["S1"][i]),
                    "S1_conf": float(values["S1_conf"][i]),
                    "ST": float(values["ST"][i]),
                    "ST_conf": float(values["ST_conf"][i]),
                }
            )
    return pd.DataFrame(rows)


def analyse_function(
    function: Callable[[Array], Array],
    names: Sequence[str],
    metrics: Sequence[str],
    options: SensitivitySection,
) -> SobolResult:
    """Indices of `function` (points (N, d) in [0, 1]^d → values (N, k)) on the unit cube."""
    U = saltelli_points(len(names), options.n, options.seed)
    Y = function(U)
    indices = sobol_indices(
        Y,
        names,
        metrics,
        n=options.n,
        confidence=options.confidence,
        resamples=options.resamples,
        seed=options.seed,
    )
    return SobolResult(indices, None, options.confidence, options.n)


def check_spec(spec: DesignSpec, base: Params) -> None:
    """Refuse, before any run, what `analyse_spec` would refuse."""
    _plan(spec, base)


def _plan(
    spec: DesignSpec, base: Params
) -> tuple[Params, list[str], list[str], list[dict[str, Any]], SensitivitySection]:
    options = spec.sensitivity or SensitivitySection()
    if spec.grid_keys:
        key = spec.grid_keys[0]
        raise spec.error(
            f"sensitivity varies bounded parameters only: give `{key}` `low` and `high`, or "
            "move it to [fixed]",
            "parameters",
            key,
            key=key,
        )
    keys = spec.bounded_keys
    if not keys:
        raise spec.error("[parameters] is empty: name the keys to analyse", key="parameters")
    metrics = list(options.metrics or spec.recorded_metrics)
    if options.metrics is None and spec.metrics is None and "duration_s" in metrics:
        metrics.remove("duration_s")  # every run's: no variance
    base = apply_fixed(spec, base)
    U = saltelli_points(len(keys), options.n, options.seed)
    try:
        points, _ = coupled_overrides(keys, spec.parameters, base, U, strict=True)
    except ConfigError as err:
        raise spec.error(err.message, "parameters", err.key or "", key=err.key) from None
    return base, keys, metrics, points, options


def analyse_spec(
    spec: DesignSpec,
    base: Params,
    *,
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
    progress: Callable[[int, int], object] | None = None,
) -> SobolResult:
    """Sobol indices of the spec's metrics over its bounded parameters, on the robot.

    Raises ConfigError for grid axes or a box reaching μ0·|tanφ| ≥ 1, before any run, and
    SensitivityError when a run fails (its `samples` hold every run)."""
    import pandas as pd

    base, keys, metrics, points, options = _plan(spec, base)

    own = backend is None
    backend = backend or InProcessBackend()
    try:
        if progress is not None:
            progress(0, len(points))
        outcomes = run_points(
            backend,
            base.to_dict(),
            points,
            spec.duration_s,
            spec.rate_hz,
            metrics,
            batch_size,
            progress=progress,
            batch=spec.batch_function,
        )
    finally:
        if own:
            backend.close()

    base_flat = flat_params(base)
    records = []
    for point, (status, error, values) in zip(points, outcomes, strict=True):
        records.append(
            {
                "run_id": run_id(base_flat, point, spec.duration_s, spec.rate_hz),
                **point,
                **dict(zip(metrics, values, strict=True)),
                "status": status,
                "error": error,
            }
        )
    samples = pd.DataFrame.from_records(records)
    # a point without a periodic gait keeps its long-run figures (`speed_m_s`)
    bad = samples[~samples["status"].isin(["ok", "no_gait"])]
    if len(bad):
        first = bad.iloc[0]
        raise SensitivityError(
            f"{len(bad)} of {len(samples)} runs did not succeed (the first: {first['status']}, "
            f"{first['error']}); Sobol indices need every run: narrow the bounds",
            samples,
        )
    Y = samples[metrics].to_numpy(dtype=float)
    nonfinite = [m for j, m in enumerate(metrics) if not np.all(np.isfinite(Y[:, j]))]
    if nonfinite:
        raise SensitivityError(
            f"`{nonfinite[0]}` is not finite in some runs (e.g. energy per metre without "
            "displacement, or a gait's figure where no periodic gait closed: `speed_m_s` has "
            "one at every point); leave it out of the sensitivity metrics or narrow the bounds",
            samples,
        )
    indices = sobol_indices(
        Y,
        keys,
        metrics,
        n=options.n,
        confidence=options.confidence,
        resamples=options.resamples,
        seed=options.seed,
    )
    return SobolResult(indices, samples, options.confidence, options.n)

"""Parameter tuning to a measured trajectory, the "reasonable parameter tuning" the paper
proposes for the remaining difference of Fig. 9.

The chosen config keys are tuned within their bounds to minimise the RMS difference between
simulated and measured X(t) (aligned as in `compare`): first globally by CMA-ES (Hansen's
`cma`; each generation is one `simulate_batch`), then locally by trust-region least squares
(`scipy.optimize.least_squares`) on the residuals. The standard errors are those of the
linearised least-squares problem at the optimum, cov = s² (JᵀJ)⁻¹ with s² the residual
variance and J the Jacobian of the residuals, which assumes independent measurement noise of
equal variance.

The Jacobian is taken by central differences over a finite step (1 % of each value by
default), not an infinitesimal one: X(t) of the model carries small wiggles in its parameters
(the timing of each landing shifts the phase of the next hop), of a few micrometres on the
default robot, and the data constrain the trend through them, not their local slope.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from .._io import atomic_path
from .._plain import json_text
from ..api import ConfigArg
from ..config import DEFAULT_PRESET, KEYS, Params, format_value, load_params
from ..design.backends import DEFAULT_BATCH_SIZE, Backend
from ..errors import CiliahopError, ConfigError, MeasurementError
from .compare import (
    Comparison,
    Trajectory,
    _check_align,
    compare_with_params,
    read_trajectory,
    simulate_at,
)

__all__ = ["FitResult", "FreeParameter", "fit_trajectory", "parse_free", "write_tuned_config"]

_FREE = re.compile(r"^\s*([^=\s]+)\s*=\s*([^:]+?)\s*:\s*(.+?)\s*$")


@dataclass(frozen=True)
class FreeParameter:
    """A config key tuned within [lo, hi]."""

    key: str
    lo: float
    hi: float

    def to_unit(self, value: float) -> float:
        return (value - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        return self.lo + float(u) * (self.hi - self.lo)


def parse_free(texts: Sequence[str], params: Params | None = None) -> list[FreeParameter]:
    """Parse "KEY=LO:HI" strings and check them against `params` (default Table I).

    Each key must be a numeric config key, named once, with LO < HI, and both bounds must be
    valid values of the key.

    Raises:
        ConfigError: naming the offending text, key or bound.
    """
    if not texts:
        raise ConfigError(
            "no free parameter: give at least one --free KEY=LO:HI "
            "(e.g. --free cilia.friction_mu0=0.1:0.35)",
            key="free",
        )
    base = params if params is not None else load_params()
    free: list[FreeParameter] = []
    for text in texts:
        match = _FREE.match(text)
        if not match:
            raise ConfigError(
                f'--free "{text}": must be KEY=LO:HI, e.g. cilia.friction_mu0=0.1:0.35',
                key="free",
                value=text,
            )
        key, lo_text, hi_text = match.groups()
        if key not in KEYS:
            # the config's own message names the closest key
            try:
                base.get(key)
            except ConfigError as err:
                raise ConfigError(f"--free {text}: {err.message}", key=key) from None
        bounds = []
        for label, raw in (("LO", lo_text), ("HI", hi_text)):
            try:
                value = float(raw)
            except ValueError:
                raise ConfigError(
                    f'--free {text}: {label} "{raw}" is not a number', key=key, value=raw
                ) from None
            if not math.isfinite(value):
                raise ConfigError(f"--free {text}: {label} must be finite", key=key, value=raw)
            bounds.append(value)
        lo, hi = bounds
        if not lo < hi:
            raise ConfigError(
                f"--free {text}: LO = {format_value(lo)} must be below HI = {format_value(hi)}",
                key=key,
                value=(lo, hi),
            )
        current = base.get(key)
        if isinstance(current, bool) or not isinstance(current, (int, float)):
            shown = format_value(current) if current is not None else "unset (a per-cilium list)"
            raise ConfigError(
                f"--free {text}: `{key}` = {shown} is not a single number that can be tuned",
                key=key,
                value=current,
            )
        if isinstance(current, int):
            raise ConfigError(
                f"--free {text}: `{key}` is an integer; only real-valued keys can be tuned",
                key=key,
                value=current,
            )
        if key == "body.x0_m":
            raise ConfigError(
                f"--free {text}: `body.x0_m` cannot be tuned: the simulated X is shifted onto "
                "the measured start (see --align), which leaves X_G0 without effect",
                key=key,
            )
        if any(f.key == key for f in free):
            raise ConfigError(f"--free names `{key}` twice", key=key)
        for value in (lo, hi):
            try:
                base.with_overrides({key: value})
            except ConfigError as err:
                raise ConfigError(
                    f"--free {text}: bound {format_value(value)}: {err.message}",
                    key=key,
                    value=value,
                ) from None
        free.append(FreeParameter(key, lo, hi))
    return free


@dataclass
class FitResult:
    """The outcome of `fit_trajectory`.

    Attributes:
        free: the tuned keys and their bounds.
        initial: the starting value of each key (the configured one, or the middle of its
            bounds when the configured one lies outside them).
        values: the fitted values.
        stderr: their standard errors (NaN when the Jacobian is singular).
        correlation: the correlation matrix of the estimates.
        at_bound: whether each value ended at a bound (its standard error is then a guess).
        before, after: the comparisons with the configured and the tuned parameters.
        tuned: the tuned parameters.
        evaluations: simulations run (global stage, polish and Jacobian).
        history: the best RMS X difference (m) after each CMA-ES generation.
        residual_std_m: s, the residual standard deviation at the optimum (m).
    """

    free: list[FreeParameter]
    initial: npt.NDArray[np.float64]
    values: npt.NDArray[np.float64]
    stderr: npt.NDArray[np.float64]
    correlation: npt.NDArray[np.float64]
    at_bound: list[bool]
    before: Comparison
    after: Comparison
    tuned: Params
    evaluations: int
    history: list[float] = field(default_factory=list)
    residual_std_m: float = math.nan

    def params_dict(self) -> dict[str, dict[str, Any]]:
        """{key: {"value", "stderr", "initial", "lo", "hi", "at_bound"}}."""
        return {
            f.key: {
                "value": float(v),
                "stderr": float(s),
                "initial": float(i),
                "lo": f.lo,
                "hi": f.hi,
                "at_bound": bool(b),
            }
            for f, v, s, i, b in zip(
                self.free, self.values, self.stderr, self.initial, self.at_bound, strict=True
            )
        }

    def as_dict(self) -> dict[str, Any]:
        """The report of `ciliahop fit --json`: the law, the parameters, the comparisons
        before and after and the fit's figures."""
        return {
            "contact_law": self.before.params.contact.law,
            "params": self.params_dict(),
            "rmse_x_m": self.after.rmse_x_m,
            "before": self.before.metrics(),
            "after": self.after.metrics(),
            "correlation": self.correlation.tolist(),
            "residual_std_m": self.residual_std_m,
            "evaluations": self.evaluations,
            "generations": len(self.history),
        }

    def to_json(self) -> str:
        """`as_dict` as strict JSON (what `ciliahop fit --json` prints)."""
        return json_text(self.as_dict())


class _Objective:
    """Residuals of simulated minus measured X at unit-scaled parameters u ∈ [0, 1]^p."""

    def __init__(
        self,
        measured: Trajectory,
        base: Params,
        free: list[FreeParameter],
        align: str,
        backend: Backend | None = None,
        batch_size: int = DEFAULT_BATCH_SIZE,
    ) -> None:
        self.measured = measured
        self.base = base
        self.free = free
        self.align = align
        self.backend = backend
        self.batch_size = batch_size
        self.evaluations = 0
        self.best: tuple[float, npt.NDArray[np.float64]] | None = None  # (RMS, u) so far

    def params(self, u: npt.ArrayLike) -> Params:
        values = {f.key: f.from_unit(x) for f, x in zip(self.free, np.ravel(u), strict=True)}
        return self.base.with_overrides(values)

    def residuals(self, points: Sequence[npt.ArrayLike]) -> list[npt.NDArray[np.float64] | None]:
        """The aligned residual vectors of several points, simulated in one batch; the offset
        of the alignment is profiled out (removed), as in `compare`."""
        runs = simulate_at(
            self.measured,
            [self.params(u) for u in points],
            backend=self.backend,
            batch_size=self.batch_size,
        )
        self.evaluations += len(points)
        out: list[npt.NDArray[np.float64] | None] = []
        for run in runs:
            if run is None:
                out.append(None)
                continue
            d = run["x_m"] - self.measured.x_m
            out.append(d - (d[0] if self.align == "first" else d.mean()))
        return out

    def jacobian(self, u: npt.NDArray[np.float64], step: float) -> npt.NDArray[np.float64]:
        """Central differences over ±`step` of each value (clipped to the bounds), in unit
        coordinates; one batch of 2p runs."""
        points, widths = [], []
        for j, f in enumerate(self.free):
            value = f.from_unit(u[j])
            h = step * max(abs(value), 1e-3 * (f.hi - f.lo)) / (f.hi - f.lo)
            up, down = u.copy(), u.copy()
            up[j] = min(1.0, u[j] + h)
            down[j] = max(0.0, u[j] - h)
            points += [up, down]
            widths.append(up[j] - down[j])
        runs = self.residuals(points)
        columns = []
        for j in range(len(self.free)):
            plus, minus = runs[2 * j], runs[2 * j + 1]
            if plus is None or minus is None:
                raise CiliahopError(
                    f"the simulation failed next to `{self.free[j].key}` = "
                    f"{format_value(self.free[j].from_unit(u[j]))} while taking the Jacobian"
                )
            columns.append((plus - minus) / widths[j])
        return np.column_stack(columns)


MIN_FIT_DURATION_S = 2.0
"""The shortest trajectory a fit accepts (s): more than one hop of the paper's robot (about
1.4 s), so that the hop length and timing constrain the parameters."""

MIN_MOTION_M = 1e-6
"""The least travel of X (peak to peak, m) a fit accepts: below it the data hold no motion for
any parameter to explain."""


class FitInterrupted(CiliahopError):
    """Ctrl-C during a fit: `tuned` holds the best parameters found so far (None before the
    first generation), `evaluations` the simulations run, `rmse_x_m` their cost."""

    def __init__(self, tuned: Params | None, evaluations: int, rmse_x_m: float) -> None:
        super().__init__(f"fit interrupted (Ctrl-C) after {evaluations} simulations")
        self.tuned = tuned
        self.evaluations = evaluations
        self.rmse_x_m = rmse_x_m


def check_fittable(measured: Trajectory, free: Sequence[FreeParameter]) -> None:
    """Refuse, before any simulation, data that cannot determine the free parameters: too
    short, too few samples for the number of parameters, or no motion."""
    n, p = measured.t_s.shape[0], len(free)
    file = measured.path
    last = None if measured.lines is None else int(measured.lines[-1])
    if measured.duration_s < MIN_FIT_DURATION_S:
        raise MeasurementError(
            f"the trajectory covers {measured.duration_s:.6g} s; a fit needs at least "
            f"{MIN_FIT_DURATION_S:g} s (more than one hop, about 1.4 s for the paper's robot)",
            key="t_s",
            value=measured.duration_s,
            file=file,
            line=last,
        )
    needed = max(10 * (p + 1), 16)
    if n < needed:
        raise MeasurementError(
            f"the trajectory has {n} samples; a fit of {p} parameter(s) needs at least {needed}",
            key="t_s",
            value=n,
            file=file,
            line=last,
        )
    travel = float(np.ptp(measured.x_m))
    if not travel >= MIN_MOTION_M:
        raise MeasurementError(
            f"column `x_m` moves by only {travel:.3g} m over the trajectory: motionless data "
            f"(under {MIN_MOTION_M:g} m) cannot determine any parameter",
            key="x_m",
            value=travel,
            file=file,
        )


def fit_trajectory(
    measured: Trajectory | str | os.PathLike[str],
    free: Sequence[FreeParameter] | Sequence[str],
    *,
    preset: str | None = DEFAULT_PRESET,
    config: ConfigArg = None,
    overrides: Mapping[str, Any] | None = None,
    popsize: int = 8,
    generations: int = 20,
    sigma0: float = 0.25,
    seed: int = 1,
    polish: bool = True,
    jacobian_step: float = 0.01,
    cutoff_hz: float = 2.0,
    align: str = "fit",
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> FitResult:
    """Tune config keys within bounds to a measured X(t).

    Args:
        measured: a `Trajectory` or a CSV file for `read_trajectory`.
        free: `FreeParameter`s or "KEY=LO:HI" strings.
        preset, config, overrides: the robot to start from, as for `ciliahop.simulate`.
        popsize: CMA-ES population (simulations per generation).
        generations: CMA-ES generations (the global stage's budget is popsize × generations).
        sigma0: CMA-ES initial step, as a fraction of each bound interval.
        seed: CMA-ES random seed (the fit is deterministic for a given seed).
        polish: run the local least-squares stage after CMA-ES.
        jacobian_step: the central-difference step, as a fraction of each value.
        cutoff_hz: the Butterworth cutoff of the velocity metrics (Hz).
        align: "fit" or "first" (see `compare.ALIGN_MODES`).
        backend: where each generation's batch runs (`ciliahop.design.backends`); None:
            this process. The fit is the same on every back end.
        batch_size: runs per batch (one Dask task).

    Returns:
        The `FitResult`.

    Raises:
        ConfigError: for a bad free parameter, budget or option.
    """
    import cma

    _check_align(align)
    if not isinstance(measured, Trajectory):
        measured = read_trajectory(measured)
    base = load_params(preset, config, overrides)
    # `free` is all strings or all FreeParameters (the signature's two sequences)
    free_list: list[FreeParameter] = (
        parse_free(cast("Sequence[str]", free), base)
        if not free or isinstance(free[0], str)
        else list(cast("Sequence[FreeParameter]", free))
    )
    for name, value in (("popsize", popsize), ("generations", generations)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"`{name}` = {value!r}: must be an integer ≥ 1", key=name)
    if not (math.isfinite(sigma0) and 0.0 < sigma0 <= 1.0):
        raise ConfigError(f"`sigma0` = {sigma0!r}: must be in (0, 1]", key="sigma0")
    if popsize < 2:
        raise ConfigError(f"`popsize` = {popsize}: CMA-ES needs at least 2", key="popsize")
    if not (math.isfinite(jacobian_step) and 0.0 < jacobian_step < 0.5):
        raise ConfigError(
            f"`jacobian_step` = {jacobian_step!r}: must be in (0, 0.5)", key="jacobian_step"
        )
    check_fittable(measured, free_list)
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ConfigError(
            f"`batch_size` = {batch_size!r}: must be an integer ≥ 1", key="batch_size"
        )
    before = compare_with_params(measured, base, cutoff_hz=cutoff_hz, align=align, backend=backend)
    objective = _Objective(measured, base, free_list, align, backend, batch_size)

    initial: list[float] = []
    for f in free_list:
        start = float(base.get(f.key))
        initial.append(start if f.lo <= start <= f.hi else 0.5 * (f.lo + f.hi))
    u0 = np.asarray([f.to_unit(v) for f, v in zip(free_list, initial, strict=True)])

    # global stage: CMA-ES in unit coordinates, each generation one batch; pycma does not
    # run in one dimension, so a single parameter gets a second coordinate that is ignored
    p = len(free_list)
    dims = max(p, 2)
    strategy = cma.CMAEvolutionStrategy(
        u0.tolist() + [0.5] * (dims - p),
        sigma0,
        {
            "bounds": [[0.0] * dims, [1.0] * dims],
            "popsize": popsize,
            "seed": seed,
            "maxiter": generations,
            "verbose": -9,
        },
    )
    best_u, best_cost = u0.copy(), math.inf
    history: list[float] = []
    try:
        return _search(
            strategy,
            objective,
            measured,
            free_list,
            initial,
            before,
            history,
            p,
            polish,
            jacobian_step,
            cutoff_hz,
            align,
            best_u,
            best_cost,
        )
    except KeyboardInterrupt:
        best = objective.best
        tuned = None if best is None else objective.params(best[1])
        cost = math.inf if best is None else best[0]
        raise FitInterrupted(tuned, objective.evaluations, cost) from None


def _search(
    strategy: Any,
    objective: _Objective,
    measured: Trajectory,
    free_list: list[FreeParameter],
    initial: list[float],
    before: Any,
    history: list[float],
    p: int,
    polish: bool,
    jacobian_step: float,
    cutoff_hz: float,
    align: str,
    best_u: npt.NDArray[np.float64],
    best_cost: float,
) -> FitResult:
    from scipy import optimize

    while not strategy.stop():
        population = strategy.ask()
        residuals = objective.residuals([np.asarray(u)[:p] for u in population])
        costs = [math.sqrt(float(np.mean(r**2))) if r is not None else math.inf for r in residuals]
        finite = [c for c in costs if math.isfinite(c)]
        # a failed run is penalised above every run that worked
        penalty = 10.0 * max(finite) if finite else 1.0
        strategy.tell(population, [c if math.isfinite(c) else penalty for c in costs])
        k = int(np.argmin(costs))
        if costs[k] < best_cost:
            best_cost, best_u = costs[k], np.asarray(population[k], dtype=float)[:p]
            objective.best = (best_cost, best_u)
        history.append(best_cost)
    if not math.isfinite(best_cost):
        raise CiliahopError("every simulation of the global stage failed; narrow the bounds")

    # local stage: Gauss-Newton (trust region) on the residuals from the CMA-ES best
    u_best = np.clip(best_u, 0.0, 1.0)
    if polish:

        def fun(u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            (r,) = objective.residuals([u])
            if r is None:
                return np.full(measured.x_m.shape, 1e3 * best_cost)
            return r

        def jac(u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            return objective.jacobian(np.asarray(u, float), jacobian_step)

        solution = optimize.least_squares(
            fun,
            u_best,
            jac=jac,
            bounds=(0.0, 1.0),
            method="trf",
            x_scale=1.0,
            max_nfev=30,
            xtol=1e-8,
            ftol=1e-10,
        )
        cost = math.sqrt(float(np.mean(solution.fun**2)))
        if cost <= best_cost:
            u_best, best_cost = np.asarray(solution.x, dtype=float), cost

    values = np.asarray([f.from_unit(x) for f, x in zip(free_list, u_best, strict=True)])
    tuned = objective.params(u_best)
    (r,) = objective.residuals([u_best])
    if r is None:
        raise CiliahopError("the simulation failed at the optimum; narrow the bounds")
    jacobian = objective.jacobian(u_best, jacobian_step)
    scale = np.asarray([f.hi - f.lo for f in free_list])
    jacobian_physical = jacobian / scale  # d residual / d value
    dof = max(1, r.shape[0] - p - 1)  # one more for the profiled offset
    variance = float(r @ r) / dof
    try:
        cov = variance * np.linalg.inv(jacobian_physical.T @ jacobian_physical)
        stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        with np.errstate(invalid="ignore", divide="ignore"):
            correlation = cov / np.outer(stderr, stderr)
    except np.linalg.LinAlgError:
        stderr = np.full(p, math.nan)
        correlation = np.full((p, p), math.nan)
    at_bound = [bool(x <= 1e-6 or x >= 1.0 - 1e-6) for x in u_best]
    after = compare_with_params(
        measured, tuned, cutoff_hz=cutoff_hz, align=align, backend=objective.backend
    )
    return FitResult(
        free=free_list,
        initial=np.asarray(initial),
        values=values,
        stderr=stderr,
        correlation=correlation,
        at_bound=at_bound,
        before=before,
        after=after,
        tuned=tuned,
        evaluations=objective.evaluations,
        history=history,
        residual_std_m=math.sqrt(variance),
    )


def write_tuned_config(fit: FitResult, path: str | os.PathLike[str]) -> Path:
    """Write the tuned parameters as a complete TOML config (`--config` reads it back), headed
    by the fitted values with their standard errors."""
    lines = ["# Tuned by `ciliahop fit` to " + fit.before.measured.name + ":"]
    for f, value, se in zip(fit.free, fit.values, fit.stderr, strict=True):
        lines.append(f"#   {f.key} = {value:.8g} ± {se:.2g} (bounds {f.lo:g} to {f.hi:g})")
    lines.append(
        f"#   RMS X difference {fit.before.rmse_x_m * 1e3:.4g} mm before, "
        f"{fit.after.rmse_x_m * 1e3:.4g} mm after"
    )
    text = "\n".join(lines) + "\n" + fit.tuned.to_toml()
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target

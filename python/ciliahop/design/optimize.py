"""Optimisation of the robot over bounded config keys: CMA-ES for one objective (Hansen's `cma`),
NSGA-II for several (pymoo, Deb et al. 2002), with metric constraints.

The algorithms see a unit cube [0, 1]^d: `coupled_overrides` maps it onto the bounds, with eq. 7's
μ0·|tanφ| < 1 kept by construction, and each generation runs as batches on the chosen back end.
Constraints are inequality limits on metrics; a failed or invalid run counts as infeasible.
CMA-ES ranks an infeasible point below every feasible one (by its violation); NSGA-II uses
Deb's feasibility rules on the violations directly.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .._plain import plain
from ..config import Params
from ..errors import ConfigError
from .backends import Backend, InProcessBackend, run_batch, split_batches
from .sampling import coupled_overrides
from .spec import Constraint, DesignSpec, Objective, digest
from .sweep import DEFAULT_BATCH_SIZE, apply_fixed, flat_params, run_id

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "Evaluation",
    "OptimizationResult",
    "RobotProblem",
    "UnitProblem",
    "cmaes",
    "nsga2",
    "optimize_spec",
    "pareto_mask",
    "random_search",
]

Array = npt.NDArray[np.float64]


@dataclass
class Evaluation:
    """Outcomes of n points: `F` (n, m) objectives to minimise, `G` (n, k) constraint values
    (≤ 0 is feasible), `ok` (n,) whether the run succeeded with finite objectives."""

    F: Array
    G: Array
    ok: npt.NDArray[np.bool_]

    @property
    def feasible(self) -> npt.NDArray[np.bool_]:
        return self.ok & np.all(self.G <= 0.0, axis=1)

    @property
    def violation(self) -> Array:
        return np.sum(np.maximum(self.G, 0.0), axis=1)


@dataclass
class UnitProblem:
    """An optimisation problem on [0, 1]^dim: `evaluate` takes points (n, dim)."""

    dim: int
    n_obj: int
    n_constr: int
    evaluate: Callable[[Array], Evaluation]


@dataclass
class History:
    """Every evaluated point, in order, with its generation."""

    U: list[Array] = field(default_factory=list)
    F: list[Array] = field(default_factory=list)
    G: list[Array] = field(default_factory=list)
    ok: list[npt.NDArray[np.bool_]] = field(default_factory=list)
    generation: list[npt.NDArray[np.int64]] = field(default_factory=list)

    def add(self, U: Array, ev: Evaluation, generation: int) -> None:
        self.U.append(np.asarray(U, dtype=float))
        self.F.append(ev.F)
        self.G.append(ev.G)
        self.ok.append(ev.ok)
        self.generation.append(np.full(len(U), generation, dtype=np.int64))

    def arrays(self) -> tuple[Array, Evaluation, npt.NDArray[np.int64]]:
        if not self.U:
            raise ValueError("no evaluations")
        ev = Evaluation(np.vstack(self.F), np.vstack(self.G), np.concatenate(self.ok))
        return np.vstack(self.U), ev, np.concatenate(self.generation)


def _generations(evaluations: int, population: int) -> int:
    return max(1, evaluations // population)


def cmaes(
    problem: UnitProblem,
    *,
    evaluations: int,
    population: int,
    seed: int = 0,
    sigma0: float = 0.25,
    x0: Sequence[float] | None = None,
    on_generation: Callable[[int, History], object] | None = None,
) -> History:
    """Minimise the single objective of `problem` with CMA-ES in the unit cube (bounds handled
    by pycma's BoundTransform), `population` points per generation, for
    evaluations // population generations or until CMA-ES converges."""
    import cma

    if problem.n_obj != 1:
        raise ValueError("CMA-ES optimises one objective")
    history = History()
    options = {
        "bounds": [0.0, 1.0],
        "popsize": population,
        "seed": seed + 1,  # pycma takes 0 as "seed from the clock"
        "verbose": -9,
        "maxfevals": evaluations,
        "tolfun": 0.0,  # the budget ends the run, not a plateau of a noisy objective
        "tolflatfitness": 10**9,
    }
    start = list(x0) if x0 is not None else [0.5] * problem.dim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycma warns for one dimension and on its own stops
        es = cma.CMAEvolutionStrategy(start, sigma0, options)
        worst = -math.inf
        for generation in range(_generations(evaluations, population)):
            if es.stop():
                break
            X = es.ask()
            U = np.clip(np.asarray(X, dtype=float), 0.0, 1.0)
            ev = problem.evaluate(U)
            history.add(U, ev, generation)
            f = ev.F[:, 0]
            feasible = ev.feasible
            if np.any(feasible):
                worst = max(worst, float(np.max(f[feasible])))
            # infeasible below every feasible point, ranked by violation; failed runs last
            floor = (worst if math.isfinite(worst) else 0.0) + 1.0
            fitness = np.where(feasible, f, floor + np.where(ev.ok, ev.violation, 1e12))
            es.tell(X, fitness.tolist())
            if on_generation is not None:
                on_generation(generation, history)
    return history


def nsga2(
    problem: UnitProblem,
    *,
    evaluations: int,
    population: int,
    seed: int = 0,
    on_generation: Callable[[int, History], object] | None = None,
) -> History:
    """Minimise the objectives of `problem` with NSGA-II (pymoo), `population` points per
    generation for evaluations // population generations. A failed run is infeasible."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem
    from pymoo.termination import get_termination

    history = History()
    inner = Problem(
        n_var=problem.dim,
        n_obj=problem.n_obj,
        n_ieq_constr=problem.n_constr + 1,  # the last: the run succeeded
        xl=np.zeros(problem.dim),
        xu=np.ones(problem.dim),
    )
    algorithm = NSGA2(pop_size=population)
    algorithm.setup(
        inner,
        termination=get_termination("n_gen", _generations(evaluations, population)),
        seed=seed,
        verbose=False,
    )
    generation = 0
    while algorithm.has_next():
        pop = algorithm.ask()
        U = np.clip(np.asarray(pop.get("X"), dtype=float), 0.0, 1.0)
        ev = problem.evaluate(U)
        history.add(U, ev, generation)
        F = np.where(ev.ok[:, None], ev.F, 0.0)
        G = np.hstack([np.where(ev.ok[:, None], ev.G, 1.0), (~ev.ok).astype(float)[:, None]])
        Evaluator().eval(StaticProblem(inner, F=F, G=G), pop)
        algorithm.tell(infills=pop)
        if on_generation is not None:
            on_generation(generation, history)
        generation += 1
    return history


def random_search(
    problem: UnitProblem,
    *,
    evaluations: int,
    population: int,
    seed: int = 0,
    on_generation: Callable[[int, History], object] | None = None,
) -> History:
    """Uniform random points, `population` per generation: the baseline for the others."""
    history = History()
    rng = np.random.default_rng(seed)
    for generation in range(_generations(evaluations, population)):
        U = rng.random((population, problem.dim))
        history.add(U, problem.evaluate(U), generation)
        if on_generation is not None:
            on_generation(generation, history)
    return history


def pareto_mask(F: Array, feasible: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """The feasible points no other feasible point dominates (all objectives minimised);
    of equal points, the first."""
    mask = np.zeros(len(F), dtype=bool)
    candidates = np.flatnonzero(feasible)
    for i in candidates:
        others = F[candidates]
        dominated = np.any(np.all(others <= F[i], axis=1) & np.any(others < F[i], axis=1))
        if dominated:
            continue
        earlier = candidates[candidates < i]
        if np.any(np.all(F[earlier] == F[i], axis=1)):
            continue
        mask[i] = True
    return mask


# ---------------------------------------------------------------------------------------------
# The robot.


def _metrics_needed(spec: DesignSpec) -> list[str]:
    assert spec.optimize is not None
    names: list[str] = list(spec.metrics or [])
    wanted = [o.metric for o in spec.optimize.objectives]
    wanted += [c.metric for c in spec.optimize.constraints]
    for metric in wanted:
        if metric not in names:
            names.append(metric)
    return names


def _loss(objective: Objective, value: Array) -> Array:
    return -value if objective.goal == "max" else value


def _constraint_values(constraint: Constraint, value: Array) -> list[Array]:
    # normalised by the limit, so that violations of different units add up fairly
    out = []
    if constraint.max is not None:
        scale = abs(constraint.max) or 1.0
        out.append((value - constraint.max) / scale)
    if constraint.min is not None:
        scale = abs(constraint.min) or 1.0
        out.append((constraint.min - value) / scale)
    return out


class RobotProblem(UnitProblem):
    """The spec's [optimize] problem on the robot: each evaluation is a batch of runs on
    `backend`, recorded (parameters, metrics, status) for the history."""

    def __init__(
        self,
        spec: DesignSpec,
        base: Params,
        *,
        backend: Backend | None = None,
        batch_size: int = DEFAULT_BATCH_SIZE,
    ) -> None:
        """Check the problem (before any run: without a `backend` it can only be checked)."""
        if spec.optimize is None:
            raise spec.error("the spec has no [optimize] section", key="optimize")
        if spec.grid_keys:
            key = spec.grid_keys[0]
            raise spec.error(
                f"optimize varies bounded parameters only: give `{key}` `low` and `high`, or "
                "move it to [fixed]",
                "parameters",
                key,
                key=key,
            )
        if not spec.parameters:
            raise spec.error("[parameters] is empty: name the keys to optimise", key="parameters")
        self.spec = spec
        self.base = apply_fixed(spec, base)
        self.keys = spec.bounded_keys
        self.backend = backend
        self.batch_size = batch_size
        self.metrics = _metrics_needed(spec)
        self.objectives = spec.optimize.objectives
        self.constraints = spec.optimize.constraints
        self.base_flat = flat_params(self.base)
        self.base_dict = self.base.to_dict()
        try:
            _, self.notes = coupled_overrides(
                self.keys,
                spec.parameters,
                self.base,
                np.full((1, len(self.keys)), 0.5),
                strict=False,
            )
        except ConfigError as err:
            key = err.key or ""
            raise spec.error(err.message, "parameters", key, key=key) from None
        n_constr = sum((c.max is not None) + (c.min is not None) for c in self.constraints)
        self.records: list[dict[str, Any]] = []
        super().__init__(len(self.keys), len(self.objectives), n_constr, self.evaluate)

    def evaluate(self, U: Array) -> Evaluation:
        if self.backend is None:
            raise ValueError("RobotProblem needs a backend to evaluate")
        points, _ = coupled_overrides(self.keys, self.spec.parameters, self.base, U, strict=False)
        outcomes = run_points(
            self.backend,
            self.base_dict,
            points,
            self.spec.duration_s,
            self.spec.rate_hz,
            self.metrics,
            self.batch_size,
            batch=self.spec.batch_function,
        )
        n = len(points)
        values = {m: np.full(n, np.nan) for m in self.metrics}
        ok = np.zeros(n, dtype=bool)
        for i, (status, error, metric_values) in enumerate(outcomes):
            # a point without a periodic gait still has its long-run figures (`speed_m_s`)
            ok[i] = status in ("ok", "no_gait")
            for m, v in zip(self.metrics, metric_values, strict=True):
                values[m][i] = np.nan if v is None else float(v)
            self.records.append(
                {
                    "run_id": run_id(
                        self.base_flat, points[i], self.spec.duration_s, self.spec.rate_hz
                    ),
                    **points[i],
                    **{m: metric_values[j] for j, m in enumerate(self.metrics)},
                    "status": status,
                    "error": error,
                }
            )
        F = np.column_stack([_loss(o, values[o.metric]) for o in self.objectives])
        G_columns = [g for c in self.constraints for g in _constraint_values(c, values[c.metric])]
        G = np.column_stack(G_columns) if G_columns else np.zeros((n, 0))
        ok &= np.all(np.isfinite(F), axis=1) & np.all(np.isfinite(G), axis=1)
        return Evaluation(F, G, ok)


def run_points(
    backend: Backend,
    base_dict: dict[str, Any],
    points: Sequence[dict[str, Any]],
    duration_s: float | None,
    rate_hz: float,
    metrics: Sequence[str],
    batch_size: int,
    progress: Callable[[int, int], object] | None = None,
    batch: Callable[..., Any] = run_batch,
) -> list[tuple[str, str | None, list[Any]]]:
    """Outcomes of `points` in their order, run as batches on `backend`; `progress` is called
    with (runs done, runs) as batches complete."""
    size = split_batches(len(points), batch_size, backend.parallel_batches)
    tasks = []
    for start in range(0, len(points), size):
        chunk = list(points[start : start + size])
        tag = f"points-{start}-{digest([duration_s, rate_hz, list(metrics), chunk], 20)}"
        tasks.append((tag, (base_dict, chunk, duration_s, rate_hz, list(metrics))))
    starts = {tag: int(tag.split("-")[1]) for tag, _ in tasks}
    outcomes: list[Any] = [None] * len(points)
    done = 0
    for tag, result in backend.imap_unordered(batch, tasks):
        start = starts[tag]
        outcomes[start : start + len(result)] = result
        done += len(result)
        if progress is not None:
            progress(done, len(points))
    return outcomes


@dataclass
class OptimizationResult:
    """The history of an optimisation and its best design (one objective) or Pareto set."""

    spec: DesignSpec
    base: Params
    algorithm: str
    history: pd.DataFrame
    """One row per evaluation: evaluation, generation, run_id, parameters, metrics, status,
    error, feasible, and `best` or `pareto`."""
    best: list[int]
    """Rows of the best design (one objective) or of the Pareto set, sorted by the first
    objective."""
    notes: list[str]

    @property
    def algorithm_name(self) -> str:
        """The algorithm's name as printed: "CMA-ES", "NSGA-II" or "random search"."""
        return _ALGORITHMS.get(self.algorithm, self.algorithm)

    def design(self, row: int) -> Params:
        """The parameters of evaluation `row` of `history`: `base` with its point applied."""
        point = {k: self.history.at[row, k] for k in self.spec.bounded_keys}
        return self.base.with_overrides({k: plain(v) for k, v in point.items()})


_ALGORITHMS = {"cmaes": "CMA-ES", "nsga2": "NSGA-II", "random": "random search"}


def optimize_spec(
    spec: DesignSpec,
    base: Params,
    *,
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
    algorithm: str | None = None,
    on_generation: Callable[[int, int, int], object] | None = None,
) -> OptimizationResult:
    """Run the spec's [optimize] problem.

    Args:
        spec: a spec with [parameters] (bounds) and [optimize].
        base: the robot (the spec's [fixed] is applied on top).
        backend: where the runs execute; in-process when None.
        algorithm: "cmaes", "nsga2" or "random", overriding the spec's.
        on_generation: called with (generation, evaluations so far, budget).
    """
    own = backend is None
    backend = backend or InProcessBackend()
    try:
        problem = RobotProblem(spec, base, backend=backend, batch_size=batch_size)
        options = spec.optimize
        assert options is not None
        method = algorithm or options.method
        budget = _generations(options.evaluations, options.population) * options.population

        def report(generation: int, history: History) -> None:
            if on_generation is not None:
                on_generation(generation, sum(len(u) for u in history.U), budget)

        common = {
            "evaluations": options.evaluations,
            "population": options.population,
            "seed": options.seed,
            "on_generation": report,
        }
        if method == "cmaes":
            history = cmaes(problem, sigma0=options.sigma0, **common)  # type: ignore[arg-type]
        elif method == "nsga2":
            history = nsga2(problem, **common)  # type: ignore[arg-type]
        elif method == "random":
            history = random_search(problem, **common)  # type: ignore[arg-type]
        else:
            raise ConfigError(f'unknown algorithm "{method}" (valid: cmaes, nsga2, random)')
    finally:
        if own:
            backend.close()
    return _result(spec, problem, history, method)


def _result(
    spec: DesignSpec, problem: RobotProblem, history: History, method: str
) -> OptimizationResult:
    import pandas as pd

    _, ev, generation = history.arrays()
    frame = pd.DataFrame.from_records(problem.records)
    frame.insert(0, "generation", generation)
    frame.insert(0, "evaluation", np.arange(len(frame)))
    feasible = ev.feasible
    frame["feasible"] = feasible
    if len(problem.objectives) == 1:
        best: list[int] = []
        if np.any(feasible):
            best = [int(np.flatnonzero(feasible)[np.argmin(ev.F[feasible, 0])])]
        frame["best"] = np.isin(np.arange(len(frame)), best)
    else:
        mask = pareto_mask(ev.F, feasible)
        best = sorted(np.flatnonzero(mask).tolist(), key=lambda i: ev.F[i, 0])
        frame["pareto"] = mask
    return OptimizationResult(spec, problem.base, method, frame, best, problem.notes)


# ---------------------------------------------------------------------------------------------
# Outputs.

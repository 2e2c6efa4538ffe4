"""Plots of design results, drawn on Agg figures (no display, the caller's backend untouched):
a metric against one swept parameter or as a heat map over two, the Pareto front, the
convergence of a single-objective search, and Sobol indices as bars.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

from .._figures import add_grid, new_figure, save_png
from ..config import KEYS, key_info
from ..units import unit_of

if TYPE_CHECKING:
    import pandas as pd

    from .optimize import OptimizationResult

__all__ = ["plot_convergence", "plot_pareto", "plot_sensitivity", "plot_sweep"]

# an axis with at most this many distinct values is drawn per value, not binned
_MAX_LEVELS = 40


def label(name: str) -> str:
    """A config key or metric with its unit: "cilia.angle_deg (deg)"."""
    unit = key_info(name).unit if name in KEYS else unit_of(name)
    return f"{name} ({unit})" if unit and unit not in ("–", "state units") else name


def _figure(width: float = 7.5, height: float = 5.0) -> Figure:
    return new_figure(width, height, dpi=120)


def _numeric(series: pd.Series) -> bool:
    return series.dtype.kind in "fiub"


def _levels(values: npt.NDArray[Any]) -> npt.NDArray[Any] | None:
    """The distinct values when few enough to draw one by one, else None."""
    unique = np.unique(values)
    return unique if len(unique) <= _MAX_LEVELS else None


def _edges(
    values: npt.NDArray[np.float64], levels: npt.NDArray[Any] | None, bins: int, log: bool
) -> npt.NDArray[np.float64]:
    """Cell edges: halfway between levels, or `bins` equal cells (equal in log for `log`)."""
    if levels is not None and len(levels) > 1:
        levels = levels.astype(float)
        mids = np.sqrt(levels[1:] * levels[:-1]) if log else (levels[1:] + levels[:-1]) / 2
        first = levels[0] ** 2 / mids[0] if log else 2 * levels[0] - mids[0]
        last = levels[-1] ** 2 / mids[-1] if log else 2 * levels[-1] - mids[-1]
        return np.concatenate([[first], mids, [last]])
    if levels is not None:  # one level: a cell around it
        v = float(levels[0])
        return np.array([v * 0.9, v * 1.1]) if log else np.array([v - 0.5, v + 0.5])
    lo, hi = float(np.min(values)), float(np.max(values))
    return np.geomspace(lo, hi, bins + 1) if log else np.linspace(lo, hi, bins + 1)


def _excluded_note(frame: pd.DataFrame, metric: str) -> str:
    status = frame["status"].to_numpy()
    counts = {s: int(np.sum(status == s)) for s in ("failed", "invalid")}
    nonfinite = int(np.sum((status == "ok") & ~np.isfinite(frame[metric].to_numpy(dtype=float))))
    parts = [f"{n} {s}" for s, n in counts.items() if n]
    if nonfinite:
        parts.append(f"{nonfinite} with non-finite {metric}")
    return ("not shown: " + ", ".join(parts)) if parts else ""


def plot_sweep(
    frame: pd.DataFrame,
    path: str | os.PathLike[str],
    *,
    x: str,
    metric: str,
    y: str | None = None,
    log_x: bool = False,
    log_y: bool = False,
    title: str | None = None,
) -> Path:
    """A metric of a sweep against parameter `x` (every run as a dot, with the mean and the
    range over the other parameters at each value of `x`, or in bins of it), or with `y` a
    heat map of its mean over cells of (`x`, `y`). Runs that failed, were invalid or gave a
    non-finite metric are left out and counted in the title.

    Args:
        frame: the rows of `load_sweep`.
        path: the PNG to write.
        x, y: parameter columns; metric: a metric column.
        log_x, log_y: logarithmic axes (as for parameters sampled with scale = "log").

    Returns:
        The path written.
    """
    note = _excluded_note(frame, metric)
    values = frame[metric].to_numpy(dtype=float)
    keep = (frame["status"].to_numpy() == "ok") & np.isfinite(values)
    data = frame[keep]
    others = [
        c
        for c in frame.columns
        if c not in ("run_id", "point", "status", "error", x, y, metric)
        and c in KEYS
        and frame[c].nunique() > 1
    ]
    figure = _figure()
    ax = figure.subplots()
    if y is None:
        _sweep_line(ax, data, x, metric, log_x)
        ax.set_ylabel(label(metric))
        varied = f"; mean and range over {', '.join(others)}" if others else ""
        heading = title or f"{metric} against {x}{varied}"
    else:
        mesh = _sweep_heat(ax, data, x, y, metric, log_x, log_y)
        colorbar = figure.colorbar(mesh, ax=ax)
        colorbar.set_label(label(metric) + (" (mean per cell)" if others else ""))
        ax.set_ylabel(label(y))
        varied = f"; mean over {', '.join(others)}" if others else ""
        heading = title or f"{metric} over {x} and {y}{varied}"
    ax.set_xlabel(label(x))
    subtitle = f"{int(keep.sum())} runs" + (f"; {note}" if note else "")
    ax.set_title(f"{heading}\n{subtitle}", fontsize=9)
    return save_png(figure, path)


def _sweep_line(ax: Any, data: pd.DataFrame, x: str, metric: str, log_x: bool) -> None:
    yv = data[metric].to_numpy(dtype=float)
    if _numeric(data[x]):
        xv = data[x].to_numpy(dtype=float)
        ticks = None
    else:  # lists or schedules: one position per distinct value, in first-seen order
        names = list(dict.fromkeys(data[x].astype(str)))
        xv = np.array([names.index(v) for v in data[x].astype(str)], dtype=float)
        ticks = names
    ax.scatter(xv, yv, s=8, alpha=0.4, color="C0", linewidths=0, label="runs")
    levels = _levels(xv)
    if levels is not None:
        centres = levels.astype(float)
        groups = [yv[xv == v] for v in levels]
    else:
        edges = _edges(xv, None, 20, log_x)
        index = np.clip(np.digitize(xv, edges) - 1, 0, len(edges) - 2)
        centres = np.sqrt(edges[1:] * edges[:-1]) if log_x else (edges[1:] + edges[:-1]) / 2
        groups = [yv[index == i] for i in range(len(centres))]
    filled = [i for i, g in enumerate(groups) if len(g)]
    centres = centres[filled]
    groups = [groups[i] for i in filled]
    mean = np.array([g.mean() for g in groups])
    lo = np.array([g.min() for g in groups])
    hi = np.array([g.max() for g in groups])
    if ticks is not None:
        # distinct values with no order between them: no line joining them
        ax.errorbar(
            centres,
            mean,
            yerr=[mean - lo, hi - mean],
            fmt="o",
            color="C1",
            markersize=4,
            capsize=4,
            linewidth=1.0,
            label="mean, min–max",
        )
    else:
        if any(len(g) > 1 for g in groups):
            ax.fill_between(centres, lo, hi, color="C0", alpha=0.15, linewidth=0, label="min–max")
        ax.plot(
            centres,
            mean,
            color="C1",
            marker="o",
            markersize=3,
            linewidth=1.2,
            label="mean" if levels is not None else "mean per bin",
        )
    if log_x:
        ax.set_xscale("log")
    if ticks is not None:
        ax.set_xticks(range(len(ticks)), ticks, rotation=30, ha="right", fontsize=7)
    add_grid(ax)
    ax.legend(fontsize=8, loc="best")


def _sweep_heat(
    ax: Any, data: pd.DataFrame, x: str, y: str, metric: str, log_x: bool, log_y: bool
) -> Any:
    xv = data[x].to_numpy(dtype=float)
    yv = data[y].to_numpy(dtype=float)
    zv = data[metric].to_numpy(dtype=float)
    bins = int(np.clip(round(math.sqrt(max(len(zv), 1) / 4)), 5, 30))  # ~4 runs a cell
    x_levels, y_levels = _levels(xv), _levels(yv)
    x_edges = _edges(xv, x_levels, bins, log_x)
    y_edges = _edges(yv, y_levels, bins, log_y)
    xi = np.clip(np.digitize(xv, x_edges) - 1, 0, len(x_edges) - 2)
    yi = np.clip(np.digitize(yv, y_edges) - 1, 0, len(y_edges) - 2)
    total = np.zeros((len(y_edges) - 1, len(x_edges) - 1))
    count = np.zeros_like(total)
    np.add.at(total, (yi, xi), zv)
    np.add.at(count, (yi, xi), 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
    lo, hi = float(np.nanmin(mean)), float(np.nanmax(mean))
    if hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1e-300):
        # a metric the two parameters do not change: a readable scale around its value
        pad = 0.01 * abs(hi) or 1.0
        lo, hi = lo - pad, hi + pad
    mesh = ax.pcolormesh(
        x_edges,
        y_edges,
        np.ma.masked_invalid(mean),
        cmap="viridis",
        shading="flat",
        vmin=lo,
        vmax=hi,
    )
    if x_levels is None or y_levels is None:
        # scattered samples: show where they are
        ax.scatter(xv, yv, s=3, color="white", alpha=0.6, linewidths=0)
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    for column, axis in ((x, ax.xaxis), (y, ax.yaxis)):
        if data[column].dtype.kind == "b":
            axis.set_ticks([0, 1], ["false", "true"])
    return mesh


def _goal_label(metric: str, goal: str) -> str:
    return f"{label(metric)}, {'higher' if goal == 'max' else 'lower'} is better"


def plot_pareto(result: OptimizationResult, path: str | os.PathLike[str]) -> Path:
    """The first two objectives of every feasible evaluation, the Pareto set joined in order,
    infeasible evaluations as crosses."""
    spec = result.spec
    assert spec.optimize is not None
    first, second = spec.optimize.objectives[:2]
    h = result.history
    xa = h[first.metric].to_numpy(dtype=float)
    ya = h[second.metric].to_numpy(dtype=float)
    feasible = h["feasible"].to_numpy(dtype=bool)
    shown = np.isfinite(xa) & np.isfinite(ya)
    figure = _figure()
    ax = figure.subplots()
    ax.scatter(
        xa[feasible & shown],
        ya[feasible & shown],
        s=10,
        color="0.6",
        alpha=0.6,
        linewidths=0,
        label=f"feasible ({int(np.sum(feasible))})",
    )
    infeasible = ~feasible & shown
    if np.any(infeasible):
        ax.scatter(
            xa[infeasible],
            ya[infeasible],
            s=12,
            marker="x",
            color="C3",
            alpha=0.5,
            linewidths=0.8,
            label=f"infeasible ({int(np.sum(~feasible))})",
        )
    rows = result.best
    ax.plot(
        xa[rows],
        ya[rows],
        color="C0",
        marker="o",
        markersize=4,
        linewidth=1.2,
        label=f"Pareto set ({len(rows)})",
    )
    ax.set_xlabel(_goal_label(first.metric, first.goal))
    ax.set_ylabel(_goal_label(second.metric, second.goal))
    more = len(spec.optimize.objectives) - 2
    extra = f" (first two of {more + 2} objectives)" if more else ""
    ax.set_title(
        f"Pareto front{extra}: {len(h)} evaluations, {result.algorithm_name}, "
        f"{spec.describe_points()}",
        fontsize=9,
    )
    add_grid(ax)
    ax.legend(fontsize=8, loc="best")
    return save_png(figure, path)


def plot_convergence(result: OptimizationResult, path: str | os.PathLike[str]) -> Path:
    """The objective of every evaluation and the best feasible one so far."""
    spec = result.spec
    assert spec.optimize is not None
    objective = spec.optimize.objectives[0]
    h = result.history
    value = h[objective.metric].to_numpy(dtype=float)
    feasible = h["feasible"].to_numpy(dtype=bool)
    evaluation = h["evaluation"].to_numpy()
    sign = 1.0 if objective.goal == "max" else -1.0
    score = np.where(feasible, sign * value, -np.inf)
    best = sign * np.maximum.accumulate(score)
    figure = _figure()
    ax = figure.subplots()
    ax.scatter(
        evaluation[feasible],
        value[feasible],
        s=8,
        color="0.55",
        alpha=0.6,
        linewidths=0,
        label="feasible",
    )
    infeasible = ~feasible & np.isfinite(value)
    if np.any(infeasible):
        ax.scatter(
            evaluation[infeasible],
            value[infeasible],
            s=10,
            marker="x",
            color="C3",
            alpha=0.5,
            linewidths=0.8,
            label="infeasible",
        )
    shown = np.isfinite(best)
    ax.plot(evaluation[shown], best[shown], color="C0", linewidth=1.5, label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(_goal_label(objective.metric, objective.goal))
    ax.set_title(
        f"{result.algorithm_name}: {len(h)} evaluations of {spec.describe_points()}", fontsize=9
    )
    add_grid(ax)
    ax.legend(fontsize=8, loc="best")
    return save_png(figure, path)


def plot_sensitivity(
    indices: pd.DataFrame, path: str | os.PathLike[str], *, confidence: float = 0.95
) -> Path:
    """Bars of S1 and ST per parameter with their confidence intervals, one panel per metric."""
    metrics = list(dict.fromkeys(indices["metric"]))
    figure = _figure(7.5, 1.0 + 2.6 * len(metrics))
    axes = np.atleast_1d(figure.subplots(len(metrics), 1, squeeze=False)[:, 0])
    for ax, metric in zip(axes, metrics, strict=True):
        rows = indices[indices["metric"] == metric]
        names = rows["parameter"].tolist()
        position = np.arange(len(names))
        width = 0.38
        for offset, column, colour, name in (
            (-width / 2, "S1", "C0", "first order S1"),
            (width / 2, "ST", "C1", "total ST"),
        ):
            values = rows[column].to_numpy(dtype=float)
            conf = rows[f"{column}_conf"].to_numpy(dtype=float)
            ax.bar(
                position + offset,
                np.nan_to_num(values),
                width,
                color=colour,
                label=name,
                yerr=np.nan_to_num(conf),
                capsize=3,
                error_kw={"linewidth": 0.8},
            )
        ax.set_xticks(position, names, fontsize=8)
        ax.set_ylabel("index")
        ax.set_title(label(metric), fontsize=9)
        ax.axhline(0.0, color="0.3", linewidth=0.6)
        add_grid(ax, axis="y")
        if np.all(np.isnan(rows["S1"].to_numpy(dtype=float))):
            ax.text(
                0.5,
                0.5,
                "constant metric: no variance",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
            )
    axes[0].legend(fontsize=8, loc="best", title=f"{confidence:.0%} intervals", title_fontsize=8)
    return save_png(figure, path)

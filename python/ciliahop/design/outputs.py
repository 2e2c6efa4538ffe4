"""The files of an optimisation: its history, the best design or the Pareto set (each a complete
config), and its plot. Above both `optimize` (the result) and `plots` (the figures)."""

from __future__ import annotations

import os
from pathlib import Path

from .._io import atomic_path
from .._plain import plain
from ..errors import ConfigError
from .optimize import OptimizationResult
from .plots import plot_convergence, plot_pareto

__all__ = ["check_output_directory", "write_outputs"]


def check_output_directory(out: Path) -> None:
    """Refuse an output directory that holds files (an earlier result would be mixed in)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: is a file, not a directory", key="out")
    if out.is_dir() and any(not p.name.startswith(".") for p in out.iterdir()):
        raise ConfigError(
            f"--out {out}: is not empty; choose a new directory (results are never mixed)",
            key="out",
        )


def write_outputs(result: OptimizationResult, out: str | os.PathLike[str]) -> list[Path]:
    """Write history.parquet, the best design (best.toml) or the Pareto set (pareto/NNN.toml),
    each a complete config for `ciliahop simulate --config`, and the plot (pareto.png or
    convergence.png). Returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = [_write_history(result, out / "history.parquet")]
    spec = result.spec
    assert spec.optimize is not None
    objectives = spec.optimize.objectives
    name = result.algorithm_name
    source = Path(spec.file).name if spec.file else "the spec"
    if len(objectives) == 1:
        if result.best:
            row = result.best[0]
            header = [f"# The best of {len(result.history)} evaluations ({name}) for {source}."]
            written.append(_write_design(result, row, out / "best.toml", header))
        written.append(plot_convergence(result, out / "convergence.png"))
    else:
        folder = out / "pareto"
        folder.mkdir(exist_ok=True)
        for rank, row in enumerate(result.best):
            header = [
                (
                    f"# Pareto design {rank} of {len(result.best)} ({name}, "
                    f"{len(result.history)} evaluations) for {source}; sorted by "
                    f"{objectives[0].metric}."
                )
            ]
            written.append(_write_design(result, row, folder / f"{rank:03d}.toml", header))
        written.append(plot_pareto(result, out / "pareto.png"))
    return written


def _write_history(result: OptimizationResult, path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(result.history, preserve_index=False)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def _write_design(result: OptimizationResult, row: int, path: Path, header: list[str]) -> Path:
    spec = result.spec
    assert spec.optimize is not None
    lines = list(header)
    for item in spec.optimize.objectives:
        lines.append(
            f"# {item.metric} = {plain(result.history.at[row, item.metric])!r} ({item.goal}) "
            f"of {spec.describe_points()}"
        )
    for limit in spec.optimize.constraints:
        bounds = " and ".join(
            f"{word} {value!r}"
            for word, value in (("≥", limit.min), ("≤", limit.max))
            if value is not None
        )
        lines.append(
            f"# {limit.metric} = {plain(result.history.at[row, limit.metric])!r} "
            f"(constrained {bounds})"
        )
    for key in spec.bounded_keys:
        lines.append(f"# {key} = {plain(result.history.at[row, key])!r}")
    lines.append(f"# run_id {result.history.at[row, 'run_id']!s}")
    text = "\n".join(lines) + "\n" + result.design(row).to_toml()
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path

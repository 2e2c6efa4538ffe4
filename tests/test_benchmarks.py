"""The benchmarks of the README run, at a small size, and print figures that hold together.

They are not timed here: each is run as a user runs it, as a script, and what it prints is read
back (the figures' consistency, the references' agreement), so that a change of the API cannot
leave a benchmark broken until its next full run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _run(script: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in:\n{text}"
    return float(match.group(1))


@pytest.mark.slow
def test_bench_core_reports_both_laws_the_batch_and_memory() -> None:
    out = _run(
        "bench_core.py",
        *("--duration", "0.5", "--repeat", "1", "--batch", "4", "--batch-duration", "0.2"),
        *("--batch-repeat", "1", "--long", "0.5"),
    )
    # Stages a step at least: table1's segmented integrator, DOPRI5's 6 (one shared with the
    # step before) on the short segments; the printed-law preset's DOP853, 12 (one shared).
    for law, stages in (("anchored", 6), ("printed", 11)):
        line = next(line for line in out.splitlines() if line.strip().startswith(law))
        steps = _number(r"second (\d+) steps", line)
        rhs = _number(r"(\d+) RHS evaluations", line)
        assert rhs >= stages * steps > 0
        assert abs(_number(r"energy created (\S+) J", line)) < 1e-9
    # the batch's speed-up is a wall-time ratio: printed, not bounded (it depends on the load)
    assert _number(r"speed-up (\S+)", out) > 0
    assert _number(r"\((\d+) rows x 26 columns\)", out) == 501
    assert _number(r"peak resident memory (\d+) MiB in memory", out) > 0


@pytest.mark.slow
def test_bench_sweep_dask_and_in_process_agree() -> None:
    out = _run("bench_sweep.py", "--runs", "8", "--duration", "0.2", "--loop-runs", "2")
    assert "(8 ok, 0 failed, 0 invalid)" in out
    assert "same numbers: True" in out


@pytest.mark.slow
def test_bench_terrain_runs_both_grounds() -> None:
    out = _run("bench_terrain.py", "--duration", "0.5", "--repeat", "1", "--law", "printed")
    assert "40001 profile points, 200 rocks" in out
    assert _number(r"terrain / flat: (\S+)x", out) > 0


@pytest.mark.slow
def test_bench_vs_scipy_agrees_with_its_reference() -> None:
    out = _run(
        "bench_vs_scipy.py", "--law", "printed", "--duration", "0.5", "--scipy-duration", "0.2"
    )
    # Both SciPy references: the tests' own, and its cilia vectorised with NumPy.
    for name in ("SciPy ref", "vectorised"):
        assert _number(rf"ratio\s*: {name} / ciliahop \(dop853\) = (\S+)", out) > 1
        assert abs(_number(rf"{name} \S+ m, difference (\S+) m", out)) < 1e-9


def test_bench_work_precision_converges_to_its_reference(tmp_path) -> None:
    plot = tmp_path / "work_precision.png"
    out = _run(
        "bench_work_precision.py",
        *("--duration", "0.5", "--preset", "paper", "--rtol", "1e-6", "1e-9", "--repeat", "1"),
        *("--plot", str(plot)),
    )
    # the figure: one preset's row, 990 × 396 pixels at 110 dpi
    from PIL import Image

    with Image.open(plot) as image:
        assert image.format == "PNG" and image.size == (990, 396)
    lines = [line.split() for line in out.splitlines() if line.startswith("paper")]
    rows = {tuple(words[1:3]): words for words in lines}
    # Both methods: the position error falls as the tolerance tightens, and is 0 for the
    # reference itself.
    for method in ("dop853", "segmented"):
        assert float(rows[method, "1e-09"][5]) < float(rows[method, "1e-06"][5])
    assert float(rows["dop853", "ref"][5]) == 0.0
    # DOP853: at least 12 evaluations per event, more at tighter tolerances.
    low, high, ref = (float(rows["dop853", k][7]) for k in ("1e-06", "1e-09", "ref"))
    assert 12 <= low < high < ref

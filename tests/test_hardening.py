"""Hardening: absurd values refused by the key that holds them, Ctrl-C and budgets respected,
memory estimated before allocating, sweeps safe under concurrency, outputs never clobbered by a
failure, measured data validated, and the documented exceptions from the Python API.

The exit codes are asserted on real processes where they are the point (Ctrl-C, parse limits,
devices); the rest goes through click's runner, which runs the same code faster."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
import ciliahop.design
import ciliahop.experiments
from ciliahop import ConfigError, load_params
from ciliahop.cli import main
from ciliahop.config import KEYS, key_info, parse_assignment
from ciliahop.ranges import RANGES
from helpers import refusal

CLI = [sys.executable, "-c", "from ciliahop.cli import main; main()"]


def run_cli(*args: str, cwd: Path | None = None, env: dict[str, str] | None = None, timeout=60):
    return subprocess.run(
        [*CLI, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=timeout,
    )


def invoke(*args: str, env: dict[str, str] | None = None):
    return CliRunner().invoke(main, list(args), catch_exceptions=False, env=env)


def one_line_error(stderr: str, *fragments: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def refused(result, *fragments: str) -> str:
    """A CliRunner result: exit 2, one error line holding every fragment."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    return one_line_error(result.stderr, *fragments)


def default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal, even when the test runner was started with
    SIGINT ignored (a background job), which Python would otherwise keep."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cpu_seconds(pid: int) -> float:
    """The CPU time a process has used, all its threads (Linux's /proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_sigint(
    args: list[str], cwd: Path, wait_s: float = 3.0, ready=None, cpu_s: float | None = None
) -> tuple[int, float, str, str]:
    """Start the CLI, send SIGINT `wait_s` after `ready()` holds and the process has used
    `cpu_s` of CPU time (polled; the wait is past the imports, where an interrupt is Python's),
    return (code, seconds to exit, out, err). Work measured in CPU time is the same on a loaded
    machine. A run that does not stop fails at the 30 s timeout; the seconds are for the
    message only (a loaded machine sets them, not the code)."""
    proc = subprocess.Popen(
        [*CLI, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        deadline = time.perf_counter() + 120
        while ready is not None and not ready() and time.perf_counter() < deadline:
            time.sleep(0.05)
        while (
            cpu_s is not None
            and proc.poll() is None
            and cpu_seconds(proc.pid) < cpu_s
            and time.perf_counter() < deadline
        ):
            time.sleep(0.05)
        time.sleep(wait_s)
        assert proc.poll() is None, proc.communicate()
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        return proc.returncode, time.perf_counter() - sent, out, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# --- 1. plausible ranges, parse limits --------------------------------------------------------


@pytest.mark.parametrize(
    ("setting", "fragments"),
    [
        ("body.mass_kg=1e300", ["`body.mass_kg` = 1e+300", "plausible range [1e-06, 1000] kg"]),
        ("cilia.stiffness_n_m=1e300", ["`cilia.stiffness_n_m` = 1e+300", "N/m"]),
        ("cilia.length_m=1e300", ["`cilia.length_m` = 1e+300", "[1e-05, 1] m"]),
        ("motor.eccentric_mass_kg=1e300", ["`motor.eccentric_mass_kg`", "[0, 10] kg"]),
        ("cilia.count=10000", ["`cilia.count` = 10000", "[1, 64]"]),
        ("body.z0_m=-1", ["`body.z0_m` = -1.0", "[0, 100] m", "above the surface"]),
        ("body.z0_m=0.01", ["`body.z0_m` = 0.01", "root of cilium 0", "below the surface"]),
        ("body.z0_m=0.025", ["`body.z0_m` = 0.025", "tip of cilium 0", "half its length"]),
        ("body.z0_m=0.03", ["`body.z0_m` = 0.03", "tips of cilia [0, 1", "contact.law"]),
        ("cilia.stiffness_n_m=[2e3,2e3,2e3,2e3,2e3,2e3,2e3,1e9]", ["`cilia.stiffness_n_m[7]`"]),
        ("motor.inductance_h=1e-12", ["`motor.inductance_h`", "electrical time constant"]),
        ("solver.rtol=1e-20", ["`solver.rtol`", "double precision"]),
        (
            "motor.pwm_edges=sometimes",
            ['`motor.pwm_edges` = "sometimes"', '"resolved", "averaged"'],
        ),
    ],
)
def test_absurd_values_are_refused_by_their_key(setting, fragments):
    # The printed law takes tips below the surface; its own limits are the ones shown here,
    # except for the last z0 case, which the anchored law (no penetration) refuses.
    preset = "table1" if setting == "body.z0_m=0.03" else "paper"
    refused(invoke("simulate", "--preset", preset, "--duration", "1", "--set", setting), *fragments)


def test_a_stiffness_the_integrator_cannot_resolve_names_the_reason():
    with pytest.raises(ConfigError, match=r"contact period .* shorter than 1e-06 s") as err:
        load_params(
            overrides={
                "body.mass_kg": 1e-6,
                "motor.eccentric_mass_kg": 0.0,
                "cilia.stiffness_n_m": 1e7,
            }
        )
    assert err.value.key == "cilia.stiffness_n_m"
    with pytest.raises(ConfigError, match="rk4 cannot resolve") as err:
        load_params(overrides={"solver.method": "rk4", "solver.fixed_step_s": 0.01})
    assert err.value.key == "solver.fixed_step_s"


def test_the_printed_start_height_and_equilibrium_still_run():
    # Table I's 0.0345 m presses the tips in by 0.5 mm of 16 mm: kept (preset paper-literal)
    assert load_params("paper-literal").body.z0_m == 0.0345
    assert load_params(overrides={"body.z0_m": 0.05}).body.z0_m == 0.05


def test_a_range_refusal_names_the_file_and_line(tmp_path):
    config = tmp_path / "robot.toml"
    config.write_text("[body]\nx0_m = 0.0\n\n[cilia]\nlength_m = 1e300\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_params(config=config)
    assert str(err.value).startswith(f"{config}:5: `cilia.length_m` = 1e+300")


def test_every_numeric_key_has_a_documented_range():
    text = (Path(__file__).resolve().parent.parent / "docs" / "config.md").read_text()
    for key in KEYS:
        default = key_info(key).default
        numeric = isinstance(default, (int, float)) and not isinstance(default, bool)
        if numeric or key in ("cilia.root_x_m", "body.z0_m"):
            assert key in RANGES, key
            row = next(line for line in text.splitlines() if line.startswith(f"| `{key}` "))
            assert RANGES[key].text(key_info(key).unit) in row, row


def test_the_range_table_tolerates_keys_it_does_not_know_and_lists_the_new_ones():
    assert RANGES["environment.drag_n_s_m"].high == 1e3
    assert "contact.tip_friction" not in RANGES  # a choice of two names, not a magnitude
    assert RANGES["terrain.rocks.radius_m"].high == 100.0
    params = load_params()
    unset = {
        "cilia.root_x_m",
        "body.outline_m",
        "environment.site",
        "terrain.points_m",
        "terrain.points_file",
    }
    assert all(params.get(k) is not None or k in unset for k in KEYS)


@pytest.mark.slow
def test_huge_integers_and_deep_nesting_are_one_clean_line(tmp_path):
    (tmp_path / "big.toml").write_text("[body]\nmass_kg = " + "1" * 5000 + "\n")
    (tmp_path / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "long.toml").write_text("[cilia]\ncount = 99999999999999999999\n")
    for name, fragment in (("big", ":2: "), ("deep", ":1: "), ("long", ":2: ")):
        result = run_cli("simulate", "--duration", "0.1", "--config", f"{name}.toml", cwd=tmp_path)
        assert result.returncode == 2, result.stderr
        line = one_line_error(result.stderr, f"{name}.toml{fragment}")
        assert len(line) < 200
    result = run_cli("simulate", "--set", "cilia.count=" + "9" * 5000)
    assert result.returncode == 2
    one_line_error(result.stderr, "`cilia.count`", "64-bit")


def test_a_set_value_with_a_newline_is_refused():
    refused(invoke("simulate", "--set", "motor.duty=0.5\ncilia.count=4"), "`motor.duty`", "newline")
    with pytest.raises(ConfigError, match="newline"):
        parse_assignment("motor.duty=0.5\r")


# --- 2. Ctrl-C and budgets ----------------------------------------------------------------------


@pytest.mark.slow
def test_ctrl_c_stops_a_long_run_and_writes_the_partial_run(tmp_path):
    old = tmp_path / "run.csv"
    old.write_text("t_s,x_m\n0.0,0.05\n")
    code, seconds, _, err = start_sigint(
        ["simulate", "--duration", "100000", "--rate", "10", "--output", "run.csv"], tmp_path
    )
    assert code == 130, (code, seconds, err)
    one_line_error(err, "interrupted at t = ", "run.partial.csv", "run.csv left untouched")
    assert old.read_text() == "t_s,x_m\n0.0,0.05\n"
    partial = (tmp_path / "run.partial.csv").read_text().splitlines()
    assert partial[0].startswith("# partial run: simulation interrupted at t = ")
    assert partial[1].startswith("t_s,x_m,") and len(partial) > 10


@pytest.mark.slow
def test_ctrl_c_stops_a_batch(tmp_path):
    script = (
        "import ciliahop\n"
        "try:\n"
        "    ciliahop.simulate_batch([{}] * 4, 100000.0, keep_samples=False)\n"
        "except KeyboardInterrupt:\n"
        "    raise SystemExit(130)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    time.sleep(3.0)  # past the imports: an interrupt there is Python's, not the batch's
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)  # a hang fails here
    assert proc.returncode == 130


@pytest.mark.slow
def test_ctrl_c_during_a_fit_writes_the_best_so_far_as_a_partial_config(tmp_path):
    data = Path(ciliahop.__file__).parent / "experiments" / "data" / "paper" / "trajectory.csv"
    (tmp_path / "tuned.toml").write_text("# an earlier result\n")
    args = ["fit", str(data), "--preset", "paper", "--free", "cilia.friction_mu0=0.1:0.35"]
    # A large population, so that the fit takes tens of seconds of CPU time (24 generations,
    # 976 runs); the interrupt comes after 8 s of it, past the imports and the first
    # generation (about 1 s of CPU time each), whatever else loads the machine.
    args += ["--generations", "500", "--popsize", "40"]
    code, seconds, _, err = start_sigint(
        [*args, "--output", "tuned.toml"], tmp_path, 0.0, cpu_s=8.0
    )
    assert code == 130, (code, seconds, err)
    one_line_error(err, "fit interrupted", "tuned.partial.toml")
    assert (tmp_path / "tuned.toml").read_text() == "# an earlier result\n"
    partial = tmp_path / "tuned.partial.toml"
    assert partial.read_text().startswith("# partial: `ciliahop fit` interrupted")
    mu0 = load_params(config=partial).cilia.friction_mu0
    assert 0.1 <= mu0 <= 0.35


@pytest.mark.slow
def test_wall_time_budgets_stop_runs_with_what_they_computed(tmp_path):
    with pytest.raises(ciliahop.SimulationError) as err:
        ciliahop.simulate(100000.0, preset="paper", rate_hz=1.0, max_wall_s=0.2)
    # stopped by the budget long before the end of the run, with the samples up to there
    assert 0.0 < err.value.time_s < 100000.0
    assert err.value.kind == "WallTimeBudget" and len(err.value.result) > 10
    assert len(err.value.result) == math.floor(err.value.time_s) + 1
    results = ciliahop.simulate_batch([{}, {}], 100000.0, keep_samples=False, max_wall_s=0.2)
    assert [r.error["kind"] for r in results] == ["WallTimeBudget"] * 2
    result = invoke(
        "simulate",
        "--duration",
        "100000",
        "--rate",
        "1",
        "--max-wall-time",
        "0.2",
        "--output",
        str(tmp_path / "r.parquet"),
    )
    refused(result, "wall-time budget of 0.2 s", "r.partial.parquet")
    partial = ciliahop.read_parquet(tmp_path / "r.partial.parquet")
    assert partial.status == "failed" and partial.error["kind"] == "WallTimeBudget"


# --- 3. memory ---------------------------------------------------------------------------------


def test_memory_is_estimated_before_allocating(tmp_path):
    line = refused(invoke("simulate", "--duration", "1", "--rate", "1e9"), "would need about")
    assert "GiB" in line and "CILIAHOP_MEMORY_LIMIT" in line
    # the limit is overridable
    small = invoke("simulate", "--duration", "10", env={"CILIAHOP_MEMORY_LIMIT": "1MiB"})
    refused(small, "more than the limit of 1 MiB")
    assert (
        invoke("simulate", "--duration", "0.1", env={"CILIAHOP_MEMORY_LIMIT": "1MiB"}).exit_code
        == 0
    )
    with pytest.raises(ConfigError, match="3 runs"):
        ciliahop.simulate_batch([{}] * 3, 10.0, rate_hz=1e8)
    for command in ("animate", "report"):
        out = tmp_path / ("a.gif" if command == "animate" else "r.html")
        refused(invoke(command, "--speed", "1e-9", "--output", str(out)), "--speed 1e-09", "frames")
        assert not out.exists()


@pytest.mark.parametrize(
    "body",
    [
        '"motor.supply_voltage_v" = { low = 2.0, high = 4.0 }\n'
        '[sampling]\nmethod = "random"\nn = 1000000000000\n',
        '"motor.supply_voltage_v" = { low = 2.0, high = 4.0, points = 1000000 }\n'
        '"cilia.angle_deg" = { low = 50.0, high = 60.0, points = 1000000 }\n'
        '[sampling]\nmethod = "grid"\n',
    ],
)
def test_a_sweep_of_1e12_points_is_refused_with_the_estimate(tmp_path, body, monkeypatch):
    spec = tmp_path / "s.toml"
    spec.write_text("duration_s = 1.0\n[parameters]\n" + body)
    enumerated = []
    monkeypatch.setattr(ciliahop.design.sweep, "iter_points", lambda *a: enumerated.append(a))
    line = refused(invoke("sweep", str(spec), "--out", str(tmp_path / "out")), "1e+12 sweep points")
    named = "`sampling.n` = 1000000000000" if "random" in body else "grid values and points"
    assert "TiB" in line and f"{spec}:" in line and named in line, line
    # refused from the estimate: no point was enumerated, nothing written
    assert enumerated == [] and not (tmp_path / "out").exists()


# --- 4. sweeps under concurrency ---------------------------------------------------------------

SPEC = """\
duration_s = 0.5
metrics = ["mean_velocity_m_s"]
[parameters]
"motor.supply_voltage_v" = { low = 2.0, high = 4.0 }
[sampling]
method = "random"
n = 12
seed = 3
"""


@pytest.mark.slow
def test_a_second_sweep_into_a_locked_directory_is_refused_naming_the_holder(tmp_path):
    from ciliahop.design.sweep import SweepLock

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    out.mkdir()
    with SweepLock(out):
        result = run_cli("sweep", str(spec), "--out", str(out), "--resume")
    assert result.returncode == 2
    one_line_error(result.stderr, "another sweep is writing to it", f"process {os.getpid()}")
    assert not list(out.glob("part-*"))
    assert invoke("sweep", str(spec), "--out", str(out)).exit_code == 0  # released


@pytest.mark.slow
def test_an_unreadable_part_is_reported_and_run_again_on_resume(tmp_path):
    import pandas as pd

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    assert invoke("sweep", str(spec), "--out", str(out), "--batch-size", "4").exit_code == 0
    part = out / "part-000001.parquet"
    part.write_bytes(part.read_bytes()[:100])  # truncated, as by a full disk

    plot = invoke(
        "plot-sweep", str(out), "--x", "motor.supply_voltage_v", "--metric", "mean_velocity_m_s"
    )
    assert plot.exit_code == 0 and "unreadable part part-000001.parquet" in plot.stderr
    with pytest.warns(UserWarning, match="part-000001"):
        assert len(ciliahop.design.load_sweep(out)) == 8

    refused(invoke("sweep", str(spec), "--out", str(out)), "part-000001.parquet", "--resume")
    resumed = invoke("sweep", str(spec), "--out", str(out), "--resume", "--batch-size", "4")
    assert resumed.exit_code == 0 and "part-000001.parquet" in resumed.stderr
    assert (out / ".unreadable-part-000001.parquet").exists()
    frame = pd.read_parquet(out)
    assert len(frame) == 12 and frame["run_id"].is_unique


@pytest.mark.slow
def test_ctrl_c_in_a_sweep_exits_130_keeping_the_finished_parts(tmp_path):
    import pandas as pd

    spec = tmp_path / "s.toml"
    spec.write_text(
        SPEC.replace("duration_s = 0.5", "duration_s = 5.0").replace("n = 12", "n = 400")
    )
    code, seconds, _, err = start_sigint(
        ["sweep", "s.toml", "--out", "out", "--batch-size", "2"],
        tmp_path,
        wait_s=0.1,
        ready=lambda: any((tmp_path / "out").glob("part-*")),
    )
    assert code == 130, (code, seconds, err)
    one_line_error(err, "interrupted", "runs were written", "--resume")
    parts = list((tmp_path / "out").glob("part-*"))
    assert parts, err
    assert pd.read_parquet(tmp_path / "out")["run_id"].is_unique


def test_a_sweep_whose_duration_or_rate_no_run_could_take_is_refused_before_any_run(tmp_path):
    for text, where in (
        (SPEC.replace("duration_s = 0.5", "duration_s = 1e300"), ":1: "),
        (SPEC.replace("duration_s = 0.5", "duration_s = 0.5\nrate_hz = 1e300"), ":2: "),
    ):
        spec = tmp_path / "s.toml"
        spec.write_text(text)
        refused(invoke("sweep", str(spec), "--out", str(tmp_path / "o")), where, "samples")
        assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_sweep_budget_stops_it_and_resume_continues(tmp_path):
    import pandas as pd

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("n = 12", "n = 40").replace("0.5", "5.0"))
    out = tmp_path / "out"
    first = invoke(
        "sweep", str(spec), "--out", str(out), "--batch-size", "2", "--max-wall-time", "0.05"
    )
    assert first.exit_code == 3, first.output
    one_line_error(first.stderr, "wall-time budget", "--resume")
    assert invoke("sweep", str(spec), "--out", str(out), "--resume").exit_code == 0
    frame = pd.read_parquet(out)
    assert len(frame) == 40 and frame["run_id"].is_unique


# --- 5. outputs --------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_failed_run_leaves_the_previous_output_untouched(tmp_path):
    out = tmp_path / "run.csv"
    assert invoke("simulate", "--duration", "0.2", "--output", str(out)).exit_code == 0
    good = out.read_bytes()
    result = invoke(
        "simulate",
        "--duration",
        "1",
        "--set",
        "solver.max_steps=200",
        "--output",
        str(out),
        "--plot",
        str(tmp_path / "run.png"),
    )
    refused(result, "max_steps", "run.partial.csv", "run.csv left untouched")
    assert out.read_bytes() == good
    assert (tmp_path / "run.partial.csv").read_text().startswith("# partial run: ")
    assert (tmp_path / "run.partial.png").exists() and not (tmp_path / "run.png").exists()


@pytest.mark.slow
def test_symlinks_are_written_through_and_devices_in_place(tmp_path):
    target = tmp_path / "target.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert invoke("simulate", "--duration", "0.1", "--output", str(link)).exit_code == 0
    assert link.is_symlink() and target.read_text().startswith("t_s,")
    result = run_cli("simulate", "--duration", "0.1", "--output", "/dev/full")
    assert result.returncode == 2
    one_line_error(result.stderr, "/dev/full", "No space left on device")
    full_link = tmp_path / "full.csv"
    full_link.symlink_to("/dev/full")
    result = run_cli("simulate", "--duration", "0.1", "--output", str(full_link))
    assert result.returncode == 2 and full_link.is_symlink()
    one_line_error(result.stderr, str(full_link), "No space left on device")
    assert run_cli("simulate", "--duration", "0.1", "--output", "/dev/null").returncode == 0
    # the same for Parquet, which is written while the run goes
    parquet, parquet_link = tmp_path / "target.parquet", tmp_path / "link.parquet"
    parquet.write_bytes(b"old")
    parquet_link.symlink_to(parquet)
    assert invoke("simulate", "--duration", "0.1", "--output", str(parquet_link)).exit_code == 0
    assert parquet_link.is_symlink() and len(ciliahop.read_parquet(parquet)) == 101
    full_parquet = tmp_path / "full.parquet"
    full_parquet.symlink_to("/dev/full")
    result = run_cli("simulate", "--duration", "0.1", "--output", str(full_parquet))
    assert result.returncode == 2 and full_parquet.is_symlink()
    one_line_error(result.stderr, str(full_parquet), "No space left on device")
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_the_output_location_is_checked_before_the_run_and_before_a_fit(tmp_path, monkeypatch):
    runs: list[str] = []  # every call of the core that would simulate

    def counted(name: str) -> Any:
        original = getattr(ciliahop._core, name)

        def call(*args: Any, **kwargs: Any) -> Any:
            runs.append(name)
            return original(*args, **kwargs)

        return call

    for name in ("simulate", "simulate_batch"):
        monkeypatch.setattr(ciliahop._core, name, counted(name))
    refused(
        invoke("simulate", "--duration", "100000", "--output", "/proc/run.csv"),
        "/proc/run.csv",
        "cannot write in /proc",
    )
    refused(
        invoke("simulate", "--output", "/no-such-dir-ciliahop/run.csv"),
        "not created at the root of the file system",
    )
    assert not Path("/no-such-dir-ciliahop").exists()
    refused(
        invoke("simulate", "--output", str(tmp_path / "a" / "b" / "run.csv")),
        "does not exist (one missing directory level is created",
    )
    data = Path(ciliahop.__file__).parent / "experiments" / "data" / "trajectory.csv"
    refused(
        invoke(
            "fit",
            str(data),
            "--free",
            "cilia.friction_mu0=0.1:0.35",
            "--output",
            "/proc/tuned.toml",
        ),
        "/proc/tuned.toml",
    )
    assert runs == []  # refused before any simulation
    assert (
        invoke(
            "simulate", "--duration", "0.1", "--output", str(tmp_path / "new" / "run.csv")
        ).exit_code
        == 0
    )
    assert runs == ["simulate"]  # the counter sees a run


# --- 6. measured data --------------------------------------------------------------------------


def trajectory_file(tmp_path: Path, x: list[float], dt: float = 0.01) -> Path:
    path = tmp_path / "traj.csv"
    rows = "".join(f"{i * dt!r},{v!r}\n" for i, v in enumerate(x))
    path.write_text("t_s,x_m\n" + rows)
    return path


def test_measured_values_outside_the_robots_scale_are_refused_with_the_line(tmp_path):
    x = [0.05] * 300
    x[5] = 1e300
    path = trajectory_file(tmp_path, x)
    refused(invoke("compare", str(path)), f"{path}:7:", "column `x_m` = 1e+300", "plausible range")
    with pytest.raises(ConfigError, match=r"x_m\[5\]"):
        ciliahop.experiments.trajectory(np.arange(300) * 0.01, x)


def test_fit_refuses_data_that_cannot_determine_the_parameters(tmp_path):
    free = ["--free", "cilia.friction_mu0=0.1:0.35"]
    still = trajectory_file(tmp_path, [0.05] * 400)
    refused(invoke("fit", str(still), *free), "moves by only 0 m", "motionless")
    short = trajectory_file(tmp_path, [0.05 + 1e-4 * i for i in range(100)])
    refused(invoke("fit", str(short), *free), f"{short}:101:", "needs at least 2 s")


def test_the_readme_fit_example_is_valid():
    from ciliahop.experiments.fit import parse_free

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    line = next(line for line in readme.splitlines() if line.startswith("ciliahop fit "))
    texts = line.split("--free ")[1:]
    frees = parse_free([t.split()[0] for t in texts], load_params())
    assert [f.key for f in frees] == ["cilia.friction_mu0", "motor.eccentric_radius_m"]


# --- 7. the Python API --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: ciliahop.simulate(1.0, config=1), "config"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(1.0, config=[1, 2]), "config"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate_batch(5, 1.0), "overrides_list"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate_batch([{}], 1.0, max_wall_s="x"), "max_wall_s"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(1.0, max_wall_s=-1), "max_wall_s"),
        (lambda: ciliahop.read_parquet(3), "path"),  # type: ignore[arg-type]
        (lambda: ciliahop.load_params(config=object()), "config"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate("1.0"), "duration_s"),  # type: ignore[arg-type]
        (lambda: ciliahop.experiments.read_trajectory(7), "path"),  # type: ignore[arg-type]
        (lambda: ciliahop.design.load_spec(7), "path"),  # type: ignore[arg-type]
    ],
)
def test_wrong_types_raise_config_error_naming_the_argument(call, argument):
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.key == argument and f"`{argument}`" in str(err.value)


def test_json_of_a_refused_sweep_is_not_printed(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("n = 12", "n = 1000000000000"))
    result = invoke("sweep", str(spec), "--out", str(tmp_path / "o"), "--json")
    refused(result, "sweep points")
    assert not result.stdout.strip() or json.loads(result.stdout) is None


# --- second round: terrain at its limits, files that are not files, both ends of every range ---


def test_step_ramps_summed_at_once_equal_one_pass_per_step():
    from ciliahop.terrain import _add_steps

    rng = np.random.default_rng(5)
    steps = [
        ciliahop.config.StepTable(x_m=x, height_m=h, width_m=w)
        for x, h, w in zip(
            rng.uniform(0, 1, 300),
            rng.uniform(-0.01, 0.01, 300),
            rng.uniform(1e-4, 0.05, 300),
            strict=True,
        )
    ]
    xs = np.unique(
        np.concatenate([rng.uniform(-0.1, 1.2, 5000), *[[s.x_m, s.x_m + s.width_m] for s in steps]])
    )
    fast = np.zeros_like(xs)
    _add_steps(xs, fast, tuple(steps))
    slow = np.zeros_like(xs)
    for s in steps:
        slow += np.interp(xs, [s.x_m, s.x_m + s.width_m], [0.0, s.height_m])
    # the same sums, in another order of addition where ramps overlap
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-15)
    assert abs(fast[-1] - sum(s.height_m for s in steps)) < 1e-15 and np.ptp(fast) > 0.01


def test_a_rock_field_at_the_top_of_its_range_builds():
    params = load_params(
        overrides={"terrain.rock_field.per_metre": 1e5, "terrain.rock_field.seed": 4}
    )
    rocks = ciliahop.terrain.compose(params)["rocks"]
    assert abs(len(rocks) - 1e5) < 5 * 1e5**0.5
    profile = ciliahop._core.terrain_profile(params.to_core_dict(), [0.5, 0.6])
    assert len(profile["boundaries_m"]) > 100 and all(z > 0 for z in profile["z_m"])


def test_the_memory_of_a_terrain_is_estimated_before_it_is_built(monkeypatch):
    sampled = []
    monkeypatch.setattr(ciliahop.terrain, "sample_rocks", lambda *a: sampled.append(a))
    monkeypatch.setenv("CILIAHOP_MEMORY_LIMIT", "64MiB")
    overrides = {"terrain.rock_field.per_metre": 1e5, "terrain.x_max_m": 10.15}
    with pytest.raises(ConfigError) as err:
        load_params(overrides=overrides)
    assert err.value.key == "terrain.rock_field.per_metre" and sampled == []
    assert "191 MiB" in str(err.value) and "64 MiB" in str(err.value), str(err.value)


@pytest.mark.parametrize(
    "text",
    [
        "\ufeff0.2,0\n0.3,0.001\n0.5,0.001\n",  # a spreadsheet's: BOM, no header
        "\ufeffx_m,z_m\r\n0.2,0\r\n0.3,0.001\r\n0.5,0.001\r\n",  # BOM, header, CRLF
        "# measured\n\n  # indented comment\nx, z\n0.2, 0\n0.3, 0.001\n0.5, 0.001\n",
    ],
)
def test_a_profile_file_is_read_as_meant(tmp_path, text):
    (tmp_path / "p.csv").write_bytes(text.encode("utf-8"))
    params = load_params(overrides={"terrain.points_file": str(tmp_path / "p.csv")})
    assert ciliahop.terrain.compose(params)["points_m"] == [[0.2, 0.0], [0.3, 0.001], [0.5, 0.001]]


def test_a_profile_file_is_read_once_per_run(tmp_path, monkeypatch):
    import pandas as pd

    (tmp_path / "p.csv").write_text("0.2,0\n0.3,0.001\n0.5,0.001\n")
    reads = []
    real = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: reads.append(1) or real(*a, **k))
    ciliahop.simulate(0.01, overrides={"terrain.points_file": str(tmp_path / "p.csv")})
    assert len(reads) == 1
    (tmp_path / "p.csv").write_text("0.2,0\n0.3,0.002\n0.5,0.001\n")  # changed: read again
    params = load_params(overrides={"terrain.points_file": str(tmp_path / "p.csv")})
    assert ciliahop.terrain.compose(params)["points_m"][1] == [0.3, 0.002] and len(reads) == 2


@pytest.mark.slow
def test_files_that_are_not_files_are_refused_by_name_without_blocking(tmp_path, monkeypatch):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    (tmp_path / "folder.csv").mkdir()
    cases = {
        str(fifo): "a FIFO (named pipe), not a CSV of x, z",
        os.devnull: "a character device, not a CSV of x, z",
        str(tmp_path / "folder.csv"): "a directory, not a CSV of x, z",
    }
    for path, fragment in cases.items():
        # in a child process with a timeout: a blocking open would fail the test, not hang it
        result = run_cli("params", "--set", f'terrain.points_file="{path}"', timeout=60)
        assert result.returncode == 2, result.stderr
        one_line_error(result.stderr, "`terrain.points_file`", path, fragment)
    (tmp_path / "big.csv").write_text("0.2,0\n" * 100)
    monkeypatch.setattr(ciliahop.terrain, "MAX_POINTS_FILE_BYTES", 512)
    with pytest.raises(ConfigError, match=r"600 B, larger than the 512 B") as err:
        load_params(overrides={"terrain.points_file": str(tmp_path / "big.csv")})
    assert err.value.key == "terrain.points_file"


def _overrides_for(key: str, value) -> dict:
    """Overrides that set `key` (a table's key: one table of that list) to `value`, with the
    other keys it is checked against at values that let it alone decide."""
    table, _, name = key.rpartition(".")
    if table == "terrain.rocks":
        row = {"x_m": 5000.0, "radius_m": 100.0, "height_m": 1.0, name: value}
        if name == "radius_m":
            row["height_m"] = value / 2
        return {"terrain.rocks": [row]}
    if table == "terrain.steps":
        return {"terrain.steps": [{"x_m": 5000.0, "height_m": 0.01, name: value}]}
    if table == "terrain.friction_patches":
        row = {"x_from_m": 5000.0, "x_to_m": 5001.0, "mu0": 0.1, name: value}
        if name == "x_to_m":
            row["x_from_m"] = -1e4
        if name == "x_from_m":
            row["x_to_m"] = 1e4
        return {"terrain.friction_patches": [row]}
    if key == "terrain.points_m":
        return {key: [[-1e4, 0.0], [value, 0.0]] if value > -1e4 else [[value, 0.0], [0.0, 0.0]]}
    if key == "body.outline_m":
        return {
            key: [[value, -0.03], [1.0, -0.03], [1.0, 0.03]]
            if value < 1.0
            else [[-0.05, -0.03], [value, -0.03], [value, 0.03]]
        }
    companions: dict[str, dict[str, Any]] = {
        # the eccentric mass is part of the robot; the start height has its own geometric check
        "body.mass_kg": {"motor.eccentric_mass_kg": 0.0},
        "motor.eccentric_mass_kg": {"body.mass_kg": 1000.0, "body.inertia_kg_m2": 1000.0},
        # an anchored tip needs a damper; the printed law takes none
        "cilia.damping_n_s_m": {"contact.law": "printed"},
        # the motor's mechanical time constant J_M R_M/(K_E K_τ) stays above 1e-6 s
        "motor.rotor_inertia_kg_m2": {"motor.resistance_ohm": 1e5},
        "terrain.x_min_m": {"terrain.x_max_m": 1e4},
        "terrain.x_max_m": {"terrain.x_min_m": -1e4},
        "terrain.rock_field.d_min_m": {"terrain.rock_field.d_max_m": 100.0},
        "terrain.rock_field.d_max_m": {"terrain.rock_field.d_min_m": 1e-6},
        "terrain.roughness.wavelength_min_m": {"terrain.roughness.wavelength_max_m": 1e4},
        "terrain.roughness.wavelength_max_m": {"terrain.roughness.wavelength_min_m": 1e-6},
    }
    return {key: value, **companions.get(key, {})}


def _ends(key: str):
    """(value, inside) at both ends of the range of `key` and one step beyond each."""
    allowed = RANGES[key]
    integer = isinstance(allowed.low, int) and isinstance(allowed.high, int)
    for bound, is_open, outward in (
        (allowed.low, allowed.low_open, -1),
        (allowed.high, allowed.high_open, 1),
    ):
        if math.isinf(bound):
            continue
        if integer:
            yield (bound - outward if is_open else bound), True
            yield (bound if is_open else bound + outward), False
        else:
            step = math.nextafter(bound, -outward * math.inf)
            yield (step if is_open else bound), True
            yield (bound if is_open else math.nextafter(bound, outward * math.inf)), False


# where an end of a range is refused by a check across keys of the default robot (not by the
# range), the key named, and why the test cannot avoid it
_GEOMETRY = {
    "body.z0_m": "the default cilia put their roots below z = 0 at a start height of 0",
    "motor.duty": "a constant or a schedule, checked by the config itself",
    "control.duty_max": "its lower end, -1, is below the default `control.duty_min` = 0",
}


_ROTOR = ("motor.eccentric_mass_kg", "motor.eccentric_radius_m", "motor.rotor_inertia_kg_m2")


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(RANGES))
def test_every_documented_range_holds_at_both_ends(key):
    base = {"body.z0_m": 1.0} if key.startswith("terrain.") else {}
    if key in _ROTOR:
        # the coupled drive joins these in J_r = J_M − m r_e² > 0; eqs. 8 and 11 do not
        base = {"motor.eccentric": "centrifugal"}
    for value, inside in _ends(key):
        overrides = {**base, **_overrides_for(key, value)}
        try:
            load_params(overrides=overrides)
        except ConfigError as err:
            if inside and key not in _GEOMETRY:
                pytest.fail(f"{key} = {value!r} (an end of its range) refused: {err}")
            if not inside:
                # refused by this key (an entry of a list by its index: `terrain.rocks[0].x_m`),
                # or where a patch's end meets its other end, by the table entry
                named = re.sub(r"\[\d+\]", "", err.key or "")
                patch = key.startswith("terrain.friction_patches.") and "must exceed" in str(err)
                assert named == key or (patch and named.startswith("terrain.friction_patches.")), (
                    key,
                    str(err),
                )
                assert "outside the plausible range" in str(err) or "must" in str(err), str(err)
        else:
            assert inside, f"{key} = {value!r} (beyond its range) accepted"


def test_a_seed_of_2_63_minus_1_is_accepted_and_one_more_refused():
    top = 2**63 - 1
    assert load_params(overrides={"terrain.rock_field.seed": top}).terrain.rock_field.seed == top
    line = str(refusal(overrides={"terrain.roughness.seed": top + 1}))
    assert "`terrain.roughness.seed` = 9223372036854775808" in line and "2^63 - 1" in line


def test_sweep_values_of_an_integer_key_are_not_rounded(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        'duration_s = 0.1\n[parameters]\n"terrain.rock_field.seed" = { values = [1.5, 2.5] }\n'
    )
    line = refused(invoke("sweep", str(spec), "--out", str(tmp_path / "out")))
    assert f"{spec}:3:" in line and 'parameters."terrain.rock_field.seed".values[0] = 1.5' in line
    assert "whole numbers" in line and not (tmp_path / "out").exists()


def _outline(n: int) -> list[list[float]]:
    return [
        [0.05 * math.cos(2 * math.pi * k / n), 0.05 * math.sin(2 * math.pi * k / n)]
        for k in range(n)
    ]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (
            ["--set", f"body.outline_m={_outline(1000)}"],
            ["`body.outline_m`", "and 998 more", "more than the 16"],
        ),
        (
            ["--set", "terrain.friction_patches=[[0.3, 0.4, 1e300]]"],
            ["`terrain.friction_patches[0].mu0`", "[0, 10]"],
        ),
        (
            ["--set", "terrain.steps=[{x_m = 0.3, height_m = 1e300}]"],
            ["`terrain.steps[0].height_m`", "[-100, 100] m"],
        ),
        (
            ["--set", "terrain.rocks=[[0.3, 1e300, 0.1]]"],
            ["`terrain.rocks[0].radius_m`", "[1e-06, 100] m"],
        ),
        (
            ["--set", f"terrain.points_m={[[k * 1e-3, 0.0] for k in range(100_001)]}"],
            ["`terrain.points_m`", "100,001 points", "and 99,999 more"],
        ),
        (["--set", "terrain.points_file=''"], ["`terrain.points_file`"]),
        (
            ["--set", "motor.duty=" + str([[k, 0.5] for k in range(100_001)])],
            ["`motor.duty`", "schedule points"],
        ),
        (["--toml", ""], ["'--toml'", "empty file name"]),
    ],
)
def test_every_refusal_is_one_short_line_naming_its_key(args, fragments):
    result = invoke("params", *args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.lower().startswith("error: ")]
    assert len(lines) == 1 and len(lines[0]) <= 220, (len(lines[0]), lines)
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_unknown_metrics_are_cut_with_a_count_and_listed_by_a_flag(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        'duration_s = 0.1\nmetrics = ["mean_velocity"]\n'
        '[parameters]\n"motor.duty" = { values = [0.5] }\n'
    )
    line = refused(invoke("sweep", str(spec), "--out", str(tmp_path / "out")))
    count = len(ciliahop.design.spec.summary_metrics())
    assert f"({count} in all, `ciliahop sweep --list-metrics`)" in line, line
    assert len(line) - len(str(spec)) <= 200, line
    assert "valid: mean_velocity_m_s," in line, line
    listed = invoke("sweep", "--list-metrics")
    runs = list(ciliahop.design.spec.summary_metrics())
    from ciliahop.gait import GAIT_METRICS

    gaits = [f'{m}  (mode = "steady")' for m in GAIT_METRICS if m not in runs]
    assert listed.exit_code == 0 and listed.output.splitlines() == runs + gaits


@pytest.mark.slow
def test_a_partial_output_keeps_its_extension_and_is_never_put_beside_a_device(tmp_path):
    from ciliahop._io import partial_path

    assert partial_path(tmp_path / "run.csv") == tmp_path / "run.partial.csv"
    fifo = tmp_path / "run.csv"
    os.mkfifo(fifo)
    assert partial_path(fifo) == fifo and partial_path(Path(os.devnull)) == Path(os.devnull)
    # a failing run (too few steps) into a FIFO: the partial samples come through it, and
    # nothing is created beside it
    proc = subprocess.Popen(
        [*CLI, "simulate", "--duration", "0.5", "--set", "solver.max_steps=200", "-o", str(fifo)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    with fifo.open() as pipe:
        data = pipe.read()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert data.startswith("# partial run: ") and data.count("\n") > 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    result = run_cli(
        "simulate",
        "--duration",
        "0.5",
        "--set",
        "solver.max_steps=200",
        "-o",
        "out.csv",
        cwd=tmp_path,
    )
    assert result.returncode == 2 and (tmp_path / "out.partial.csv").is_file()
    assert not (tmp_path / "out.csv").exists()


def _all_commands(command, prefix=()):
    yield prefix, command
    for name, sub in getattr(command, "commands", {}).items():
        yield from _all_commands(sub, (*prefix, name))


def test_every_preset_key_and_command_named_in_help_exists():
    from ciliahop.config import PRESETS, SUBSECTIONS

    commands = set(main.commands)
    checked = {"keys": 0, "commands": 0, "presets": 0}
    for path, _command in _all_commands(main):
        output = invoke(*path, "--help").output
        text = " ".join(output.split())
        # commands: in backquotes, and the examples (lines that start with one)
        named = re.findall(r"`ciliahop ([a-z][a-z-]*)", text) + [
            line.split()[1]
            for line in output.splitlines()
            if line.strip().startswith("ciliahop ") and line.split()[1][0].isalpha()
        ]
        for key in re.findall(
            r"\b(?:body|environment|cilia|motor|contact|terrain|run|solver)\.[a-z0-9_.]*[a-z0-9_]",
            text,
        ):
            if key.rpartition(".")[2] in ("csv", "parquet", "png", "toml", "json", "html", "gif"):
                continue  # a file name (run.parquet), not a key
            assert key in KEYS or key in SUBSECTIONS, (path, key)
            checked["keys"] += 1
        for name in named:
            assert name in commands, (path, name)
            checked["commands"] += 1
        for name in re.findall(r"\b((?:table1|paper)[a-z0-9-]*)\b", text):
            assert name in PRESETS, (path, name)
            checked["presets"] += 1
    assert all(n > 5 for n in checked.values()), checked


@pytest.mark.parametrize(
    ("call", "argument"),
    [
        (lambda: ciliahop.simulate_to_parquet(123, 0.1), "path"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate_to_parquet("", 0.1), "path"),
        (lambda: ciliahop.simulate_to_parquet("a.parquet", 0.1, partial=5), "partial"),  # type: ignore[arg-type]
        (
            lambda: ciliahop.simulate_to_parquet("a.parquet", 0.1, record_forces="yes"),  # type: ignore[arg-type]
            "record_forces",
        ),
        (lambda: ciliahop.simulate("1"), "duration_s"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(0.1, rate_hz=None), "rate_hz"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(0.1, record_forces="yes"), "record_forces"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(0.1, record_accelerations=1), "record_accelerations"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate(0.1, max_wall_s="x"), "max_wall_s"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate_batch([{}], 0.1, keep_samples=None), "keep_samples"),  # type: ignore[arg-type]
        (lambda: ciliahop.simulate_batch(3, 0.1), "overrides_list"),  # type: ignore[arg-type]
        (lambda: ciliahop.read_parquet(3), "path"),  # type: ignore[arg-type]
        (lambda: ciliahop.Result.to_csv(None, 3), "path"),  # type: ignore[arg-type]
        (lambda: ciliahop.Result.to_parquet(None, 3.5), "path"),  # type: ignore[arg-type]
    ],
)
def test_every_entry_point_names_the_argument_of_a_wrong_type(
    call, argument, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.key == argument and f"`{argument}`" in str(err.value), str(err.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_configs_specs_and_measurements_that_are_not_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for args, fragment in (
        (["params", "--config", str(fifo)], "is a FIFO (named pipe), not a config file"),
        (["sweep", str(fifo), "--out", str(tmp_path / "o")], "is a FIFO (named pipe), not a spec"),
        (["friction", str(fifo)], "is a FIFO (named pipe), not a slope-test angle file"),
    ):
        result = run_cli(*args, timeout=60)  # a blocking open would time out, not hang
        assert result.returncode == 2, result.stderr
        one_line_error(result.stderr, str(fifo), fragment)

"""Design exploration: sweep specs, datasets and resume, the Dask back end under a worker kill,
the optimisers on problems with known optima and on the robot, and Sobol indices."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import load_params
from ciliahop.cli import main
from ciliahop.design.optimize import (
    Evaluation,
    UnitProblem,
    cmaes,
    nsga2,
    optimize_spec,
    pareto_mask,
)
from ciliahop.design.outputs import write_outputs
from ciliahop.design.sampling import (
    EQ7_MARGIN,
    coupled_overrides,
    iter_points,
    sample_unit,
)
from ciliahop.design.sensitivity import analyse_function
from ciliahop.design.spec import SensitivitySection, canonical_value, parse_spec
from ciliahop.design.sweep import load_sweep, run_sweep
from ciliahop.errors import ConfigError, SimulationError
from helpers import write

ISSUE_SPEC = """\
duration_s = 10.0
metrics = ["mean_velocity_m_s"]          # names from the run summary
[fixed]
"motor.duty" = 1.0
[parameters]
"cilia.angle_deg" = { values = [50, 60, 70] }          # a grid axis
"motor.supply_voltage_v" = { low = 2.0, high = 4.0 }   # sampled
[sampling]
method = "sobol"   # grid | random | lhs | sobol, for the low/high parameters
n = 64
seed = 1
"""

# a small sweep with every kind of row: ok, invalid (80° breaks eq. 7), failed (max_steps)
MIXED_SPEC = """\
duration_s = 0.5
metrics = ["mean_velocity_m_s", "hop_count", "energy_per_metre_j_m", "max_abs_pitch_rad"]
[parameters]
"cilia.angle_deg" = { values = [55, 80] }
"solver.max_steps" = { values = [100000000, 40] }
"motor.supply_voltage_v" = { low = 2.0, high = 4.0 }
[sampling]
method = "random"
n = 3
seed = 7
"""


def invoke(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def assert_refused(result, *fragments: str) -> str:
    """Exit code 2, no traceback, one line on stderr holding every fragment."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    stderr = result.stderr
    assert stderr.startswith("error: ") and stderr.count("\n") == 1, stderr
    for fragment in fragments:
        assert fragment in stderr, stderr
    return stderr


# --- the spec and its points ---------------------------------------------------------------------


def test_issue_spec_crosses_each_sobol_sample_with_the_grid():
    spec = parse_spec(ISSUE_SPEC, file="issue.toml")
    points = list(iter_points(spec))
    assert spec.sweep_size() == len(points) == 64 * 3
    angles = [p["cilia.angle_deg"] for p in points]
    assert {a: angles.count(a) for a in set(angles)} == {50.0: 64, 60.0: 64, 70.0: 64}
    voltages = np.array([p["motor.supply_voltage_v"] for p in points]).reshape(64, 3)
    # every sample is crossed with all three angles
    assert np.all(voltages == voltages[:, :1])
    assert np.all((voltages >= 2.0) & (voltages <= 4.0))
    # a scrambled Sobol' set of 64 puts one point in each 1/64 of the interval
    strata = np.floor((voltages[:, 0] - 2.0) / 2.0 * 64).astype(int)
    assert sorted(strata) == list(range(64))
    assert list(iter_points(parse_spec(ISSUE_SPEC))) == points  # the seed fixes the points


def test_sampling_methods_and_axis_scales():
    lhs = sample_unit("lhs", 10, 3, seed=4)
    for column in lhs.T:  # one point in each of the 10 strata of every axis
        assert sorted(np.floor(column * 10).astype(int)) == list(range(10))
    assert np.array_equal(sample_unit("random", 5, 2, 3), sample_unit("random", 5, 2, 3))
    assert not np.array_equal(sample_unit("random", 5, 2, 3), sample_unit("random", 5, 2, 4))
    spec = parse_spec(
        """
        duration_s = 1.0
        [parameters]
        "cilia.stiffness_n_m" = { low = 100.0, high = 10000.0, scale = "log", points = 3 }
        "cilia.count" = { low = 2, high = 6 }
        [sampling]
        method = "grid"
        n = 5
        """
    )
    points = list(iter_points(spec))
    stiffness = sorted({p["cilia.stiffness_n_m"] for p in points})
    assert stiffness == pytest.approx([100.0, 1000.0, 10000.0], rel=1e-12)
    assert sorted({p["cilia.count"] for p in points}) == [2, 3, 4, 5, 6]
    assert all(isinstance(p["cilia.count"], int) for p in points)
    assert len(points) == 15


BAD_SPECS = [
    (
        'duration_s = 1.0\n[parameters]\n"cilia.angel_deg" = { values = [50, 60] }\n',
        ["bad.toml:3:", "cilia.angel_deg", "did you mean `cilia.angle_deg`"],
    ),
    (
        'duration_s = 1.0\nmetrics = ["mean_velocity_m_s", "speed"]\n',
        ["bad.toml:2:", 'unknown metric "speed"', "mean_velocity_m_s"],
    ),
    (
        (
            'duration_s = 1.0\n[parameters]\n"motor.supply_voltage_v" = { low = 4.0, high = 2.0 }\n'
            "[sampling]\nn = 4\n"
        ),
        [
            "bad.toml:3:",
            "motor.supply_voltage_v",
            "`low` = 4.0 is not below `high` = 2.0",
            "wrong way round",
        ],
    ),
    (
        (
            'duration_s = 1.0\n[parameters]\n"motor.duty" = { low = 0.1, high = 0.9 }\n'
            '[sampling]\nmethod = "halton"\nn = 4\n'
        ),
        ["bad.toml:5:", '"halton"', '"grid", "random", "lhs", "sobol"'],
    ),
    (
        'duration_s = 1.0\n[fixed]\n"motor.duty" = 1.5\n',
        ["bad.toml:3:", "`motor.duty` = 1.5", "must be in [0, 1]"],
    ),
    (
        (
            'duration_s = 1.0\n[parameters]\n"motor.duty" = { low = 0.5, high = 1.5 }\n'
            "[sampling]\nn = 2\n"
        ),
        ["bad.toml:3:", 'parameters."motor.duty".high = 1.5', "must be in [0, 1]"],
    ),
    (
        'duration_s = 1.0\n[sampling]\nmetod = "lhs"\n',
        ["bad.toml:3:", "unknown key `sampling.metod`", "method, n, seed"],
    ),
    ("duration_s = -1.0\n", ["bad.toml:1:", "`duration_s` = -1.0", "greater than 0"]),
]


@pytest.mark.parametrize(("text", "fragments"), BAD_SPECS)
def test_bad_spec_is_one_line_naming_file_line_and_key(tmp_path, monkeypatch, text, fragments):
    spec = write(tmp_path, "bad.toml", text)
    monkeypatch.chdir(tmp_path)  # the message names the file as given
    result = invoke("sweep", "bad.toml", "--out", str(tmp_path / "out"))
    assert_refused(result, *fragments)
    assert not (tmp_path / "out").exists()
    assert spec.read_text(encoding="utf-8") == text  # the spec left as it was


@pytest.mark.slow
def test_unreachable_scheduler_fails_after_the_connect_timeout(tmp_path):
    spec = write(
        tmp_path, "s.toml", 'duration_s = 0.5\n[parameters]\n"motor.duty" = { values = [0.5] }\n'
    )
    with socket.socket() as sock:  # a port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    result = invoke(
        "sweep",
        str(spec),
        "--out",
        str(tmp_path / "out"),
        "--scheduler",
        f"tcp://127.0.0.1:{port}",
        "--connect-timeout",
        "2",
    )
    # the refusal names the timeout it waited (a hang would never return)
    assert_refused(result, f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 2 s")
    assert_refused(
        invoke("sweep", str(spec), "--out", str(tmp_path / "o2"), "--scheduler", "host:port"),
        '"host:port" is not a scheduler address',
    )


def test_output_directory_of_another_sweep_is_refused(tmp_path):
    first = write(
        tmp_path,
        "a.toml",
        'duration_s = 0.5\n[parameters]\n"motor.duty" = { values = [0.5, 1.0] }\n',
    )
    second = write(
        tmp_path,
        "b.toml",
        'duration_s = 0.6\n[parameters]\n"motor.duty" = { values = [0.5, 1.0] }\n',
    )
    out = tmp_path / "out"
    assert invoke("sweep", str(first), "--out", str(out)).exit_code == 0
    assert_refused(
        invoke("sweep", str(second), "--out", str(out), "--resume"), "holds another sweep's data"
    )
    assert_refused(
        invoke("sweep", str(first), "--out", str(out)),
        "already holds 2 of this sweep's runs",
        "--resume",
    )
    done = invoke("sweep", str(first), "--out", str(out), "--resume")
    assert done.exit_code == 0 and "all 2 runs are done" in done.output
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert_refused(invoke("sweep", str(first), "--out", str(foreign)), "holds no sweep")


# --- sweeps ---------------------------------------------------------------------------------------


def test_sweep_rows_equal_single_simulate_runs(tmp_path):
    spec = parse_spec(MIXED_SPEC)
    # The printed law: its eq. 7 makes the 80° points invalid.
    report = run_sweep(spec, load_params("paper"), tmp_path / "out")
    assert (report.points, report.ran, report.ok, report.invalid, report.failed) == (
        12,
        12,
        3,
        6,
        3,
    )
    frame = load_sweep(tmp_path / "out")
    assert frame["run_id"].is_unique and len(frame) == 12
    assert list(frame["point"]) == list(range(12))
    metrics = ["mean_velocity_m_s", "hop_count", "energy_per_metre_j_m", "max_abs_pitch_rad"]
    for row in frame.to_dict("records"):
        point = {k: canonical_value(k, row[k]) for k in spec.parameters}
        if row["status"] == "ok":
            summary = ciliahop.simulate(0.5, preset="paper", overrides=point).summary
            for name in metrics:  # bit for bit: the batch is the single run
                assert row[name] == summary[name], name
            assert row["error"] is None or pd.isna(row["error"])
        elif row["status"] == "invalid":
            assert point["cilia.angle_deg"] == 80.0
            with pytest.raises(ConfigError) as refused:
                load_params("paper", overrides=point)
            assert row["error"] == str(refused.value)
            assert "μ0·|tanφ| = 1.30 ≥ 1" in row["error"]
            assert all(pd.isna(row[m]) for m in metrics)
        else:
            assert row["status"] == "failed" and point["solver.max_steps"] == 40
            with pytest.raises(SimulationError) as failed:
                ciliahop.simulate(0.5, preset="paper", overrides=point)
            assert failed.value.kind == "TooManySteps"
            assert row["error"].startswith("TooManySteps: more than solver.max_steps = 40 steps")
    # the run id depends on the parameters only
    again = run_sweep(spec, load_params("paper"), tmp_path / "again")
    assert again.ran == 12
    assert load_sweep(tmp_path / "again").equals(frame)


class Interrupted(Exception):
    pass


@pytest.mark.slow
def test_resume_after_an_interruption_gives_the_uninterrupted_dataset(tmp_path):
    spec = parse_spec(
        """
        duration_s = 0.5
        metrics = ["mean_velocity_m_s", "contact_fraction"]
        [parameters]
        "cilia.angle_deg" = { values = [50, 65] }
        "motor.supply_voltage_v" = { low = 2.0, high = 4.0 }
        [sampling]
        method = "lhs"
        n = 10
        seed = 2
        """
    )
    full = run_sweep(spec, load_params(), tmp_path / "full", batch_size=4)
    assert (full.ran, full.parts) == (20, 5)

    out = tmp_path / "cut"

    def stop_after_two(path: Path, runs: int) -> None:
        if len(list(out.glob("part-*.parquet"))) == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        run_sweep(spec, load_params(), out, batch_size=4, on_part=stop_after_two)
    assert len(load_sweep(out)) == 8  # both finished parts kept
    # a part interrupted while being written leaves only a temporary file, which is ignored
    (out / ".part-000002.parquet.1234.abcd.tmp").write_bytes(b"PAR1 half a part")
    with pytest.raises(ConfigError, match="add --resume"):
        run_sweep(spec, load_params(), out, batch_size=4)
    resumed = run_sweep(spec, load_params(), out, batch_size=4, resume=True)
    assert (resumed.skipped, resumed.ran) == (8, 12)
    frame = load_sweep(out)
    assert frame["run_id"].is_unique
    assert frame.equals(load_sweep(tmp_path / "full"))
    assert run_sweep(spec, load_params(), out, resume=True).ran == 0


@pytest.mark.slow
def test_cli_sweep_then_plots(tmp_path):
    spec = write(
        tmp_path,
        "s.toml",
        MIXED_SPEC.replace('"solver.max_steps" = { values = [100000000, 40] }\n', ""),
    )
    out = tmp_path / "out"
    result = invoke(
        "sweep", str(spec), "--out", str(out), "--preset", "paper", "--set", "motor.duty=0.8"
    )
    assert result.exit_code == 0, result.output
    assert "ran 6 of 6 runs (3 ok, 3 invalid)" in result.output
    frame = pd.read_parquet(out)  # a plain Parquet dataset for other tools
    assert len(frame) == 6 and set(frame["status"]) == {"ok", "invalid"}
    row = frame.sort_values("point").iloc[0]
    point = {k: float(row[k]) for k in ("cilia.angle_deg", "motor.supply_voltage_v")}
    single = ciliahop.simulate(0.5, preset="paper", overrides={"motor.duty": 0.8, **point})
    assert row["mean_velocity_m_s"] == single.summary["mean_velocity_m_s"]

    line = invoke("plot-sweep", str(out), "--x", "motor.supply_voltage_v", "--metric", "hop_count")
    assert line.exit_code == 0, line.output
    heat = invoke(
        "plot-sweep",
        str(out),
        "--x",
        "cilia.angle_deg",
        "--y",
        "motor.supply_voltage_v",
        "--metric",
        "mean_velocity_m_s",
        "-o",
        str(tmp_path / "heat.png"),
    )
    assert heat.exit_code == 0, heat.output
    for png in [*(out / "_plots").glob("*.png"), tmp_path / "heat.png"]:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert len(pd.read_parquet(out)) == 6  # the plots do not disturb the dataset
    assert_refused(
        invoke("plot-sweep", str(out), "--x", "cilia.length_m", "--metric", "hop_count"),
        "not a parameter",
        "cilia.angle_deg, motor.supply_voltage_v",
    )
    assert_refused(
        invoke("plot-sweep", str(out), "--x", "cilia.angle_deg", "--metric", "speed"),
        "not recorded",
        "mean_velocity_m_s",
    )


# --- the Dask back end ----------------------------------------------------------------------------


KILL_SPEC = """\
duration_s = 1.0
metrics = ["mean_velocity_m_s", "hop_count", "energy_drawn_j"]
[parameters]
"cilia.angle_deg" = { values = [50, 60, 70, 80] }
"motor.supply_voltage_v" = { low = 2.0, high = 4.0 }
[sampling]
method = "lhs"
n = 60
seed = 3
"""


@pytest.mark.slow
def test_dask_sweep_survives_a_killed_worker(tmp_path, design_dask_cluster):
    from ciliahop.design.backends import DaskBackend

    _, client = design_dask_cluster
    spec = parse_spec(KILL_SPEC)
    reference = run_sweep(spec, load_params("paper"), tmp_path / "local", batch_size=8)
    assert reference.ran == 240

    killed: dict[str, int] = {}

    def kill_a_busy_worker(path: Path, runs: int) -> None:
        if killed:
            return
        deadline = time.perf_counter() + 10.0
        busy: list[str] = []
        while not busy and time.perf_counter() < deadline:  # the next batch reaching a worker
            busy = [w for w, keys in client.processing().items() if keys]
            time.sleep(0.002)
        pids = client.run(os.getpid)
        worker = busy[0]
        killed["pid"] = pids[worker]
        killed["done_before"] = len(list((tmp_path / "dask").glob("part-*.parquet")))
        os.kill(pids[worker], signal.SIGKILL)

    backend = DaskBackend(client=client)
    report = run_sweep(
        spec,
        load_params("paper"),
        tmp_path / "dask",
        backend=backend,
        batch_size=8,
        on_part=kill_a_busy_worker,
    )
    assert killed["done_before"] < report.parts == 30  # killed in the middle, with work on it
    assert killed["pid"] not in client.run(os.getpid).values()
    frame = load_sweep(tmp_path / "dask")
    assert len(frame) == 240 and frame["run_id"].is_unique
    assert frame.equals(load_sweep(tmp_path / "local"))  # the same numbers, bit for bit
    assert (frame["status"] == "ok").sum() == 180


@pytest.mark.slow
def test_cli_sweep_on_a_scheduler_and_on_a_local_cluster(tmp_path, design_dask_cluster):
    cluster, _ = design_dask_cluster
    spec = write(tmp_path, "s.toml", KILL_SPEC.replace("n = 60", "n = 6"))
    local = invoke("sweep", str(spec), "--out", str(tmp_path / "a"))
    remote = invoke(
        "sweep",
        str(spec),
        "--out",
        str(tmp_path / "b"),
        "--scheduler",
        cluster.scheduler_address,
        "--batch-size",
        "5",
    )
    assert local.exit_code == 0 and remote.exit_code == 0, remote.output
    assert "Dask scheduler at" in remote.output
    started = invoke(
        "sweep", str(spec), "--out", str(tmp_path / "c"), "--cluster", "local", "--workers", "2"
    )
    assert started.exit_code == 0 and "local Dask cluster" in started.output
    for other in ("b", "c"):
        assert load_sweep(tmp_path / other).equals(load_sweep(tmp_path / "a"))


# --- optimisation ---------------------------------------------------------------------------------


def test_cmaes_finds_the_optimum_of_a_constrained_quadratic():
    # min (x − 0.3)² + (y − 0.8)² with x + y ≤ 0.9: the optimum (0.2, 0.7) lies on the constraint
    def quadratic(U):
        F = ((U[:, 0] - 0.3) ** 2 + (U[:, 1] - 0.8) ** 2)[:, None]
        G = (U[:, 0] + U[:, 1] - 0.9)[:, None]
        return Evaluation(F, G, np.ones(len(U), dtype=bool))

    history = cmaes(UnitProblem(2, 1, 1, quadratic), evaluations=600, population=12, seed=1)
    U, ev, _ = history.arrays()
    f = np.where(ev.feasible, ev.F[:, 0], np.inf)
    best = int(np.argmin(f))
    assert np.abs(U[best] - [0.2, 0.7]).max() < 1e-3
    assert f[best] == pytest.approx(0.02, abs=1e-5)
    assert len(U) <= 600


@pytest.mark.slow
def test_nsga2_finds_the_zdt1_front():
    # ZDT1 (Zitzler, Deb, Thiele 2000): the front is f2 = 1 − √f1 for f1 in [0, 1]
    def zdt1(U):
        f1 = U[:, 0]
        g = 1.0 + 9.0 * np.mean(U[:, 1:], axis=1)
        F = np.column_stack([f1, g * (1.0 - np.sqrt(f1 / g))])
        return Evaluation(F, np.zeros((len(U), 0)), np.ones(len(U), dtype=bool))

    history = nsga2(UnitProblem(3, 2, 0, zdt1), evaluations=6000, population=40, seed=1)
    _, ev, generation = history.arrays()
    assert generation.max() == 149
    front = ev.F[pareto_mask(ev.F, ev.feasible)]
    assert np.abs(front[:, 1] - (1.0 - np.sqrt(front[:, 0]))).max() < 0.01
    covered = np.unique(np.floor(front[:, 0] * 10).clip(0, 9))
    assert list(covered) == list(range(10))  # spread along the whole front


def test_pareto_mask():
    F = np.array([[1.0, 4.0], [2.0, 2.0], [3.0, 3.0], [4.0, 1.0], [2.0, 2.0], [0.5, 9.0]])
    feasible = np.array([True, True, True, True, True, False])
    assert pareto_mask(F, feasible).tolist() == [True, True, False, True, False, False]


@pytest.mark.slow
def test_eq7_is_respected_by_construction():
    spec = parse_spec(
        """
        duration_s = 1.0
        [parameters]
        "cilia.angle_deg" = { low = 60.0, high = 85.0 }
        "cilia.friction_mu0" = { low = 0.1, high = 0.5 }
        """
    )
    keys = spec.bounded_keys
    U = np.random.default_rng(0).random((2000, 2))
    # Eq. 7 binds under the printed law; the isotropic anchored law maps the box as it is.
    free, none = coupled_overrides(keys, spec.parameters, load_params(), U, strict=False)
    assert none == [] and max(p["cilia.angle_deg"] for p in free) > 77.1
    points, notes = coupled_overrides(keys, spec.parameters, load_params("paper"), U, strict=False)
    products = [
        p["cilia.friction_mu0"] * math.tan(math.radians(p["cilia.angle_deg"])) for p in points
    ]
    assert max(products) <= EQ7_MARGIN + 1e-12
    assert max(products) > 0.99  # the space reaches the limit
    assert max(p["cilia.angle_deg"] for p in points) == pytest.approx(
        math.degrees(math.atan(EQ7_MARGIN / 0.1)), abs=0.05
    )
    assert "cut to [60, 84.2" in notes[0]
    for point in points[:50]:
        load_params("paper", overrides=point)  # every design is a valid config
    straddle = parse_spec(
        'duration_s = 1.0\n[parameters]\n"cilia.angle_deg" = { low = 60.0, high = 120.0 }\n'
    )
    with pytest.raises(ConfigError, match=r"straddle the band from 77\.0° to 103\.0°"):
        coupled_overrides(
            ["cilia.angle_deg"], straddle.parameters, load_params("paper"), U, strict=False
        )


ROBOT_OPTIMIZE = """\
duration_s = 3.0
[parameters]
"cilia.angle_deg" = { low = 40, high = 70 }
"motor.supply_voltage_v" = { low = 1.5, high = 4.5 }
"cilia.stiffness_n_m" = { low = 1000, high = 4000, scale = "log" }
"cilia.length_m" = { low = 0.012, high = 0.02 }
[optimize]
objectives = [{ metric = "mean_velocity_m_s", goal = "max" }]
constraints = [{ metric = "max_hop_height_m", max = 1.2e-4 }]
evaluations = 96
population = 8
seed = 0
"""


@pytest.mark.slow
def test_cmaes_beats_equal_budget_random_search_on_the_robot(tmp_path):
    spec = parse_spec(ROBOT_OPTIMIZE, file="robot.toml")
    cma = optimize_spec(spec, load_params("paper"))
    rnd = optimize_spec(spec, load_params("paper"), algorithm="random")
    assert len(cma.history) == len(rnd.history) == 96
    best_cma = cma.history.loc[cma.best[0]]
    best_rnd = rnd.history.loc[rnd.best[0]]
    assert best_cma["max_hop_height_m"] <= 1.2e-4
    assert best_cma["mean_velocity_m_s"] > best_rnd["mean_velocity_m_s"] > 0.0
    assert best_cma["mean_velocity_m_s"] > 3.4e-4
    written = write_outputs(cma, tmp_path / "opt")
    assert {p.name for p in written} == {"history.parquet", "best.toml", "convergence.png"}
    # the written design is a complete config that reproduces the optimum
    rerun = ciliahop.simulate(3.0, preset=None, config=tmp_path / "opt" / "best.toml")
    assert rerun.summary["mean_velocity_m_s"] == best_cma["mean_velocity_m_s"]
    assert len(pd.read_parquet(tmp_path / "opt" / "history.parquet")) == 96


@pytest.mark.slow
def test_cli_optimize_writes_a_pareto_set_that_simulate_runs(tmp_path):
    spec = write(
        tmp_path,
        "speed-energy.toml",
        """
        duration_s = 1.0
        [parameters]
        "cilia.angle_deg" = { low = 50, high = 85 }
        "motor.supply_voltage_v" = { low = 1.5, high = 4.5 }
        [optimize]
        objectives = [{ metric = "max_hop_height_m", goal = "max" },
                      { metric = "energy_drawn_j", goal = "min" }]
        evaluations = 48
        population = 12
        seed = 2
        """,
    )
    out = tmp_path / "opt"
    result = invoke("optimize", str(spec), "--preset", "paper", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "bounds cut to [50, 77.0347]" in result.stderr  # eq. 7, by construction
    history = pd.read_parquet(out / "history.parquet")
    assert len(history) == 48 and history["cilia.angle_deg"].max() <= 77.0347
    designs = sorted((out / "pareto").glob("*.toml"))
    assert len(designs) == int(history["pareto"].sum()) >= 2
    front = history[history["pareto"]].sort_values("max_hop_height_m")
    # higher hops cost more energy: the front rises in both
    assert front["energy_drawn_j"].is_monotonic_increasing
    for path in designs[:3]:
        simulated = invoke("simulate", "--config", str(path), "--duration", "1", "--json")
        assert simulated.exit_code == 0, simulated.output
        summary = json.loads(simulated.output)["summary"]
        match = front[front["max_hop_height_m"] == summary["max_hop_height_m"]]
        assert len(match) == 1 and match["energy_drawn_j"].item() == summary["energy_drawn_j"]
    assert (out / "pareto.png").stat().st_size > 10_000
    assert_refused(invoke("optimize", str(spec), "--out", str(out)), "is not empty")


# --- sensitivity ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_sobol_indices_of_the_ishigami_function():
    a, b = 7.0, 0.1  # Ishigami & Homma (1990); indices from Saltelli et al. (2008)
    V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
    V1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    V2 = a**2 / 8
    V13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    S1 = [V1 / V, V2 / V, 0.0]
    ST = [(V1 + V13) / V, V2 / V, V13 / V]
    assert pytest.approx([0.3139, 0.4424, 0.0], abs=1e-4) == S1
    assert pytest.approx([0.5576, 0.4424, 0.2437], abs=1e-4) == ST

    def ishigami(U):
        X = -math.pi + 2 * math.pi * U
        return (np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0]))[
            :, None
        ]

    result = analyse_function(
        ishigami, ["x1", "x2", "x3"], ["y"], SensitivitySection(n=2**13, seed=1, resamples=100)
    )
    table = result.indices
    assert np.abs(table["S1"].to_numpy() - S1).max() < 0.01
    assert np.abs(table["ST"].to_numpy() - ST).max() < 0.01
    assert (table["S1_conf"] < 0.03).all() and (table["ST_conf"] < 0.04).all()
    assert (np.abs(table["ST"].to_numpy() - ST) < table["ST_conf"].to_numpy()).all()


@pytest.mark.slow
def test_cli_sensitivity_on_the_robot(tmp_path):
    spec = write(
        tmp_path,
        "sens.toml",
        """
        duration_s = 0.5
        metrics = ["energy_drawn_j", "mean_velocity_m_s"]
        [parameters]
        "cilia.angle_deg" = { low = 50, high = 70 }
        "motor.supply_voltage_v" = { low = 2.0, high = 4.0 }
        [sensitivity]
        n = 32
        seed = 1
        """,
    )
    out = tmp_path / "sens"
    result = invoke("sensitivity", str(spec), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "N = 32 (128 runs)" in result.output
    indices = pd.read_parquet(out / "indices.parquet").set_index(["metric", "parameter"])
    # the energy the motor draws depends on its voltage, hardly on the cilia
    assert indices.loc[("energy_drawn_j", "motor.supply_voltage_v"), "ST"] > 0.95
    assert indices.loc[("energy_drawn_j", "cilia.angle_deg"), "ST"] < 0.02
    assert len(pd.read_parquet(out / "runs.parquet")) == 128
    assert (out / "sensitivity.png").stat().st_size > 10_000
    wide = write(
        tmp_path,
        "wide.toml",
        'duration_s = 0.5\n[parameters]\n"cilia.angle_deg" = { low = 50, high = 85 }\n',
    )
    # Eq. 7 binds under the printed law (the anchored law's isotropic tips have no such band).
    assert_refused(
        invoke("sensitivity", str(wide), "--preset", "paper", "--out", str(tmp_path / "w")),
        "wide.toml:3:",
        "Sobol indices need every point valid",
        "[50, 77.0347]",
    )


def test_the_controller_gains_are_optimizable_like_any_key():
    # the speed PI's gains as variables (docs/control.md, "Tuning the controller's gains")
    spec = parse_spec(
        """
        duration_s = 2.0
        rate_hz = 100.0
        [fixed]
        "control.kind" = "speed"
        [parameters]
        "control.kp_s_m" = { low = 50.0, high = 800.0, scale = "log" }
        "control.ki_1_m" = { low = 10.0, high = 160.0, scale = "log" }
        [optimize]
        objectives = [{ metric = "energy_drawn_j", goal = "min" }]
        evaluations = 8
        population = 4
        seed = 0
        """,
        file="gains.toml",
    )
    result = optimize_spec(spec, load_params())
    history = result.history
    assert len(history) == 8 and (history["status"] == "ok").all()
    assert history["control.kp_s_m"].between(50.0, 800.0).all()
    assert history["control.kp_s_m"].nunique() == 8
    # the gains change the run: eight different energies, and the best is the run of its gains
    assert history["energy_drawn_j"].nunique() == 8
    best = result.design(result.best[0])
    assert best.control.kind == "speed"
    rerun = ciliahop.simulate(2.0, preset=None, config=best, rate_hz=100.0)
    assert rerun.summary["energy_drawn_j"] == history.loc[result.best[0], "energy_drawn_j"]
    assert rerun.summary["energy_drawn_j"] == history["energy_drawn_j"].min()

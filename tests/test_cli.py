"""The command line: bad input exits 2 with one line and no traceback; files it writes read back."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import load_params
from ciliahop.cli import main

DOCUMENTED_COLUMNS = [
    "t_s",
    "x_m",
    "z_m",
    "theta_rad",
    "vx_m_s",
    "vz_m_s",
    "theta_dot_rad_s",
    "motor_angle_rad",
    "motor_speed_rad_s",
    "motor_current_a",
    "energy_drawn_j",
    "energy_dissipated_j",
    "work_eccentric_j",
    "work_reaction_torque_j",
    "dissipated_dampers_j",
    "dissipated_friction_j",
    "dissipated_drag_j",
    "dissipated_body_contact_j",
    "motor_torque_n_m",
    "voltage_v",
    "contacts",
    "clearance_m",
    "com_x_m",
    "com_z_m",
    "mechanical_energy_j",
    "energy_created_j",
]


def invoke(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def assert_refused(result, *fragments: str) -> str:
    """Exit code 2, no traceback, and (for our own errors) exactly one line on stderr."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    stderr = result.stderr
    for fragment in fragments:
        assert fragment in stderr, stderr
    return stderr


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (
            ["--preset", "paper", "--set", "cilia.angle_deg=80"],
            ["error: `cilia.angle_deg` = 80 makes μ0·|tanφ| = 1.30 ≥ 1"],
        ),
        (
            ["--set", "cilia.angle=60"],
            ["error: unknown key `cilia.angle`; did you mean `cilia.angle_deg`?"],
        ),
        (
            ["--set", "body.mass_kg=-1"],
            ["error: `body.mass_kg` = -1: must be a finite number > 0 (kg)"],
        ),
        (["--set", "motor.duty=1.5"], ["error: `motor.duty` = 1.5"]),
        (["--set", "contact.friction_law=smoth"], ['"coulomb", "smooth"']),
        (["--set", "motor.duty"], ["error:", "key=value"]),
        (["--set", "cilia.root_x_m=[0.03,0.01"], ["error:", "not a TOML value"]),
        (
            ["--set", "cilia.root_x_m=[0.03,0.01]"],
            ["error: `cilia.root_x_m`", "has 2 values", "`cilia.count` = 8"],
        ),
        (["--set", "solver.method=rk45"], ['"dopri5", "dop853", "rk4"']),
        (
            ["--output", "run.txt"],
            ['error: --output run.txt: ".txt" is not a known format', ".csv or .parquet"],
        ),
        (["--output", "run"], ["no extension"]),
        (["--output", "run.csv/run.csv"], ["run.csv is a file"]),
        (["--plot", "run.jpg"], ["error: --plot run.jpg", ".png"]),
        (["--config", "absent.toml"], ["error: absent.toml: no such config file"]),
    ],
)
def test_simulate_refuses_bad_input_in_one_line(args, fragments, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.csv").write_text("")
    stderr = assert_refused(invoke("simulate", "--duration", "0.01", *args), *fragments)
    assert stderr.count("\n") == 1 and stderr.startswith("error: ")
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]  # nothing written
    assert (tmp_path / "run.csv").read_text() == ""


def test_simulate_creates_the_output_directory(tmp_path):
    out = tmp_path / "out" / "run.parquet"
    assert invoke("simulate", "--duration", "0.1", "-o", str(out)).exit_code == 0
    run = ciliahop.read_parquet(out)  # 0.1 s at the default 1 kHz: t = 0, 1 ms, ..., 0.1 s
    assert run.status == "ok" and len(run) == 101 and run["t_s"][-1] == pytest.approx(0.1)


def test_bad_config_file_names_file_and_line(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(
        '[body]\nmass_kg = 1.4\n\n[cilia]\nangle_deg = 80\n\n[contact]\nlaw = "printed"\n',
        encoding="utf-8",
    )
    assert_refused(
        invoke("simulate", "--config", str(path)), f"error: {path}:5: `cilia.angle_deg` = 80"
    )
    path.write_text("[body]\nmass_kg = = 1.4\n", encoding="utf-8")
    assert_refused(invoke("params", "--config", str(path)), f"error: {path}:2: invalid TOML")


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--duration", "-1"],
        ["simulate", "--duration", "nan"],
        ["simulate", "--rate", "0"],
        ["simulate", "--preset", "table2"],
        ["simulate", "--no-such-option"],
        ["bench", "--repeat", "0"],
    ],
)
def test_click_usage_errors_exit_2_without_traceback(args):
    assert_refused(invoke(*args), "Error")


@pytest.mark.parametrize("command", ["params", "bench"])
def test_other_commands_share_the_error_report(command):
    stderr = assert_refused(
        invoke(command, "--preset", "paper", "--set", "cilia.angle_deg=80"),
        "error: `cilia.angle_deg` = 80",
    )
    assert stderr.count("\n") == 1


# --- simulate -----------------------------------------------------------------------------------


def test_simulate_writes_csv_with_the_documented_columns(tmp_path):
    import pandas as pd

    out = tmp_path / "run.csv"
    result = invoke(
        "simulate",
        "--duration",
        "0.5",
        "--rate",
        "200",
        "--set",
        "motor.duty=0.8",
        "--output",
        str(out),
    )
    assert result.exit_code == 0, result.output
    frame = pd.read_csv(out)
    assert list(frame.columns) == DOCUMENTED_COLUMNS
    assert len(frame) == 101 and frame["t_s"].iloc[-1] == 0.5
    direct = ciliahop.simulate(0.5, rate_hz=200.0, overrides={"motor.duty": 0.8})
    assert np.array_equal(frame["x_m"].to_numpy(), direct["x_m"])  # same run, full precision
    assert "x_m" not in result.stderr
    assert "displacement_m" in result.stdout and "m/s" in result.stdout  # the summary with units


def test_simulate_writes_parquet_with_forces_and_metadata(tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "run.parquet"
    result = invoke(
        "simulate",
        "--duration",
        "0.2",
        "--forces",
        "--set",
        "contact.law=printed",
        "--set",
        "contact.friction_law=smooth",
        "-o",
        str(out),
    )
    assert result.exit_code == 0, result.output
    table = pq.read_table(out)
    forces = [
        f"{name}_{i}"
        for name in (
            "normal_force_n",
            "tangential_force_n",
            "friction_force_n",
            "mode",
            "anchor_m",
            "tip_x_m",
            "tip_z_m",
        )
        for i in range(8)
    ]
    assert table.column_names == DOCUMENTED_COLUMNS + forces
    assert table.num_rows == 201
    meta = table.schema.metadata
    saved = tmp_path / "params.toml"
    saved.write_bytes(meta[b"ciliahop.params"])
    printed = {"contact.law": "printed", "contact.friction_law": "smooth"}
    assert load_params(config=saved) == load_params(overrides=printed)
    assert json.loads(meta[b"ciliahop.summary"])["duration_s"] == 0.2


def test_simulate_json_summary():
    result = invoke("simulate", "--duration", "0.3", "--json")
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["status"] == "ok" and payload["error"] is None
    assert payload["samples"] == 301
    assert payload["summary"]["duration_s"] == 0.3
    # the same run through the API: the same integration, evaluation for evaluation
    assert payload["stats"]["rhs_evaluations"] == ciliahop.simulate(0.3).stats["rhs_evaluations"]
    assert 0.034 < payload["z0_m"] < 0.036


@pytest.mark.slow
def test_simulate_plot_writes_a_png(tmp_path):
    out = tmp_path / "run.png"
    result = invoke("simulate", "--duration", "0.3", "--plot", str(out))
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_numerical_failure_writes_what_was_computed_and_exits_2(tmp_path):
    import pandas as pd

    out = tmp_path / "run.csv"
    result = invoke(
        "simulate", "--duration", "1", "--set", "solver.max_steps=200", "--output", str(out)
    )
    stderr = assert_refused(result, "error: simulation failed", "max_steps", "t = ")
    assert stderr.count("\n") == 1
    # the partial data go beside the output, marked, never to the output itself
    partial = tmp_path / "run.partial.csv"
    assert not out.exists() and "run.partial.csv" in stderr
    assert partial.read_text().startswith("# partial run: simulation failed")
    frame = pd.read_csv(partial, comment="#")
    assert 0 < len(frame) < 1001 and frame["t_s"].iloc[-1] < 1.0
    assert "failed" in result.stdout  # the summary is still printed


def test_numerical_failure_with_json(tmp_path):
    result = invoke("simulate", "--duration", "1", "--set", "solver.max_steps=200", "--json")
    assert result.exit_code == 2
    payload = json.loads(result.stdout)
    assert payload["status"] == "failed" and payload["error"]["kind"] == "TooManySteps"


# --- params ---------------------------------------------------------------------------------------


def test_params_prints_keys_values_and_units():
    result = invoke("params", "--set", "cilia.angle_deg=60")
    assert result.exit_code == 0, result.output
    out = result.stdout
    for text in [
        "body.mass_kg",
        "1.4",
        "kg",
        "cilia.angle_deg",
        "60.0",
        "deg",
        "N·m·s/rad",
        "solver.rtol",
    ]:
        assert text in out, text
    assert "0.035" in out and "-0.035" in out  # the default roots, expanded


def test_params_toml_round_trip(tmp_path):
    path = tmp_path / "robot.toml"
    sets = [
        "--set",
        "cilia.count=4",
        "--set",
        "cilia.root_x_m=[0.03,0.01,-0.01,-0.03]",
        "--set",
        "motor.duty=[[0, 0.3], [2, 1]]",
        "--set",
        "contact.friction_law=smooth",
    ]
    result = invoke("params", "--preset", "paper-literal", *sets, "--toml", str(path))
    assert result.exit_code == 0, result.output
    expected = load_params(
        "paper-literal",
        overrides={
            "cilia.count": 4,
            "cilia.root_x_m": [0.03, 0.01, -0.01, -0.03],
            "motor.duty": [[0, 0.3], [2, 1]],
            "contact.friction_law": "smooth",
        },
    )
    assert load_params(config=path) == expected
    again = invoke("params", "--config", str(path), "--toml", "-")
    assert again.exit_code == 0
    assert again.stdout == path.read_text(encoding="utf-8")  # --config reads back what --toml wrote


# --- bench ----------------------------------------------------------------------------------------


def test_bench_reports_time_and_work():
    result = invoke("bench", "--duration", "0.5", "--repeat", "2", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["repeat"] == 2 and report["duration_s"] == 0.5
    assert 0 < report["wall_best_s"] <= report["wall_median_s"]
    assert report["steps"] > 0 and report["rhs_evaluations"] > report["steps"]
    assert report["rhs_evaluations_per_wall_second"] == pytest.approx(
        report["rhs_evaluations"] / report["wall_best_s"]
    )
    table = invoke("bench", "--duration", "0.2", "--repeat", "1")
    assert table.exit_code == 0 and "ms/s" in table.stdout


# --- help ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("command", "units"),
    [("simulate", ["(s)", "(Hz)", "(N)", "(mm"]), ("params", ["TOML"]), ("bench", ["(s)", "ms/s"])],
)
def test_help_texts_give_units(command, units):
    result = invoke(command, "--help")
    assert result.exit_code == 0
    for unit in units:
        assert unit in result.stdout, unit


# --- the installed entry point --------------------------------------------------------------


def _entry_point() -> str | None:
    beside = Path(sys.executable).with_name("ciliahop")
    return str(beside) if beside.exists() else shutil.which("ciliahop")


@pytest.mark.slow
@pytest.mark.skipif(_entry_point() is None, reason="the ciliahop script is not installed")
def test_installed_entry_point(tmp_path):
    exe = _entry_point()
    assert exe is not None
    ok = subprocess.run(
        [exe, "simulate", "--duration", "0.2", "--json", "-o", str(tmp_path / "run.csv")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["status"] == "ok"
    rows = (tmp_path / "run.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,x_m,") and len(rows) == 1 + 201  # the header, 0 to 0.2 s

    bad = subprocess.run(
        [exe, "simulate", "--preset", "paper", "--set", "cilia.angle_deg=80"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    assert bad.stderr.startswith("error: `cilia.angle_deg` = 80 makes")
    assert "Traceback" not in bad.stderr + bad.stdout

    version = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and ciliahop.__version__ in version.stdout

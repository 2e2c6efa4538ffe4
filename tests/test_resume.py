"""Resumable runs: a run started from another's final state continues it bit for bit, through
the API, a JSON state file, a streamed Parquet file and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import ConfigError, HybridState, load_state
from ciliahop.cli import main

RATE_HZ = 2000.0
COLUMNS = ("t_s", "x_m", "z_m", "theta_rad", "vx_m_s", "motor_speed_rad_s", "energy_created_j")


def joined(*results: ciliahop.Result, name: str) -> np.ndarray:
    return np.concatenate([r[name] for r in results])


@pytest.mark.parametrize(
    "overrides",
    [{}, {"contact.law": "printed"}, {"motor.duty": [[0.0, 1.0], [0.2, 1.0], [0.21, 0.5]]}],
    ids=["anchored", "printed", "duty-schedule"],
)
def test_a_run_cut_twice_and_resumed_is_the_uninterrupted_run_bit_for_bit(overrides):
    whole = ciliahop.simulate(0.5, overrides=overrides, rate_hz=RATE_HZ, record_forces=True)
    first = ciliahop.simulate(0.15, overrides=overrides, rate_hz=RATE_HZ, record_forces=True)
    second = ciliahop.simulate(
        0.2,
        overrides=overrides,
        rate_hz=RATE_HZ,
        record_forces=True,
        initial_state=first.final_state,
    )
    third = ciliahop.simulate(
        0.15,
        overrides=overrides,
        rate_hz=RATE_HZ,
        record_forces=True,
        initial_state=second.final_state,
    )
    for name in (*COLUMNS, "mode_3", "anchor_m_3"):
        a = joined(first, second, third, name=name)
        assert a.tobytes() == whole[name].tobytes(), name
    np.testing.assert_array_equal(
        joined(first, second, third, name="t_s"), np.arange(1001) / RATE_HZ
    )
    ends = [np.asarray(r.events["t_s"]) for r in (first, second, third)]
    assert np.concatenate(ends).tobytes() == np.asarray(whole.events["t_s"]).tobytes()
    assert len(whole.events["t_s"]) > 20
    assert third.final_state.raw == whole.final_state.raw
    # each part's summary covers it alone: the three durations add up to the whole
    total = sum(r.summary["duration_s"] for r in (first, second, third))
    assert total == pytest.approx(0.5, abs=1e-12)


def test_a_state_saved_as_json_resumes_as_the_state_itself(tmp_path):
    first = ciliahop.simulate(0.2, rate_hz=RATE_HZ)
    path = first.final_state.save(tmp_path / "state.json")
    data = json.loads(path.read_text())
    assert data["format"] == "ciliahop-state" and data["version"] == 1
    assert data["law"] == "anchored" and len(data["modes"]) == 8 and len(data["y"]) == 25
    assert "[cilia]" in data["params"]
    loaded = load_state(path)
    assert loaded.raw == first.final_state.raw  # floats round-trip exactly
    a = ciliahop.simulate(0.1, rate_hz=RATE_HZ, initial_state=first.final_state)
    b = ciliahop.simulate(0.1, rate_hz=RATE_HZ, initial_state=path)
    assert a["x_m"].tobytes() == b["x_m"].tobytes()
    assert json.dumps(a.summary) == json.dumps(b.summary)  # NaN figures included


def test_a_streamed_parquet_run_carries_its_final_state(tmp_path):
    whole = ciliahop.simulate(0.3, rate_hz=RATE_HZ)
    part = tmp_path / "part1.parquet"
    ciliahop.simulate_to_parquet(part, 0.1, rate_hz=RATE_HZ, chunk_samples=64)
    rest = ciliahop.simulate(0.2, rate_hz=RATE_HZ, initial_state=part)
    back = ciliahop.read_parquet(part)
    assert back.final_state is not None
    x = np.concatenate([back["x_m"], rest["x_m"]])
    assert x.tobytes() == whole["x_m"].tobytes()


def test_the_cli_checkpoints_and_resumes_with_the_saved_parameters(tmp_path):
    runner = CliRunner()
    sets = ["--set", "motor.supply_voltage_v=2.5", "--set", "cilia.angle_deg=65"]
    whole = tmp_path / "whole.csv"
    r = runner.invoke(main, ["simulate", "--duration", "0.3", "-o", str(whole), *sets])
    assert r.exit_code == 0, r.output
    first, state = tmp_path / "first.csv", tmp_path / "first.json"
    r = runner.invoke(
        main,
        ["simulate", "--duration", "0.1", "-o", str(first), "--save-state", str(state), *sets],
    )
    assert r.exit_code == 0, r.output
    assert "wrote the final state" in r.output
    # no --set: the saved parameters are the robot's
    second = tmp_path / "second.csv"
    r = runner.invoke(
        main, ["simulate", "--duration", "0.2", "-o", str(second), "--resume", str(state)]
    )
    assert r.exit_code == 0, r.output
    import pandas as pd

    a = pd.read_csv(whole)
    b = pd.concat([pd.read_csv(first), pd.read_csv(second)], ignore_index=True)
    np.testing.assert_array_equal(b["x_m"].to_numpy(), a["x_m"].to_numpy())
    np.testing.assert_array_equal(b["t_s"].to_numpy(), a["t_s"].to_numpy())


def test_a_state_that_is_not_one_is_refused_by_name(tmp_path: Path) -> None:
    first = ciliahop.simulate(0.05)
    with pytest.raises(ConfigError, match="components"):
        ciliahop.simulate(
            0.05, overrides={"contact.law": "printed"}, initial_state=first.final_state
        )
    with pytest.raises(ConfigError, match="initial_state"):
        ciliahop.simulate(0.05, initial_state=42)  # type: ignore[arg-type]
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    with pytest.raises(ConfigError, match=r"junk\.json: is not a saved state \(JSON error"):
        load_state(junk)
    with pytest.raises(ConfigError, match="lacks t_s"):
        HybridState.from_dict({"y": []})
    r = CliRunner().invoke(main, ["simulate", "--resume", str(tmp_path / "missing.json")])
    assert r.exit_code == 2
    assert "missing.json: no such file" in r.output
    assert "Traceback" not in r.output

"""The Python API over the core: Result, files, failures, batches."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import ConfigError, Result, SimulationError, load_params

STATE_COLUMNS = [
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
]


@pytest.fixture(scope="module")
def run() -> Result:
    return ciliahop.simulate(0.5, rate_hz=200.0)


def test_result_columns_and_samples(run):
    assert list(run.columns[: len(STATE_COLUMNS)]) == STATE_COLUMNS
    assert len(run) == 101  # t = 0, 5 ms, ..., 0.5 s
    np.testing.assert_allclose(run["t_s"], np.arange(101) / 200.0, rtol=0, atol=1e-15)
    # The anchored rest: 0.8154 mm forward of X_G0 = 0.05 m, the cilia carrying the eccentric
    # mass too (docs/model.md; 0.8146 mm for the body alone under eqs. 8 and 11).
    assert abs(run["x_m"][0] - 0.05081539023445409) < 1e-15
    body_alone = ciliahop.simulate(0.01, overrides={"motor.eccentric": "centrifugal"})
    assert abs(body_alone["x_m"][0] - 0.05081459791941925) < 1e-15
    assert run.contact_law == "anchored"
    assert run.start["modes"] == ["stick"] * 7 + ["slip_forward"]
    assert run.status == "ok" and run.ok and run.error is None
    assert run.params == load_params()
    assert run.summary["duration_s"] == 0.5
    assert run.stats["steps"] > 0 and run.stats["rhs_evaluations"] > run.stats["steps"]
    assert 0.034 < run.z0_m < 0.036  # the equilibrium height, near first touch at 0.035 m
    for name in run.columns:
        assert len(run[name]) == len(run), name


def test_columns_are_read_only(run):
    with pytest.raises(ValueError):
        run["x_m"][0] = 1.0


def test_unknown_column_lists_the_columns(run):
    with pytest.raises(KeyError, match="x_m"):
        run["X"]


def test_motor_step_response_eq_12(run):
    # ω(t) = (V/K_E)(1 − exp(−t/T)), T = J_M R_M / (K_τ K_E), until the contacts load the rotor
    t, omega = run["t_s"], run["motor_speed_rad_s"]
    k, r, jm = 3.39e-3, 11.0, 3.06e-8
    expected = 3.0 / k * (1 - np.exp(-t * k * k / (jm * r)))
    early = t <= 0.01
    np.testing.assert_allclose(omega[early], expected[early], rtol=0.05, atol=1.0)


def test_to_pandas(run):
    frame = run.to_pandas()
    assert list(frame.columns) == list(run.columns)
    assert len(frame) == len(run)
    assert np.array_equal(frame["x_m"].to_numpy(), run["x_m"])


def test_csv_and_parquet_round_trip(run, tmp_path):
    import pandas as pd
    import pyarrow.parquet as pq

    run.to_csv(tmp_path / "run.csv")
    csv = pd.read_csv(tmp_path / "run.csv")
    assert list(csv.columns) == list(run.columns)
    assert np.array_equal(csv["x_m"].to_numpy(), run["x_m"])  # full precision

    run.to_parquet(tmp_path / "run.parquet")
    table = pq.read_table(tmp_path / "run.parquet")
    assert table.column_names == list(run.columns)
    assert np.array_equal(table.column("theta_rad").to_numpy(), run["theta_rad"])
    meta = table.schema.metadata
    assert meta[b"ciliahop.status"] == b"ok"
    saved = tmp_path / "saved.toml"
    saved.write_bytes(meta[b"ciliahop.params"])
    assert load_params(config=saved) == run.params
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.parquet", "saved.toml"]


def test_a_failed_write_leaves_no_file(run, tmp_path, monkeypatch):
    import pandas as pd

    def broken(self, path, **kwargs):
        with open(path, "w") as f:
            f.write("t_s,x_m\n0.0,")  # half a file, then the disk fills
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    with pytest.raises(OSError):
        run.to_csv(tmp_path / "run.csv")
    assert list(tmp_path.iterdir()) == []


def test_record_forces_adds_per_cilium_columns():
    result = ciliahop.simulate(0.05, record_forces=True)
    for i in range(8):
        assert f"normal_force_n_{i}" in result and f"tangential_force_n_{i}" in result
    # at the equilibrium height the cilia carry the weight (M + m) g, the eccentric mass's too
    total = sum(result[f"normal_force_n_{i}"][0] for i in range(8))
    assert total == pytest.approx((1.4 + 0.0012) * 5.0e-4, rel=1e-9)


def test_a_numerical_failure_raises_with_the_partial_result():
    with pytest.raises(SimulationError) as info:
        ciliahop.simulate(1.0, overrides={"solver.max_steps": 200})
    err = info.value
    assert err.kind == "TooManySteps"
    assert 0.0 < err.time_s < 1.0
    assert err.result.status == "failed" and not err.result.ok
    assert 0 < len(err.result) < 1001
    assert err.result["t_s"][-1] <= err.time_s
    assert "max_steps" in str(err) and "t = " in str(err)


@pytest.mark.slow
def test_the_progress_callback_sees_simulated_time():
    seen: list[float] = []
    ciliahop.simulate(150.0, rate_hz=10.0, progress=seen.append)
    assert seen, "no progress report in a run of several tenths of a second"
    assert all(0.0 <= t <= 150.0 for t in seen) and seen == sorted(seen)


def test_an_exception_in_the_progress_callback_stops_the_run_and_propagates():
    def broken(t_s: float) -> None:
        raise ZeroDivisionError("in the callback")

    with pytest.raises(ZeroDivisionError, match="in the callback"):
        ciliahop.simulate(150.0, rate_hz=10.0, progress=broken)


def test_runs_are_deterministic():
    a = ciliahop.simulate(0.3, overrides={"motor.duty": 0.7})
    b = ciliahop.simulate(0.3, overrides={"motor.duty": 0.7})
    for name in a.columns:
        assert np.array_equal(a[name], b[name]), name
    assert a.stats == b.stats


def test_batch_equals_single_runs_and_returns_failures():
    variants = [{}, {"motor.duty": 0.6}, {"solver.max_steps": 100}]
    results = ciliahop.simulate_batch(variants, 0.3, rate_hz=100.0)
    assert [r.status for r in results] == ["ok", "ok", "failed"]
    assert results[2].error["kind"] == "TooManySteps" and len(results[2]) > 0
    single = ciliahop.simulate(0.3, overrides={"motor.duty": 0.6}, rate_hz=100.0)
    assert np.array_equal(results[1]["x_m"], single["x_m"])
    assert results[1].params.motor.duty == 0.6
    assert ciliahop.simulate_batch([], 0.3) == []


def test_batch_validates_every_entry_first():
    with pytest.raises(ConfigError) as info:
        ciliahop.simulate_batch([{}, {"cilia.angle_deg": 80, "contact.law": "printed"}], 0.3)
    assert str(info.value).startswith("overrides[1]: `cilia.angle_deg` = 80")


def test_batch_takes_params_too():
    params = load_params(overrides={"motor.duty": 0.5})
    (result,) = ciliahop.simulate_batch([params], 0.1)
    assert result.params == params


def test_simulate_takes_a_config_file(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[motor]\nduty = 0.5\n", encoding="utf-8")
    result = ciliahop.simulate(0.1, config=path, overrides={"motor.supply_voltage_v": 2.0})
    assert result.params.motor.duty == 0.5 and result.params.motor.supply_voltage_v == 2.0
    assert math.isclose(result["voltage_v"][0], 1.0)


def test_a_saved_run_reads_back_whole(tmp_path):
    import ciliahop

    run = ciliahop.simulate(1.0, overrides={"cilia.angle_deg": 65.0}, record_forces=True)
    path = run.to_parquet(tmp_path / "run.parquet")
    back = ciliahop.read_parquet(path)
    assert back.params == run.params
    np.testing.assert_equal(back.summary, run.summary)  # nan (no traverse) equals nan
    assert back.stats == run.stats
    assert back.z0_m == run.z0_m and back.rate_hz == run.rate_hz
    for name in run.columns:
        np.testing.assert_array_equal(back[name], run[name])


def test_a_streamed_run_writes_the_same_file_in_row_groups(tmp_path):
    import pyarrow.parquet as pq

    whole = ciliahop.simulate(2.0, record_forces=True)
    path = tmp_path / "run.parquet"
    streamed = ciliahop.simulate_to_parquet(path, 2.0, record_forces=True, chunk_samples=300)
    assert streamed.ok and streamed.written_to == path and streamed.samples_written == 2001
    assert len(streamed) == 0 and len(streamed.events["t_s"]) == 0  # nothing kept in memory
    np.testing.assert_equal(streamed.summary, whole.summary)
    assert streamed.stats == whole.stats
    meta = pq.read_metadata(path)
    assert meta.num_row_groups == 7 and all(
        300 <= meta.row_group(k).num_rows < 316 for k in range(6)
    )
    back = ciliahop.read_parquet(path)
    assert back.columns == whole.columns and back.params == whole.params
    for name in whole.columns:
        np.testing.assert_array_equal(back[name], whole[name], err_msg=name)
        assert back[name].dtype == whole[name].dtype, name
    np.testing.assert_equal(back.summary, whole.summary)
    # the metadata is the schema's, as for a run written whole
    assert pq.read_table(path).schema.metadata[b"ciliahop.status"] == b"ok"


def test_a_failed_streamed_run_keeps_what_it_wrote_and_the_earlier_file(tmp_path):
    path = tmp_path / "run.parquet"
    path.write_bytes(b"an earlier result")
    with pytest.raises(SimulationError) as err:
        ciliahop.simulate_to_parquet(
            path, 100000.0, preset="paper", rate_hz=100.0, max_wall_s=0.5, chunk_samples=500
        )
    assert err.value.kind == "WallTimeBudget"
    assert path.read_bytes() == b"an earlier result"
    partial = ciliahop.read_parquet(tmp_path / "run.partial.parquet")
    assert partial.status == "failed" and partial.error["kind"] == "WallTimeBudget"
    assert len(partial) == err.value.result.samples_written > 1000  # several row groups
    np.testing.assert_allclose(np.diff(partial["t_s"]), 0.01, rtol=1e-9)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet", "run.partial.parquet"]


def test_a_streamed_run_refuses_a_bad_chunk_size(tmp_path):
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ConfigError, match="chunk_samples"):
            ciliahop.simulate_to_parquet(tmp_path / "r.parquet", 0.1, chunk_samples=bad)
    assert not list(tmp_path.iterdir())

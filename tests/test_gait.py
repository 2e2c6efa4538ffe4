"""The steady gait: Newton on the revolution map finds the periodic orbit a long run settles
to, its period, its stability and its speed, at a fraction of the long run's cost."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import ConfigError
from ciliahop.cli import main
from ciliahop.gait import continue_gait, steady_gait


@pytest.fixture(scope="module")
def table1():
    return steady_gait()


def test_table1_walks_a_stable_period_one_gait(table1):
    g = table1
    assert g.found and g.period_revs == 1 and g.stable
    assert g.residual < 1e-9
    # one revolution at about the loaded motor speed (the no-load speed is 884.956 rad/s)
    assert 870.0 < g.mean_motor_speed_rad_s < 884.956
    assert g.period_s == pytest.approx(2 * math.pi / g.mean_motor_speed_rad_s, rel=1e-3)
    # the slow forward-speed mode: a multiplier just inside 1, a time constant of seconds
    assert 0.99 < max(abs(g.multipliers)) < 1.0
    assert 1.0 < g.slow_time_constant_s < 200.0
    assert 0.0 < g.contact_fraction < 1.0 and g.hop_height_m > 0.0
    assert g.energy_per_metre_j_m > 0.0 and g.mean_current_a > 0.0
    assert abs(g.energy_created_j) < 1e-6 * g.energy_per_revolution_j
    # the cost: a fraction of the minutes a run takes to settle (3.4 s with the multipliers'
    # ten-period Jacobian)
    assert g.simulated_s < 4.0


@pytest.mark.slow
def test_the_slow_time_constant_is_the_decay_of_a_perturbation_from_the_orbit(table1):
    """A run from the orbit with Ẋ raised by 2e-5 m/s against one from the orbit itself: their
    speed difference (1 s windows) decays at the slowest multiplier's rate, τ = 22.2 s over
    10–40 s (22.3 s over 10–80 s). The solver's τ, from the ten-period Jacobian, is 22.0 s;
    one period's Jacobian gave 19.0 s, 15 % short."""
    raw = dict(table1.orbit_state.raw)
    raw["y"] = [*raw["y"]]
    raw["y"][3] += 2e-5
    kicked = ciliahop.simulate(40.0, initial_state=raw, rate_hz=1000.0)
    steady = ciliahop.simulate(40.0, initial_state=table1.orbit_state, rate_hz=1000.0)
    gap_m = np.asarray(kicked["x_m"]) - np.asarray(steady["x_m"])
    t = np.asarray(kicked["t_s"])
    edges = np.arange(0, len(t), 1000)
    speed = np.diff(gap_m[edges]) / np.diff(t[edges])
    middle = 0.5 * (t[edges][1:] + t[edges][:-1])
    late = middle > 10.0
    assert np.all(speed[late] > 0.0)  # no sign change: one real slow mode
    slope = np.polyfit(middle[late], np.log(speed[late]), 1)[0]
    decay_tau_s = -1.0 / slope
    assert decay_tau_s == pytest.approx(22.2, rel=0.01)
    assert table1.slow_time_constant_s == pytest.approx(decay_tau_s, rel=0.03)


def test_the_orbit_is_a_fixed_point_a_run_from_it_keeps(table1):
    """Resumed from the orbit's state, a 2 s run keeps the gait's speed, where a run from rest
    is still far below it."""
    g = table1
    on = ciliahop.simulate(2.0, initial_state=g.orbit_state, rate_hz=200.0)
    assert on.summary["mean_velocity_m_s"] == pytest.approx(g.steady_speed_m_s, rel=0.02)
    cold = ciliahop.simulate(2.0, rate_hz=200.0)
    assert cold.summary["mean_velocity_m_s"] < 0.5 * g.steady_speed_m_s


@pytest.mark.slow
def test_the_gait_is_what_a_long_run_settles_to(table1):
    """The speed of a run that has settled (a long run, brute force) over whole revolutions
    agrees with the gait's: measured against the resumed orbit, the brute force is the slow
    mode's decay, so the gap shrinks as e^(-t/τ)."""
    g = table1
    # from the orbit pushed off it in the slow direction, the speed returns at the rate of τ
    state = json.loads(json.dumps(dict(g.orbit_state.raw)))
    state["y"][3] -= 2e-4  # vx 0.2 mm/s below the gait's
    run = ciliahop.simulate(3 * g.slow_time_constant_s, initial_state=state, rate_hz=50.0)
    t, x = run["t_s"], run["x_m"]
    tail = t >= t[-1] - 1.0
    speed = (x[tail][-1] - x[tail][0]) / (t[tail][-1] - t[tail][0])
    assert speed == pytest.approx(g.steady_speed_m_s, rel=0.02)


def test_no_gait_on_terrain_or_under_a_schedule_or_with_the_motor_off():
    with pytest.raises(ConfigError, match="flat ground"):
        steady_gait(overrides={"terrain.steps": [[0.2, 0.001, 0.01]]})
    with pytest.raises(ConfigError, match="schedule"):
        steady_gait(overrides={"motor.duty": [[0.0, 0.5], [1.0, 1.0]]})
    with pytest.raises(ConfigError, match="motor is off"):
        steady_gait(overrides={"motor.duty": 0.0})


def test_the_cli_reports_the_gait_as_json():
    r = CliRunner().invoke(main, ["gait", "--json", "--set", "motor.supply_voltage_v=2.5"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["found"] is True and data["period_revs"] >= 1
    assert data["steady_speed_m_s"] > 0 and data["residual"] < 1e-9
    assert len(data["multiplier_moduli"]) >= 6


def test_continuation_follows_the_voltage_and_writes_its_table(tmp_path):
    branch = continue_gait("motor.supply_voltage_v", 2.6, 3.0, steps=3)
    assert [round(r["motor.supply_voltage_v"], 6) for r in branch.rows] == [2.6, 2.8, 3.0]
    assert all(r["found"] for r in branch.rows)
    speeds = [r["steady_speed_m_s"] for r in branch.rows]
    assert all(np.isfinite(speeds))
    path = branch.write(tmp_path / "branch.csv")
    import pandas as pd

    frame = pd.read_csv(path)
    assert len(frame) == 3 and "steady_speed_m_s" in frame
    picture = branch.plot(tmp_path / "branch.png")
    assert picture.stat().st_size > 10_000


@pytest.mark.slow
def test_the_gait_agrees_with_the_stored_brute_force_runs():
    """benchmarks/data/gait_brute_force.json holds 300 s runs of nine designs (made by
    benchmarks/gait_brute_force.py); the solver agrees with each that settled to a periodic
    gait, to 0.5 %, at the same period."""
    from pathlib import Path

    data = json.loads(
        (Path(__file__).parents[1] / "benchmarks/data/gait_brute_force.json").read_text()
    )
    checked = 0
    for row in data["designs"]:
        key = (row["cilia.angle_deg"], row["motor.supply_voltage_v"])
        if key not in {(70.0, 3.0), (70.0, 4.0), (80.0, 2.0)}:
            continue  # the others in the benchmark; these three here, to keep the suite short
        overrides = {"cilia.angle_deg": key[0], "motor.supply_voltage_v": key[1]}
        g = steady_gait(overrides=overrides)
        assert g.found and g.stable
        assert g.period_revs == row["brute_period_revs"]
        assert g.steady_speed_m_s == pytest.approx(row["brute_speed_m_s"], rel=5e-3)
        checked += 1
    assert checked == 3


@pytest.mark.slow
def test_a_design_sweep_ranks_steady_gaits_by_default(tmp_path):
    import pandas as pd

    spec = tmp_path / "gaits.toml"
    spec.write_text(
        'metrics = ["steady_speed_m_s", "gait_period_revs", "gait_stable", "gait_found"]\n'
        "[parameters]\n"
        '"motor.supply_voltage_v" = { values = [3.0, 4.0] }\n'
    )
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert "note:" not in r.output
    rows = pd.read_parquet(tmp_path / "out").sort_values("motor.supply_voltage_v")
    assert list(rows["status"]) == ["ok", "ok"]
    assert list(rows["gait_period_revs"]) == [1, 1] and list(rows["gait_stable"]) == [1, 1]
    # the same numbers as the solver alone (the stored brute force: 2.22613 and 1.75756 mm/s)
    np.testing.assert_allclose(rows["steady_speed_m_s"], [2.22613e-3, 1.75759e-3], rtol=1e-4)


def test_a_spec_says_what_its_points_are():
    from ciliahop.design.spec import DesignSpec

    assert DesignSpec.model_validate({}).steady
    old = DesignSpec.model_validate({"duration_s": 10.0})
    assert not old.steady and "mean_velocity_m_s" in old.recorded_metrics
    with pytest.raises(ValueError, match="no meaning under mode"):
        DesignSpec.model_validate({"mode": "steady", "duration_s": 10.0})
    with pytest.raises(ValueError, match="needs `duration_s`"):
        DesignSpec.model_validate({"mode": "transient"})


def test_an_old_spec_keeps_its_meaning_and_says_so_once(tmp_path):
    spec = tmp_path / "old.toml"
    spec.write_text(
        'duration_s = 0.2\nmetrics = ["mean_velocity_m_s"]\n'
        '[parameters]\n"motor.supply_voltage_v" = { values = [3.0] }\n'
    )
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    assert r.output.count('mode = "steady" ranks steady gaits') == 1


def test_a_run_can_start_on_the_steady_gait(table1):
    """body.start = "gait": the run starts on the orbit at X = x0 and walks at the gait's
    speed from its first second, with the first sample at t = 0."""
    r = ciliahop.simulate(2.0, overrides={"body.start": "gait"}, rate_hz=100.0)
    assert r["t_s"][0] == 0.0 and len(r) == 201
    assert r["x_m"][0] == pytest.approx(0.05, abs=1e-12)
    assert r.summary["mean_velocity_m_s"] == pytest.approx(table1.steady_speed_m_s, rel=0.02)
    assert abs(r.summary["energy_created_j"]) < 1e-6 * r.summary["energy_drawn_j"]
    with pytest.raises(ConfigError, match=r"body\.start"):
        ciliahop.simulate(0.1, overrides={"body.start": "sometimes"})


def test_every_point_has_a_speed_to_rank_by(table1):
    """`speed_m_s` is the gait's speed where one closed and the long-run mean where none did
    (55° at 3 V under DOP853: two cilia stay down through the revolution and no period closes
    from the state the warm-up reaches; a weakly stable period-1 orbit exists there, which the
    next test finds)."""
    m = table1.metrics()
    assert m["speed_m_s"] == table1.steady_speed_m_s == pytest.approx(2.22613e-3, rel=1e-4)
    assert m["speed_stderr_m_s"] == 0.0
    g = steady_gait(
        overrides={
            "cilia.angle_deg": 55.0,
            "motor.supply_voltage_v": 3.0,
            "solver.method": "dop853",
        },
        max_period=2,
    )
    assert not g.found and "no periodic gait found" in g.reason
    m = g.metrics()
    assert math.isnan(m["steady_speed_m_s"])
    assert m["speed_m_s"] == g.long_run_speed_m_s
    assert m["speed_stderr_m_s"] == g.long_run_speed_stderr_m_s
    # 2.370 mm/s over the 20 s window after a minute, known to about 0.2 %
    assert 2.2e-3 < m["speed_m_s"] < 2.5e-3
    assert 0.0 < m["speed_stderr_m_s"] < 0.01 * m["speed_m_s"]


@pytest.mark.slow
def test_at_55_degrees_a_weakly_stable_gait_is_found_under_the_segmented_integrator():
    """The segmented integrator's warm-up ends near an orbit that DOP853's does not: a period-1
    gait at 2.4314 mm/s, 2.6 % above DOP853's long-run mean from rest (2.370 mm/s after 83 s),
    with Floquet multipliers at |λ| = 0.99994 (τ near two minutes: the run from rest is still
    spiralling in). DOP853 at rtol 1e-12 from the orbit's state stays on it."""
    overrides = {"cilia.angle_deg": 55.0, "motor.supply_voltage_v": 3.0}
    g = steady_gait(overrides={**overrides, "solver.method": "segmented"}, max_period=2)
    assert g.found and g.period_revs == 1 and g.stable
    assert g.steady_speed_m_s == pytest.approx(2.43143e-3, rel=1e-4)
    assert 0.9999 < max(abs(g.multipliers)) < 1.0
    tight = {"solver.method": "dop853", "solver.rtol": 1e-12, "solver.atol": 1e-15}
    r = ciliahop.simulate(5.0, overrides={**overrides, **tight}, initial_state=g.orbit_state)
    x, t = np.asarray(r["x_m"]), np.asarray(r["t_s"])
    # observed 2.43116 mm/s over these 5 s (the orbit's phase at the first sample aside)
    assert (x[-1] - x[0]) / (t[-1] - t[0]) == pytest.approx(g.steady_speed_m_s, rel=5e-4)


def test_an_optimiser_counts_a_point_without_a_gait_by_its_finite_metrics(monkeypatch):
    """A `no_gait` row is feasible under an objective it has a value of (`speed_m_s`) and
    infeasible under one it has not (`steady_speed_m_s`)."""
    from ciliahop.design import optimize as opt
    from ciliahop.design.spec import parse_spec

    def outcomes(*args, **kwargs):
        return [("ok", None, [2.0e-3, 2.0e-3]), ("no_gait", "none", [float("nan"), 2.5e-3])]

    monkeypatch.setattr(opt, "run_points", outcomes)
    spec = parse_spec(
        "[parameters]\n"
        '"cilia.angle_deg" = { low = 50.0, high = 80.0 }\n'
        "[optimize]\n"
        'objectives = [{ metric = "steady_speed_m_s", goal = "max" }]\n'
    )
    problem = opt.RobotProblem(spec, ciliahop.load_params(), backend=object())
    problem.metrics = ["steady_speed_m_s", "speed_m_s"]
    U = np.array([[0.2], [0.8]])
    assert list(problem.evaluate(U).ok) == [True, False]
    problem.objectives = [type(problem.objectives[0])(metric="speed_m_s", goal="max")]
    evaluation = problem.evaluate(U)
    assert list(evaluation.ok) == [True, True]
    np.testing.assert_allclose(evaluation.F[:, 0], [-2.0e-3, -2.5e-3])

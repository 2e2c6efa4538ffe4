"""The switched PWM drive, the controllers in the loop and their resumable state
(docs/control.md)."""

from __future__ import annotations

import json

import ciliahop
import numpy as np
import pytest
from ciliahop.errors import ConfigError

# the default robot's rest: the target of the go-to runs is 10 mm beyond it
X_REST_M = 0.05081539023445409


def test_pwm_levels_and_unknown_values_are_refused_with_the_key():
    r = ciliahop.simulate(0.02, overrides={"motor.pwm_hz": 1000.0, "motor.duty": 0.3}, rate_hz=1e5)
    assert set(np.unique(r["voltage_v"])) <= {0.0, 3.0}
    with pytest.raises(ConfigError, match=r"control\.kind.*\"feedforward\", \"speed\", \"goto\""):
        ciliahop.simulate(0.01, overrides={"control.kind": "bang-bang"})
    with pytest.raises(ConfigError, match=r"control\.duty_max.*\[-1, 1\]"):
        ciliahop.simulate(0.01, overrides={"control.duty_max": 2.0})
    with pytest.raises(ConfigError, match=r"control\.kind.*run\.target_x_m"):
        ciliahop.simulate(0.01, overrides={"control.kind": "goto"})


@pytest.mark.slow
def test_the_pi_holds_1_mm_s_within_5_percent():
    r = ciliahop.simulate(30.0, overrides={"control.kind": "speed"}, rate_hz=20)
    x = r["x_m"]
    # the rise overshoots by 7 % (10-15 s); from 15 s on each 5 s window's mean speed is
    # within ±5 % of the setpoint
    for a in (15, 20, 25):
        speed = (x[(a + 5) * 20] - x[a * 20]) / 5.0
        assert speed == pytest.approx(1e-3, rel=0.05), (a, speed)


@pytest.mark.slow
def test_goto_stops_within_half_a_millimetre_of_a_target_10_mm_away():
    target = X_REST_M + 0.01
    r = ciliahop.simulate(
        30.0, overrides={"control.kind": "goto", "run.target_x_m": target}, rate_hz=20
    )
    assert r.stats["stop_reason"] == "duration"
    assert abs(r.summary["final_error_m"]) <= 5e-4
    assert r.summary["overshoot_m"] <= 5e-4
    assert 10.0 < r.summary["settling_time_s"] < 30.0
    # the motor is off for good once it cut
    v = r["voltage_v"]
    off = np.flatnonzero(v > 0)[-1] + 1
    assert off < len(v) - 20 and not v[off:].any()


@pytest.mark.parametrize(("pwm_hz", "edges"), [(2000.0, "resolved"), (33_333.0, "averaged")])
def test_a_run_under_a_controller_is_deterministic_and_resumes_bit_for_bit(pwm_hz, edges):
    overrides = {
        "control.kind": "speed",
        "motor.pwm_hz": pwm_hz,
        "motor.pwm_edges": edges,
        "control.duty_max": 0.6,
    }
    whole = ciliahop.simulate(0.4, overrides=overrides)
    again = ciliahop.simulate(0.4, overrides=overrides)
    first = ciliahop.simulate(0.2, overrides=overrides)
    # through JSON, as a saved state goes
    state = json.loads(json.dumps(dict(first.final_state.raw)))
    assert state["control"]["updates"] == 200
    rest = ciliahop.simulate(0.2, overrides=overrides, initial_state=state)
    for name in ("x_m", "motor_speed_rad_s", "voltage_v", "energy_drawn_j"):
        assert np.array_equal(whole[name], again[name])
        joined = np.concatenate([first[name], rest[name]])
        assert joined.tobytes() == whole[name].tobytes(), name
    assert rest.final_state.raw == whole.final_state.raw


def test_averaged_edges_cost_the_averaged_drive_and_close_the_energy_audit():
    def run(pwm_hz: float, edges: str) -> ciliahop.Result:
        overrides = {"motor.duty": 0.5, "motor.pwm_hz": pwm_hz, "motor.pwm_edges": edges}
        return ciliahop.simulate(0.3, overrides=overrides, rate_hz=1000)

    averaged_drive = run(0.0, "auto")
    resolved, averaged, auto = (run(50_000.0, edges) for edges in ("resolved", "averaged", "auto"))
    # the edges of 15,000 periods against none: 30,806 steps against the averaged drive's 1,661
    assert resolved.stats["steps"] > 30_000
    assert averaged.stats["steps"] == auto.stats["steps"] == averaged_drive.stats["steps"] < 1700
    np.testing.assert_array_equal(averaged["x_m"], averaged_drive["x_m"])
    # the square wave's extra winding loss d(1 - d) V²/R, drawn and dissipated: 0.0614 J
    base_j = averaged_drive.summary["energy_drawn_j"]
    excess_j = averaged.summary["energy_drawn_j"] - base_j
    assert excess_j == pytest.approx(0.25 * 9.0 / 11.0 * 0.3, rel=1e-12)
    assert excess_j == pytest.approx(resolved.summary["energy_drawn_j"] - base_j, rel=1e-6)
    assert abs(averaged.summary["energy_created_j"]) < 1e-9 * excess_j
    # auto keeps 20 kHz resolved: its predicted ripple of ω, 1 / (f τ_m) = 1.7e-3, is above 1e-3
    assert run(20_000.0, "auto").stats["steps"] > 12_000


def test_a_bad_pwm_edges_value_is_refused_with_the_key_and_the_valid_values():
    with pytest.raises(ConfigError, match=r'motor\.pwm_edges.*"auto", "resolved", "averaged"'):
        ciliahop.simulate(0.01, overrides={"motor.pwm_hz": 5e4, "motor.pwm_edges": "sometimes"})


def test_a_python_controller_is_called_at_each_update_with_sensor_readings():
    calls: list[tuple[float, dict[str, float]]] = []

    def reverse_after_50_ms(t_s: float, seen: dict[str, float]) -> float:
        calls.append((t_s, dict(seen)))
        return 0.8 if t_s < 0.05 else -0.8

    r = ciliahop.simulate(0.1, controller=reverse_after_50_ms, rate_hz=1e4)
    assert len(calls) == 100 and calls[3][0] == 0.003
    assert set(calls[0][1]) == {"x_m", "z_m", "theta_rad", "motor_speed_rad_s"}
    v = r["voltage_v"]
    assert v[100] == pytest.approx(2.4) and v[900] == pytest.approx(-2.4)
    assert calls[-1][1]["motor_speed_rad_s"] < 0  # the rotor reversed

    def broken(t_s: float, seen: dict[str, float]) -> float:
        raise RuntimeError("controller failed")

    with pytest.raises(RuntimeError, match="controller failed"):
        ciliahop.simulate(0.01, controller=broken)


def test_a_python_controller_at_1_khz_is_called_once_a_period_and_adds_no_integration_work():
    # the same duty and updates: the built-in PI pinned by its limits
    duty = {"control.kind": "speed", "control.duty_min": 0.5, "control.duty_max": 0.5}
    calls: list[float] = []

    def held(t_s: float, seen: dict[str, float]) -> float:
        calls.append(t_s)
        return 0.5

    built_in = ciliahop.simulate(2.0, rate_hz=100, overrides=duty)
    python = ciliahop.simulate(2.0, rate_hz=100, controller=held)
    # once per control period (t = k / 1 kHz, k = 0..1999), never per evaluation of the
    # right-hand side (140,623 of them here)
    assert len(calls) == 2000 and calls[1] == pytest.approx(1e-3)
    assert calls[-1] == pytest.approx(1.999)
    # observed: the same steps, evaluations and events as the built-in controller, bit for bit
    for name in ("steps", "rejected_steps", "rhs_evaluations", "events"):
        assert python.stats[name] == built_in.stats[name], name
    assert python.stats["rhs_evaluations"] > 50 * len(calls)
    np.testing.assert_array_equal(python["x_m"], built_in["x_m"])


def test_a_python_controller_streams_to_parquet_as_it_runs_in_memory(tmp_path):
    calls: list[float] = []

    def reverse(t_s, observation):
        calls.append(t_s)
        return 0.8 if t_s < 0.05 else -0.8

    whole = ciliahop.simulate(0.1, controller=reverse)
    updates = len(calls)
    path = tmp_path / "reverse.parquet"
    ciliahop.simulate_to_parquet(path, 0.1, controller=reverse, chunk_samples=16)
    assert updates == 100 and len(calls) == 2 * updates  # 1 kHz over 0.1 s, each run
    streamed = ciliahop.read_parquet(path)
    for name in whole.columns:
        assert np.array_equal(streamed[name], whole[name]), name
    assert streamed["motor_speed_rad_s"][-1] < 0.0 < streamed["motor_speed_rad_s"][50]

"""The experiments of Section IV (Figs. 4b, 7, 8, 9): each test checks the numbers against
values worked out here from the paper's equations, not from the code under test."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop.cli import main
from ciliahop.errors import ConfigError
from ciliahop.experiments import (
    EXAMPLE_DATA,
    EXAMPLE_DATA_PAPER,
    FreeParameter,
    butterworth_velocity,
    dominant_frequency,
    estimate_supply_voltage,
    fit_trajectory,
    frequency_sweep,
    mu0_from_angle,
    predicted_onset,
    read_trajectory,
    rest_state,
    slope_test,
    trajectory,
)
from ciliahop.experiments.compare import compare_with_params
from ciliahop.experiments.friction import (
    SlopeAngles,
    anchored_onset_deg,
    angle_from_mu0,
    identify_mu0,
)

K_E = 3.39e-3  # Table I, V·s/rad
PHI_DEG = 70.0  # Table I


def invoke(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def refused(result, *fragments: str) -> str:
    """Exit code 2, one line on stderr starting with "error: ", no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert "Traceback" not in result.output
    stderr = result.stderr
    assert stderr.startswith("error: ") and stderr.count("\n") == 1, stderr
    for fragment in fragments:
        assert fragment in stderr, stderr
    return stderr


# --- Fig. 7: frequency against duty ------------------------------------------------------------


def test_interpolated_peak_of_a_pure_tone_is_exact_between_bins():
    rate, n = 1000.0, 2000  # bins of 0.5 Hz
    t = np.arange(n) / rate
    errors = []
    for f in np.linspace(50.0, 50.5, 11):  # every offset from on-bin to half a bin
        peak = dominant_frequency(np.sin(2 * np.pi * f * t + 0.3), rate)
        errors.append(abs(peak.frequency_hz - f))
    assert peak.resolution_hz == 0.5
    assert max(errors) < 1e-3 * peak.resolution_hz  # measured 2.5e-4 Hz


@pytest.mark.slow
@pytest.mark.parametrize("volts", [2.0, 3.0, 5.0])
def test_sensor_frequency_equals_the_steady_motor_speed(volts):
    duties = [0.2, 0.5, 1.0]
    sweep = frequency_sweep(duties, overrides={"motor.supply_voltage_v": volts})
    expected_hz = np.asarray(duties) * volts / (2 * math.pi * K_E)  # eq. 11 at ω̇ = 0
    assert sweep.resolution_hz == pytest.approx(0.5)  # the default 2 s window
    error = np.abs(sweep.frequency_hz - expected_hz)
    assert np.all(error < sweep.resolution_hz)
    # the interpolation does far better than a bin: measured at most 2.6e-3 Hz
    assert np.all(error < 0.01 * sweep.resolution_hz), error
    # the motor itself is near ω = V_M / K_E after ten time constants, and below it: the coupled
    # drive loads it with the robot's motion (measured 1.2e-5 below at 2 V and 20 % duty)
    assert np.allclose(sweep.motor_frequency_hz, expected_hz, rtol=1e-4, atol=0)
    assert np.all(sweep.motor_frequency_hz < expected_hz)
    assert sweep.fit.slope_hz == pytest.approx(volts / (2 * math.pi * K_E), rel=1e-4)
    assert abs(sweep.fit.intercept_hz) < 0.01


@pytest.mark.slow
def test_supply_voltage_is_recovered_from_measurements():
    params = ciliahop.load_params()
    duty = np.round(np.arange(1, 11) * 0.1, 1)
    hz_per_volt = 1 / (2 * math.pi * K_E)  # 46.95 Hz/V
    exact = estimate_supply_voltage(duty, duty * 2.4 * hz_per_volt, params)
    assert exact.supply_voltage_v == pytest.approx(2.4, rel=1e-13)

    # noisy: the estimate errs by about σ / (c √Σd²) = 1 Hz / (46.95 · 1.962) = 0.0109 V
    expected_stderr = 1.0 / (hz_per_volt * math.sqrt(float(np.sum(duty**2))))
    rng = np.random.default_rng(7)
    z, reported = [], []
    for _ in range(400):
        noisy = duty * 2.4 * hz_per_volt + rng.normal(0.0, 1.0, duty.shape)
        est = estimate_supply_voltage(duty, noisy, params)
        z.append((est.supply_voltage_v - 2.4) / expected_stderr)
        reported.append(est.stderr_v)
    assert abs(np.mean(z)) < 0.2 and np.std(z) == pytest.approx(1.0, abs=0.1)
    # the reported error, from the scatter about the fit (9 degrees of freedom), on average
    assert np.mean(reported) == pytest.approx(expected_stderr, rel=0.06)

    # from the simulated sensor and FFT at 2.4 V, read back at the default 3 V
    sweep = frequency_sweep(duty, overrides={"motor.supply_voltage_v": 2.4})
    est = estimate_supply_voltage(sweep.duty, sweep.frequency_hz, params)
    assert est.supply_voltage_v == pytest.approx(2.4, abs=2e-5)  # measured 2.4000032


# --- Fig. 8: friction from the slope test --------------------------------------------------------


def test_eq7_inversion_recovers_mu0_exactly():
    mu0 = np.linspace(0.01, 0.4, 40)
    for phi in (45.0, 60.0, 70.0):
        t = math.tan(math.radians(phi))
        usable = mu0 * t < 1
        for direction, sign in (("forward", 1.0), ("backward", -1.0)):
            # eq. 7 written out here: μ± = μ0 / (1 ± μ0 tan φ), the angle of friction atan μ±
            angle = np.degrees(np.arctan(mu0[usable] / (1 + sign * mu0[usable] * t)))
            back = mu0_from_angle(angle, [direction] * int(usable.sum()), phi)
            assert np.max(np.abs(back / mu0[usable] - 1)) < 1e-12
    # Table I: μ0 = 0.23 at 70° slides at 8.022° forward and 32.000° backward
    assert angle_from_mu0(0.23, "forward", PHI_DEG) == pytest.approx(8.02233, abs=1e-5)
    assert angle_from_mu0(0.23, "backward", PHI_DEG) == pytest.approx(31.99977, abs=1e-5)


@pytest.mark.slow
def test_confidence_interval_covers_the_true_mu0_at_95_percent():
    rng = np.random.default_rng(1)
    mu0, n, draws, sigma_deg = 0.23, 10, 2000, 0.5
    forward = float(angle_from_mu0(mu0, "forward", PHI_DEG))
    backward = float(angle_from_mu0(mu0, "backward", PHI_DEG))
    directions = ("forward",) * n + ("backward",) * n
    covered = {"pooled": 0, "forward": 0, "backward": 0}
    for _ in range(draws):
        angles = np.concatenate(
            [
                forward + sigma_deg * rng.standard_normal(n),
                backward + sigma_deg * rng.standard_normal(n),
            ]
        )
        trials = SlopeAngles(
            None, tuple(str(i) for i in range(2 * n)), directions, angles, np.arange(2 * n)
        )
        result = identify_mu0(trials, PHI_DEG)
        for name, estimate in (
            ("pooled", result.pooled),
            ("forward", result.forward),
            ("backward", result.backward),
        ):
            covered[name] += estimate.ci95[0] <= mu0 <= estimate.ci95[1]
    rates = {k: v / draws for k, v in covered.items()}
    # binomial standard error of a 95 % rate over 2000 draws: 0.5 %; measured 0.9575,
    # 0.9515, 0.9545
    for name, rate in rates.items():
        assert 0.935 <= rate <= 0.97, (name, rates)


def test_rest_state_carries_the_weight_component_normal_to_the_slope():
    params = ciliahop.load_params()
    for slope in (-40.0, 0.0, 30.0):
        state = rest_state(params, slope)
        weight_n = 1.4 * 5.0e-4
        assert state.normal_load_n == pytest.approx(
            weight_n * math.cos(math.radians(slope)), rel=1e-9
        )
        # the slanted springs push forward by cot φ of the load (docs/model.md)
        assert state.kappa == pytest.approx(1 / math.tan(math.radians(PHI_DEG)), rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("mu0", "phi", "backward_mode"),
    [(0.23, 70.0, "slide"), (0.26, 70.0, "tip"), (0.23, 60.0, "slide")],
)
def test_simulated_slope_test_matches_the_derived_onsets(mu0, phi, backward_mode):
    # The printed law: its slanted springs push the robot forward at rest.
    params = ciliahop.load_params(
        "paper", overrides={"cilia.friction_mu0": mu0, "cilia.angle_deg": phi}
    )
    t, cot = math.tan(math.radians(phi)), 1 / math.tan(math.radians(phi))
    # docs/experiments.md: held while −μ− ≤ tan α + cot φ ≤ μ+, i.e.
    # tan α_f = −cot φ / (1 + μ0 tan φ), tan |α_b| = cot φ / (1 − μ0 tan φ)
    slide_forward = math.degrees(math.atan(-cot / (1 + mu0 * t)))
    slide_backward = math.degrees(math.atan(cot / (1 - mu0 * t)))
    # and while the weight's line passes between the rear and the front tip (eq. 3):
    # tan α = a_i / −b_i with a_i = r_ix − h cos φ, −b_i = −r_iz + h sin φ
    h, rz = 0.01596, -0.02
    lean = -rz + h * math.sin(math.radians(phi))
    tip_backward = math.degrees(math.atan((0.035 + h * math.cos(math.radians(phi))) / lean))
    expected_backward = min(slide_backward, tip_backward)

    prediction = predicted_onset(params)
    assert prediction.slide_forward_deg == pytest.approx(slide_forward, abs=2e-3)
    assert prediction.slide_backward_deg == pytest.approx(slide_backward, abs=2e-3)
    assert prediction.backward_mode == backward_mode
    assert prediction.backward_deg == pytest.approx(expected_backward, abs=3e-3)

    test = slope_test(params, step_deg=1.0, tolerance_deg=1e-3)
    # the onset is the first moving tilt of a bracket 1e-3° wide
    assert test.onset_forward_deg == pytest.approx(prediction.forward_deg, abs=1.5e-3)
    assert test.onset_backward_deg == pytest.approx(prediction.backward_deg, abs=1.5e-3)
    # and neither is the paper's tan α = μ±: forward below zero, backward steeper
    assert test.onset_forward_deg < 0 < prediction.paper_forward_deg
    assert test.onset_backward_deg > prediction.paper_backward_deg + 5.0


@pytest.mark.slow
@pytest.mark.parametrize("tip_friction", ["isotropic", "eq7"])
def test_anchored_slope_test_onsets_are_the_tip_friction_angles(tip_friction):
    # A massless cilium passes the surface's force to the body: the robot is held while
    # tan α stays inside the tips' cone, whatever the cilia angle (docs/experiments.md).
    params = ciliahop.load_params(overrides={"contact.tip_friction": tip_friction})
    mu0, t = 0.23, math.tan(math.radians(70.0))
    if tip_friction == "isotropic":
        forward = backward = math.degrees(math.atan(mu0))  # 12.953°
    else:
        forward = math.degrees(math.atan(mu0 / (1 + mu0 * t)))  # 8.03°
        backward = math.degrees(math.atan(mu0 / (1 - mu0 * t)))  # 32.0°
    assert anchored_onset_deg(params) == pytest.approx((forward, backward), abs=1e-12)
    test = slope_test(params, step_deg=2.0, tolerance_deg=1e-3)
    print(
        f"{tip_friction}: anchored {test.onset_forward_deg:.4f}° / {test.onset_backward_deg:.4f}°"
    )
    assert test.onset_forward_deg == pytest.approx(forward, abs=1.5e-3)
    if tip_friction == "isotropic":
        assert test.onset_backward_deg == pytest.approx(backward, abs=1.5e-3)
    else:
        # Backward on eq. 7's steep μ− the front tips unload and the robot tips over its rear
        # tip before the cone's 32.0°: the rest ends at 29.10° (converged to 1e-3°).
        assert test.onset_backward_deg == pytest.approx(29.1035, abs=2e-3)
        assert test.onset_backward_deg < backward - 2.0


# --- Figs. 4b and 9: velocity and comparison -----------------------------------------------------


def test_butterworth_velocity_matches_the_derivative_away_from_the_ends():
    t = np.arange(0.0, 10.0, 0.01)  # 100 Hz
    x = 2e-3 * np.sin(2 * np.pi * 0.3 * t) + 5e-4 * t + 1e-4 * t**2
    v = 2e-3 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * t) + 5e-4 + 2e-4 * t
    inner = (t > 1.0) & (t < 9.0)
    for cutoff in (2.0, 5.0):
        error = np.abs(butterworth_velocity(t, x, cutoff) - v)
        assert error[inner].max() < 1e-4 * np.abs(v).max()  # measured 3.6e-5 (central diff.)
    # unevenly spaced samples are resampled, filtered and read back
    rng = np.random.default_rng(3)
    jittered = np.sort(t + rng.uniform(-3e-3, 3e-3, t.shape))
    xj = 2e-3 * np.sin(2 * np.pi * 0.3 * jittered) + 5e-4 * jittered + 1e-4 * jittered**2
    vj = 2e-3 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * jittered) + 5e-4 + 2e-4 * jittered
    inner = (jittered > 1.0) & (jittered < 9.0)
    error = np.abs(butterworth_velocity(jittered, xj, 2.0) - vj)
    assert error[inner].max() < 2e-3 * np.abs(vj).max()


@pytest.mark.slow
def test_a_simulation_compared_with_itself_agrees_after_alignment():
    params = ciliahop.load_params()
    run = ciliahop.simulate(5.0, rate_hz=100.0)
    # a recording that started its clock at 12.3 s and its X origin 0.1 m away
    measured = trajectory(run["t_s"] + 12.3, run["x_m"] + 0.1, run["z_m"], run["theta_rad"])
    for align in ("fit", "first"):
        comparison = compare_with_params(measured, params, align=align)
        assert comparison.x_offset_m == pytest.approx(0.1, abs=1e-12)
        assert comparison.rmse_x_m < 1e-12
        assert abs(comparison.final_error_x_m) < 1e-12
        assert abs(comparison.mean_velocity_error_m_s) < 1e-12
        assert comparison.rmse_z_m < 1e-12 and comparison.rmse_theta_rad < 1e-12


def test_compare_reads_the_simulated_motion_capture():
    params = ciliahop.load_params()
    run = ciliahop.simulate(5.0, rate_hz=100.0)
    measured = trajectory(run["t_s"], run["x_m"], run["z_m"], run["theta_rad"])
    # a perfect motion capture at the measured rate reads the truth: the same comparison
    exact = params.with_overrides({"sensors.mocap.rate_hz": 100.0})
    perfect = compare_with_params(measured, exact, sensor="mocap")
    assert perfect.rmse_x_m < 1e-12 and perfect.rmse_theta_rad < 1e-12
    # 0.1 mm of noise on X: the RMS difference is the noise's, to 4 standard errors
    noisy = exact.with_overrides({"sensors.mocap.sigma_x_m": 1e-4, "sensors.mocap.seed": 2})
    seen = compare_with_params(measured, noisy, sensor="mocap")
    assert seen.rmse_x_m == pytest.approx(1e-4, abs=4 * 1e-4 / np.sqrt(2 * 501))
    assert seen.rmse_z_m < 1e-12
    with pytest.raises(ConfigError, match=r"`sensors.mocap.rate_hz` = 0; set it"):
        compare_with_params(measured, params, sensor="mocap")


def test_the_compare_command_takes_the_sensor(tmp_path):
    data = EXAMPLE_DATA / "trajectory.csv"
    truth = json.loads(invoke("compare", data, "--json").stdout)
    sensed = json.loads(
        invoke(
            "compare", data, "--set", "sensors.mocap.rate_hz=100", "--sensor", "mocap", "--json"
        ).stdout
    )
    assert sensed["simulated"] == "mocap readings" and truth["simulated"] == "true motion"
    # a noiseless capture at the file's 100 Hz: the truth, held up to a reading's rounding
    assert sensed["rmse_x_m"] == pytest.approx(truth["rmse_x_m"], rel=0.05)
    refused(invoke("compare", data, "--sensor", "mocap"), "sensors.mocap.rate_hz")


# --- parameter tuning ---------------------------------------------------------------------------

TRUTH = {"cilia.friction_mu0": 0.26, "motor.eccentric_radius_m": 0.0032}
FREE = [
    FreeParameter("cilia.friction_mu0", 0.15, 0.35),
    FreeParameter("motor.eccentric_radius_m", 0.0025, 0.004),
]


@pytest.mark.slow
def test_fit_recovers_two_parameters_within_its_uncertainty():
    # The fit's statistics on the printed law (fast); the commands' test runs the anchored law.
    run = ciliahop.simulate(10.0, preset="paper", rate_hz=100.0, overrides=TRUTH)
    truth = np.asarray(list(TRUTH.values()))
    stderr = {}
    for sigma_m in (4e-4, 1e-4):
        rng = np.random.default_rng(11)
        noisy = run["x_m"] + rng.normal(0.0, sigma_m, run["x_m"].shape)
        # starts from Table I: μ0 = 0.23, r_e = 3 mm
        fit = fit_trajectory(
            trajectory(run["t_s"], noisy), FREE, preset="paper", popsize=8, generations=10
        )
        assert np.all(np.abs(fit.values - truth) < 3 * fit.stderr), (fit.values, fit.stderr)
        assert fit.residual_std_m == pytest.approx(sigma_m, rel=0.05)
        assert fit.after.rmse_x_m < fit.before.rmse_x_m
        stderr[sigma_m] = fit.stderr
    # a quarter of the noise, a quarter of the uncertainty: measured 0.236 and 0.271
    ratio = stderr[1e-4] / stderr[4e-4]
    assert np.all((ratio > 0.15) & (ratio < 0.4)), ratio


# --- the commands -------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["frequency", "friction", "compare", "fit"])
def test_each_command_has_help(command):
    result = invoke(command, "--help")
    assert result.exit_code == 0
    for option in ("--config", "--set", "--plot", "--output", "--json"):
        assert option in result.output


@pytest.mark.slow
def test_frequency_command_on_the_example_data(tmp_path):
    out, plot = tmp_path / "freq.csv", tmp_path / "fig7.png"
    result = invoke(
        "frequency",
        "--duties",
        "0.2,0.6,1.0",
        "--measured",
        EXAMPLE_DATA / "frequency.csv",
        "--output",
        out,
        "--plot",
        plot,
        "--json",
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    # the example was made at 3.3 V with 1.5 Hz of noise: ±0.014 V
    assert payload["supply_voltage_v"] == pytest.approx(3.3, abs=0.05)
    assert payload["frequency_hz"][-1] == pytest.approx(3.0 / (2 * math.pi * K_E), abs=0.01)
    header = out.read_text().splitlines()[0]
    assert header == "duty,frequency_hz,motor_frequency_hz,no_load_frequency_hz"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_friction_command_on_the_example_data(tmp_path):
    result = invoke(
        "friction",
        EXAMPLE_DATA / "slope_angles.csv",
        "--simulate",
        "--step",
        "2",
        "--output",
        tmp_path / "mu.csv",
        "--plot",
        tmp_path / "fig8.png",
        "--json",
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    for key in ("mu0", "mu0_forward", "mu0_backward", "ci95"):
        assert key in payload
    assert payload["ci95"][0] < 0.26 < payload["ci95"][1]  # made at μ0 = 0.26
    test = payload["slope_test"]
    assert test["mu0"] == payload["mu0"]
    assert test["onset_forward_deg"] == pytest.approx(test["predicted"]["forward_deg"], abs=2e-3)
    assert test["onset_backward_deg"] == pytest.approx(test["predicted"]["backward_deg"], abs=2e-3)
    rows = (tmp_path / "mu.csv").read_text().splitlines()
    assert rows[0] == "trial,direction,angle_deg,mu_apparent,mu0" and len(rows) == 17


@pytest.mark.slow
def test_compare_and_fit_commands_round_trip_the_tuned_config(tmp_path):
    data = EXAMPLE_DATA / "trajectory.csv"
    before = json.loads(invoke("compare", data, "--json").stdout)
    assert set(before) >= {"rmse_x_m", "final_error_x_m", "mean_velocity_error_m_s"}
    tuned = tmp_path / "tuned.toml"
    result = invoke(
        "fit",
        data,
        "--free",
        "cilia.friction_mu0=0.15:0.35",
        "--popsize",
        "4",
        "--generations",
        "3",
        "--output",
        tuned,
        "--plot",
        tmp_path / "fit.png",
        "--json",
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    fitted = payload["params"]["cilia.friction_mu0"]
    assert set(fitted) >= {"value", "stderr"} and fitted["stderr"] > 0
    assert payload["rmse_x_m"] < before["rmse_x_m"]
    # the tuned file reads back through --config to the same run
    assert ciliahop.load_params(config=tuned).cilia.friction_mu0 == fitted["value"]
    again = json.loads(invoke("compare", data, "--config", tuned, "--json").stdout)
    assert again["rmse_x_m"] == pytest.approx(payload["rmse_x_m"], rel=1e-12)


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


TRAJECTORY_ROWS = "".join(f"{0.01 * k:.2f},{0.05 + 1e-5 * k:.6f}\n" for k in range(20))


@pytest.mark.parametrize(
    ("name", "text", "fragments"),
    [
        ("malformed", "t_s,x_m\n0.00,0.05\n0.01,0.05,9\n", [":3: 3 fields, but the header has 2"]),
        ("missing", "time,x_m\n" + TRAJECTORY_ROWS, [":1: missing column `t_s`"]),
        ("misnamed", "t_s,x_mm\n" + TRAJECTORY_ROWS, ["missing column `x_m`; is `x_mm` meant?"]),
        (
            "backwards",
            "t_s,x_m\n" + TRAJECTORY_ROWS.replace("0.04,", "0.02,", 1),
            [":6: column `t_s` = 0.02 goes back from the previous sample's 0.03"],
        ),
        (
            "repeated",
            "t_s,x_m\n" + TRAJECTORY_ROWS.replace("0.04,", "0.03,", 1),
            [":6: column `t_s` = 0.03 repeats the previous sample's 0.03"],
        ),
        (
            "nan",
            "# a comment line\nt_s,x_m\n" + TRAJECTORY_ROWS.replace("0.050030", "nan"),
            [":6: column `x_m` = nan: must be a finite number (m)"],
        ),
        (
            "word",
            "t_s,x_m\n" + TRAJECTORY_ROWS.replace("0.050030", "abc"),
            [':5: column `x_m`: "abc" is not a number (m)'],
        ),
        ("empty", "", ["empty trajectory"]),
        ("short", "t_s,x_m\n0,0.05\n0.01,0.05\n", ["only 2 data rows"]),
    ],
)
def test_bad_trajectories_are_refused_in_one_line(tmp_path, name, text, fragments):
    path = _write(tmp_path / f"{name}.csv", text)
    for command in (["compare"], ["fit", "--free", "cilia.friction_mu0=0.1:0.3"]):
        refused(invoke(*command, path), f"error: {path}", *fragments)


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        (
            "trial,direction,angle_deg\n1,forward,8\n2,backward,95\n",
            [":3: column `angle_deg` = 95: a slope angle must be strictly between 0° and 90°"],
        ),
        ("trial,direction,angle_deg\n1,forward,0\n", [":2: column `angle_deg` = 0"]),
        (
            "trial,direction,angle_deg\n1,sideways,8\n",
            [':2: column `direction` = "sideways": must be "forward"'],
        ),
        (
            "trial,direction,angle_deg\n1,forward,25\n",
            [":2: column `angle_deg` = 25 (forward)", "below 20°"],
        ),
        ("trial,direction\n1,forward\n", ["missing column `angle_deg`"]),
    ],
)
def test_bad_slope_angles_are_refused_in_one_line(tmp_path, text, fragments):
    path = _write(tmp_path / "angles.csv", text)
    refused(invoke("friction", path), f"error: {path}", *fragments)


def test_bad_frequency_input_is_refused_in_one_line(tmp_path):
    path = _write(tmp_path / "freq.csv", "duty,frequency_hz\n0.5,70\n1.5,140\n")
    refused(
        invoke("frequency", "--measured", path),
        f"error: {path}:3: column `duty` = 1.5: a PWM duty must be in [0, 1]",
    )
    refused(invoke("frequency", "--duties", "0.5,1.2"), "--duties 0.5,1.2: 1.2 is outside [0, 1]")
    refused(invoke("frequency", "--duties", "0.5,x"), '"x" is not a number')
    refused(invoke("frequency", "--rate", "200"), "too low for the motor's 140.8 Hz")


@pytest.mark.parametrize(
    ("free", "fragments"),
    [
        (
            ["cilia.frictoin_mu0=0.1:0.3"],
            ["unknown key `cilia.frictoin_mu0`; did you mean `cilia.friction_mu0`?"],
        ),
        (["cilia.friction_mu0=0.3:0.1"], ["LO = 0.3 must be below HI = 0.1"]),
        (["cilia.friction_mu0=0.3:0.3"], ["LO = 0.3 must be below HI = 0.3"]),
        (["cilia.friction_mu0=0.1"], ["must be KEY=LO:HI"]),
        (["body.mass_kg=-1:2"], ["bound -1", "`body.mass_kg` = -1"]),
        (["cilia.count=4:9"], ["is an integer"]),
        (["body.x0_m=0:1"], ["`body.x0_m` cannot be tuned"]),
        ([], ["no free parameter"]),
    ],
)
def test_bad_free_parameters_are_refused_in_one_line(free, fragments):
    args = [a for f in free for a in ("--free", f)]
    refused(invoke("fit", EXAMPLE_DATA / "trajectory.csv", *args), *fragments)


def test_other_bad_options_are_refused_in_one_line(tmp_path):
    data = EXAMPLE_DATA / "trajectory.csv"
    refused(
        invoke("compare", data, "--cutoff-hz", "80"),
        "cutoff 80 Hz: must be > 0 and below the Nyquist frequency 50 Hz",
    )
    refused(invoke("compare", tmp_path / "absent.csv"), "absent.csv: no such trajectory")
    refused(invoke("friction", tmp_path), "is a directory, not a slope-test angle file")
    refused(invoke("compare", data, "--output", tmp_path / "out.txt"), '".txt" is not a known')
    refused(
        invoke(
            "friction",
            EXAMPLE_DATA / "slope_angles.csv",
            "--set",
            "cilia.angle_deg=[70,70,70,70,70,70,70,60]",
        ),
        "one cilia angle",
    )


# --- the shipped example data -------------------------------------------------------------------


@pytest.mark.slow
def test_example_data_is_labelled_synthetic_and_regenerates(tmp_path):
    from ciliahop.experiments import make_example_data

    assert make_example_data.main([str(tmp_path)]) == 0
    for shipped_dir, fresh_dir, law, drive in (
        (EXAMPLE_DATA, tmp_path, "anchored", "coupled"),
        (EXAMPLE_DATA_PAPER, tmp_path / "paper", "printed", "centrifugal"),
    ):
        readme = (shipped_dir / "README.md").read_text(encoding="utf-8")
        assert "**synthetic**" in readme
        assert f'`contact.law = "{law}"`' in readme and f'`motor.eccentric = "{drive}"`' in readme
        assert (fresh_dir / "README.md").read_text(encoding="utf-8") == readme
        for name in ("frequency.csv", "slope_angles.csv", "trajectory.csv"):
            shipped = (shipped_dir / name).read_text(encoding="utf-8").splitlines()
            fresh = (fresh_dir / name).read_text(encoding="utf-8").splitlines()
            assert shipped[0].startswith("# SYNTHETIC") and len(fresh) == len(shipped)
            for old_line, new_line in zip(shipped, fresh, strict=True):
                if old_line.startswith("#") or not old_line[:1].isdigit():
                    assert new_line == old_line
                    continue
                # the same numbers to one unit in their last printed digit (a change in the
                # core's rounding may flip one)
                for a, b in zip(old_line.split(","), new_line.split(","), strict=True):
                    if a.replace(".", "").replace("-", "").isdigit():
                        last = 10.0 ** -len(a.partition(".")[2])
                        assert abs(float(a) - float(b)) <= 1.01 * last, (name, old_line, new_line)


def _rows(path: Path) -> list[str]:
    return [line for line in path.read_text(encoding="utf-8").splitlines() if line[:1].isdigit()]


def test_the_two_example_sets_share_their_noise_and_differ_by_the_model():
    # the slope angles come from eq. 7 alone: one file in both sets
    assert _rows(EXAMPLE_DATA / "slope_angles.csv") == _rows(
        EXAMPLE_DATA_PAPER / "slope_angles.csv"
    )
    default = read_trajectory(EXAMPLE_DATA / "trajectory.csv")
    printed = read_trajectory(EXAMPLE_DATA_PAPER / "trajectory.csv")
    assert np.array_equal(default.t_s, printed.t_s) and default.t_s[-1] == pytest.approx(10.0)
    # the same noise draws on different motions: the two runs differ by far more than it
    rmse_x = float(np.sqrt(np.mean((default.x_m - printed.x_m) ** 2)))
    assert rmse_x > 1e-3, rmse_x  # m; the noise is 1e-4 m
    # the default model moves forward from its start; eqs. 8 and 11 kick the robot backwards
    # first (its lowest X in the first 2 s is 0.62 mm behind the start, under 0.3 mm of noise)
    early = default.t_s <= 2.0
    start = float(np.mean(default.x_m[:10]))
    assert np.min(printed.x_m[early]) < start - 4e-4
    assert np.min(default.x_m[early]) > start - 4e-4


TESTBED_TOML = """# the example test bed: the supply from `ciliahop frequency`,
# mu0 from `ciliahop friction`
[motor]
supply_voltage_v = 3.33

[cilia]
friction_mu0 = 0.262
"""


@pytest.mark.slow
def test_fit_recovers_the_eccentric_radius_of_the_default_example_set(tmp_path):
    # The default set under the default model, as the tutorial runs it, with μ0 and the supply
    # from the first two steps; a small budget (27 simulations of 10 s, about 20 s on two cores).
    config = _write(tmp_path / "testbed.toml", TESTBED_TOML)
    result = invoke(
        "fit",
        EXAMPLE_DATA / "trajectory.csv",
        "--config",
        config,
        "--free",
        "motor.eccentric_radius_m=0.0025:0.004",
        "--popsize",
        "4",
        "--generations",
        "3",
        "--json",
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    r_e = payload["params"]["motor.eccentric_radius_m"]
    truth = make_example_truth()["motor.eccentric_radius_m"]
    # measured 3.1673 ± 0.016 mm: 1.0 % and 2.1 stderr below the 3.2 mm that made the data
    # (the supply read from the frequencies is 0.9 % above the 3.3 V that made them)
    assert not r_e["at_bound"]
    assert abs(r_e["value"] - truth) < 0.015 * truth, r_e
    assert abs(r_e["value"] - truth) < 3.0 * r_e["stderr"], r_e
    # the fit reaches the noise of the data (0.1 mm on X): measured 0.1052 mm, from 0.1107 mm
    assert payload["rmse_x_m"] == pytest.approx(1.0e-4, rel=0.08)
    assert payload["rmse_x_m"] < payload["before"]["rmse_x_m"]


@pytest.mark.slow
def test_fit_recovers_both_parameters_of_the_printed_example_set():
    # The printed set under --preset paper (fast: 125 simulations in about 4 s).
    fit = fit_trajectory(
        EXAMPLE_DATA_PAPER / "trajectory.csv",
        ["cilia.friction_mu0=0.15:0.35", "motor.eccentric_radius_m=0.0025:0.004"],
        preset="paper",
        overrides={"motor.supply_voltage_v": 3.33, "cilia.friction_mu0": 0.262},
        popsize=6,
        generations=6,
    )
    truth = make_example_truth()
    # measured μ0 = 0.25746 ± 0.0023, r_e = 3.1632 ± 0.033 mm: 1.1 stderr each from the truth
    for key, value, stderr, at_bound in zip(
        (f.key for f in fit.free), fit.values, fit.stderr, fit.at_bound, strict=True
    ):
        assert not at_bound, key
        assert abs(value - truth[key]) < 2.0 * stderr, (key, value, stderr)
        assert abs(value - truth[key]) < 0.02 * truth[key], (key, value)
    assert fit.after.rmse_x_m == pytest.approx(1.0e-4, rel=0.08)  # measured 0.1053 mm
    assert fit.before.rmse_x_m > 2.0 * fit.after.rmse_x_m  # measured 0.2187 mm before


def make_example_truth() -> dict[str, float]:
    from ciliahop.experiments.make_example_data import TRUTH

    return TRUTH


# --- the experiments on a Dask cluster ------------------------------------------------------------


@pytest.mark.slow
def test_fit_on_a_dask_cluster_equals_the_fit_in_process(design_dask_cluster):
    from ciliahop.design.backends import DaskBackend
    from distributed import get_task_stream

    _, client = design_dask_cluster
    data = EXAMPLE_DATA_PAPER / "trajectory.csv"
    options = dict(preset="paper", popsize=4, generations=3, polish=False, seed=5, batch_size=2)
    free = ["cilia.friction_mu0=0.1:0.35"]
    here = fit_trajectory(data, free, **options)
    with get_task_stream(client=client) as stream, DaskBackend(client=client) as backend:
        there = fit_trajectory(data, free, backend=backend, **options)
    assert json.dumps(there.as_dict()) == json.dumps(here.as_dict())
    assert there.values.tolist() == here.values.tolist()
    assert there.history == here.history and len(here.history) == 3
    # the runs went to the workers, split so that both have one: "before", two batches of two
    # per generation, the optimum, its Jacobian (two runs, one batch each) and "after"
    batches = [t for t in stream.data if str(t["key"]).startswith("ciliahop-_sample_batch")]
    assert len(batches) == 1 + 2 * 3 + 1 + 2 + 1
    assert here.evaluations == there.evaluations == 4 * 3 + 1 + 2


@pytest.mark.slow
def test_the_frequency_command_on_a_scheduler_prints_the_in_process_json(design_dask_cluster):
    cluster, _ = design_dask_cluster
    args = ["frequency", "--preset", "paper", "--duties", "0.3,0.6,0.9", "--json"]
    here = invoke(*args)
    there = invoke(*args, "--scheduler", cluster.scheduler_address, "--batch-size", "1")
    assert here.exit_code == 0 and there.exit_code == 0, there.output
    assert there.stdout == here.stdout
    payload = json.loads(here.stdout)
    assert payload["duty"] == [0.3, 0.6, 0.9] and len(payload["frequency_hz"]) == 3
    # the sensor reads the motor's no-load frequency within the FFT's resolution (0.5 Hz)
    resolution_hz = payload["resolution_hz"]
    assert resolution_hz == 0.5
    for measured, no_load in zip(
        payload["frequency_hz"], payload["no_load_frequency_hz"], strict=True
    ):
        assert measured == pytest.approx(no_load, abs=resolution_hz)


@pytest.mark.slow
@pytest.mark.parametrize(("law", "rounds"), [("printed", 4), ("anchored", 7)])
def test_the_friction_command_on_a_scheduler_prints_the_in_process_json(
    design_dask_cluster, law, rounds
):
    from distributed import get_task_stream

    cluster, client = design_dask_cluster
    args = ["friction", EXAMPLE_DATA / "slope_angles.csv", "--simulate", "--json"]
    args += ["--step", "4", "--tolerance", "0.05", "--set", f'contact.law="{law}"']
    here = invoke(*args)
    with get_task_stream(client=client) as stream:
        there = invoke(*args, "--scheduler", cluster.scheduler_address, "--batch-size", "64")
    assert here.exit_code == 0 and there.exit_code == 0, there.output
    assert there.stdout == here.stdout
    test = json.loads(here.stdout)["slope_test"]
    # Rounds of tilts: the scan's 45 (−88° to 88° by 4°), then 7 a bisection step: the anchored
    # law's two onsets take three steps each (4° → 0.5° → 0.0625° → 0.0078° < 0.05°), the
    # printed law's three in all (its forward onset is downhill, at −11.94°). Every round is
    # split in two batches, one per worker.
    name = "_anchored_rest_batch" if law == "anchored" else "_hold_batch"
    keys = [str(t["key"]) for t in stream.data if str(t["key"]).startswith(f"ciliahop-{name}")]
    assert len(keys) == 2 * rounds, keys
    assert test["runs"] == 45 + 7 * (rounds - 1)
    assert abs(test["onset_forward_deg"] - test["predicted"]["forward_deg"]) < 0.01


def test_the_cluster_options_of_friction_apply_to_the_slope_test():
    result = invoke("friction", EXAMPLE_DATA / "slope_angles.csv", "--cluster", "local")
    assert result.exit_code == 2
    assert result.output.strip() == (
        "error: --scheduler, --cluster and --workers apply to --simulate: the slope test's runs"
    )


# --- reports as data ------------------------------------------------------------------------------


def _printed(payload: dict) -> str:
    """What --json prints: strict JSON indented by two, one trailing newline."""
    from ciliahop._plain import jsonable

    return json.dumps(jsonable(payload), indent=2, allow_nan=False) + "\n"


def test_compare_json_is_the_comparison_report_as_the_command_assembled_it():
    data = EXAMPLE_DATA_PAPER / "trajectory.csv"
    printed = invoke("compare", data, "--preset", "paper", "--cutoff-hz", "3", "--json")
    assert printed.exit_code == 0, printed.output
    measured = read_trajectory(data)
    params = ciliahop.load_params("paper")
    comparison = compare_with_params(measured, params, cutoff_hz=3.0)
    assert printed.stdout == comparison.to_json() + "\n"
    # the report the command assembled before the result type held it, key for key
    before = {
        "contact_law": params.contact.law,
        **comparison.metrics(),
        "x_offset_m": comparison.x_offset_m,
        "duration_s": measured.duration_s,
        "samples": int(measured.t_s.shape[0]),
        "cutoff_hz": 3.0,
        "align": "fit",
        "simulated": "true motion",
    }
    assert printed.stdout == _printed(before)
    report = json.loads(printed.stdout)
    assert report["contact_law"] == "printed" and report["samples"] == len(measured.t_s)
    assert report["rmse_x_m"] == comparison.rmse_x_m > 0.0


def test_frequency_json_with_measurements_is_the_sweep_report_as_the_command_assembled_it():
    from ciliahop.experiments import read_frequency_measurements
    from ciliahop.experiments.frequency import fit_line, no_load_frequency_hz

    data = EXAMPLE_DATA / "frequency.csv"
    args = ["frequency", "--duties", "0.25,0.75", "--measured", data, "--json"]
    printed = invoke(*args, "--set", "motor.supply_voltage_v=3.3")
    assert printed.exit_code == 0, printed.output
    params = ciliahop.load_params(overrides={"motor.supply_voltage_v": 3.3})
    sweep = frequency_sweep([0.25, 0.75], preset=None, config=params)
    measured = read_frequency_measurements(data)
    voltage = estimate_supply_voltage(measured.duty, measured.frequency_hz, params)
    assert printed.stdout == sweep.to_json(measured) + "\n"
    before = {
        **sweep.table(),
        "fit": sweep.fit.as_dict(),
        "no_load_slope_hz": float(no_load_frequency_hz(params, 1.0)),
        "supply_voltage_config_v": params.motor.supply_voltage_v,
        "resolution_hz": sweep.resolution_hz,
        "settle_s": sweep.settle_s,
        "window_s": sweep.window_s,
        "rate_hz": sweep.rate_hz,
        "sensor_point_m": list(sweep.sensor_point_m),
        "axis": sweep.axis,
        "measured": {
            "duty": measured.duty,
            "frequency_hz": measured.frequency_hz,
            "fit": fit_line(measured.duty, measured.frequency_hz).as_dict(),
        },
        "supply_voltage_v": voltage.supply_voltage_v,
        "supply_voltage_stderr_v": voltage.stderr_v,
        "measured_rms_residual_hz": voltage.rms_residual_hz,
    }
    assert printed.stdout == _printed(before)
    # the example was made at 3.3 V with 1.5 Hz of noise
    assert json.loads(printed.stdout)["supply_voltage_v"] == pytest.approx(3.3, abs=0.05)


def test_friction_json_is_the_identification_report():
    data = EXAMPLE_DATA / "slope_angles.csv"
    printed = invoke("friction", data, "--json")
    assert printed.exit_code == 0, printed.output
    from ciliahop.experiments import read_slope_angles

    identified = identify_mu0(read_slope_angles(data), PHI_DEG)
    assert printed.stdout == identified.to_json() + "\n"
    report = json.loads(printed.stdout)
    assert list(report) == [
        "mu0",
        "mu0_forward",
        "mu0_backward",
        "ci95",
        "std",
        "n",
        "cilia_angle_deg",
        "forward",
        "backward",
    ]
    assert report["n"] == 16 and report["cilia_angle_deg"] == PHI_DEG
    assert report["ci95"][0] < 0.26 < report["ci95"][1]  # made at μ0 = 0.26

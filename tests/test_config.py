"""Parameters: Table I defaults, layering, overrides, validation messages, TOML round trip."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import helpers
from ciliahop import CiliahopError, ConfigError, Params, SimulationError, load_params
from ciliahop.config import KEYS, PRESETS, RESOLVED_KEYS, parse_assignment, parse_assignments
from helpers import refusal

# The model page's config table (Table I with its errata resolved) and the solver defaults.
TABLE_1 = {
    "body.mass_kg": 1.4,
    "body.inertia_kg_m2": 0.02,
    "body.x0_m": 0.05,
    "body.z0_m": "equilibrium",
    "body.theta0_rad": 0.0,
    "environment.gravity_m_s2": 5.0e-4,
    "environment.slope_deg": 0.0,
    "environment.drag_n_s_m": 0.0,
    "cilia.count": 8,
    "cilia.length_m": 0.01596,
    "cilia.angle_deg": 70.0,
    "cilia.root_x_m": None,  # the default 0.035 − 0.01 i, expanded by to_core_dict
    "cilia.root_z_m": -0.02,
    "cilia.stiffness_n_m": 2.0e3,
    "cilia.damping_n_s_m": 0.1,
    "cilia.rot_stiffness_n_m_rad": 1.0e-5,
    "cilia.rot_damping_n_m_s_rad": 1.0e-5,
    "cilia.friction_mu0": 0.23,
    "motor.eccentric_mass_kg": 0.0012,
    "motor.eccentric_radius_m": 0.003,
    "motor.shaft_offset_m": 0.003,
    "motor.force_point_x_m": 0.0,
    "motor.force_point_z_m": 0.0,
    "motor.back_emf_v_s_rad": 3.39e-3,
    "motor.torque_constant_n_m_a": 3.39e-3,
    "motor.resistance_ohm": 11.0,
    "motor.inductance_h": 0.0,
    "motor.rotor_inertia_kg_m2": 3.06e-8,
    "motor.viscous_damping_n_m_s_rad": 0.0,
    "motor.initial_angle_rad": 0.0,
    "motor.supply_voltage_v": 3.0,
    "motor.duty": 1.0,
    "motor.reaction_torque": "physical",
    "motor.gravity_load_torque": False,
    "motor.eccentric": "coupled",
    "contact.law": "anchored",
    "contact.tip_friction": "isotropic",
    "contact.friction_law": "coulomb",
    "contact.smooth_velocity_m_s": 1.0e-4,
    "contact.unilateral": True,
    "solver.method": "segmented",
    "solver.rtol": 1e-10,
    "solver.atol": 1e-13,
    "solver.max_step_s": math.inf,
    "solver.first_step_s": 0.0,
    "solver.max_steps": 100_000_000,
    "solver.fixed_step_s": 1e-5,
    "solver.event_tolerance_s": 1e-12,
}

# Keys beyond the paper (terrain, small bodies, stops), with their defaults: flat ground, the
# test bed, no stop before the duration.
BEYOND_TABLE_1 = {
    "body.vx0_m_s": 0.0,
    "body.start": "rest",
    "body.vz0_m_s": 0.0,
    "body.outline_m": None,
    "body.contact_stiffness_n_m": 1.0e3,
    "body.contact_damping_s_m": 50.0,
    "body.contact_friction_mu": 0.5,
    "body.contact_slip_speed_m_s": 1.0e-4,
    "environment.site": None,
    "environment.escape_speed_m_s": math.inf,
    "environment.stop_at_escape": False,
    "terrain.points_m": None,
    "terrain.points_file": None,
    "terrain.steps": (),
    "terrain.rocks": (),
    "terrain.friction_patches": (),
    "terrain.x_min_m": 0.15,
    "terrain.x_max_m": 1.15,
    "terrain.rock_field.per_metre": 0.0,
    "terrain.rock_field.alpha": 2.65,
    "terrain.rock_field.d_min_m": 0.005,
    "terrain.rock_field.d_max_m": 0.05,
    "terrain.rock_field.height_ratio": 0.25,
    "terrain.rock_field.seed": 0,
    "terrain.roughness.rms_m": 0.0,
    "terrain.roughness.hurst": 0.8,
    "terrain.roughness.wavelength_min_m": 0.002,
    "terrain.roughness.wavelength_max_m": 0.2,
    "terrain.roughness.seed": 0,
    "run.target_x_m": math.inf,
    "run.stuck_window_s": 30.0,
    "run.stuck_progress_m": 1.0e-3,
    "motor.pwm_hz": 0.0,
    "motor.pwm_edges": "auto",
    "control.kind": "feedforward",
    "control.rate_hz": 1000.0,
    "control.target_speed_m_s": 1.0e-3,
    "control.kp_s_m": 200.0,
    "control.ki_1_m": 40.0,
    "control.duty_min": 0.0,
    "control.duty_max": 1.0,
    "control.speed_filter_s": 0.2,
    "control.goto_speed_m_s": 1.0e-3,
    "control.goto_decel_m_s2": 1.1e-4,
    "control.goto_stop_short_m": 0.0,
    "control.goto_band_m": 5.0e-4,
    **{
        f"sensors.{kind}.{key}": 0.0
        for kind in ("mocap", "imu", "motor")
        for key in ("rate_hz", "delay_s")
    },
    **{f"sensors.{kind}.seed": 0 for kind in ("mocap", "imu", "motor")},
    **{
        f"sensors.mocap.{what}_{axis}": 0.0
        for what in ("sigma", "bias")
        for axis in ("x_m", "z_m", "theta_rad")
    },
    "sensors.imu.sigma_accel_m_s2": 0.0,
    "sensors.imu.sigma_gyro_rad_s": 0.0,
    "sensors.imu.bias_accel_x_m_s2": 0.0,
    "sensors.imu.bias_accel_z_m_s2": 0.0,
    "sensors.imu.bias_gyro_rad_s": 0.0,
    "sensors.motor.sigma_rad_s": 0.0,
    "sensors.motor.bias_rad_s": 0.0,
}

ROOT_X_TABLE_1 = [0.035, 0.025, 0.015, 0.005, -0.005, -0.015, -0.025, -0.035]


def write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    return helpers.write(tmp_path, name, text)


# --- defaults and presets ---------------------------------------------------------------------


def test_every_key_is_in_the_table():
    assert set(KEYS) == set(TABLE_1) | set(BEYOND_TABLE_1)


@pytest.mark.parametrize("key", list(TABLE_1) + list(BEYOND_TABLE_1))
def test_default_equals_table_1(key):
    expected = TABLE_1.get(key, BEYOND_TABLE_1.get(key))
    value = load_params().get(key)
    assert value == expected
    assert type(value) is type(expected)


def test_root_x_default_is_symmetric_about_the_centre_of_mass():
    core = load_params().to_core_dict()
    assert core["cilia"]["root_x_m"] == ROOT_X_TABLE_1  # exactly, not approximately
    assert load_params(overrides={"cilia.count": 4}).to_core_dict()["cilia"]["root_x_m"] == [
        0.035,
        0.025,
        0.015,
        0.005,
    ]


def test_model_defaults_equal_the_table1_preset():
    assert load_params(preset=None) == load_params("table1") == Params()


def test_paper_presets_differ_from_table1_in_the_law_integrator_tolerances_and_start():
    paper = load_params("paper")
    printed = {
        "contact.law": "printed",
        "solver.method": "dop853",
        "solver.rtol": 1e-8,
        "solver.atol": 1e-11,
        "motor.eccentric": "centrifugal",
    }
    assert paper == load_params(overrides=printed)
    literal = load_params("paper-literal")
    assert literal.body.z0_m == 0.0345
    assert literal == load_params(overrides={**printed, "body.z0_m": 0.0345})


def test_unknown_preset_lists_the_valid_ones():
    err = refusal(preset="tabel1")
    assert err.key == "preset"
    assert '"tabel1"' in str(err) and '"table1"' in str(err) and '"paper-literal"' in str(err)


def test_core_dict_layout():
    params = load_params(
        overrides={"cilia.count": 3, "cilia.angle_deg": [60, 65, 70], "motor.duty": 0.25}
    )
    core = params.to_core_dict()
    assert list(core) == [
        "body",
        "environment",
        "cilia",
        "motor",
        "contact",
        "terrain",
        "run",
        "control",
        "solver",
    ]
    assert core["cilia"]["count"] == 3
    for name, values in core["cilia"].items():
        if name != "count":
            assert isinstance(values, list) and len(values) == 3, name
    assert core["cilia"]["angle_deg"] == [60.0, 65.0, 70.0]
    assert core["cilia"]["length_m"] == [0.01596] * 3
    assert core["motor"]["duty"] == [[0.0, 0.25]]
    assert core["body"]["z0_m"] == "equilibrium"
    assert core["solver"]["max_step_s"] == math.inf
    schedule = load_params(overrides={"motor.duty": [[0.0, 0.2], [1.5, 1.0]]})
    assert schedule.to_core_dict()["motor"]["duty"] == [[0.0, 0.2], [1.5, 1.0]]


def test_core_dict_is_a_copy():
    params = load_params()
    core = params.to_core_dict()
    core["cilia"]["angle_deg"][0] = 10.0
    core["body"]["mass_kg"] = 99.0
    assert params.to_core_dict()["cilia"]["angle_deg"][0] == 70.0
    assert params.body.mass_kg == 1.4


def test_params_are_immutable() -> None:
    from pydantic import ValidationError

    params = load_params()
    with pytest.raises(ValidationError, match="frozen"):
        params.body.mass_kg = 2.0  # type: ignore[misc]
    with pytest.raises(ValidationError, match="frozen"):
        params.body = params.body  # type: ignore[misc]
    listed = load_params(overrides={"cilia.angle_deg": [70.0] * 8})
    assert isinstance(listed.cilia.angle_deg, tuple)


def test_the_core_accepts_the_resolved_dict():
    from ciliahop import _core

    _core.validate(load_params().to_core_dict())
    _core.validate(
        load_params("paper-literal", overrides={"motor.duty": [[0, 0.5], [1, 1]]}).to_core_dict()
    )


# --- layering and overrides -------------------------------------------------------------------


def test_precedence_preset_then_config_then_overrides(tmp_path):
    config = write(
        tmp_path, "[body]\nmass_kg = 2.0\ninertia_kg_m2 = 0.03\n[cilia]\nangle_deg = 60\n"
    )
    params = load_params("paper-literal", config=config, overrides={"body.mass_kg": 3.0})
    assert params.body.mass_kg == 3.0  # override over config
    assert params.body.inertia_kg_m2 == 0.03  # config over preset
    assert params.cilia.angle_deg == 60.0
    assert params.body.z0_m == 0.0345  # preset over the model default
    assert params.motor.duty == 1.0  # untouched keys keep the preset's value


def test_config_as_dict_and_as_params():
    nested = {"body": {"mass_kg": 2.5}, "motor": {"duty": 0.5}}
    from_dict = load_params(config=nested)
    assert (from_dict.body.mass_kg, from_dict.motor.duty) == (2.5, 0.5)
    assert load_params(config=from_dict) == from_dict
    assert from_dict.with_overrides({"motor.duty": 0.75}).motor.duty == 0.75
    assert from_dict.with_overrides({"motor.duty": 0.75}).body.mass_kg == 2.5


def test_overrides_dotted_nested_and_numpy():
    a = load_params(overrides={"cilia.angle_deg": 60, "motor.duty": 0.5})
    b = load_params(overrides={"cilia": {"angle_deg": 60}, "motor": {"duty": 0.5}})
    c = load_params(overrides={"cilia.angle_deg": np.float64(60.0), "motor.duty": np.float32(0.5)})
    assert a == b == c
    arr = load_params(overrides={"cilia.root_x_m": np.linspace(0.035, -0.035, 8)})
    assert arr.to_core_dict()["cilia"]["root_x_m"][0] == 0.035
    assert load_params(overrides={"cilia.count": np.int64(4)}).cilia.count == 4


def test_per_cilium_list_overrides_the_default_root_x():
    roots = [0.03, 0.01, -0.01, -0.03]
    params = load_params(overrides={"cilia.count": 4, "cilia.root_x_m": roots})
    assert params.to_core_dict()["cilia"]["root_x_m"] == roots


@pytest.mark.parametrize(
    ("text", "key", "value"),
    [
        ("motor.duty=0.5", "motor.duty", 0.5),
        ("contact.friction_law=smooth", "contact.friction_law", "smooth"),
        ('contact.friction_law="smooth"', "contact.friction_law", "smooth"),
        ("cilia.root_x_m=[0.03,0.01,-0.01,-0.03]", "cilia.root_x_m", [0.03, 0.01, -0.01, -0.03]),
        ("cilia.count=4", "cilia.count", 4),
        ("contact.unilateral=false", "contact.unilateral", False),
        ("solver.max_step_s=inf", "solver.max_step_s", math.inf),
        ("body.z0_m=equilibrium", "body.z0_m", "equilibrium"),
        ("motor.duty=[[0, 0.5], [2, 1]]", "motor.duty", [[0, 0.5], [2, 1]]),
        (" motor.supply_voltage_v = -3 ", "motor.supply_voltage_v", -3),
    ],
)
def test_parse_assignment_reads_toml_values(text, key, value):
    assert parse_assignment(text) == (key, value)


@pytest.mark.parametrize("text", ["motor.duty", "=0.5", "cilia.root_x_m=[0.03,0.01", "a.b=1 2"])
def test_parse_assignment_refuses_malformed_text(text):
    with pytest.raises(ConfigError):
        parse_assignment(text)


def test_later_assignment_wins():
    assert parse_assignments(["motor.duty=0.2", "motor.duty=0.4"]) == {"motor.duty": 0.4}


def test_negative_supply_voltage_reverses_the_motor_and_is_valid():
    assert load_params(overrides={"motor.supply_voltage_v": -3.0}).motor.supply_voltage_v == -3.0


# --- refusals ---------------------------------------------------------------------------------

BAD = [
    # (overrides, key named, value as shown, a fragment saying what is valid)
    ({"body.mass_kg": 0}, "body.mass_kg", "0", "> 0 (kg)"),
    ({"body.mass_kg": -1.4}, "body.mass_kg", "-1.4", "> 0 (kg)"),
    ({"body.inertia_kg_m2": 0.0}, "body.inertia_kg_m2", "0.0", "> 0"),
    ({"cilia.length_m": -0.01}, "cilia.length_m", "-0.01", "> 0 (m)"),
    ({"motor.rotor_inertia_kg_m2": 0}, "motor.rotor_inertia_kg_m2", "0", "> 0"),
    ({"motor.eccentric_mass_kg": -0.001}, "motor.eccentric_mass_kg", "-0.001", "≥ 0 (kg)"),
    ({"motor.resistance_ohm": 0}, "motor.resistance_ohm", "0", "> 0 (Ω)"),
    ({"cilia.stiffness_n_m": -1}, "cilia.stiffness_n_m", "-1", "≥ 0 (N/m)"),
    ({"cilia.damping_n_s_m": -0.1}, "cilia.damping_n_s_m", "-0.1", "≥ 0"),
    ({"cilia.rot_stiffness_n_m_rad": -1e-5}, "cilia.rot_stiffness_n_m_rad", "-1e-05", "≥ 0"),
    ({"cilia.rot_damping_n_m_s_rad": -1e-5}, "cilia.rot_damping_n_m_s_rad", "-1e-05", "≥ 0"),
    ({"motor.viscous_damping_n_m_s_rad": -1.0}, "motor.viscous_damping_n_m_s_rad", "-1.0", "≥ 0"),
    ({"cilia.count": 0}, "cilia.count", "0", "integer ≥ 1"),
    ({"cilia.count": 8.5}, "cilia.count", "8.5", "integer ≥ 1"),
    ({"cilia.count": 8.0}, "cilia.count", "8.0", "integer ≥ 1"),
    ({"cilia.count": "8"}, "cilia.count", '"8"', "integer ≥ 1"),
    ({"cilia.angle_deg": [70.0] * 7}, "cilia.angle_deg", "[70.0", "`cilia.count` = 8"),
    ({"cilia.count": 4, "cilia.root_x_m": ROOT_X_TABLE_1}, "cilia.root_x_m", "[0.035", "give 4"),
    ({"cilia.length_m": [0.01] * 7 + [0.0]}, "cilia.length_m[7]", "0.0", "> 0 (m)"),
    ({"motor.duty": 1.5}, "motor.duty", "1.5", "[0, 1]"),
    ({"motor.duty": -0.1}, "motor.duty", "-0.1", "[0, 1]"),
    ({"motor.duty": [[0.0, 0.5], [1.0, 1.2]]}, "motor.duty[1]", "[1.0, 1.2]", "[0, 1]"),
    ({"motor.duty": [[0.0, 0.5], [0.0, 1.0]]}, "motor.duty[1]", "[0.0, 1.0]", "increase strictly"),
    ({"motor.duty": [[-1.0, 0.5]]}, "motor.duty[0]", "[-1.0, 0.5]", "≥ 0 s"),
    ({"motor.duty": [[0.0, 0.5, 1.0]]}, "motor.duty[0]", "[0.0, 0.5, 1.0]", "[t_s, duty]"),
    ({"motor.duty": []}, "motor.duty", "[]", "schedule"),
    ({"solver.rtol": -1e-8}, "solver.rtol", "-1e-08", "> 0"),
    ({"solver.atol": -1e-11}, "solver.atol", "-1e-11", "≥ 0"),
    ({"solver.event_tolerance_s": -1e-12}, "solver.event_tolerance_s", "-1e-12", "> 0 (s)"),
    ({"solver.max_step_s": 0.0}, "solver.max_step_s", "0.0", "> 0 (s)"),
    ({"solver.first_step_s": -1.0}, "solver.first_step_s", "-1.0", "≥ 0 (s)"),
    ({"solver.max_steps": 0}, "solver.max_steps", "0", "integer ≥ 1"),
    ({"solver.fixed_step_s": 0}, "solver.fixed_step_s", "0", "> 0 (s)"),
    ({"solver.method": "rk45"}, "solver.method", '"rk45"', '"dopri5", "dop853", "rk4"'),
    (
        {"motor.reaction_torque": "on"},
        "motor.reaction_torque",
        '"on"',
        '"physical", "paper", "off"',
    ),
    (
        {"contact.friction_law": "viscous"},
        "contact.friction_law",
        '"viscous"',
        '"coulomb", "smooth"',
    ),
    ({"contact.unilateral": 1}, "contact.unilateral", "1", "true or false"),
    ({"motor.gravity_load_torque": "no"}, "motor.gravity_load_torque", '"no"', "true or false"),
    ({"body.mass_kg": "heavy"}, "body.mass_kg", '"heavy"', "finite number"),
    ({"body.mass_kg": True}, "body.mass_kg", "true", "finite number"),
    ({"body.x0_m": math.nan}, "body.x0_m", "nan", "finite"),
    ({"body.mass_kg": math.inf}, "body.mass_kg", "inf", "finite"),
    ({"motor.supply_voltage_v": -math.inf}, "motor.supply_voltage_v", "-inf", "finite"),
    ({"body.z0_m": "low"}, "body.z0_m", '"low"', '"equilibrium" or a finite number (m)'),
    ({"body.z0_m": math.nan}, "body.z0_m", "nan", '"equilibrium" or a finite number'),
    ({"environment.gravity_m_s2": -9.81}, "environment.gravity_m_s2", "-9.81", "≥ 0 (m/s²)"),
    ({"contact.smooth_velocity_m_s": 0}, "contact.smooth_velocity_m_s", "0", "> 0 (m/s)"),
    (
        {
            "motor.reaction_torque": "paper",
            "motor.shaft_offset_m": 0.0,
            "motor.eccentric": "centrifugal",
        },
        "motor.shaft_offset_m",
        "0",
        '"paper"',
    ),
]


@pytest.mark.parametrize(("overrides", "key", "shown", "valid"), BAD)
def test_bad_value_is_refused_naming_key_value_and_what_is_valid(overrides, key, shown, valid):
    err = refusal(overrides=overrides)
    message = str(err)
    assert err.key == key
    assert f"`{key}` = {shown}" in message
    assert valid in message
    assert "\n" not in message
    assert err.file is None and err.line is None


@pytest.mark.parametrize(
    ("key", "suggestion"),
    [
        ("cilia.angle", "cilia.angle_deg"),
        ("body.mass", "body.mass_kg"),
        ("motor.dutty", "motor.duty"),
        ("bodyy.mass_kg", "body.mass_kg"),
        ("angle_deg", "cilia.angle_deg"),
        ("cilia.mass_kg", "body.mass_kg"),
    ],
)
def test_unknown_key_suggests_the_closest(key, suggestion):
    err = refusal(overrides={key: 1.0})
    assert err.key == key
    assert f"unknown key `{key}`; did you mean `{suggestion}`?" in str(err)


def test_a_section_alone_is_not_a_key():
    err = refusal(overrides={"body": 3})
    assert err.key == "body" and "section" in str(err)


# --- eq. 7: μ0·|tan φ| < 1 --------------------------------------------------------------------


def test_eq7_binds_only_where_the_law_uses_it():
    # The isotropic anchored law has no eq. 7 limit; eq. 7 at the tip brings it back.
    assert load_params(overrides={"cilia.angle_deg": 85.0}).cilia.angle_deg == 85.0
    err = refusal(overrides={"cilia.angle_deg": 80.0, "contact.tip_friction": "eq7"})
    assert err.key == "cilia.angle_deg" and "eq. 7" in str(err)


@pytest.mark.parametrize(
    ("overrides", "key", "fragment"),
    [
        ({"cilia.damping_n_s_m": 0.0}, "cilia.damping_n_s_m", "axial damping > 0"),
        ({"contact.friction_law": "smooth"}, "contact.friction_law", "printed-law option"),
        ({"contact.unilateral": False}, "contact.unilateral", "printed-law option"),
        ({"body.z0_m": 0.0345}, "body.z0_m", "below the surface"),
    ],
)
def test_anchored_law_refusals_name_the_key_and_the_way_out(overrides, key, fragment):
    err = refusal(overrides=overrides)
    assert err.key == key, str(err)
    assert fragment in str(err) and 'contact.law` = "printed"' in str(err).replace(
        'contact.law = "printed"', 'contact.law` = "printed"'
    )
    # The same values are the printed law's to take.
    load_params(overrides={**overrides, "contact.law": "printed"})


def test_the_paper_example_message():
    err = refusal(preset="paper", overrides={"cilia.angle_deg": 80})
    assert str(err) == (
        "`cilia.angle_deg` = 80 makes μ0·|tanφ| = 1.30 ≥ 1 at `cilia.friction_mu0` = 0.23 (eq. 7 "
        "undefined for |φ| between 77.0° and 103.0° at μ0 = 0.23; at 80° it needs μ0 < 0.176)"
    )
    assert err.key == "cilia.angle_deg" and err.value == 80


@pytest.mark.parametrize("angle", [76.9, 103.1, -76.9, 0.0, 180.0, 256.9])
def test_angles_outside_the_undefined_band_are_accepted(angle):
    # μ0 = 0.23: the band is |φ| in (77.05°, 102.95°) modulo 180°
    assert load_params(overrides={"cilia.angle_deg": angle}).cilia.angle_deg == angle


@pytest.mark.parametrize("angle", [77.1, 90.0, 102.9, -77.1, 257.1])
def test_angles_inside_the_undefined_band_are_refused(angle):
    err = refusal(preset="paper", overrides={"cilia.angle_deg": angle})
    assert err.key == "cilia.angle_deg"
    assert f"`cilia.angle_deg` = {angle:g} makes μ0·|tanφ| = " in str(err)
    assert "≥ 1" in str(err) and "77.0°" in str(err) and "103.0°" in str(err)


def test_one_bad_cilium_is_named_by_index():
    angles = [70.0, 70.0, 70.0, 77.1, 70.0, 70.0, 70.0, 70.0]
    err = refusal(preset="paper", overrides={"cilia.angle_deg": angles})
    assert err.key == "cilia.angle_deg[3]"
    assert "`cilia.angle_deg[3]` = 77.1" in str(err)


def test_the_band_moves_with_mu0():
    # μ0 = 0.1: the band starts at atan(10) = 84.3°
    assert load_params(overrides={"cilia.friction_mu0": 0.1, "cilia.angle_deg": 84.0})
    err = refusal(preset="paper", overrides={"cilia.friction_mu0": 0.1, "cilia.angle_deg": 84.5})
    assert "between 84.3° and 95.7° at μ0 = 0.1" in str(err)


def test_the_key_set_last_is_blamed(tmp_path):
    config = write(tmp_path, "[cilia]\nangle_deg = 70\n")
    err = refusal(preset="paper", config=config, overrides={"cilia.friction_mu0": 0.5})
    # the message names both keys; the key set last (the override's μ0) is blamed
    assert err.key == "cilia.friction_mu0" and err.value == 0.5
    assert "`cilia.angle_deg` = 70 makes μ0·|tanφ| = 1.37 ≥ 1 at `cilia.friction_mu0` = 0.5" in str(
        err
    )
    assert "μ0 < 0.364" in str(err)
    # from a file: pointed at the line of the key set last
    late = write(tmp_path, "[cilia]\nangle_deg = 70\nfriction_mu0 = 0.5\n")
    err = refusal(preset="paper", config=late, overrides={"cilia.angle_deg": 70})
    assert err.key == "cilia.angle_deg" and err.line is None  # the override, not the file
    err = refusal(preset="paper", config=late)
    assert (err.key, err.line) == ("cilia.angle_deg", 2)  # one layer: the core's own key


# --- TOML files: syntax, file and line ------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "line", "key", "fragment"),
    [
        ("[body]\nmass_kg = 1.4\nmass_kg = = 2\n", 3, None, "invalid TOML"),
        (
            "[body]\nmass_kg = 1.4\n\n[cilia]\nangle = 60\n",
            5,
            "cilia.angle",
            "did you mean `cilia.angle_deg`",
        ),
        (
            "[body]\nmass_kg = 1.4\n\n[cilia]\ncount = 8\nangle_deg = 80   # steep\n",
            6,
            "cilia.angle_deg",
            "= 80 makes",
        ),
        ("# robot\ncilia.angle_deg = 80\n", 2, "cilia.angle_deg", "= 80 makes"),
        ("cilia = { angle_deg = 80 }\n", 1, "cilia.angle_deg", "= 80 makes"),
        ("[body]\nx0_m = 0.0\nmass_kg = -2.0\n", 3, "body.mass_kg", "`body.mass_kg` = -2.0"),
        (
            "[cilia]\nlength_m = [0.01, 0.01, -0.01, 0.01, 0.01, 0.01, 0.01, 0.01]\n",
            2,
            "cilia.length_m[2]",
            "= -0.01",
        ),
        (
            "[cilia]\ncount = 8\nangle_deg = [70, 70,\n  70, 70]\n",
            3,
            "cilia.angle_deg",
            "has 4 values",
        ),
        ("\n[bodyy]\nmass_kg = 2.0\n", 2, "bodyy", "did you mean `body`"),
        ("[motor]\nduty = [\n  [0.0, 0.5],\n  [1.0, 1.5],\n]\n", 2, "motor.duty[1]", "[0, 1]"),
        ('[solver]\nmethod = "rk45"\n', 2, "solver.method", '"dopri5", "dop853", "rk4"'),
        ('[body]\nz0_m = "high"\n', 2, "body.z0_m", '"equilibrium"'),
    ],
)
def test_file_errors_name_the_file_and_line(tmp_path, text, line, key, fragment):
    path = write(tmp_path, text)
    err = refusal(preset="paper", config=path)
    assert err.file == str(path)
    assert err.line == line
    assert err.key == key
    assert str(err).startswith(f"{path}:{line}: ")
    assert fragment in str(err)


def test_toml_syntax_error_gives_the_column(tmp_path):
    err = refusal(config=write(tmp_path, "[body]\nmass_kg = = 2\n"))
    assert "column 11" in str(err) and err.line == 2


def test_missing_config_file(tmp_path):
    err = refusal(config=tmp_path / "absent.toml")
    assert err.file == str(tmp_path / "absent.toml") and "no such config file" in str(err)


def test_a_key_changed_by_an_override_is_not_blamed_on_the_file(tmp_path):
    path = write(tmp_path, "[cilia]\nangle_deg = 70\n")
    err = refusal(preset="paper", config=path, overrides={"cilia.angle_deg": 80})
    assert err.file is None and err.line is None


# --- TOML round trip ------------------------------------------------------------------------

VARIANTS = [
    {},
    {"body.z0_m": 0.036, "solver.method": "rk4", "solver.max_step_s": 1e-3},
    {
        "cilia.count": 4,
        "cilia.root_x_m": [0.03, 0.01, -0.01, -0.03],
        "cilia.angle_deg": [60.0, 65.5, 70.0, 1 / 3],
        "cilia.friction_mu0": 0.1 + 0.2,  # a float that needs all 17 digits
        "motor.duty": [[0.0, 0.2], [1.5, 1.0], [4.0, 0.0]],
        "motor.supply_voltage_v": -2.7,
        "motor.reaction_torque": "paper",
        "motor.gravity_load_torque": True,
        "motor.eccentric": "centrifugal",
        "contact.law": "printed",
        "contact.friction_law": "smooth",
        "contact.unilateral": False,
        "solver.max_steps": 12345,
    },
]


@pytest.mark.parametrize("overrides", VARIANTS)
def test_toml_round_trip(tmp_path, overrides):
    params = load_params(overrides=overrides)
    text = params.to_toml()
    path = write(tmp_path, text)
    assert load_params(config=path) == params
    assert load_params(config=path).to_core_dict() == params.to_core_dict()
    # the file is complete: no preset under it changes the result
    assert load_params(preset="paper-literal", config=path) == params
    tomllib.loads(text)


def test_toml_has_every_key_with_its_unit():
    text = load_params().to_toml()
    sections = tomllib.loads(text)
    assert set(sections) == {
        "body",
        "environment",
        "cilia",
        "motor",
        "contact",
        "terrain",
        "run",
        "control",
        "solver",
        "sensors",
    }
    assert set(sections["terrain"]) >= {"rock_field", "roughness"}  # [terrain.rock_field], ...
    for key in KEYS:
        name = key.rsplit(".", 1)[1]
        assert f"{name} = " in text, key
    assert "# site = (unset)" in text
    assert "(kg)" in text and "(N/m)" in text and "(m/s²)" in text and "(V)" in text


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_are_valid_toml_with_every_key(preset):
    from ciliahop.config import preset_path

    data = tomllib.loads(preset_path(preset).read_text(encoding="utf-8"))
    given = {f"{s}.{k}" for s, values in data.items() for k in values}
    # every key of the paper's robot; root_x is left to its count-aware default, and the keys
    # beyond the paper (terrain, site, stops) to theirs: flat ground, the test bed
    assert given == set(TABLE_1) - {"cilia.root_x_m"}


# --- errors and run arguments ---------------------------------------------------------------


def test_error_hierarchy():
    assert issubclass(ConfigError, CiliahopError) and issubclass(SimulationError, CiliahopError)
    assert issubclass(ConfigError, ValueError)
    err = ConfigError("bad", key="body.mass_kg", value=-1, file="robot.toml", line=3)
    assert str(err) == "robot.toml:3: bad"
    assert (err.key, err.value, err.file, err.line) == ("body.mass_kg", -1, "robot.toml", 3)


def test_config_error_survives_pickling():
    import pickle

    err = ConfigError("bad", key="body.mass_kg", value=-1, file="robot.toml", line=3)
    copy = pickle.loads(pickle.dumps(err))
    assert (str(copy), copy.key, copy.value, copy.file, copy.line) == (
        str(err),
        "body.mass_kg",
        -1,
        "robot.toml",
        3,
    )


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"duration_s": 0.0}, "duration_s"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": math.inf}, "duration_s"),
        ({"duration_s": math.nan}, "duration_s"),
        ({"duration_s": "10"}, "duration_s"),
        ({"duration_s": 1.0, "rate_hz": 0.0}, "rate_hz"),
        ({"duration_s": 1.0, "rate_hz": math.nan}, "rate_hz"),
        ({"duration_s": 1e9, "rate_hz": 1e3}, "rate_hz"),
    ],
)
def test_run_arguments_are_checked_before_any_work(kwargs, name):
    import ciliahop

    with pytest.raises(ConfigError) as info:
        ciliahop.simulate(**kwargs)
    assert info.value.key == name
    assert f"`{name}`" in str(info.value)
    with pytest.raises(ConfigError):
        ciliahop.simulate_batch([{}], **kwargs)


def test_the_core_reads_exactly_the_config_keys():
    # The binding's conversion is checked against the config's keys, so that the two cannot
    # drift apart (a key added to one and not the other fails here).
    from ciliahop import _core

    # (the smooth law's velocity is read only with that law; the site and the terrain's parts
    # are resolved before the core, which reads the composed terrain)
    core_keys = set(KEYS) - RESOLVED_KEYS
    coulomb = core_keys - {"contact.smooth_velocity_m_s"}
    for preset in ("table1", "paper"):
        read = _core.config_keys(load_params(preset).to_core_dict())
        assert set(read) == coulomb, set(read) ^ coulomb
        assert len(read) == len(set(read))
    smooth = load_params("paper", overrides={"contact.friction_law": "smooth"})
    assert set(_core.config_keys(smooth.to_core_dict())) == core_keys
    assert "environment.site" in RESOLVED_KEYS and "terrain.rock_field.seed" in RESOLVED_KEYS

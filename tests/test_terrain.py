"""The terrain section: its keys at three levels, the composition of the core's terrain, the
sampled rocks and rough profile against their laws, and every refusal."""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import optimize, signal, stats

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import itertools

from ciliahop import _core, load_params
from ciliahop.cli import main
from ciliahop.config import KEYS, RockFieldSection, RoughnessSection, parse_assignments
from ciliahop.design.spec import parse_spec
from ciliahop.design.sweep import flat_params, load_sweep, run_sweep
from ciliahop.terrain import compose, rock_diameter_cdf, rough_profile, sample_rocks
from helpers import refusal, write

# --- the sampled rocks ----------------------------------------------------------------------------


def test_rock_diameters_follow_the_truncated_power_law():
    field = RockFieldSection(per_metre=500.0, alpha=2.65, d_min_m=0.005, d_max_m=0.05, seed=11)
    rocks = sample_rocks(field, 0.0, 10.0)
    n = len(rocks)
    assert abs(n - 5000) < 4 * math.sqrt(5000)  # Poisson with mean 5000
    d = 2.0 * rocks[:, 1]
    assert d.min() >= 0.005 and d.max() <= 0.05
    np.testing.assert_allclose(rocks[:, 2], 0.25 * d, rtol=1e-15)  # height_ratio · D
    assert np.all(np.diff(rocks[:, 0]) >= 0) and rocks[0, 0] >= 0 and rocks[-1, 0] <= 10.0
    ks = stats.kstest(d, lambda x: rock_diameter_cdf(x, 2.65, 0.005, 0.05))
    assert ks.pvalue > 0.01, ks

    # the exponent by maximum likelihood of the truncated law's density α D^−α−1 / (norm)
    def negative_log_likelihood(alpha: float) -> float:
        norm = 0.005**-alpha - 0.05**-alpha
        return -float(np.sum(np.log(alpha) - (alpha + 1) * np.log(d) - np.log(norm)))

    fit = optimize.minimize_scalar(negative_log_likelihood, bounds=(1.01, 6.0), method="bounded")
    assert abs(fit.x - 2.65) < 0.08, fit.x
    # and a different law is told apart at this size
    assert stats.kstest(d, lambda x: rock_diameter_cdf(x, 3.25, 0.005, 0.05)).pvalue < 1e-6


def test_rock_field_seed_from_the_command_line_changes_the_rocks_deterministically():
    base = {"terrain.rock_field.per_metre": 20}
    first = compose(
        load_params(overrides={**base, **parse_assignments(["terrain.rock_field.seed=3"])})
    )
    again = compose(load_params(overrides={**base, "terrain.rock_field.seed": 3}))
    other = compose(load_params(overrides={**base, "terrain.rock_field.seed": 4}))
    assert first["rocks"] == again["rocks"] and len(first["rocks"]) > 5
    assert first["rocks"] != other["rocks"]
    xs = [r[0] for r in first["rocks"]]
    assert min(xs) >= 0.15 and max(xs) <= 1.15  # terrain.x_min_m, x_max_m
    # with_overrides, from a params that has a rock field already
    params = load_params(overrides=base)
    assert compose(params.with_overrides({"terrain.rock_field.seed": 3}))["rocks"] == first["rocks"]
    assert params.with_overrides({"terrain.rock_field.seed": 3}).terrain.rock_field.per_metre == 20


# --- the rough profile ----------------------------------------------------------------------------


def test_rough_profile_has_the_requested_hurst_exponent_and_rms():
    rough = RoughnessSection(
        rms_m=1e-3, hurst=0.7, wavelength_min_m=0.002, wavelength_max_m=0.5, seed=5
    )
    x, z = rough_profile(rough, 0.0, 10.0)
    dx = x[1] - x[0]
    assert dx == pytest.approx(0.002 / 8, rel=1e-3)  # sampled every wavelength_min / 8
    assert z[0] == 0.0 and z[-1] == 0.0  # tapered to the level ground
    interior = (x > 0.1) & (x < 9.9)
    rms = float(np.sqrt(np.mean(z[interior] ** 2)))
    assert rms == pytest.approx(1e-3, rel=0.02), rms
    # no window: the profile meets the level ground at both ends, so it is periodic on the track
    k, power = signal.periodogram(z, fs=1.0 / dx)
    band = (k > 1.0 / 0.5 * 1.5) & (k < 1.0 / 0.002 / 1.5)  # inside the band, clear of its edges
    # mean power in log-spaced bins, then the log-log slope: −(1 + 2H)
    edges = np.geomspace(k[band][0], k[band][-1], 30)
    centre, mean_power = [], []
    for lo, hi in itertools.pairwise(edges):
        inside = band & (k >= lo) & (k < hi)
        if inside.sum() >= 3:
            centre.append(np.sqrt(lo * hi))
            mean_power.append(power[inside].mean())
    slope = np.polyfit(np.log(centre), np.log(mean_power), 1)[0]
    hurst = (-slope - 1.0) / 2.0
    assert abs(hurst - 0.7) < 0.05, hurst  # 0.7007 at this seed
    # no power outside the band (beyond the taper's leakage)
    assert power[k > 1.0 / 0.002 * 1.2].max() < 1e-6 * power[band].max()


def test_rough_terrain_composes_into_one_polyline():
    params = load_params(overrides={"terrain.roughness.rms_m": 5e-4, "terrain.roughness.seed": 2})
    points = np.asarray(compose(params)["points_m"])
    assert points[0, 0] == 0.15 and points[-1, 0] == 1.15
    assert np.all(np.diff(points[:, 0]) > 0)
    assert points[0, 1] == 0.0 and points[-1, 1] == 0.0
    assert float(np.sqrt(np.mean(points[:, 1] ** 2))) == pytest.approx(5e-4, rel=0.05)
    # the core's envelope is the polyline where there are no rocks
    xs = np.linspace(0.2, 1.1, 777)
    profile = _core.terrain_profile(params.to_core_dict(), xs.tolist())
    np.testing.assert_allclose(
        profile["z_m"], np.interp(xs, points[:, 0], points[:, 1]), atol=1e-15
    )


# --- composition ----------------------------------------------------------------------------------


def test_a_step_of_two_millimetres():
    params = load_params(overrides={"terrain.steps": [{"x_m": 0.3, "height_m": 0.002}]})
    assert compose(params) == {
        "points_m": [[0.3, 0.0], [0.3001, 0.002]],
        "rocks": [],
        "friction_patches": [],
    }
    xs = [0.0, 0.1, 0.3, 0.30005, 0.3001, 0.5, 10.0]
    z = _core.terrain_profile(params.to_core_dict(), xs)["z_m"]
    np.testing.assert_allclose(z, [0.0, 0.0, 0.0, 0.001, 0.002, 0.002, 0.002], atol=1e-15)


def test_base_profile_steps_rocks_and_patches_compose():
    params = load_params(
        overrides={
            "terrain.points_m": [[0.2, 0.0], [0.4, 0.004]],
            "terrain.steps": [{"x_m": 0.3, "height_m": -0.001, "width_m": 0.01}],
            "terrain.rocks": [{"x_m": 0.5, "radius_m": 0.01, "height_m": 0.004}],
            "terrain.friction_patches": [{"x_from_m": 0.6, "x_to_m": 0.7, "mu0": 0.1}],
        }
    )
    core = compose(params)
    np.testing.assert_allclose(
        core["points_m"], [[0.2, 0.0], [0.3, 0.002], [0.31, 0.0012], [0.4, 0.003]], atol=1e-15
    )
    assert core["rocks"] == [[0.5, 0.01, 0.004]]
    assert core["friction_patches"] == [[0.6, 0.7, 0.1]]
    profile = _core.terrain_profile(params.to_core_dict(), [0.0, 0.5, 1.0])
    # level before the profile, the rock's top 4 mm above the ground at 0.5, level after
    np.testing.assert_allclose(profile["z_m"], [0.0, 0.007, 0.003], atol=1e-15)
    assert any(p[0] == 0.5 and abs(p[1] - 0.007) < 1e-15 for p in profile["peaks_m"])


def test_flat_terrain_is_the_flat_model():
    flat = load_params().to_core_dict()
    assert {k: np.size(v) for k, v in flat["terrain"].items()} == dict.fromkeys(
        ("points_m", "rocks", "friction_patches"), 0
    )
    assert _core.terrain_profile(flat, [0.0, 1.0])["z_m"].tolist() == [0.0, 0.0]


def test_a_core_dict_reads_back_as_a_config():
    # rows [x_m, radius_m, height_m] as the core takes them, an empty outline for its default
    params = load_params(overrides={"terrain.rocks": [[0.3, 0.01, 0.002]], "body.outline_m": []})
    assert params.terrain.rocks[0].radius_m == 0.01 and params.body.outline_m is None
    core = load_params(overrides={"terrain.roughness.rms_m": 1e-4}).to_core_dict()
    again = load_params(preset=None, config=core).to_core_dict()
    # the composition is idempotent
    assert {k: v for k, v in again.items() if k != "terrain"} == {
        k: v for k, v in core.items() if k != "terrain"
    }
    for key, rows in core["terrain"].items():
        np.testing.assert_array_equal(again["terrain"][key], rows, err_msg=key)
    assert len(core["terrain"]["points_m"]) > 100


def test_csv_profile_relative_to_its_config_with_header_and_comments(tmp_path):
    (tmp_path / "ground").mkdir()
    write(
        tmp_path / "ground", "profile.csv", "x_m, z_m\n# a ramp\n0.2, 0\n\n0.3, 0.001\n0.5,0.001\n"
    )
    config = write(tmp_path, "robot.toml", '[terrain]\npoints_file = "ground/profile.csv"\n')
    params = load_params(config=config)
    assert compose(params)["points_m"] == [[0.2, 0.0], [0.3, 0.001], [0.5, 0.001]]
    # without a header
    write(tmp_path / "ground", "profile.csv", "0.2,0\n0.3,0.002\n")
    assert compose(load_params(config=config))["points_m"] == [[0.2, 0.0], [0.3, 0.002]]


@pytest.mark.parametrize(
    ("text", "line", "fragments"),
    [
        ("x,z\n0.2,0\n0.3,abc\n", 3, ["column 2 (z) = 'abc'", "not a finite number"]),
        ("0.2,0\nzero,0.1\n", 2, ["column 1 (x) = 'zero'"]),
        ("0.2,0\n0.3,nan\n", 2, ["column 2 (z) = 'nan'"]),
        ("0.2,0\n0.3,0.1,7\n", 2, ["has 3 cells"]),
        ("0.2,0\n0.3,0\n0.25,0\n", 3, ["column 1 (x) = 0.25", "overhang"]),
        ("0.2,0\n0.2,0.01\n", 2, ["duplicate x"]),
    ],
)
def test_csv_bad_cells_name_file_line_and_column(tmp_path, text, line, fragments):
    csv = write(tmp_path, "bad.csv", text)
    config = write(tmp_path, "robot.toml", '[terrain]\npoints_file = "bad.csv"\n')
    err = refusal(config=config)
    assert err.file == str(csv) and err.line == line
    assert str(err).startswith(f"{csv}:{line}: `terrain.points_file` ")
    assert "\n" not in str(err)
    for fragment in fragments:
        assert fragment in str(err), str(err)


def test_csv_missing_names_the_config_line(tmp_path):
    config = write(
        tmp_path, "robot.toml", '[body]\nmass_kg = 1.4\n[terrain]\npoints_file = "no.csv"\n'
    )
    err = refusal(config=config)
    assert (err.file, err.line, err.key) == (str(config), 4, "terrain.points_file")
    assert "no such file" in str(err) and "no.csv" in str(err)


# --- keys at three levels -------------------------------------------------------------------------


def test_sub_table_keys_in_config_files(tmp_path):
    header = write(
        tmp_path,
        "a.toml",
        "[terrain.rock_field]\nper_metre = 10\nseed = 3\n[terrain.roughness]\nhurst = 0.6\n",
    )
    dotted = write(
        tmp_path, "b.toml", "[terrain]\nrock_field.per_metre = 10\nrock_field.seed = 3\n"
    )
    inline = write(tmp_path, "c.toml", "[terrain]\nrock_field = { per_metre = 10, seed = 3 }\n")
    rocks = [compose(load_params(config=path))["rocks"] for path in (header, dotted, inline)]
    assert rocks[0] == rocks[1] == rocks[2] and rocks[0]
    assert load_params(config=header).get("terrain.roughness.hurst") == 0.6
    # a layer sets one key of the sub-table, the others stay from the layer below
    params = load_params(config=header, overrides={"terrain.rock_field.alpha": 3.05})
    assert params.terrain.rock_field.per_metre == 10 and params.terrain.rock_field.seed == 3
    assert "terrain.rock_field.seed" in KEYS and "terrain.rock_field" not in KEYS


def test_tables_of_terrain_in_toml_and_round_trip(tmp_path):
    config = write(
        tmp_path,
        "t.toml",
        "[[terrain.rocks]]\nx_m = 0.3\nradius_m = 0.01\nheight_m = 0.002\n"
        "[[terrain.rocks]]\nx_m = 0.6\nradius_m = 0.02\nheight_m = 0.005\n"
        "[[terrain.steps]]\nx_m = 0.8\nheight_m = 0.003\n"
        "[terrain.roughness]\nrms_m = 2e-4\n",
    )
    params = load_params(config=config)
    assert [r.radius_m for r in params.terrain.rocks] == [0.01, 0.02]
    assert params.terrain.steps[0].width_m == 1e-4  # the default ramp
    again = write(tmp_path, "again.toml", params.to_toml())
    text = again.read_text()
    assert "[terrain.rock_field]" in text and "[terrain.roughness]" in text
    tomllib.loads(text)
    assert load_params(preset=None, config=again) == params
    assert compose(load_params(preset=None, config=again)) == compose(params)
    assert flat_params(params)["terrain.roughness.rms_m"] == 2e-4
    assert flat_params(params)["terrain.rocks"][1] == {
        "x_m": 0.6,
        "radius_m": 0.02,
        "height_m": 0.005,
    }


def test_errors_in_tables_name_the_entry_key_and_line(tmp_path):
    config = write(
        tmp_path,
        "t.toml",
        "[[terrain.rocks]]\nx_m = 0.3\nradius_m = 0.01\nheight_m = 0.002\n"
        "[[terrain.rocks]]\nx_m = 0.6\nradius_m = -0.02\nheight_m = 0.005\n",
    )
    err = refusal(config=config)
    assert err.key == "terrain.rocks[1].radius_m" and err.line == 7 and err.value == -0.02
    assert "`terrain.rocks[1].radius_m` = -0.02: must be a finite number > 0 (m)" in str(err)
    sub = write(
        tmp_path,
        "s.toml",
        "[terrain]\nx_min_m = 0.2\n[terrain.roughness]\nrms_m = 1e-4\nhurst = 1.2\n",
    )
    err = refusal(config=sub)
    assert (err.key, err.line) == ("terrain.roughness.hurst", 5)
    assert "strictly between 0 and 1" in str(err)


def test_terrain_keys_sweep(tmp_path):
    spec = parse_spec(
        'duration_s = 0.05\nmetrics = ["mean_velocity_m_s"]\n'
        '[fixed]\n"terrain.rock_field.per_metre" = 5.0\n'
        '[parameters]\n"terrain.rock_field.seed" = { values = [1, 2] }\n'
    )
    report = run_sweep(spec, load_params(), tmp_path / "out")
    assert (report.points, report.ok) == (2, 2)
    frame = load_sweep(tmp_path / "out")
    assert sorted(frame["terrain.rock_field.seed"]) == [1, 2]
    assert frame["run_id"].is_unique


# --- refusals -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "key", "fragments"),
    [
        (
            {"terrain.points_m": [[0.2, 0.0], [0.1, 0.001]]},
            "terrain.points_m[1]",
            ["overhang", "[0.1, 0.001]"],
        ),
        ({"terrain.points_m": [[0.2, 0.0], [0.2, 0.001]]}, "terrain.points_m[1]", ["duplicate x"]),
        ({"terrain.points_m": [[0.2, 0.0], [0.3]]}, "terrain.points_m[1]", ["pair [x, z]"]),
        ({"terrain.points_m": [[0.2, math.nan]]}, "terrain.points_m[0]", ["finite"]),
        ({"terrain.points_m": 0.2}, "terrain.points_m", ["list of [x, z] pairs"]),
        (
            {"terrain.rocks": [{"x_m": 0.3, "radius_m": 0.01, "height_m": 0.01}]},
            "terrain.rocks[0].height_m",
            ["= 0.01", "less than its `radius_m` = 0.01 m"],
        ),
        (
            {"terrain.rocks": [{"x_m": 0.3, "radius_m": 0.01}]},
            "terrain.rocks[0]",
            ["needs `height_m`"],
        ),
        (
            {"terrain.rocks": [{"x_m": 0.3, "radius_m": 0.01, "height_m": 0.001, "mass": 1}]},
            "terrain.rocks[0]",
            ["`mass` is not a key"],
        ),
        ({"terrain.rocks": [[0.3, 0.01]]}, "terrain.rocks[0]", ["must be a table", "row of 3"]),
        (
            {"terrain.rocks": [{"x_m": 0.3, "radius_m": 0.01, "height_m": -0.001}]},
            "terrain.rocks[0].height_m",
            ["= -0.001", "> 0 (m)"],
        ),
        (
            {"terrain.steps": [{"x_m": 0.3, "height_m": 0.001, "width_m": -1e-3}]},
            "terrain.steps[0].width_m",
            ["-0.001", "> 0"],
        ),
        ({"terrain.rock_field.alpha": 1.0}, "terrain.rock_field.alpha", ["= 1.0", "> 1"]),
        ({"terrain.rock_field.alpha": 0.5}, "terrain.rock_field.alpha", ["= 0.5"]),
        ({"terrain.rock_field.per_metre": -2}, "terrain.rock_field.per_metre", ["= -2", "≥ 0"]),
        ({"terrain.rock_field.d_min_m": -0.01}, "terrain.rock_field.d_min_m", ["= -0.01"]),
        (
            {"terrain.rock_field.per_metre": 5, "terrain.rock_field.d_min_m": 0.05},
            "terrain.rock_field.d_min_m",
            ["= 0.05", "less than `terrain.rock_field.d_max_m` = 0.05 m"],
        ),
        (
            {"terrain.rock_field.height_ratio": 0.5},
            "terrain.rock_field.height_ratio",
            ["strictly between 0 and 0.5"],
        ),
        ({"terrain.rock_field.seed": -1}, "terrain.rock_field.seed", ["integer ≥ 0"]),
        (
            {"terrain.roughness.hurst": 1.0},
            "terrain.roughness.hurst",
            ["= 1.0", "strictly between 0 and 1"],
        ),
        ({"terrain.roughness.hurst": 0}, "terrain.roughness.hurst", ["= 0"]),
        ({"terrain.roughness.rms_m": -1e-4}, "terrain.roughness.rms_m", ["= -0.0001"]),
        (
            {"terrain.roughness.rms_m": 1e-4, "terrain.roughness.wavelength_max_m": 0.001},
            "terrain.roughness.wavelength_min_m",
            ["= 0.002", "less than `terrain.roughness.wavelength_max_m` = 0.001 m"],
        ),
        (
            {"terrain.roughness.rms_m": 1e-4, "terrain.roughness.wavelength_min_m": 1e-7},
            "terrain.roughness.wavelength_min_m",
            ["1e-07", "samples"],
        ),
        (
            {"terrain.roughness.rms_m": 1e-4, "terrain.x_max_m": 0.1},
            "terrain.x_max_m",
            ["= 0.1", "must exceed `terrain.x_min_m` = 0.15 m"],
        ),
        (
            {"terrain.friction_patches": [{"x_from_m": 0.5, "x_to_m": 0.4, "mu0": 0.1}]},
            "terrain.friction_patches[0].x_to_m",
            ["= 0.4", "exceed its `x_from_m` = 0.5 m"],
        ),
        (
            {
                "terrain.friction_patches": [
                    {"x_from_m": 0.3, "x_to_m": 0.5, "mu0": 0.1},
                    {"x_from_m": 0.4, "x_to_m": 0.6, "mu0": 0.2},
                ]
            },
            "terrain.friction_patches[1].x_from_m",
            ["= 0.4", "overlaps `terrain.friction_patches[0]`"],
        ),
        (
            {"terrain.friction_patches": [{"x_from_m": 0.3, "x_to_m": 0.5, "mu0": -0.1}]},
            "terrain.friction_patches[0].mu0",
            ["= -0.1", "≥ 0"],
        ),
        (
            {"terrain.points_m": [[0.0, 0.0]], "terrain.points_file": "p.csv"},
            "terrain.points_file",
            ['"p.csv"', "`terrain.points_m` is given too"],
        ),
        (
            {"terrain.rock_field.sed": 3},
            "terrain.rock_field.sed",
            ["did you mean `terrain.rock_field.seed`"],
        ),
        ({"terrain.rock_field": 3}, "terrain.rock_field", ["is a section"]),
        (
            {"terrain.steps": [{"x_m": 0.04, "height_m": 0.002}]},
            "body.x0_m",
            ["no start on this terrain", "level ground"],
        ),
        ({"body.outline_m": [[0, 0], [0, 0.01], [0.01, 0]]}, "body.outline_m", ["clockwise"]),
        ({"body.outline_m": [[0, 0], [0.01, 0]]}, "body.outline_m", ["at least 3"]),
        ({"run.stuck_window_s": -1}, "run.stuck_window_s", ["= -1", "≥ 0"]),
        ({"run.target_x_m": math.nan}, "run.target_x_m", ["nan"]),
    ],
)
def test_bad_terrain_is_one_line_naming_key_and_value(overrides, key, fragments):
    err = refusal(overrides=overrides)
    assert err.key == key, str(err)
    message = str(err)
    assert f"`{key}`" in message and "\n" not in message
    for fragment in fragments:
        assert fragment in message, message


def test_bad_terrain_on_the_command_line_exits_without_a_traceback():
    result = CliRunner().invoke(
        main, ["params", "--set", "terrain.roughness.hurst=1.5"], catch_exceptions=False
    )
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert result.stderr.startswith("error: `terrain.roughness.hurst` = 1.5: must be a finite")
    assert result.stderr.count("\n") == 1


# --- the terrain command --------------------------------------------------------------------------


def test_cli_terrain_plots_and_summarises(tmp_path):
    config = write(
        tmp_path,
        "track.toml",
        "[terrain]\nrocks = [{x_m = 0.3, radius_m = 0.02, height_m = 0.01}]\n"
        "friction_patches = [{x_from_m = 0.5, x_to_m = 0.6, mu0 = 0.1}]\n"
        "[terrain.rock_field]\nper_metre = 10\nseed = 3\n",
    )
    out = tmp_path / "plots" / "track.png"
    result = CliRunner().invoke(
        main, ["terrain", str(config), "--plot", str(out)], catch_exceptions=False
    )
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    rocks = len(compose(load_params(config=config))["rocks"])  # 1 explicit, the sampled ones
    assert rocks > 3
    assert re.search(rf"│ rocks\s+│\s+{rocks} │", result.output), result.output
    assert "length_m" in result.output and "rms_height_m" in result.output
    # a preset as SPEC, --set on top, and a view of our own
    again = CliRunner().invoke(
        main,
        [
            "terrain",
            "table1",
            "--set",
            "terrain.steps=[{x_m = 0.3, height_m = 0.002}]",
            "--to",
            "0.5",
        ],
        catch_exceptions=False,
    )
    assert again.exit_code == 0, again.output
    assert "steps" in again.output


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--set", "terrain.rock_field.alpha=0.9"], "`terrain.rock_field.alpha` = 0.9"),
        (["no-such-preset"], 'SPEC "no-such-preset" is neither a preset'),
        (["--plot", "out.jpg"], '".jpg" is not a known format'),
        (["--from", "1", "--to", "0.5"], "--to 0.5: must be beyond --from 1"),
        (["table1", "--config", "x.toml"], "give the config once"),
    ],
)
def test_cli_terrain_bad_input_exits_without_a_traceback(tmp_path, args, fragment):
    result = CliRunner().invoke(main, ["terrain", *args], catch_exceptions=False)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert fragment in result.stderr, result.stderr


# --- the terrain drawn under a run ----------------------------------------------------------------


@pytest.mark.slow
def test_animation_and_report_draw_the_terrain(tmp_path):
    import ciliahop
    from ciliahop.visual.animate import FrameRenderer
    from ciliahop.visual.report import write_report

    rock = {"terrain.rocks": [{"x_m": 0.1, "radius_m": 0.012, "height_m": 0.006}]}
    run = ciliahop.simulate(0.2, overrides=rock, record_forces=True)
    flat = ciliahop.simulate(0.2, record_forces=True)
    on_rock = FrameRenderer(run)
    assert on_rock.factor == 1.0  # a terrain is drawn at true scale
    pixels = on_rock.render(len(run) - 1)
    col, row = on_rock.to_pixels(0.1, 0.003)  # inside the rock's cap
    assert tuple(pixels[round(row), round(col)]) == (0x8C, 0x7B, 0x62)
    plain = FrameRenderer(flat)
    assert plain.factor > 1.0  # flat ground keeps its exaggerated view
    pixels = plain.render(len(flat) - 1)
    col, row = plain.to_pixels(0.1, 0.003 / plain.factor)
    assert tuple(pixels[round(row), round(col)]) != (0x8C, 0x7B, 0x62)
    page, _ = write_report(run, tmp_path / "rock.html", animation="none")
    assert 'id="figure-terrain"' in page.read_text(encoding="utf-8")
    page, _ = write_report(flat, tmp_path / "flat.html", animation="none")
    assert 'id="figure-terrain"' not in page.read_text(encoding="utf-8")


def test_the_core_takes_terrain_rows_as_arrays_or_lists_and_rebuilds_when_they_change():
    core = load_params().to_core_dict()
    ramp = np.array([[0.2, 0.0], [0.3, 0.001]])
    core["terrain"] = {"points_m": ramp, "rocks": [], "friction_patches": []}
    assert _core.terrain_profile(core, [0.25])["z_m"].tolist() == [0.0005]
    core["terrain"]["points_m"] = ramp.tolist()
    assert _core.terrain_profile(core, [0.25])["z_m"].tolist() == [0.0005]
    # the last terrain built is reused only while the rows are the same
    core["terrain"]["points_m"] = ramp * [1.0, 2.0]
    assert _core.terrain_profile(core, [0.25])["z_m"].tolist() == [0.001]
    for bad in (np.zeros((2, 3)), [[0.2, 0.0, 1.0]]):
        core["terrain"]["points_m"] = bad
        with pytest.raises(TypeError, match=r"`terrain.points_m` must be a list of rows of 2"):
            _core.terrain_profile(core, [0.25])

"""The animation and the report: frames put the cilia tips where eq. 4 and the deflections of
docs/model.md put them, animations have the frames and size asked for, a run saved as Parquet reads
back, bad input is refused in one line, and the report opens in headless Chromium with its
figures and animation showing."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("ciliahop._core", reason="the compiled core is not built")

import ciliahop
from ciliahop import _core
from ciliahop.cli import main
from ciliahop.visual import FrameRenderer, Robot, State, read_run, scene, write_animation
from ciliahop.visual.animate import (
    BODY_COLOUR,
    CONTACT_COLOUR,
    FREE_COLOUR,
    frame_times,
    sampling_rate_hz,
)
from ciliahop.visual.report import write_report

SMALL = (320, 180)


@pytest.fixture(scope="module")
def run() -> ciliahop.Result:
    # 3 s: the spin-up, the first hop and its landing on the rear cilia (t ≈ 1.43 s)
    return ciliahop.simulate(3.0, rate_hz=1000.0, record_forces=True)


@pytest.fixture(scope="module")
def robot(run) -> Robot:
    return Robot.from_params(run.params)


def eq4_tips(params, x, z, theta):
    """Eq. 4 written out per cilium, from the per-cilium parameter lists (angle in degrees)."""
    cilia = params.to_core_dict()["cilia"]
    tips = []
    for rx, rz, h, phi_deg in zip(
        cilia["root_x_m"], cilia["root_z_m"], cilia["length_m"], cilia["angle_deg"], strict=True
    ):
        phi = math.radians(phi_deg)
        a = rx * math.cos(theta) - rz * math.sin(theta) - h * math.cos(theta + phi)
        b = rx * math.sin(theta) + rz * math.cos(theta) - h * math.sin(theta + phi)
        tips.append((x + a, z + b))
    return np.array(tips)


def deflected_tips(params, x, z, theta):
    """The drawn tip of docs/model.md: in contact (p_iz ≤ 0) root − h*(cos(θ+φ*), sin(θ+φ*)) with
    h* = h + p_iz sin(θ+φ), φ* = φ + p_iz cos(θ+φ)/h; in the air eq. 4's tip."""
    cilia = params.to_core_dict()["cilia"]
    undeformed = eq4_tips(params, x, z, theta)
    tips = []
    for i, (rx, rz, h, phi_deg) in enumerate(
        zip(
            cilia["root_x_m"], cilia["root_z_m"], cilia["length_m"], cilia["angle_deg"], strict=True
        )
    ):
        phi = math.radians(phi_deg)
        p_z = undeformed[i, 1]
        if p_z > 0:
            tips.append(undeformed[i])
            continue
        h_star = h + p_z * math.sin(theta + phi)
        phi_star = phi + p_z * math.cos(theta + phi) / h
        root = (
            x + rx * math.cos(theta) - rz * math.sin(theta),
            z + rx * math.sin(theta) + rz * math.cos(theta),
        )
        tips.append(
            (
                root[0] - h_star * math.cos(theta + phi_star),
                root[1] - h_star * math.sin(theta + phi_star),
            )
        )
    return np.array(tips), undeformed[:, 1]


def test_the_cores_cilia_geometry_is_eq4_and_the_deflection(robot, run):
    """`_core.cilia_geometry` against eq. 4 and docs/model.md's deflection written out, over
    states in the air, pressed in and pitched both ways; and against the printed law's static
    tip offsets a_i, b_i (`printed_static_forces`), another caller of the same equations."""
    core = run.params.to_core_dict()
    rest = robot.rest_height_m
    states = [(0.05, rest + 1e-4, 0.0), (0.05, rest - 2e-5, 3e-3), (-0.01, rest + 2e-5, -4e-3)]
    x, z, theta = (np.array(column) for column in zip(*states, strict=True))
    cilia = _core.cilia_geometry(core, x, z, theta)
    assert cilia["tip_z_m"].shape == (3, 8)
    for k, (xk, zk, thk) in enumerate(states):
        tips, p_z = deflected_tips(run.params, xk, zk, thk)
        undeformed = eq4_tips(run.params, xk, zk, thk)
        np.testing.assert_allclose(cilia["tip_x_m"][k], undeformed[:, 0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(cilia["tip_z_m"][k], p_z, rtol=0, atol=1e-15)
        drawn = np.column_stack([cilia["deflected_tip_x_m"][k], cilia["deflected_tip_z_m"][k]])
        np.testing.assert_allclose(drawn, tips, rtol=0, atol=1e-15)
        air = p_z > 0
        assert np.array_equal(cilia["h_star_m"][k][air], robot.length_m[air])
        assert np.array_equal(cilia["phi_star_rad"][k][air], robot.angle_rad[air])
        a, b, _, _ = _core.printed_static_forces(core, zk, thk)
        np.testing.assert_allclose(cilia["tip_z_m"][k], zk + np.asarray(b), rtol=0, atol=1e-15)
        np.testing.assert_allclose(cilia["tip_x_m"][k], xk + np.asarray(a), rtol=0, atol=1e-15)
    # the first state is in the air, the second presses the rear cilia in by up to 22 µm
    assert np.all(cilia["tip_z_m"][0] > 0) and cilia["tip_z_m"][1].min() < -2e-5
    assert np.count_nonzero(cilia["tip_z_m"][1] <= 0) == 5
    with pytest.raises(ValueError, match="one length"):
        _core.cilia_geometry(core, x, z[:2], theta)


def touching_state(robot: Robot) -> State:
    """Pitched nose-up so that the three rear cilia press 11, 31 and 51 µm into the surface
    and the five front ones are in the air."""
    return State(
        t_s=0.5, x_m=0.05, z_m=robot.rest_height_m + 3e-5, theta_rad=2e-3, motor_angle_rad=1.0
    )


# --- the geometry of a frame --------------------------------------------------------------------


def test_tips_in_the_air_are_where_eq4_puts_them(run, robot):
    state = State(t_s=0.0, x_m=0.0512, z_m=robot.rest_height_m + 5e-5, theta_rad=1e-3)
    frame = scene(robot, state, factor=1.0)
    expected = eq4_tips(run.params, state.x_m, state.z_m, state.theta_rad)
    assert not frame.in_contact.any()
    np.testing.assert_allclose(frame.tips, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(frame.p_z_m, expected[:, 1], rtol=0, atol=1e-15)
    # the default robot at rest: every undeformed tip exactly on the surface
    rest = eq4_tips(run.params, 0.05, robot.rest_height_m, 0.0)
    np.testing.assert_allclose(rest[:, 1], 0.0, atol=1e-15)


def test_tips_in_contact_are_deflected_by_h_star_and_phi_star(run, robot):
    state = touching_state(robot)
    frame = scene(robot, state, factor=1.0)
    expected, p_z = deflected_tips(run.params, state.x_m, state.z_m, state.theta_rad)
    touching = p_z <= 0
    assert touching.sum() == 3, p_z  # both kinds in one frame
    np.testing.assert_array_equal(frame.in_contact, touching)
    np.testing.assert_allclose(frame.tips, expected, rtol=0, atol=1e-15)
    # the deflection moves a pressed tip back onto the surface, to second order in p_iz / h
    h = robot.length_m[touching]
    assert np.all(np.abs(frame.tips[touching, 1]) <= 2 * p_z[touching] ** 2 / h)
    assert np.all(p_z[touching] < -1e-5)  # so that the check above is not trivial


def test_exaggeration_scales_heights_from_rest_and_keeps_x(run, robot):
    state = touching_state(robot)
    true, scaled = scene(robot, state, 1.0), scene(robot, state, 50.0)
    tip_rest = robot.rest_height_m + robot.root_z_m - robot.length_m * np.sin(robot.angle_rad)
    np.testing.assert_allclose(scaled.tips[:, 0], true.tips[:, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        scaled.tips[:, 1], tip_rest + 50.0 * (true.tips[:, 1] - tip_rest), rtol=0, atol=1e-14
    )
    np.testing.assert_allclose(
        scaled.com[1], robot.rest_height_m + 50.0 * (state.z_m - robot.rest_height_m), atol=1e-14
    )
    # the eccentric mass turns at Ω + θ (eq. 8) a true r_e from the drawn shaft
    offset = scaled.mass - scaled.shaft
    assert math.hypot(*offset) == pytest.approx(robot.eccentric_radius_m, rel=1e-12)
    assert math.atan2(offset[1], offset[0]) == pytest.approx(1.0 + 2e-3, rel=1e-12)


def test_drawn_cilia_end_at_the_eq4_tips(run, robot):
    factor = 10.0
    renderer = FrameRenderer(run, size_px=(640, 360), factor=factor)
    state = touching_state(robot)
    renderer.draw(state)
    pixels = renderer.pixels()
    assert pixels.shape == (360, 640, 3)
    expected, p_z = deflected_tips(run.params, state.x_m, state.z_m, state.theta_rad)
    tip_rest = robot.rest_height_m + robot.root_z_m - robot.length_m * np.sin(robot.angle_rad)
    expected[:, 1] = tip_rest + factor * (expected[:, 1] - tip_rest)

    # the artists' data
    segments = np.array(renderer.cilia.get_segments())
    np.testing.assert_allclose(segments[:, 1, :], expected, rtol=0, atol=1e-12)
    colours = renderer.cilia.get_colors()
    for i, touching in enumerate(p_z <= 0):
        want = CONTACT_COLOUR if touching else FREE_COLOUR
        np.testing.assert_allclose(colours[i % len(colours)][:3], _rgb(want) / 255, atol=1e-6)

    # the pixels: the cilium's colour just inside its drawn tip, not a few pixels beyond it
    for i, touching in enumerate(p_z <= 0):
        colour = _rgb(CONTACT_COLOUR if touching else FREE_COLOUR)
        tip = np.array(renderer.to_pixels(*expected[i]))
        root = np.array(renderer.to_pixels(*segments[i, 0]))
        along = (tip - root) / np.linalg.norm(tip - root)
        inside, beyond = tip - 1.5 * along, tip + 6.0 * along
        assert _distance(pixels, inside, colour) < 60, (i, inside, _pixel(pixels, inside))
        assert _distance(pixels, beyond, colour) > 100, (i, beyond, _pixel(pixels, beyond))


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[k : k + 2], 16) for k in (1, 3, 5)], dtype=float)


def _pixel(pixels: np.ndarray, at: np.ndarray) -> np.ndarray:
    col, row = round(float(at[0])), round(float(at[1]))
    return pixels[row, col].astype(float)


def _distance(pixels: np.ndarray, at: np.ndarray, colour: np.ndarray) -> float:
    return float(np.linalg.norm(_pixel(pixels, at) - colour))


# --- animations ---------------------------------------------------------------------------------


def test_frames_fall_on_samples():
    assert sampling_rate_hz(0.01, 25.0) == pytest.approx(2500.0)
    assert sampling_rate_hz(1.0, 25.0) == pytest.approx(1000.0)
    assert sampling_rate_hz(1.0, 30.0) == pytest.approx(1020.0)  # a multiple of 30, ≥ 1000
    times = frame_times(0.0, 3.0, 1.0, 10.0)
    assert len(times) == 31 and times[-1] == pytest.approx(3.0)
    assert len(frame_times(2.9, 3.0, 0.01, 25.0)) == 251


@pytest.mark.slow
def test_gif_has_the_frames_and_size_and_is_written_as_it_renders(run, tmp_path):
    from PIL import Image, ImageSequence

    target = tmp_path / "robot.gif"
    sizes: list[int] = []

    def progress(done: int, total: int) -> None:
        # the file being written sits next to the target under a temporary name
        sizes.append(sum(p.stat().st_size for p in tmp_path.glob(".robot.gif.*.tmp")))

    info = write_animation(run, target, speed=1.0, fps=10.0, size_px=SMALL, progress=progress)
    assert info.frames == 31  # 3 s at 10 frames per simulated second, both ends included
    assert len(sizes) == 31 and sizes == sorted(sizes) and 0 < sizes[15] < target.stat().st_size
    with Image.open(target) as gif:
        assert gif.size == SMALL
        assert gif.n_frames == 31
        durations, firsts = [], []
        for frame in ImageSequence.Iterator(gif):
            durations.append(frame.info["duration"])
            firsts.append(np.asarray(frame.convert("RGB")))
        assert durations == [100] * 31
        assert not np.array_equal(firsts[0], firsts[15])  # it moves


@pytest.mark.slow
def test_mp4_has_the_frames_and_size(run, tmp_path):
    import imageio_ffmpeg

    target = tmp_path / "robot.mp4"
    info = write_animation(run, target, speed=0.5, fps=8.0, size_px=SMALL, start_s=1.0, end_s=2.0)
    assert info.frames == 17  # 1 s at 0.5×: 2 s of video at 8 frames/s, both ends included
    reader = imageio_ffmpeg.read_frames(str(target))
    meta = next(reader)
    count = sum(1 for _ in reader)
    assert meta["size"] == SMALL and meta["codec"] == "h264"
    assert count == 17


@pytest.mark.slow
def test_a_saved_run_reads_back_and_animates(tmp_path):
    runner = CliRunner()
    saved = tmp_path / "run.parquet"
    done = runner.invoke(
        main,
        ["simulate", "--duration", "2", "--forces", "--output", str(saved)],
        catch_exceptions=False,
    )
    assert done.exit_code == 0, done.output
    back = read_run(saved)
    fresh = ciliahop.simulate(2.0, record_forces=True)
    assert back.params == fresh.params
    np.testing.assert_equal(back.summary, fresh.summary)  # nan (no traverse) equals nan
    assert back.stats == fresh.stats and back.rate_hz == 1000.0 and back.duration_s == 2.0
    for name in fresh.columns:
        np.testing.assert_array_equal(back[name], fresh[name])

    movie = tmp_path / "from.gif"
    done = runner.invoke(
        main,
        ["animate", "--from", str(saved), "--fps", "5", "--size", "320x180", "-o", str(movie)],
        catch_exceptions=False,
    )
    assert done.exit_code == 0, done.output
    assert "wrote 11 frames" in done.output
    from PIL import Image

    with Image.open(movie) as gif:
        assert gif.n_frames == 11 and gif.size == SMALL


# --- bad input ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> dict[str, Path]:
    import pandas as pd

    folder = tmp_path_factory.mktemp("bad")
    text = folder / "text.parquet"
    text.write_text("t_s,x_m\n0,0\n")
    plain = folder / "plain.parquet"
    pd.DataFrame({"t_s": [0.0, 0.1], "x_m": [0.0, 0.0]}).to_parquet(plain)
    csv = folder / "run.csv"
    csv.write_text("t_s\n0\n")
    return {"TEXT": text, "PLAIN": plain, "CSV": csv, "MISSING": folder / "missing.parquet"}


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (
            ["animate", "--from", "MISSING", "-o", "OUT.gif"],
            ["--from", "missing.parquet", "no such file"],
        ),
        (
            ["animate", "--from", "TEXT", "-o", "OUT.gif"],
            ["--from", "text.parquet", "cannot read it as Parquet"],
        ),
        (
            ["animate", "--from", "PLAIN", "-o", "OUT.gif"],
            ["--from", "plain.parquet", "ciliahop.params"],
        ),
        (
            ["animate", "--from", "CSV", "-o", "OUT.gif"],
            ["--from", "run.csv", '".csv" is not a run file'],
        ),
        (
            ["animate", "--from", "PLAIN", "--set", "motor.duty=0.5", "-o", "OUT.gif"],
            ["--from", "--set"],
        ),
        (
            ["animate", "--preset", "paper", "--set", "cilia.angle_deg=80", "-o", "OUT.gif"],
            ["`cilia.angle_deg` = 80"],
        ),
        (["animate", "--duration", "0", "-o", "OUT.gif"], ["--duration 0", "> 0"]),
        (["animate", "--speed", "0", "-o", "OUT.gif"], ["--speed 0", "> 0"]),
        (["animate", "--speed", "-0.5", "-o", "OUT.gif"], ["--speed -0.5", "> 0"]),
        (["animate", "--speed", "nan", "-o", "OUT.gif"], ["--speed nan", "finite"]),
        (["animate", "--speed", "fast", "-o", "OUT.gif"], ["--speed 'fast'", "not a number"]),
        (["animate", "--fps", "0", "-o", "OUT.gif"], ["--fps 0", "> 0"]),
        (["animate", "--fps", "60", "-o", "OUT.gif"], ["--fps 60", "at most 50"]),
        (
            ["animate", "-o", "OUT.avi"],
            ["--output", "OUT.avi", '".avi" is not a known format', ".gif or .mp4"],
        ),
        (["animate"], ["--output", "required"]),
        (["animate", "--size", "321x180", "-o", "OUT.mp4"], ["--size 321x180", "even"]),
        (["animate", "--size", "big", "-o", "OUT.gif"], ["--size 'big'", "WIDTHxHEIGHT"]),
        (["animate", "--exaggerate", "0.5", "-o", "OUT.gif"], ["--exaggerate 0.5", "≥ 1"]),
        (
            ["animate", "--duration", "1", "--start", "5", "-o", "OUT.gif"],
            ["--start 5", "0 to 1 s"],
        ),
        (
            ["animate", "--duration", "10", "--speed", "0.001", "-o", "OUT.gif"],
            ["--speed 0.001", "frames"],
        ),
        (
            ["report", "-o", "OUT.pdf"],
            ["--output", "OUT.pdf", '".pdf" is not a known format', ".html"],
        ),
        (["report", "--from", "TEXT", "-o", "OUT.html"], ["--from", "text.parquet", "Parquet"]),
        (["report", "--speed", "0", "-o", "OUT.html"], ["--speed 0", "> 0"]),
    ],
)
def test_bad_input_is_refused_in_one_line(args, fragments, bad_files, tmp_path):
    out = {
        "OUT.gif": tmp_path / "a.gif",
        "OUT.mp4": tmp_path / "a.mp4",
        "OUT.avi": tmp_path / "OUT.avi",
        "OUT.pdf": tmp_path / "OUT.pdf",
        "OUT.html": tmp_path / "a.html",
    }
    argv = [str(bad_files.get(a, out.get(a, a))) for a in args]
    result = CliRunner().invoke(main, argv, catch_exceptions=False)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert not any(p.exists() for p in out.values())  # refused before writing anything


# --- the report in a browser --------------------------------------------------------------------

_PROBE = """<script>
window.addEventListener("load", () => setTimeout(() => {
  const seen = {images: [], videos: []};
  for (const im of document.images)
    seen.images.push({figure: im.closest("figure").id, w: im.naturalWidth, h: im.naturalHeight});
  for (const v of document.querySelectorAll("video"))
    seen.videos.push({w: v.videoWidth, h: v.videoHeight, ready: v.readyState, t: v.currentTime});
  const pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(seen);
  document.body.appendChild(pre);
}, 1000));
</script>"""


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    pytest.skip("Debian's chromium package is not installed (apt-get install chromium)")


def _headless(page: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        return subprocess.run(
            [
                _chromium(),
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                *extra,
                page.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )


def _probe(report: Path) -> dict:
    """What the browser decoded: every image's natural size, every video's state."""
    probed = report.with_name("probe-" + report.name)
    probed.write_text(report.read_text(encoding="utf-8").replace("</body>", _PROBE + "</body>"))
    done = _headless(probed, "--virtual-time-budget=5000", "--dump-dom")
    found = re.search(r'<pre id="probe">(.*?)</pre>', done.stdout, re.DOTALL)
    assert found, done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(found.group(1))


@pytest.fixture(scope="module")
def short_run() -> ciliahop.Result:
    return ciliahop.simulate(2.0, rate_hz=1000.0, record_forces=True)


@pytest.mark.slow
def test_gif_report_shows_its_figures_and_animation_in_chromium(short_run, tmp_path):
    report, info = write_report(short_run, tmp_path / "run.html", fps=10.0, size_px=(480, 270))
    assert info.frames == 21 and info.path == report  # 2 s at 10 frames/s, embedded
    page = report.read_text(encoding="utf-8")
    assert "http://" not in page and "https://" not in page  # nothing to fetch
    for quantity in ("mean_velocity_m_s", "rhs_evaluations", "cilia.angle_deg", "kg·m²"):
        assert quantity in page

    seen = _probe(report)
    by_figure = {image["figure"]: image for image in seen["images"]}
    assert set(by_figure) == {"animation", "figure-motion", "figure-forces", "figure-energy"}
    assert (by_figure["animation"]["w"], by_figure["animation"]["h"]) == (480, 270)
    for name in ("figure-motion", "figure-forces", "figure-energy"):
        assert by_figure[name]["w"] > 500 and by_figure[name]["h"] > 500, by_figure[name]

    # and on screen: the animation's body and the figures' ink in a screenshot of the page
    shot = tmp_path / "shot.png"
    done = _headless(report, f"--screenshot={shot}", "--window-size=1000,2400")
    assert shot.exists(), done.stderr[-2000:]
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    body = np.all(np.abs(pixels - _rgb(BODY_COLOUR)) < 8, axis=-1)
    assert body.sum() > 5000  # the robot's body, drawn only in the animation
    ink = np.any(pixels < 200, axis=-1)
    assert ink[1300:2400].mean() > 0.02  # the figures further down the page


@pytest.mark.slow
def test_mp4_report_plays_in_chromium(short_run, tmp_path):
    report, info = write_report(
        short_run, tmp_path / "run.html", animation="mp4", fps=10.0, size_px=(480, 270)
    )
    assert info.frames == 21
    seen = _probe(report)
    assert len(seen["images"]) == 3  # the figures; the animation is the video
    (video,) = seen["videos"]
    assert (video["w"], video["h"]) == (480, 270)
    assert video["ready"] >= 2  # decoded a frame at least


@pytest.mark.slow
def test_report_of_a_file_without_forces_says_so(tmp_path):
    saved = tmp_path / "run.parquet"
    ciliahop.simulate(1.0).to_parquet(saved)
    target = tmp_path / "run.html"
    done = CliRunner().invoke(
        main,
        ["report", "--from", str(saved), "--animation", "none", "-o", str(target)],
        catch_exceptions=False,
    )
    assert done.exit_code == 0, done.output
    page = target.read_text(encoding="utf-8")
    assert "did not record the contact forces" in page
    assert page.count('<img alt="') == 2  # motion and energy
    assert "run.parquet" in page  # the source named

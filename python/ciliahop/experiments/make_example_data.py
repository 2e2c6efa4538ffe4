"""Regenerate the synthetic example measurements in `ciliahop.experiments.EXAMPLE_DATA`.

    python -m ciliahop.experiments.make_example_data [OUT_DIR]

The paper publishes no measurements, so the examples are made from stated parameters plus
noise of a plausible size, with a fixed seed: the same files come out every time (on the same
NumPy). They are synthetic, not test-bed data; every file says so in its header, and the
README.md written beside them lists the parameters and the noise.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import simulate
from ..config import load_params
from .frequency import frequency_sweep
from .friction import angle_from_mu0

SEED = 20130503
"""The seed of every noise draw."""

TRUTH: dict[str, float] = {
    "motor.supply_voltage_v": 3.3,
    "cilia.friction_mu0": 0.26,
    "motor.eccentric_radius_m": 0.0032,
}
"""The synthetic test bed: Table I with these keys changed."""

FREQUENCY_DUTIES = tuple(round(0.1 * k, 1) for k in range(1, 11))
FREQUENCY_NOISE_HZ = 1.5
"""Standard deviation of the Gaussian noise added to each simulated sensor frequency (Hz)."""

SLOPE_TRIALS_PER_DIRECTION = 8
SLOPE_NOISE_DEG = 0.8
"""Standard deviation of the Gaussian noise added to each slope angle (deg)."""

TRAJECTORY_DURATION_S = 10.0
TRAJECTORY_RATE_HZ = 100.0
TRAJECTORY_NOISE = {"x_m": 1.0e-4, "z_m": 5.0e-5, "theta_rad": 5.0e-4}
"""Standard deviation of the Gaussian noise on each motion-capture column (m, m, rad)."""

REGENERATE = "python -m ciliahop.experiments.make_example_data"


def _truth_text() -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in TRUTH.items())


def _noise_text() -> str:
    x, z, theta = (TRAJECTORY_NOISE[k] for k in ("x_m", "z_m", "theta_rad"))
    return f"{x * 1e3:g} mm on x_m, {z * 1e3:g} mm on z_m, {theta * 1e3:g} mrad on theta_rad"


def _header(lines: Sequence[str]) -> str:
    return "".join(f"# {line}\n" for line in lines)


def write_frequency(directory: Path, rng: np.random.Generator) -> Path:
    sweep = frequency_sweep(FREQUENCY_DUTIES, preset=PRESET, overrides=TRUTH)
    measured = sweep.frequency_hz + rng.normal(0.0, FREQUENCY_NOISE_HZ, sweep.duty.shape)
    path = directory / "frequency.csv"
    header = _header(
        [
            "SYNTHETIC vibration-sensor frequencies, not test-bed data.",
            "Made by ciliahop's simulated sensor and FFT (ciliahop frequency) on Table I with",
            f"{_truth_text()}, plus Gaussian noise of {FREQUENCY_NOISE_HZ:g} Hz (seed {SEED}).",
            f"Regenerate: {REGENERATE}",
        ]
    )
    rows = "".join(f"{d:.1f},{f:.2f}\n" for d, f in zip(sweep.duty, measured, strict=True))
    path.write_text(header + "duty,frequency_hz\n" + rows, encoding="utf-8")
    return path


def write_slope_angles(directory: Path, rng: np.random.Generator) -> Path:
    mu0 = TRUTH["cilia.friction_mu0"]
    phi = float(load_params(PRESET, overrides=TRUTH).cilia.angle_deg)  # type: ignore[arg-type]
    rows = []
    trial = 1
    for direction in ("forward", "backward"):
        exact = float(angle_from_mu0(mu0, direction, phi))
        for _ in range(SLOPE_TRIALS_PER_DIRECTION):
            rows.append(f"{trial},{direction},{exact + rng.normal(0.0, SLOPE_NOISE_DEG):.2f}\n")
            trial += 1
    path = directory / "slope_angles.csv"
    header = _header(
        [
            "SYNTHETIC slope-test angles, not test-bed data.",
            "Made by eq. 7 read as the paper reads it, tan(angle) = mu+ (forward) or mu-",
            f"(backward), at mu0 = {mu0:g} and phi = {phi:g} deg, plus Gaussian noise of",
            f"{SLOPE_NOISE_DEG:g} deg (seed {SEED}). Regenerate: {REGENERATE}",
        ]
    )
    path.write_text(header + "trial,direction,angle_deg\n" + "".join(rows), encoding="utf-8")
    return path


# The law the shipped files were made with (fitting them under both laws is the tutorial's point).
PRESET = "paper"


def write_trajectory(directory: Path, rng: np.random.Generator) -> Path:
    result = simulate(
        TRAJECTORY_DURATION_S, preset=PRESET, overrides=TRUTH, rate_hz=TRAJECTORY_RATE_HZ
    )
    t = np.asarray(result["t_s"])
    noisy = {
        name: np.asarray(result[name]) + rng.normal(0.0, sigma, t.shape)
        for name, sigma in TRAJECTORY_NOISE.items()
    }
    noise_text = _noise_text()
    header = _header(
        [
            "SYNTHETIC motion-capture trajectory, not test-bed data.",
            f"Made by ciliahop simulate on Table I with {_truth_text()},",
            f"{TRAJECTORY_DURATION_S:g} s at {TRAJECTORY_RATE_HZ:g} Hz,",
            f"plus Gaussian noise of {noise_text} (seed {SEED}).",
            f"Regenerate: {REGENERATE}",
        ]
    )
    rows = "".join(
        f"{ti:.2f},{x:.7f},{z:.7f},{th:.6f}\n"
        for ti, x, z, th in zip(t, noisy["x_m"], noisy["z_m"], noisy["theta_rad"], strict=True)
    )
    path = directory / "trajectory.csv"
    path.write_text(header + "t_s,x_m,z_m,theta_rad\n" + rows, encoding="utf-8")
    return path


def write_readme(directory: Path) -> Path:
    truth = "\n".join(f"| `{k}` | {v:g} |" for k, v in TRUTH.items())
    noise = _noise_text()
    files = "\n".join(
        "| " + " | ".join(cells) + " |"
        for cells in (
            (
                "`frequency.csv`",
                "`duty`, `frequency_hz`",
                "the simulated vibration sensor and FFT of `ciliahop frequency`, duties "
                f"{FREQUENCY_DUTIES[0]:g} to {FREQUENCY_DUTIES[-1]:g}",
                f"{FREQUENCY_NOISE_HZ:g} Hz",
            ),
            (
                "`slope_angles.csv`",
                "`trial`, `direction`, `angle_deg`",
                "eq. 7 read as the paper reads it, tan α = μ+ (forward) or μ− (backward), "
                f"at μ0 = {TRUTH['cilia.friction_mu0']:g}, φ = 70°; "
                f"{SLOPE_TRIALS_PER_DIRECTION} trials each way",
                f"{SLOPE_NOISE_DEG:g}°",
            ),
            (
                "`trajectory.csv`",
                "`t_s`, `x_m`, `z_m`, `theta_rad`",
                f"`ciliahop simulate`, {TRAJECTORY_DURATION_S:g} s at {TRAJECTORY_RATE_HZ:g} Hz",
                noise,
            ),
        )
    )
    text = f"""# Example measurements (synthetic)

These files are **synthetic**: the paper publishes no measurements, so they were made by
ciliahop itself from the parameters below plus Gaussian noise, with the seed {SEED}. They
serve the tutorial in `docs/experiments.md` and the tests; they are not test-bed data.

The synthetic test bed is Table I with the printed contact law (preset `{PRESET}`, the law of
the earlier default under which these files were made) and:

| key | value |
|---|---|
{truth}

| file | columns | made by | noise (standard deviation) |
|---|---|---|---|
{files}

Lines starting with `#` are comments (read `pandas.read_csv(path, comment="#")`).

Regenerate them with `{REGENERATE}` (or pass a folder to write elsewhere).
"""
    path = directory / "README.md"
    path.write_text(text, encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    directory = Path(args[0]) if args else Path(__file__).with_name("data")
    directory.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    # one generator in a fixed order, so that each file's noise is reproducible
    written = [
        write_frequency(directory, rng),
        write_slope_angles(directory, rng),
        write_trajectory(directory, rng),
        write_readme(directory),
    ]
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

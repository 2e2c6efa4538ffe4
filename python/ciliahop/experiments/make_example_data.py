"""Regenerate the synthetic example measurements in `ciliahop.experiments.EXAMPLE_DATA`.

    python -m ciliahop.experiments.make_example_data [OUT_DIR]

Two sets are written, each complete (the same three files and a README.md):

- OUT_DIR itself: made by the default model (preset `table1`: the anchored contact law and
  the coupled eccentric drive), which `ciliahop fit` under the default model recovers;
- OUT_DIR/paper: made by the paper's equations as printed (preset `paper`: the printed
  contact law and eqs. 8 and 11), for the tutorial's `--preset paper` part.

The paper publishes no measurements, so the examples are made from stated parameters plus
noise of a plausible size, with a fixed seed: the same files come out every time (on the same
NumPy). Each set draws its noise from a fresh generator with the same seed in the same order,
so the two sets carry the same noise and differ only by the model that made them. They are
synthetic, not test-bed data; every file says so in its header, and the README.md written
beside them lists the model, the parameters and the noise.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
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
"""The synthetic test bed: Table I with these keys changed (in both sets)."""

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

FILES = ("frequency.csv", "slope_angles.csv", "trajectory.csv")
"""The measurement files of each set."""


@dataclass(frozen=True)
class ExampleSet:
    """One set of example files: the preset that made it and where it goes."""

    preset: str
    subfolder: str
    """"" for the folder itself, else a subfolder of it."""
    model: str
    """The model in words, for the headers and the README."""
    purpose: str
    """What the set is for, for the README."""


DEFAULT_SET = ExampleSet(
    preset="table1",
    subfolder="",
    model="the default model (preset table1: anchored contact law, coupled eccentric drive)",
    purpose=(
        "the commands under the default model (no `--preset`): `ciliahop fit` recovers the "
        "parameters from it. The same measurements made by the paper's equations as printed "
        "are in `paper/`."
    ),
)
PRINTED_SET = ExampleSet(
    preset="paper",
    subfolder="paper",
    model="the printed equations (preset paper: printed contact law, eqs. 8 and 11)",
    purpose=(
        "the commands under `--preset paper`: `ciliahop fit --preset paper` recovers the "
        "parameters from it. The same measurements made by the default model are in the "
        "folder above."
    ),
)
SETS = (DEFAULT_SET, PRINTED_SET)
"""Every set, in the order they are written."""


def _truth_text() -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in TRUTH.items())


def _noise_text() -> str:
    x, z, theta = (TRAJECTORY_NOISE[k] for k in ("x_m", "z_m", "theta_rad"))
    return f"{x * 1e3:g} mm on x_m, {z * 1e3:g} mm on z_m, {theta * 1e3:g} mrad on theta_rad"


def _header(lines: Sequence[str]) -> str:
    return "".join(f"# {line}\n" for line in lines)


def write_frequency(directory: Path, rng: np.random.Generator, example: ExampleSet) -> Path:
    sweep = frequency_sweep(FREQUENCY_DUTIES, preset=example.preset, overrides=TRUTH)
    measured = sweep.frequency_hz + rng.normal(0.0, FREQUENCY_NOISE_HZ, sweep.duty.shape)
    path = directory / "frequency.csv"
    header = _header(
        [
            "SYNTHETIC vibration-sensor frequencies, not test-bed data.",
            "Made by ciliahop's simulated sensor and FFT (ciliahop frequency) with",
            f"{example.model},",
            f"on Table I with {_truth_text()},",
            f"plus Gaussian noise of {FREQUENCY_NOISE_HZ:g} Hz (seed {SEED}).",
            f"Regenerate: {REGENERATE}",
        ]
    )
    rows = "".join(f"{d:.1f},{f:.2f}\n" for d, f in zip(sweep.duty, measured, strict=True))
    path.write_text(header + "duty,frequency_hz\n" + rows, encoding="utf-8")
    return path


def write_slope_angles(directory: Path, rng: np.random.Generator, example: ExampleSet) -> Path:
    mu0 = TRUTH["cilia.friction_mu0"]
    params = load_params(example.preset, overrides=TRUTH)
    phi = float(params.cilia.angle_deg)  # type: ignore[arg-type]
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


def write_trajectory(directory: Path, rng: np.random.Generator, example: ExampleSet) -> Path:
    result = simulate(
        TRAJECTORY_DURATION_S, preset=example.preset, overrides=TRUTH, rate_hz=TRAJECTORY_RATE_HZ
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
            f"Made by ciliahop simulate with {example.model},",
            f"on Table I with {_truth_text()},",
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


def write_readme(directory: Path, example: ExampleSet) -> Path:
    truth = "\n".join(f"| `{k}` | {v:g} |" for k, v in TRUTH.items())
    noise = _noise_text()
    params = load_params(example.preset)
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

This set was made by {example.model}, that is
`contact.law = "{params.get("contact.law")}"` and
`motor.eccentric = "{params.get("motor.eccentric")}"`. Use it for {example.purpose} Both sets
share the parameters, the noise draws and the seed; `slope_angles.csv` (eq. 7 alone) is the
same file in both.

The synthetic test bed is Table I with:

| key | value |
|---|---|
{truth}

| file | columns | made by | noise (standard deviation) |
|---|---|---|---|
{files}

Lines starting with `#` are comments (read `pandas.read_csv(path, comment="#")`).

Regenerate both sets with `{REGENERATE}` (or pass a folder to write
elsewhere: the default model's set goes into it, the printed one into its subfolder
`{PRINTED_SET.subfolder}/`).
"""
    path = directory / "README.md"
    path.write_text(text, encoding="utf-8")
    return path


def write_set(directory: Path, example: ExampleSet) -> list[Path]:
    """Write one set's files and README into `directory` (created if needed)."""
    directory.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    # one generator in a fixed order, so that each file's noise is reproducible
    return [
        write_frequency(directory, rng, example),
        write_slope_angles(directory, rng, example),
        write_trajectory(directory, rng, example),
        write_readme(directory, example),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    directory = Path(args[0]) if args else Path(__file__).with_name("data")
    written: list[Path] = []
    for example in SETS:
        written += write_set(directory / example.subfolder, example)
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The paper's experiments on measured data (Nagaoka & Yoshida, IROS 2013, Section IV).

- `frequency`: vibration frequency against PWM duty from a simulated vibration sensor and its
  FFT, and the supply voltage that explains measured frequencies (Fig. 7).
- `friction`: μ0 from slope-test angles by eq. 7, and the slope test run in the model (Fig. 8).
- `compare`: a measured trajectory against the simulation, velocity by the Butterworth filter
  of Fig. 4b, X(t) overlay of Fig. 9.
- `fit`: config keys tuned to a measured trajectory (CMA-ES, then least squares).

Each has a command: ``ciliahop frequency``, ``friction``, ``compare``, ``fit``. `EXAMPLE_DATA`
is the folder of synthetic example measurements made by the default model, `EXAMPLE_DATA_PAPER`
the same measurements made by the paper's equations as printed (see their README.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ._io import MeasurementError
from .compare import (
    Comparison,
    Trajectory,
    butterworth_velocity,
    compare_trajectory,
    plot_comparison,
    read_trajectory,
    trajectory,
)
from .fit import FitResult, FreeParameter, fit_trajectory, parse_free, write_tuned_config
from .frequency import (
    FrequencySweep,
    dominant_frequency,
    estimate_supply_voltage,
    frequency_sweep,
    no_load_frequency_hz,
    plot_frequency,
    read_frequency_measurements,
)
from .friction import (
    FrictionIdentification,
    OnsetPrediction,
    SlopeTest,
    identify_mu0,
    mu0_from_angle,
    plot_friction,
    predicted_onset,
    read_slope_angles,
    rest_state,
    slope_test,
)

EXAMPLE_DATA: Path = Path(str(resources.files("ciliahop") / "experiments" / "data"))
"""The shipped synthetic measurements made by the default model (preset `table1`: the anchored
contact law and the coupled eccentric drive): frequency.csv, slope_angles.csv, trajectory.csv
and a README.md with the parameters, the noise and the seed."""

EXAMPLE_DATA_PAPER: Path = EXAMPLE_DATA / "paper"
"""The same measurements (same parameters, noise and seed) made by the paper's equations as
printed (preset `paper`: the printed contact law and eqs. 8 and 11), for `--preset paper`."""

__all__ = [
    "EXAMPLE_DATA",
    "EXAMPLE_DATA_PAPER",
    "Comparison",
    "FitResult",
    "FreeParameter",
    "FrequencySweep",
    "FrictionIdentification",
    "MeasurementError",
    "OnsetPrediction",
    "SlopeTest",
    "Trajectory",
    "butterworth_velocity",
    "compare_trajectory",
    "dominant_frequency",
    "estimate_supply_voltage",
    "fit_trajectory",
    "frequency_sweep",
    "identify_mu0",
    "mu0_from_angle",
    "no_load_frequency_hz",
    "parse_free",
    "plot_comparison",
    "plot_frequency",
    "plot_friction",
    "predicted_onset",
    "read_frequency_measurements",
    "read_slope_angles",
    "read_trajectory",
    "rest_state",
    "slope_test",
    "trajectory",
    "write_tuned_config",
]

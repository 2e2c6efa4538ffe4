"""ciliahop: a simulator of ciliary micro-hopping robots (Nagaoka & Yoshida, IROS 2013).

    import ciliahop
    result = ciliahop.simulate(10.0, overrides={"motor.duty": 0.5})
    result["x_m"], result.summary

`load_params` resolves and validates parameters (presets, TOML files, overrides);
`simulate` and `simulate_batch` run the compiled core, `simulate_to_parquet` streams a long
run to a file; `read_parquet` reads a saved run back; `Result.final_state` (a `HybridState`)
resumes a run bit for bit (``simulate(d, initial_state=...)``); `steady_gait` finds the
periodic gait and its speed, `continue_gait` follows it along a parameter;
`errors` holds the exceptions.
"""

from . import errors
from ._core import __version__
from .api import Result, read_parquet, simulate, simulate_batch, simulate_to_parquet
from .config import Params, load_params
from .errors import CiliahopError, ConfigError, MeasurementError, SimulationError
from .gait import Branch, Gait, continue_gait, steady_gait
from .state import HybridState, load_state

__all__ = [
    "Branch",
    "CiliahopError",
    "ConfigError",
    "Gait",
    "HybridState",
    "MeasurementError",
    "Params",
    "Result",
    "SimulationError",
    "__version__",
    "continue_gait",
    "errors",
    "load_params",
    "load_state",
    "read_parquet",
    "simulate",
    "simulate_batch",
    "simulate_to_parquet",
    "steady_gait",
]

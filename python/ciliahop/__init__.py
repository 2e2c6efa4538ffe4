"""ciliahop: a simulator of ciliary micro-hopping robots (Nagaoka & Yoshida, IROS 2013).

    import ciliahop
    result = ciliahop.simulate(10.0, overrides={"motor.duty": 0.5})
    result["x_m"], result.summary

`load_params` resolves and validates parameters (presets, TOML files, overrides);
`simulate` and `simulate_batch` run the compiled core, `simulate_to_parquet` streams a long
run to a file; `read_parquet` reads a saved run back;
`errors` holds the exceptions.
"""

from . import errors
from ._core import __version__
from .api import Result, read_parquet, simulate, simulate_batch, simulate_to_parquet
from .config import Params, load_params
from .errors import CiliahopError, ConfigError, MeasurementError, SimulationError

__all__ = [
    "CiliahopError",
    "ConfigError",
    "MeasurementError",
    "Params",
    "Result",
    "SimulationError",
    "__version__",
    "errors",
    "load_params",
    "read_parquet",
    "simulate",
    "simulate_batch",
    "simulate_to_parquet",
]

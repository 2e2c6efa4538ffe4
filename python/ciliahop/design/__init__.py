"""Design exploration over any config keys: sweeps written as Parquet datasets, optimisation
(CMA-ES, NSGA-II) and Sobol sensitivity analysis, in-process or on a Dask cluster.

    from ciliahop.design import load_spec, run_sweep, load_sweep
    spec = load_spec("spec.toml")
    run_sweep(spec, ciliahop.load_params(), "sweeps/av")
    frame = load_sweep("sweeps/av")

docs/design.md describes the spec, the outputs and the execution back ends.
"""

from .backends import BackendError, DaskBackend, InProcessBackend, make_backend
from .optimize import OptimizationResult, optimize_spec
from .outputs import write_outputs
from .sensitivity import SensitivityError, SobolResult, analyse_spec
from .spec import DesignSpec, load_spec, parse_spec
from .success import success_probability, wilson_interval
from .sweep import SweepReport, load_sweep, run_sweep

__all__ = [
    "BackendError",
    "DaskBackend",
    "DesignSpec",
    "InProcessBackend",
    "OptimizationResult",
    "SensitivityError",
    "SobolResult",
    "SweepReport",
    "analyse_spec",
    "load_spec",
    "load_sweep",
    "make_backend",
    "optimize_spec",
    "parse_spec",
    "run_sweep",
    "success_probability",
    "wilson_interval",
    "write_outputs",
]

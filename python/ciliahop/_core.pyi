"""Type stub of the compiled core (`ciliahop._core`), built from crates/ciliahop-py.

Parameters arrive as a *resolved* nested dict: every section of MODEL.md's config table, every
per-cilium field a list of length `cilia.count`, the duty a list of `[t_s, duty]` points (a
constant duty is `[[0.0, d]]`), and a `solver` section. `ciliahop.config` builds it; users call
`ciliahop.simulate`, not this module.
"""

from typing import Any, Callable, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

class RunError(TypedDict):
    kind: Literal["NonFinite", "StepSizeTooSmall", "TooManySteps", "Interrupted"]
    message: str
    time_s: float

class RawResult(TypedDict):
    columns: dict[str, npt.NDArray[np.float64] | npt.NDArray[np.int32]]
    summary: dict[str, float | int]
    stats: dict[str, int]
    status: Literal["ok", "failed"]
    error: RunError | None
    z0_m: float

def validate(params: dict[str, Any]) -> None:
    """Raise ValueError naming the first invalid field (a second line of defence)."""

def equilibrium_height(params: dict[str, Any]) -> float:
    """Z_G at which Σ F_iz = M g at θ = θ0 with all rates zero (m)."""

def simulate(
    params: dict[str, Any],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
    progress: Callable[[float], object] | None = None,
) -> RawResult:
    """One run with the GIL released. `progress(t_s)` is called about ten times a second of
    wall time; Ctrl-C stops the run with error kind "Interrupted" and keeps the samples."""

def simulate_batch(
    params_list: list[dict[str, Any]],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
) -> list[RawResult]:
    """Many runs in parallel on the rayon pool (RAYON_NUM_THREADS respected), GIL released;
    each result equals that of `simulate` with the same parameters, bit for bit."""

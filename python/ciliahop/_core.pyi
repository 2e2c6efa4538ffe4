"""Type stub of the compiled core (`ciliahop._core`), built from crates/ciliahop-py.

Parameters arrive as a *resolved* nested dict: every section of docs/model.md's config table, every
per-cilium field a list of length `cilia.count`, the duty a list of `[t_s, duty]` points (a
constant duty is `[[0.0, d]]`), and a `solver` section. `ciliahop.config` builds it; users call
`ciliahop.simulate`, not this module.
"""

from collections.abc import Callable
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

class RunError(TypedDict):
    kind: Literal[
        "InvalidParameter",
        "NonFinite",
        "StepSizeTooSmall",
        "TooManySteps",
        "Interrupted",
        "WallTimeBudget",
    ]
    message: str
    time_s: float

class EventLog(TypedDict):
    # One entry per function that crossed: time (s), cilium index (-1 for the stick group's
    # bounds) and what crossed, as a code into kind_names (printed law: "contact", "load",
    # "slip", "stick"; anchored law: "touch_down", "lift_off", "slip_start", "slip_stop",
    # "jam", "unjam").
    t_s: npt.NDArray[np.float64]
    cilium: npt.NDArray[np.int32]
    kind_code: npt.NDArray[np.uint8]
    kind_names: list[str]

class StartState(TypedDict):
    # The start the core used: the pose, the COM height at first touch, and per cilium the
    # anchor (NaN if free) and the rest's set ("stick", "slip_forward", "slip_backward", "air").
    x_m: float
    z_m: float
    theta_rad: float
    touch_z_m: float
    anchors_m: list[float]
    modes: list[str]
    residual: float

class Schema(TypedDict):
    state: list[str]
    modes: list[str]
    event_kinds: list[str]
    summary: list[tuple[str, str]]

class RawResult(TypedDict):
    # t_s, x_m, z_m, theta_rad, vx_m_s, vz_m_s, theta_dot_rad_s, motor_angle_rad,
    # motor_speed_rad_s, motor_current_a, energy_drawn_j, energy_dissipated_j,
    # work_eccentric_j, work_reaction_torque_j, dissipated_dampers_j, dissipated_friction_j,
    # dissipated_drag_j, motor_torque_n_m, voltage_v, contacts (int32), clearance_m,
    # mechanical_energy_j, energy_created_j; with record_forces, for each cilium i:
    # normal_force_n_{i}, tangential_force_n_{i}, friction_force_n_{i}, mode_{i} (uint8 codes
    # into mode_names), anchor_m_{i}, tip_x_m_{i}, tip_z_m_{i}; with record_accelerations
    # ax_m_s2, az_m_s2, theta_ddot_rad_s2. Empty arrays when keep_samples is false.
    columns: dict[str, npt.NDArray[np.float64] | npt.NDArray[np.int32] | npt.NDArray[np.uint8]]
    # schema()["summary"]'s names (docs/results.md)
    summary: dict[str, float | int]
    # steps, rejected_steps, rhs_evaluations, events, and the counts by event kind of the law
    # (<kind>_events); the anchored law adds jams
    stats: dict[str, int]
    events: EventLog
    status: Literal["ok", "failed"]
    error: RunError | None
    z0_m: float
    contact_law: Literal["anchored", "printed"]
    start: StartState
    mode_names: list[str]

def validate(params: dict[str, Any]) -> None:
    """Raise ValueError naming the first invalid field (a second line of defence)."""

def equilibrium_height(params: dict[str, Any]) -> float:
    """Z_G of the law's rest at θ = θ0 with all rates zero (m)."""

def start_state(params: dict[str, Any]) -> StartState:
    """The start the core would use (the solved rest for "equilibrium"); ValueError naming
    `body.z0_m` when there is none."""

def printed_static_forces(
    params: dict[str, Any], z_m: float, theta_rad: float
) -> tuple[list[float], list[float], list[float], list[float]]:
    """The printed law at rest at height z and pitch θ, per cilium: a_i, b_i (eq. 4) and the
    transmitted F_ix, F_iz (eq. 6)."""

def schema() -> Schema:
    """The core's names: state columns, per-cilium modes, event kinds, summary figures with
    their kinds ("float" or "int")."""

def simulate(
    params: dict[str, Any],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
    progress: Callable[[float], object] | None = None,
    *,
    keep_samples: bool = True,
    record_accelerations: bool = False,
) -> RawResult:
    """One run with the GIL released. `progress(t_s)` is called about ten times a second of
    wall time; Ctrl-C stops the run with error kind "Interrupted" and keeps the samples."""

def simulate_batch(
    params_list: list[dict[str, Any]],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
    *,
    keep_samples: bool = True,
    record_accelerations: bool = False,
    max_wall_s: float | None = None,
) -> list[RawResult]:
    """Many runs in parallel on the rayon pool (RAYON_NUM_THREADS respected), GIL released;
    each result equals that of `simulate` with the same parameters, bit for bit. Signals are
    checked every 50 ms (Ctrl-C stops every run and raises KeyboardInterrupt); a run longer
    than `max_wall_s` of wall time fails with kind "WallTimeBudget"."""

def cancel() -> None:
    """Stop every batch run in progress, from any thread (they end as "Interrupted")."""

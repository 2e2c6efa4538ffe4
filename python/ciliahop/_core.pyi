"""Type stub of the compiled core (`ciliahop._core`), built from crates/ciliahop-py.

Parameters arrive as a *resolved* nested dict: every section of the model page's config table, every
per-cilium field a list of length `cilia.count`, the duty a list of `[t_s, duty]` points (a
constant duty is `[[0.0, d]]`), and a `solver` section. `ciliahop.config` builds it; users call
`ciliahop.simulate`, not this module.
"""

from collections.abc import Callable
from typing import Any, Literal, TypedDict, type_check_only

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "cancel",
    "cilia_geometry",
    "config_keys",
    "equilibrium_height",
    "printed_static_forces",
    "schema",
    "simulate",
    "simulate_batch",
    "start_state",
    "terrain_profile",
    "uses_eq7",
    "validate",
]

__version__: str

# The dicts the functions take and return are plain dicts at run time; these TypedDicts exist
# for the type checker only.

@type_check_only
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

@type_check_only
class EventLog(TypedDict):
    # One entry per function that crossed: time (s), cilium index (-1 for the stick group's
    # bounds) and what crossed, as a code into kind_names ("contact", "load", "slip", "stick").
    t_s: npt.NDArray[np.float64]
    cilium: npt.NDArray[np.int32]
    kind_code: npt.NDArray[np.uint8]
    kind_names: list[str]

@type_check_only
class StartState(TypedDict):
    # The start the core uses: X, Z, θ (m, m, rad), the COM height at first touch (m), each
    # tip's anchor (m) and mode ("stick", "slip_forward", "slip_backward", "air"), and the
    # rest solve's largest force imbalance (N).
    x_m: float
    z_m: float
    theta_rad: float
    touch_z_m: float
    anchors_m: list[float]
    modes: list[str]
    residual: float

@type_check_only
class Schema(TypedDict):
    # The shared state columns, the per-cilium mode names and the event kinds, in the core's
    # order, and the summary figures with their kinds ("float" or "int").
    state: list[str]
    modes: list[str]
    event_kinds: list[str]
    summary: list[tuple[str, str]]

@type_check_only
class RawResult(TypedDict):
    # t_s, x_m, z_m, theta_rad, vx_m_s, vz_m_s, theta_dot_rad_s, motor_angle_rad,
    # motor_speed_rad_s, motor_current_a, energy_drawn_j, energy_dissipated_j,
    # motor_torque_n_m, voltage_v, contacts (int32), clearance_m; with record_forces, for
    # each cilium i: normal_force_n_{i} = F_iz transmitted (0 in the air or unloaded),
    # tangential_force_n_{i} = F_ix + f_i (friction included), friction_force_n_{i} = f_i;
    # with record_accelerations ax_m_s2, az_m_s2, theta_ddot_rad_s2. Empty arrays when
    # keep_samples is false.
    columns: dict[str, npt.NDArray[np.float64] | npt.NDArray[np.int32]]
    # duration_s, mean_velocity_m_s, displacement_m, hop_count, max_hop_height_m,
    # contact_fraction, energy_drawn_j, energy_dissipated_j, energy_per_metre_j_m,
    # max_abs_pitch_rad, mean_motor_speed_rad_s (docs/results.md)
    summary: dict[str, float | int]
    # steps, rejected_steps, rhs_evaluations, events, contact_events, load_events,
    # slip_events, stick_events, kink_events; stop_reason ("duration", "target reached",
    # "stuck", "flipped", "escaped", "failed")
    stats: dict[str, Any]
    events: EventLog
    status: Literal["ok", "failed"]
    error: RunError | None
    z0_m: float
    contact_law: Literal["anchored", "printed"]
    energy_audit: Literal["system", "body"]
    start: StartState
    mode_names: list[str]
    # the hybrid state to resume from (ciliahop.state.HybridState.raw)
    final_state: dict[str, Any]

def validate(params: dict[str, Any]) -> None:
    """Raise ValueError naming the first invalid field (a second line of defence)."""

def terrain_profile(params: dict[str, Any], x_m: list[float]) -> dict[str, Any]:
    """The terrain of a resolved dict: "z_m" (heights at x_m, an array), "boundaries_m" (the
    x of the boundaries between pieces), "peaks_m" ([x, z] of convex corners and rock tops)."""

def equilibrium_height(params: dict[str, Any]) -> float:
    """Z_G of the law's rest at θ = θ0 with all rates zero (m): the printed law's
    Σ F_iz = M g, the anchored law's solved quasi-static rest."""

def start_state(params: dict[str, Any]) -> StartState:
    """The start the core would use for these parameters (the solved rest for "equilibrium");
    ValueError when there is none."""

def printed_static_forces(
    params: dict[str, Any], z_m: float, theta_rad: float
) -> tuple[list[float], list[float], list[float], list[float]]:
    """The printed law's static geometry at height z and pitch θ, all rates zero, per cilium:
    the tip offsets a_i, b_i of eq. 4 and the transmitted forces F_ix, F_iz of eq. 6."""

@type_check_only
class CiliaGeometry(TypedDict):
    root_x_m: npt.NDArray[np.float64]
    root_z_m: npt.NDArray[np.float64]
    tip_x_m: npt.NDArray[np.float64]
    tip_z_m: npt.NDArray[np.float64]
    h_star_m: npt.NDArray[np.float64]
    phi_star_rad: npt.NDArray[np.float64]
    deflected_tip_x_m: npt.NDArray[np.float64]
    deflected_tip_z_m: npt.NDArray[np.float64]

def cilia_geometry(
    params: dict[str, Any],
    x_m: npt.NDArray[np.float64],
    z_m: npt.NDArray[np.float64],
    theta_rad: npt.NDArray[np.float64],
) -> CiliaGeometry:
    """The printed law's cilia geometry at the given states by the core's equations, arrays of
    shape (states, n) (m, rad): the roots, the undeformed tips of eq. 4 (``tip_z_m`` is p_iz),
    the deflected lengths h* and angles φ* of eq. 6 (h and φ in the air) and the deflected
    tips root − h* (cos(θ+φ*), sin(θ+φ*))."""

def uses_eq7(law: str, tip_friction: str) -> bool:
    """Whether eq. 7 (and its μ0·|tanφ| < 1) is in use for this `contact.law` and
    `contact.tip_friction`: the core's rule."""

def config_keys(params: dict[str, Any]) -> list[str]:
    """The dotted config keys the core reads from a resolved dict, in its order."""

def schema() -> Schema:
    """Names of the shared state columns, the per-cilium modes and the event kinds."""

def simulate(
    params: dict[str, Any],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
    progress: Callable[[float], object] | None = None,
    *,
    keep_samples: bool = True,
    record_accelerations: bool = False,
    chunk_samples: int = 0,
    on_chunk: Callable[[dict[str, npt.NDArray[Any]]], object] | None = None,
    initial_state: dict[str, Any] | None = None,
    stop_at_rotor_angle_rad: float | None = None,
    controller: Callable[[float, dict[str, float]], float] | None = None,
    held_duty: float | None = None,
) -> RawResult:
    """One run with the GIL released. `progress(t_s)` is called about ten times a second of
    wall time; Ctrl-C stops the run with error kind "Interrupted" and keeps the samples. With
    `chunk_samples` > 0 and `on_chunk`, every chunk of that many samples is handed to
    `on_chunk` as columns and dropped; the result's columns are the last, shorter chunk.
    With `initial_state` (a `final_state` of an earlier run) the run goes on from it; with
    `stop_at_rotor_angle_rad` it ends where ψ = θ + Ω reaches that angle (stop reason
    "section"). With `controller`, ``controller(t_s, observation) -> duty`` is called at every
    update of `control.rate_hz`; the first exception it raises stops the run and is raised.
    With `held_duty`, an external controller holds that duty at every update instead, as a
    `controller` returning it would, without calling Python."""

def simulate_batch(
    params_list: list[dict[str, Any]],
    duration_s: float,
    rate_hz: float,
    record_forces: bool = False,
    *,
    keep_samples: bool = True,
    record_accelerations: bool = False,
    max_wall_s: float | None = None,
    initial_states: list[dict[str, Any] | None] | None = None,
    held_duties: list[float | None] | None = None,
) -> list[RawResult]:
    """Many runs in parallel on the rayon pool (RAYON_NUM_THREADS respected), GIL released;
    each result equals that of `simulate` with the same parameters, bit for bit. Signals are
    checked every 50 ms (Ctrl-C stops every run and raises KeyboardInterrupt); a run longer
    than `max_wall_s` of wall time fails with kind "WallTimeBudget". Run i goes on from
    `initial_states[i]` (None: the start), and a duty `held_duties[i]` replaces its controller
    by one that holds it (as `simulate` with ``controller=lambda t, o: duty``)."""

def cancel() -> None:
    """Stop every batch run in progress, from any thread (they end as "Interrupted")."""

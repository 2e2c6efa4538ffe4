"""The names the core declares (`ciliahop._core.schema()`): state columns, per-cilium modes,
event kinds and summary figures, with their definitions, and the generated tables of
docs/results.md (checked for drift by the tests)."""

from __future__ import annotations

from . import _core

__all__ = ["SUMMARY_DEFINITIONS", "results_summary_markdown", "summary_names"]

# One definition per summary figure of the core (`Summary::figures`); a figure the core adds
# without a definition here fails the docs test.
SUMMARY_DEFINITIONS: dict[str, str] = {
    "duration_s": "simulated time reached (the duration, unless the run failed)",
    "mean_velocity_m_s": "mean forward velocity: displacement / duration",
    "displacement_m": "X_G(end) − X_G(0), from the final state (not a sample)",
    "hop_count": "lift-offs: instants at which the last cilium in contact leaves the surface "
    "(from the events, exact)",
    "max_hop_height_m": "the largest `clearance_m` over the samples taken with no cilium in "
    "contact; 0 if there are none",
    "contact_fraction": "fraction of the time with at least one cilium in contact (from the "
    "event times, exact)",
    "energy_drawn_j": "`energy_drawn_j` at the end",
    "energy_dissipated_j": "`energy_dissipated_j` at the end",
    "energy_per_metre_j_m": "energy drawn / \\|displacement\\| (J/m); NaN when the robot did "
    "not move",
    "max_abs_pitch_rad": "largest \\|θ\\| over the samples",
    "mean_motor_speed_rad_s": "mean of ω over the samples",
    "max_speed_m_s": "largest speed \\|V_G\\| of the centre of mass at the ends of the "
    "integrator's steps",
    "escape_speed_ratio": "`max_speed_m_s` / `environment.escape_speed_m_s` (0 without an "
    "escape speed): above 1 a hop could have left the body",
    "traverse_time_s": "when X_G first reached `run.target_x_m` (linear within the step); NaN "
    "if it did not (or there is no target)",
    "max_body_depth_m": "largest penetration of the body's outline into the ground (the "
    "penalty contact's deflection), at the ends of the steps; 0 if the body never touched",
    "max_body_contact_force_n": "largest total normal force of the body contact at the ends of "
    "the steps (N)",
    "work_eccentric_j": "the audit: the eccentric force's work on the body at its point; under "
    "the coupled drive the eccentric mass's push m(g⃗ − p̈_e) on the carrier at the axis (J)",
    "work_reaction_torque_j": "the audit: the motor's reaction torque's work on the body (J)",
    "dissipated_dampers_j": "the audit: the cilia dampers' dissipation, airborne relaxation "
    "included (J)",
    "dissipated_friction_j": "the audit: the tip friction's dissipation (J)",
    "dissipated_drag_j": "the audit: the air-bearing drag's dissipation (J)",
    "dissipated_body_contact_j": "the audit: the body contact's damping and friction "
    "dissipation (J)",
    "motor_losses_j": "the motor's copper and viscous losses ∫ (R I² + ν ω²) dt (J)",
    "mechanical_energy_change_j": "E(end) − E(0): the body's kinetic, gravity and the cilia's "
    "elastic energy; under the coupled drive also the rotor's and the eccentric mass's "
    "kinetic and gravity energy and ½ L_M I² (J)",
    "energy_created_j": "the audit's residual over the run (`Result.energy_audit` says whose): "
    "coupled drive, ΔE − (energy drawn − motor losses) + dissipation; eqs. 8 and 11, ΔE − "
    "W_ecc − W_τ + dissipation. No energy was created when it is at integration error "
    "(anchored); under the printed law it is the work its F_ix does with no source (J)",
}


def summary_names() -> list[tuple[str, str]]:
    """The core's summary figures in its order, each with its kind ("float" or "int")."""
    return [(str(name), str(kind)) for name, kind in _core.schema()["summary"]]


def results_summary_markdown() -> str:
    """The summary table of docs/results.md, from the core's names and the definitions."""
    lines = ["| key | type | definition |", "|---|---|---|"]
    for name, kind in summary_names():
        lines.append(f"| `{name}` | {kind} | {SUMMARY_DEFINITIONS[name]} |")
    return "\n".join(lines) + "\n"

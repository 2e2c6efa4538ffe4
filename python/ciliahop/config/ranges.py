"""The plausible range of every numeric config key and the size bound of every list-valued one:
key metadata, read by the value checks (`_values`), the key table (`keys.key_info`), the range
checks (`checks.check_ranges`) and the reference page (`render`).

`RANGES` is keyed by the dotted key. A key the table does not list is not range-checked (only
its type and sign), so that keys added to the config later need no entry to work. The ranges
are wide — they hold every robot of the paper's kind from a few milligrams to a few hundred
kilograms, on any body of the solar system — and are there to refuse magnitudes nobody means
(``body.mass_kg = 1e300``) by the key that holds them, before any work, rather than as a
non-finite state or a run that takes hours."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..formatting import format_bound

__all__ = [
    "MAX_ENTRIES",
    "MIN_TIMESCALE_S",
    "RANGES",
    "RK4_STEPS_PER_TIMESCALE",
    "Range",
    "entries_text",
    "range_text",
]

MIN_TIMESCALE_S = 1.0e-6
"""The shortest time scale of the dynamics accepted (s): contact period, damper, motor
electrical and mechanical time constants. An explicit integrator needs several steps within it,
so below it a run takes millions of steps per simulated second (and rk4 needs its fixed step
well under it)."""

RK4_STEPS_PER_TIMESCALE = 10
"""rk4's fixed step must be at most this fraction of the shortest time scale."""


@dataclass(frozen=True)
class Range:
    """A closed interval [low, high] (or open at a bound where `*_open`), with the reason."""

    low: float
    high: float
    reason: str = ""
    low_open: bool = False
    high_open: bool = False

    def contains(self, x: float) -> bool:
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def text(self, unit: str = "") -> str:
        lo = f"{format_bound(self.low)}"
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        shown_unit = f" {unit}" if unit and unit not in ("–", "state units") else ""
        return f"{left}{lo}, {format_bound(self.high)}{right}{shown_unit}"


RANGES: dict[str, Range] = {
    # body
    "body.mass_kg": Range(1e-6, 1e3),
    "body.inertia_kg_m2": Range(1e-12, 1e3),
    "body.x0_m": Range(-1e4, 1e4),
    "body.z0_m": Range(0.0, 100.0, "the centre of mass starts above the surface"),
    "body.theta0_rad": Range(-2 * math.pi, 2 * math.pi),
    "body.vx0_m_s": Range(-100.0, 100.0),
    "body.vz0_m_s": Range(-100.0, 100.0),
    "body.outline_m": Range(-1.0, 1.0, "as the cilia roots"),  # every vertex's x and z
    "body.contact_stiffness_n_m": Range(0.0, 1e7),
    "body.contact_damping_s_m": Range(0.0, 1e4),
    "body.contact_friction_mu": Range(0.0, 10.0),
    "body.contact_slip_speed_m_s": Range(1e-9, 1.0),
    # environment
    "environment.gravity_m_s2": Range(0.0, 100.0, "Earth is 9.81, Jupiter's cloud tops 24.8"),
    "environment.escape_speed_m_s": Range(0.0, math.inf, low_open=True),
    "environment.slope_deg": Range(-90.0, 90.0, low_open=True, high_open=True),
    "environment.drag_n_s_m": Range(0.0, 1e3),
    # cilia
    "cilia.count": Range(
        1, 64, "a step costs more than the square of the count: 64 bundles take ~70 µs a step"
    ),
    "cilia.length_m": Range(1e-5, 1.0),
    "cilia.angle_deg": Range(-360.0, 360.0),
    "cilia.root_x_m": Range(-1.0, 1.0),
    "cilia.root_z_m": Range(-1.0, 1.0),
    "cilia.stiffness_n_m": Range(0.0, 1e7),
    "cilia.damping_n_s_m": Range(0.0, 1e4),
    "cilia.rot_stiffness_n_m_rad": Range(0.0, 10.0),
    "cilia.rot_damping_n_m_s_rad": Range(0.0, 10.0),
    "cilia.friction_mu0": Range(0.0, 10.0),
    # motor
    "motor.eccentric_mass_kg": Range(0.0, 10.0),
    "motor.eccentric_radius_m": Range(0.0, 0.1),
    "motor.shaft_offset_m": Range(0.0, 1.0),
    "motor.force_point_x_m": Range(-1.0, 1.0),
    "motor.force_point_z_m": Range(-1.0, 1.0),
    "motor.back_emf_v_s_rad": Range(0.0, 10.0),
    "motor.torque_constant_n_m_a": Range(0.0, 10.0),
    "motor.resistance_ohm": Range(1e-3, 1e5),
    "motor.inductance_h": Range(0.0, 10.0),
    "motor.rotor_inertia_kg_m2": Range(1e-12, 1.0),
    "motor.viscous_damping_n_m_s_rad": Range(0.0, 1.0),
    "motor.initial_angle_rad": Range(-1e3, 1e3),
    "motor.supply_voltage_v": Range(-1e3, 1e3),
    "motor.duty": Range(0.0, 1.0),  # checked by the config (a constant or a schedule)
    "motor.pwm_hz": Range(0.0, 1e7),
    # contact
    "contact.smooth_velocity_m_s": Range(1e-9, 1.0),
    # terrain
    "terrain.points_m": Range(-1e4, 1e4),  # both coordinates of every point
    "terrain.steps.x_m": Range(-1e4, 1e4),
    "terrain.steps.height_m": Range(-100.0, 100.0),
    "terrain.steps.width_m": Range(1e-9, 1e4),
    "terrain.rocks.x_m": Range(-1e4, 1e4),
    "terrain.rocks.radius_m": Range(1e-6, 100.0),
    "terrain.rocks.height_m": Range(1e-9, 100.0, "less than its radius", high_open=True),
    "terrain.friction_patches.x_from_m": Range(-1e4, 1e4, "below its x_to_m", high_open=True),
    "terrain.friction_patches.x_to_m": Range(-1e4, 1e4, "beyond its x_from_m", low_open=True),
    "terrain.friction_patches.mu0": Range(0.0, 10.0, "as `cilia.friction_mu0`"),
    "terrain.x_min_m": Range(-1e4, 1e4),
    "terrain.x_max_m": Range(-1e4, 1e4),
    "terrain.rock_field.per_metre": Range(0.0, 1e5),
    "terrain.rock_field.alpha": Range(
        1.0, 10.0, "published boulder exponents are 2-4", low_open=True
    ),
    "terrain.rock_field.d_min_m": Range(1e-6, 100.0),
    "terrain.rock_field.d_max_m": Range(1e-6, 100.0),
    "terrain.rock_field.height_ratio": Range(0.0, 0.5, low_open=True, high_open=True),
    "terrain.rock_field.seed": Range(0, 2**63 - 1),
    "terrain.roughness.rms_m": Range(0.0, 1.0),
    "terrain.roughness.hurst": Range(0.0, 1.0, low_open=True, high_open=True),
    "terrain.roughness.wavelength_min_m": Range(1e-6, 100.0),
    "terrain.roughness.wavelength_max_m": Range(1e-6, 1e4),
    "terrain.roughness.seed": Range(0, 2**63 - 1),
    # run
    "run.target_x_m": Range(-math.inf, math.inf),
    "run.stuck_window_s": Range(0.0, 1e6),
    "run.stuck_progress_m": Range(0.0, 1e3),
    # control
    "control.rate_hz": Range(1e-3, 1e6),
    "control.target_speed_m_s": Range(-1.0, 1.0),
    "control.kp_s_m": Range(0.0, 1e9),
    "control.ki_1_m": Range(0.0, 1e12),
    "control.duty_min": Range(-1.0, 1.0),
    "control.duty_max": Range(-1.0, 1.0),
    "control.speed_filter_s": Range(1e-6, 1e4),
    "control.goto_speed_m_s": Range(1e-9, 1.0),
    "control.goto_decel_m_s2": Range(1e-12, 1e3),
    "control.goto_stop_short_m": Range(0.0, 100.0),
    "control.goto_band_m": Range(1e-9, 100.0),
    # sensors: readings are held in memory, one row a reading
    **{f"sensors.{kind}.rate_hz": Range(0.0, 1e6) for kind in ("mocap", "imu", "motor")},
    **{f"sensors.{kind}.delay_s": Range(0.0, 1e4) for kind in ("mocap", "imu", "motor")},
    **{f"sensors.{kind}.seed": Range(0, 2**63 - 1) for kind in ("mocap", "imu", "motor")},
    **{f"sensors.mocap.sigma_{axis}_m": Range(0.0, 100.0) for axis in ("x", "z")},
    **{f"sensors.mocap.bias_{axis}_m": Range(-100.0, 100.0) for axis in ("x", "z")},
    "sensors.mocap.sigma_theta_rad": Range(0.0, 100.0),
    "sensors.mocap.bias_theta_rad": Range(-100.0, 100.0),
    "sensors.imu.sigma_accel_m_s2": Range(0.0, 1e6),
    "sensors.imu.bias_accel_x_m_s2": Range(-1e6, 1e6),
    "sensors.imu.bias_accel_z_m_s2": Range(-1e6, 1e6),
    "sensors.imu.sigma_gyro_rad_s": Range(0.0, 1e6),
    "sensors.imu.bias_gyro_rad_s": Range(-1e6, 1e6),
    "sensors.motor.sigma_rad_s": Range(0.0, 1e7),
    "sensors.motor.bias_rad_s": Range(-1e7, 1e7),
    # solver
    "solver.rtol": Range(1e-14, 0.1, "double precision cannot meet a tighter relative tolerance"),
    "solver.atol": Range(0.0, 1.0),
    "solver.max_step_s": Range(1e-9, math.inf),
    "solver.first_step_s": Range(0.0, 1.0),
    "solver.max_steps": Range(1, 10**12),
    "solver.fixed_step_s": Range(1e-9, 0.1),
    "solver.event_tolerance_s": Range(1e-15, 1e-3),
}


MAX_ENTRIES: dict[str, tuple[int, str, str]] = {
    # key: (most entries, what an entry is, why)
    "body.outline_m": (
        16,
        "vertices",
        "the core tests each vertex at every evaluation",
    ),
    "motor.duty": (100_000, "schedule points", "a longer schedule is a signal, not a duty"),
    "terrain.points_m": (
        100_000,
        "points",
        "a longer profile: `terrain.points_file`",
    ),
    "terrain.steps": (10_000, "steps", "each is checked in Python"),
    "terrain.rocks": (
        100_000,
        "rocks",
        "each is checked in Python; a denser field: `terrain.rock_field`",
    ),
    "terrain.friction_patches": (10_000, "patches", "each is checked in Python"),
}
"""The size bound of every list-valued key (the per-cilium lists have `cilia.count` entries),
checked before its entries are."""


def entries_text(key: str) -> str:
    """The size bound of a list-valued key as written in docs/config.md, or ""."""
    found = MAX_ENTRIES.get(key)
    return "" if found is None else f"at most {found[0]:,} {found[1]}"


def range_text(key: str, unit: str = "") -> str:
    """The range of `key` as written in docs/config.md, or "–" for a key without one."""
    found = RANGES.get(key)
    text = "" if found is None else found.text(unit)
    size = entries_text(key)
    return "; ".join(part for part in (text, size) if part) or "–"

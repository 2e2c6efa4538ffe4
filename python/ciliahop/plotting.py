"""Plots of a run, drawn with matplotlib's Agg backend (no display needed).

The figure is built on a `matplotlib.figure.Figure` with an Agg canvas rather than through
pyplot, so that plotting never changes the backend of the caller's own session.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes

from ._figures import add_grid, new_figure, save_png
from .api import Result

__all__ = ["AUDIT_COLUMNS", "draw_energy_audit", "plot_run"]

# The energy audit's running terms (J), as the core records them, with their labels.
AUDIT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("work_eccentric_j", "work of the eccentric force"),
    ("work_reaction_torque_j", "work of the reaction torque"),
    ("dissipated_dampers_j", "dissipated by the dampers"),
    ("dissipated_friction_j", "dissipated by friction"),
    ("dissipated_drag_j", "dissipated by drag"),
)

# Under the coupled drive the audit is the system's: energy enters as electrical work.
SYSTEM_AUDIT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("energy_drawn_j", "electrical energy drawn"),
    ("energy_dissipated_j", "dissipated: motor, dampers on the ground, friction"),
    ("dissipated_drag_j", "dissipated by drag"),
)


def draw_energy_audit(ax_terms: Axes, ax_created: Axes, result: Result) -> bool:
    """Draw the energy audit (docs/model.md): on `ax_terms` the body's works, dissipations and
    change of mechanical energy (eqs. 8 and 11), or the energy drawn, the dissipation and the
    change of the system's stored energy (the coupled drive) (µJ, cumulative); on `ax_created`
    the residual `energy_created_j` (J). False when the run has no audit columns."""
    system = result.energy_audit == "system"
    columns = SYSTEM_AUDIT_COLUMNS if system else AUDIT_COLUMNS
    needed = [name for name, _ in columns] + ["mechanical_energy_j", "energy_created_j"]
    if not all(name in result for name in needed):
        return False
    t = np.asarray(result["t_s"])
    for k, (name, label) in enumerate(columns):
        values = np.asarray(result[name])
        if name == "dissipated_drag_j" and not np.any(values):
            continue
        ax_terms.plot(t, values * 1e6, linewidth=0.9, color=f"C{k}", label=label)
    mechanical = np.asarray(result["mechanical_energy_j"])
    if len(mechanical):
        ax_terms.plot(
            t,
            (mechanical - mechanical[0]) * 1e6,
            linewidth=0.9,
            color="black",
            linestyle="--",
            label="change of the system's stored energy"
            if system
            else "change of mechanical energy",
        )
    ax_terms.set_ylabel("energy (µJ)")
    ax_terms.legend(fontsize=7, loc="upper left")
    add_grid(ax_terms)
    ax_created.plot(t, np.asarray(result["energy_created_j"]), linewidth=0.9, color="C3")
    ax_created.set_ylabel("energy created (J)")
    add_grid(ax_created)
    law = result.contact_law
    ax_created.set_title(
        f"{law} law: "
        + (
            "integration error only"
            if law == "anchored"
            else "the work its F_ix does with no source"
        ),
        fontsize=8,
    )
    return True


# (column, axis label, scale to the plotted unit)
_PANELS: tuple[tuple[str, str, float], ...] = (
    ("x_m", r"$X_G$ (mm)", 1e3),
    ("z_m", r"$Z_G$ (mm)", 1e3),
    ("theta_rad", r"$\theta$ (rad)", 1.0),
    ("motor_speed_rad_s", r"motor $\omega$ (rad/s)", 1.0),
)


def plot_run(result: Result, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Write a PNG of a run: X(t) of the centre of mass on top, as in the paper's Fig. 9 (in mm
    here, the paper plots m), with the height Z(t) (mm), the pitch θ(t) (rad), the motor
    speed ω(t) (rad/s) and the energy audit (works and dissipations, µJ, and the energy
    created, J) beneath on a shared time axis (s).

    Args:
        result: a `Result` with the columns t_s, x_m, z_m, theta_rad and motor_speed_rad_s.
        path: the PNG to write (written under a temporary name, then renamed).
        title: the figure title; by default the run's duration, duty, supply voltage and status.

    Returns:
        The path written.
    """
    missing = [name for name in ("t_s", *(p[0] for p in _PANELS)) if name not in result]
    if missing:
        raise KeyError(
            f"plot_run needs the columns {missing}; the result has {list(result.columns)}"
        )
    t = np.asarray(result["t_s"])
    audit = all(name in result for name, _ in AUDIT_COLUMNS)
    rows = len(_PANELS) + (2 if audit else 0)
    figure = new_figure(8.0, 9.0 + (3.5 if audit else 0.0), dpi=120)
    axes = figure.subplots(rows, 1, sharex=True)
    if audit:
        draw_energy_audit(axes[len(_PANELS)], axes[len(_PANELS) + 1], result)
    for ax, (name, label, scale) in zip(axes, _PANELS, strict=False):
        ax.plot(t, np.asarray(result[name]) * scale, linewidth=0.8, color="C0")
        ax.set_ylabel(label)
        add_grid(ax)
    axes[-1].set_xlabel(r"$t$ (s)")
    if len(t):
        axes[-1].set_xlim(float(t[0]), float(t[-1]))
    if result.error is not None:
        # mark where the integration stopped
        for ax in axes:
            ax.axvline(float(result.error["time_s"]), color="C3", linewidth=0.8, linestyle="--")
    figure.suptitle(title if title is not None else _default_title(result), fontsize=10)
    return save_png(figure, path)


def _default_title(result: Result) -> str:
    motor = result.params.motor
    duty = f"duty {motor.duty:g}" if isinstance(motor.duty, float) else "scheduled duty"
    text = (
        f"{result.contact_law} law, {result.duration_s:g} s at {duty}, supply "
        f"{motor.supply_voltage_v:g} V, $Z_{{G0}}$ = {result.z0_m * 1e3:.3f} mm"
    )
    if result.error is not None:
        text += f" — {result.error['kind']} at t = {result.error['time_s']:.6g} s"
    return text

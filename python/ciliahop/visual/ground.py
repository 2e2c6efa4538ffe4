"""The ground drawn under a robot: the core's terrain envelope (`ciliahop.terrain.ground_m`),
the rocks' caps and the friction patches, on any matplotlib axes; flat ground is the line z = 0.

Shared by `ciliahop terrain --plot`, `animate` and `report`, so that the three draw one ground;
`plot_terrain` is the preview of `ciliahop terrain --plot` and the report's terrain figure.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .._figures import add_grid, new_figure, save_png
from ..terrain import body_outline_m, compose, describe, ground_m, is_flat

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..config import Params

__all__ = [
    "GROUND_FILL",
    "GROUND_LINE",
    "PATCH_COLOUR",
    "ROCK_COLOUR",
    "draw_ground",
    "plot_terrain",
]

Array = npt.NDArray[np.float64]

GROUND_FILL = "#e8dcc4"
GROUND_LINE = "#6b5a3a"
ROCK_COLOUR = "#8c7b62"
PATCH_COLOUR = "#3498db"


def draw_ground(
    ax: Axes,
    params: Params,
    x_from_m: float,
    x_to_m: float,
    *,
    scale: float = 1.0,
    depth: float = 10.0,
    labels: bool = True,
) -> list[Any]:
    """Draw the ground of `params` over [x_from_m, x_to_m]: the surface line, the soil below it
    (down to `depth` in drawn units), each rock's cap shaded, and each friction patch as a band
    along the surface with its μ0. Heights are multiplied by `scale` (1e3 for mm), x is not.
    Returns the artists drawn."""
    if is_flat(params):
        return [
            ax.axhspan(-depth, 0.0, facecolor=GROUND_FILL, edgecolor="none", zorder=0),
            ax.axhline(0.0, color=GROUND_LINE, linewidth=1.2, zorder=1),
        ]
    x, z = ground_m(params, x_from_m, x_to_m)
    artists: list[Any] = [
        ax.fill_between(x, z * scale, -depth, color=GROUND_FILL, linewidth=0, zorder=0),
    ]
    core = compose(params)
    polyline = np.asarray(core["points_m"], dtype=float).reshape(-1, 2)
    for x_c, radius, height in core["rocks"]:
        if x_c + radius < x_from_m or x_c - radius > x_to_m:
            continue
        # the cap stands on the polyline under its centre; shade it where it is the envelope
        base = float(np.interp(x_c, polyline[:, 0], polyline[:, 1])) if len(polyline) else 0.0
        centre_z = base + height - radius
        inside = np.abs(x - x_c) < radius
        cap = centre_z + np.sqrt(np.maximum(radius**2 - (x[inside] - x_c) ** 2, 0.0))
        on_top = cap >= z[inside] - 1e-12
        if on_top.any():
            artists.append(
                ax.fill_between(
                    x[inside],
                    np.where(on_top, cap, np.nan) * scale,
                    np.where(on_top, np.minimum(base, cap), np.nan) * scale,
                    color=ROCK_COLOUR,
                    linewidth=0,
                    zorder=0.5,
                )
            )
    artists += ax.plot(x, z * scale, color=GROUND_LINE, linewidth=1.0, zorder=1)
    for x_lo, x_hi, mu0 in core["friction_patches"]:
        lo, hi = max(x_lo, x_from_m), min(x_hi, x_to_m)
        if hi <= lo:
            continue
        band = (x >= lo) & (x <= hi)
        artists += ax.plot(
            x[band], z[band] * scale, color=PATCH_COLOUR, linewidth=4.0, alpha=0.45, zorder=1.5
        )
        if labels:
            artists.append(
                ax.annotate(
                    f"μ0 = {mu0:g}",
                    (0.5 * (lo + hi), float(np.max(z[band])) * scale),
                    xytext=(0, 4),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    color=PATCH_COLOUR,
                    zorder=2,
                )
            )
    return artists


def plot_terrain(
    params: Params,
    path: str | os.PathLike[str],
    view: tuple[float, float],
    *,
    com_path_m: tuple[Array, Array] | None = None,
) -> Path:
    """Draw the terrain over `view` (m) with the robot at rest at its start, and the path of
    the centre of mass when given ((x, z) in m), to a PNG."""

    from .scene import Robot

    mm = 1e3
    figure = new_figure(10, 3.6, dpi=120, layout=None)
    ax = figure.add_subplot(1, 1, 1)
    x, z = ground_m(params, *view)
    low, high = float(z.min()), float(z.max())
    robot = Robot.from_params(params)
    # the robot at rest on the ground under its centre (true shape; both axes in mm below)
    x0 = params.body.x0_m
    ground0 = float(np.interp(x0, x, z))
    body = body_outline_m(params)
    outline = body + np.array([x0, ground0 + robot.rest_height_m])
    top = float(outline[:, 1].max())
    depth = (max(high, top) - low) * 0.25 + 1e-3
    draw_ground(ax, params, *view, scale=mm, depth=(low - depth) * -mm)
    ax.fill(outline[:, 0], outline[:, 1] * mm, facecolor="#c6d4e1", edgecolor="#34495e", zorder=3)
    roots_z = ground0 + robot.rest_height_m + robot.root_z_m
    roots_x = x0 + robot.root_x_m
    tips_x = x0 + robot.rest_tip_m[:, 0]
    tips_z = ground0 + robot.rest_height_m + robot.rest_tip_m[:, 1]
    for rx, rz, tx, tz in zip(roots_x, roots_z, tips_x, tips_z, strict=True):
        ax.plot([rx, tx], [rz * mm, tz * mm], color="#7f7f7f", linewidth=1.2, zorder=4)
    # a bar of the robot's length, for the scale along the track
    length = float(np.ptp(body[:, 0]))
    bar_z = (top + 0.08 * (top - low + 1e-3)) * mm
    left = x0 + float(body[:, 0].min())
    ax.plot([left, left + length], [bar_z, bar_z], color="black", linewidth=2.0, zorder=5)
    ax.annotate(
        f"robot, {length * mm:.0f} mm",
        (left + length / 2, bar_z),
        xytext=(0, 3),
        textcoords="offset points",
        ha="center",
        va="bottom",
        fontsize=8,
    )
    if com_path_m is not None:
        ax.plot(
            com_path_m[0],
            np.asarray(com_path_m[1]) * mm,
            color="#1f77b4",
            linewidth=0.8,
            zorder=6,
            label="path of the centre of mass",
        )
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlim(*view)
    ax.set_ylim((low - depth) * mm, (top + 0.3 * (top - low + 1e-3)) * mm)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (mm)")
    add_grid(ax)
    _exaggeration_note(ax, figure)
    summary = describe(params)
    ax.set_title(
        f"{summary['length_m']:.3g} m of terrain, rocks: {summary['rocks']}, "
        f"RMS height {summary['rms_height_m'] * mm:.3g} mm",
        fontsize=10,
    )
    figure.tight_layout()
    return save_png(figure, path)


def _exaggeration_note(ax: Any, figure: Any) -> None:
    """The vertical exaggeration of the axes (x in m, z in mm), written in a corner."""
    figure.canvas.draw()
    (x0, x1), (z0, z1) = ax.get_xlim(), ax.get_ylim()
    box = ax.get_window_extent()
    per_m_x = box.width / (x1 - x0)
    per_m_z = box.height / ((z1 - z0) / 1e3)
    ax.text(
        0.995,
        0.02,
        f"vertical scale ×{per_m_z / per_m_x:.3g}",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=7,
        color="#555555",
    )

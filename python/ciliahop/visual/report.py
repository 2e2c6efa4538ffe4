"""A one-page HTML report of a run that opens anywhere without a network: inline CSS, the figures
as base64 PNG and the animation as a base64 GIF or MP4 data URI, in a single file.

The page shows the run (status, duration, sampling), the animation, the motion (X, Z, θ, ω over
time, as `plotting.plot_run`), the contact forces, the energy, the summary metrics, the solver
statistics and every resolved parameter with its unit.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from matplotlib.figure import Figure

from .. import _core
from .._figures import add_grid, new_figure, save_png
from .._io import atomic_path
from ..api import Result
from ..config import format_value
from ..errors import ConfigError
from ..plotting import draw_energy_audit
from ..units import format_number, unit_of
from .animate import AnimationInfo, check_animation, run_span_s, write_animation
from .scene import force_columns

__all__ = ["plot_energy", "plot_forces", "write_report"]

ANIMATION_FORMATS: tuple[str, ...] = ("gif", "mp4", "none")

_MIME = {".png": "image/png", ".gif": "image/gif", ".mp4": "video/mp4"}

# base64 is streamed in chunks of a multiple of 3 bytes, so that no chunk needs padding
_CHUNK_BYTES = 3 * 2**16


def _figure(rows: int, height_in: float) -> tuple[Figure, Any]:
    figure = new_figure(8.0, height_in, dpi=110)
    axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    for ax in axes:
        add_grid(ax)
    return figure, axes


def _finish(figure: Figure, axes: Any, t: np.ndarray, path: str | os.PathLike[str]) -> Path:
    axes[-1].set_xlabel(r"$t$ (s)")
    if len(t) > 1:
        axes[-1].set_xlim(float(t[0]), float(t[-1]))
    return save_png(figure, path)


def plot_forces(result: Result, path: str | os.PathLike[str]) -> Path | None:
    """Write a PNG of the contact forces over time: the normal force F_iz of each cilium (mN),
    the horizontal force on the robot Σ(F_ix + f_i) with its friction part Σ f_i (mN), and the
    number of cilia in contact. Returns None (and writes nothing) when the run did not record
    forces."""
    forces = force_columns(result)
    if forces is None:
        return None
    fx, fz = forces
    t = np.asarray(result["t_s"])
    n = fz.shape[1]
    rx = result.params.cilia.values("root_x_m")
    figure, axes = _figure(3, 7.5)
    colours = [_viridis(i / max(n - 1, 1)) for i in range(n)]
    for i in range(n):
        axes[0].plot(
            t,
            fz[:, i] * 1e3,
            linewidth=0.7,
            color=colours[i],
            label=f"{i}: $r_{{ix}}$ = {rx[i] * 1e3:g} mm",
        )
    axes[0].set_ylabel(r"normal $F_{iz}$ (mN)")
    axes[0].legend(fontsize=7, ncol=min(n, 4), loc="upper right", title="cilium", title_fontsize=7)
    friction = (
        np.column_stack([np.asarray(result[f"friction_force_n_{i}"]) for i in range(n)]).sum(axis=1)
        if all(f"friction_force_n_{i}" in result for i in range(n))
        else None
    )
    axes[1].plot(t, fx.sum(axis=1) * 1e3, linewidth=0.8, color="C0", label=r"$\Sigma(F_{ix}+f_i)$")
    if friction is not None:
        axes[1].plot(t, friction * 1e3, linewidth=0.8, color="C3", label=r"friction $\Sigma f_i$")
    axes[1].set_ylabel("horizontal (mN)")
    axes[1].legend(fontsize=7, loc="upper right")
    if "contacts" in result:
        axes[2].step(t, np.asarray(result["contacts"]), where="mid", linewidth=0.8, color="C2")
    axes[2].set_ylabel("cilia in contact")
    axes[2].set_ylim(-0.3, n + 0.3)
    figure.suptitle("Contact forces on the robot (eq. 6, friction eq. 7)", fontsize=10)
    return _finish(figure, axes, t, path)


def plot_energy(result: Result, path: str | os.PathLike[str]) -> Path:
    """Write a PNG of the energy over time: the electrical energy drawn and the energy
    dissipated (J, cumulative), the rotor's kinetic energy ½ J_M ω² (mJ), and the body's
    energy audit from the core's columns: works, dissipations and the change of mechanical
    energy (µJ), and the energy created (J; docs/model.md)."""
    t = np.asarray(result["t_s"])
    p = result.params
    figure, axes = _figure(4, 9.0)
    for name, label, colour in (
        ("energy_drawn_j", "drawn from the supply", "C0"),
        ("energy_dissipated_j", "dissipated", "C3"),
    ):
        if name in result:
            axes[0].plot(t, np.asarray(result[name]), linewidth=0.9, color=colour, label=label)
    axes[0].set_ylabel("energy (J)")
    axes[0].legend(fontsize=7, loc="upper left")
    if "motor_speed_rad_s" in result:
        omega = np.asarray(result["motor_speed_rad_s"])
        axes[1].plot(
            t, 0.5 * p.motor.rotor_inertia_kg_m2 * omega**2 * 1e3, linewidth=0.9, color="C1"
        )
    axes[1].set_ylabel("rotor ½$J_M\\omega^2$ (mJ)")
    if not draw_energy_audit(axes[2], axes[3], result):
        axes[2].set_ylabel("audit: not recorded")
    figure.suptitle(f"Energy ({result.contact_law} law)", fontsize=10)
    return _finish(figure, axes, t, path)


def _viridis(fraction: float) -> Any:
    from matplotlib import colormaps

    return colormaps["viridis"](0.9 * fraction)


# ---------------------------------------------------------------------------------------------
# The page.


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #222;
       max-width: 1000px; margin: 1.5em auto; padding: 0 1em; line-height: 1.4; }
h1 { font-size: 1.5em; margin-bottom: 0.1em; }
h2 { font-size: 1.15em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
p.sub { color: #555; margin-top: 0; }
.status-ok { color: #1e7e34; font-weight: bold; }
.status-failed { color: #c0392b; font-weight: bold; }
figure { margin: 0.8em 0; }
figure img, figure video { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
table { border-collapse: collapse; font-size: 0.88em; margin: 0.4em 0 1em 0; }
th, td { padding: 0.18em 0.7em; text-align: left; vertical-align: top; }
th { background: #eef2f5; }
tr:nth-child(even) td { background: #f8f9fa; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.doc { color: #555; font-size: 0.92em; min-width: 18em; }
td.val { text-align: right; min-width: 8em; max-width: 20em; }
table.params { width: 100%; }
.grid { display: flex; flex-wrap: wrap; gap: 2em; }
.note { color: #666; font-style: italic; }
code { font-size: 0.95em; }
"""


# Units by name suffix, longest first (summary and column names end in their unit).
def _rows(rows: Iterable[Iterable[tuple[str, str]]]) -> str:
    """Table rows from (text, css class) cells; the text is escaped here."""
    out = []
    for row in rows:
        cells = "".join(
            f'<td class="{cls}">{html.escape(text)}</td>'
            if cls
            else f"<td>{html.escape(text)}</td>"
            for text, cls in row
        )
        out.append(f"<tr>{cells}</tr>")
    return "\n".join(out)


def _quantity_table(values: Mapping[str, Any], *, units: bool = True) -> str:
    head = "<tr><th>quantity</th><th>value</th>" + ("<th>unit</th>" if units else "") + "</tr>"
    rows = []
    for name, value in values.items():
        row = [(name, ""), (format_number(value), "num")]
        if units:
            row.append((unit_of(name), ""))
        rows.append(row)
    return f"<table>{head}\n{_rows(rows)}</table>"


def _params_table(result: Result) -> str:
    rows = []
    for key, value, info in result.params.rows():
        if value is None and key == "cilia.root_x_m":
            shown = format_value(result.params.cilia.values("root_x_m"), full=True) + " (default)"
        else:
            shown = format_value(value, full=True)
        # the first sentence: "eq. 7" and "i = 0…n−1." do not end one, ". Table I" does
        doc = re.split(r"\.\s+(?=[A-Z])", info.doc, maxsplit=1)[0].rstrip(".")
        rows.append([(key, ""), (info.symbol, ""), (shown, "val"), (info.unit, ""), (doc, "doc")])
    head = "<tr><th>key</th><th>symbol</th><th>value</th><th>unit</th><th>meaning</th></tr>"
    return f'<table class="params">{head}\n{_rows(rows)}</table>'


def _run_table(result: Result, source: str) -> str:
    status = html.escape(result.status)
    run = [
        ("source", source),
        ("duration", f"{result.duration_s:g} s"),
        ("sampling rate", f"{result.rate_hz:g} Hz"),
        ("samples", f"{len(result):,}"),
        ("start height Z_G0", f"{result.z0_m:.9g} m"),
        ("ciliahop version", _core.__version__),
    ]
    if result.error:
        error = result.error
        where = f"t = {error.get('time_s')} s"
        run.append(("error", f"{error.get('kind')}: {error.get('message')} ({where})"))
    rows = [f'<tr><td>status</td><td class="status-{status}">{status}</td></tr>']
    rows.append(_rows([[(k, ""), (v, "")] for k, v in run]))
    return "<table>" + "\n".join(rows) + "</table>"


def _write_data_uri(out: IO[str], path: Path) -> None:
    """Stream a file into the page as base64, a chunk at a time."""
    out.write(f"data:{_MIME[path.suffix.lower()]};base64,")
    with open(path, "rb") as source:
        while chunk := source.read(_CHUNK_BYTES):
            out.write(base64.b64encode(chunk).decode("ascii"))


def _plot_ground(result: Result, path: Path) -> Path | None:
    """The terrain figure over the run's stretch of track; None on flat ground."""
    from ..terrain import body_outline_m, is_flat
    from .ground import plot_terrain

    if is_flat(result.params):
        return None
    x, z = np.asarray(result["x_m"], float), np.asarray(result["z_m"], float)
    body = body_outline_m(result.params)
    margin = float(np.ptp(body[:, 0]))  # a robot's length either side
    view = (float(x.min()) - margin, float(x.max()) + margin)
    return plot_terrain(result.params, path, view, com_path_m=(x, z))


def write_report(
    result: Result,
    path: str | os.PathLike[str],
    *,
    source: str = "simulated",
    animation: str = "gif",
    speed: float = 1.0,
    fps: float = 20.0,
    size_px: tuple[int, int] = (768, 432),
    factor: float | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    title: str | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> tuple[Path, AnimationInfo | None]:
    """Write a self-contained HTML report of a run (written under a temporary name, then
    renamed).

    Args:
        result: the run; the forces figure needs its per-cilium forces (``record_forces``).
        path: the .html file to write.
        source: where the run came from, shown on the page (a file name, or "simulated").
        animation: "gif", "mp4" (H.264, for browsers that play it) or "none".
        speed, fps, size_px, factor, start_s, end_s: the animation's options, as in
            `write_animation`.
        title: the page's title; by default one naming the duration and the drive.
        progress: called with (frames written, total) while the animation is rendered.

    Returns:
        The path written and the animation's `AnimationInfo`, its path that of the report it
        is embedded in (None without an animation).
    """
    if animation not in ANIMATION_FORMATS:
        raise ConfigError(
            f'`animation` = "{animation}": must be one of {", ".join(ANIMATION_FORMATS)}',
            key="animation",
        )
    if animation != "none":
        check_animation(
            fmt=f".{animation}",
            speed=speed,
            fps=fps,
            size_px=size_px,
            start_s=start_s,
            end_s=end_s,
            run_s=run_span_s(result),
        )
    if len(result) == 0:
        raise ConfigError("the run has no samples to report")
    from ..plotting import plot_run

    target = Path(path)
    motor = result.params.motor
    duty = f"duty {motor.duty:g}" if isinstance(motor.duty, float) else "scheduled duty"
    heading = title or (
        f"Run of {result.duration_s:g} s at {duty}, supply {motor.supply_voltage_v:g} V"
    )
    info: AnimationInfo | None = None
    with tempfile.TemporaryDirectory(prefix="ciliahop-report-") as work:
        folder = Path(work)
        plot_run(result, folder / "motion.png", title="Motion of the centre of mass and the motor")
        forces = plot_forces(result, folder / "forces.png")
        plot_energy(result, folder / "energy.png")
        ground = _plot_ground(result, folder / "terrain.png")
        if animation != "none":
            info = write_animation(
                result,
                folder / f"robot.{animation}",
                speed=speed,
                fps=fps,
                size_px=size_px,
                factor=factor,
                start_s=start_s,
                end_s=end_s,
                progress=progress,
            )
        with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8") as out:
            out.write(
                '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
                f"<title>{html.escape(heading)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
                f"<h1>{html.escape(heading)}</h1>\n"
                '<p class="sub">Ciliary micro-hopping robot (Nagaoka &amp; Yoshida, IROS 2013), '
                f"simulated with ciliahop {html.escape(_core.__version__)}.</p>\n"
                f"<h2>Run</h2>\n{_run_table(result, source)}\n"
            )
            out.write('<h2>Animation</h2>\n<figure id="animation">\n')
            if info is None:
                out.write('<p class="note">No animation was made for this report.</p>\n')
            else:
                movie = folder / f"robot.{animation}"
                if animation == "gif":
                    out.write(
                        f'<img id="animation-media" width="{info.size_px[0]}" '
                        f'height="{info.size_px[1]}" alt="animation of the robot" src="'
                    )
                    _write_data_uri(out, movie)
                    out.write('">\n')
                else:
                    out.write(
                        f'<video id="animation-media" width="{info.size_px[0]}" '
                        f'height="{info.size_px[1]}" controls autoplay loop muted '
                        'playsinline src="'
                    )
                    _write_data_uri(out, movie)
                    out.write('"></video>\n')
                out.write(
                    "<figcaption>"
                    + html.escape(
                        f"{info.frames} frames, {info.fps:g} frames/s at {info.speed:g}× real "
                        f"time, t = {info.start_s:g} to {info.end_s:g} s. Vertical motion, "
                        f"pitch and cilia deflection are exaggerated ×{info.factor:g} (every "
                        "point's height above its rest height; horizontal at true scale), so "
                        "that the pitch shows as a shear of the body. Red cilia touch the "
                        "surface (p_iz ≤ 0 in eq. 4), green arrows are the contact forces on "
                        "the robot, the black dot is the eccentric mass at the angle Ω + θ."
                    )
                    + "</figcaption>\n"
                )
            out.write("</figure>\n")
            figures = [
                (
                    "motion",
                    folder / "motion.png",
                    "X_G (mm), Z_G (mm), pitch θ (rad) and motor speed ω (rad/s) against time.",
                ),
                (
                    "forces",
                    forces,
                    (
                        "Normal force of each cilium, the horizontal force on the robot with its "
                        "friction part, and the number of cilia in contact."
                    ),
                ),
                (
                    "energy",
                    folder / "energy.png",
                    (
                        "Energy drawn from the supply and dissipated, the rotor's kinetic energy "
                        "and the body's mechanical energy."
                    ),
                ),
            ]
            if ground is not None:
                figures.insert(
                    0,
                    (
                        "terrain",
                        ground,
                        "The terrain under the run (the ground, rocks shaded, friction patches in "
                        "blue) at a stretched vertical scale, the robot at rest at its start and "
                        "the path of its centre of mass.",
                    ),
                )
            out.write("<h2>Figures</h2>\n")
            for name, png, caption in figures:
                if png is None:
                    out.write(
                        f'<p class="note" id="figure-{name}">The run did not record the contact '
                        "forces (simulate with <code>--forces</code>), so there is no forces "
                        "figure.</p>\n"
                    )
                    continue
                out.write(f'<figure id="figure-{name}"><img alt="{name} figure" src="')
                _write_data_uri(out, png)
                out.write(f'"><figcaption>{html.escape(caption)}</figcaption></figure>\n')
            out.write(
                '<div class="grid"><div>\n<h2>Summary</h2>\n'
                f"{_quantity_table(result.summary)}\n</div><div>\n<h2>Solver statistics</h2>\n"
                f"{_quantity_table(result.stats, units=False)}\n</div></div>\n"
                f"<h2>Parameters</h2>\n{_params_table(result)}\n</body>\n</html>\n"
            )
    return target, None if info is None else dataclasses.replace(info, path=target)

"""The robot drawn hopping: frames of a run rendered one at a time with matplotlib (Agg) and
streamed to a GIF (Pillow) or an MP4 (the ffmpeg binary of imageio-ffmpeg), so that no more
than one frame is held in memory however long the run.

At playback speed s and frame rate f, frame k shows the sample nearest to t = t_start + k s / f:
s = 1 is real time (the hops, about a second each, in the default robot), s = 0.01 slows the
141 Hz vibration of the eccentric mass to 1.4 turns a second.

`read_run` (`ciliahop.read_parquet`) reads back a run written by `ciliahop simulate --output
FILE.parquet`, with its parameters and summary from the file's metadata.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .. import _core
from .._io import atomic_path
from ..api import Result
from ..api import read_parquet as read_run
from ..errors import ConfigError
from ..terrain import is_flat
from .ground import draw_ground
from .scene import (
    Robot,
    State,
    cilia_geometry,
    force_columns,
    scene,
    tip_columns,
    vertical_excursion_m,
)

__all__ = [
    "FORMATS",
    "MAX_FRAMES",
    "AnimationInfo",
    "FrameRenderer",
    "check_animation",
    "frame_times",
    "open_writer",
    "read_run",
    "run_span_s",
    "sampling_rate_hz",
    "write_animation",
]

FORMATS: tuple[str, ...] = (".gif", ".mp4")

MAX_FRAMES = 20_000
"""More frames than this is a mistake in --speed or the window, not a video anyone watches."""

# GIF delays are whole hundredths of a second and browsers slow delays below 0.02 s to 0.1 s.
GIF_MAX_FPS = 50.0

# The figures and the COM trail want at least this sampling, whatever the frame rate (Hz).
MIN_RATE_HZ = 1000.0

# colours of the frame, also used by the report
CONTACT_COLOUR = "#d62728"
FREE_COLOUR = "#7f7f7f"
SLIP_COLOUR = "#ff7f0e"
FORCE_COLOUR = "#2ca02c"
TRAIL_COLOUR = "#1f77b4"
BODY_COLOUR = "#c6d4e1"


# ---------------------------------------------------------------------------------------------
# Timing.


def sampling_rate_hz(speed: float, fps: float, *, minimum_hz: float = MIN_RATE_HZ) -> float:
    """The simulation's sampling rate for frames every speed/fps simulated seconds: a whole
    multiple of fps/speed (so that every frame falls on a sample) and at least `minimum_hz`."""
    per_frame = fps / speed
    return per_frame * max(1, math.ceil(minimum_hz / per_frame - 1e-9))


def frame_count(start_s: float, end_s: float, speed: float, fps: float) -> int:
    """The number of `frame_times`, computed without allocating them."""
    count = math.floor((end_s - start_s) / (speed / fps) * (1 + 1e-12) + 1e-9) + 1
    return max(count, 0)


def frame_times(start_s: float, end_s: float, speed: float, fps: float) -> npt.NDArray[np.float64]:
    """Simulated times of the frames: start, start + speed/fps, ... up to end (inclusive)."""
    return start_s + speed / fps * np.arange(frame_count(start_s, end_s, speed, fps), dtype=float)


def _nice(value: float) -> float:
    """The largest 1, 2 or 5 × 10^k not above `value` (> 0)."""
    exponent = math.floor(math.log10(value))
    base = 10.0**exponent
    for mantissa in (5.0, 2.0, 1.0):
        if mantissa * base <= value * (1 + 1e-9):
            return mantissa * base
    return base


def _length_text(metres: float) -> str:
    if metres >= 1e-3:
        return f"{metres * 1e3:g} mm"
    if metres >= 1e-6:
        return f"{metres * 1e6:g} µm"
    return f"{metres * 1e9:g} nm"


def _force_text(newtons: float) -> str:
    if newtons >= 1.0:
        return f"{newtons:g} N"
    if newtons >= 1e-3:
        return f"{newtons * 1e3:g} mN"
    return f"{newtons * 1e6:g} µN"


# ---------------------------------------------------------------------------------------------
# Rendering.


@dataclass(frozen=True)
class AnimationInfo:
    """What `write_animation` wrote.

    Attributes:
        path: the file. frames: the number of frames. size_px: (width, height).
        fps: frames per second of playback. speed: simulated seconds per second of playback.
        factor: the vertical exaggeration drawn. start_s, end_s: the simulated window (s).
        samples_per_frame: recorded samples between two frames; below 1 frames repeat samples.
    """

    path: Path
    frames: int
    size_px: tuple[int, int]
    fps: float
    speed: float
    factor: float
    start_s: float
    end_s: float
    samples_per_frame: float


class FrameRenderer:
    """Draws frames of one run on a matplotlib figure kept for the whole animation; each
    `render` moves the artists to the state of one sample and returns the RGB pixels.

    Args:
        result: the run (columns t_s, x_m, z_m, theta_rad, motor_angle_rad; per-cilium forces
            are drawn when recorded).
        size_px: (width, height) of a frame in pixels.
        factor: vertical exaggeration; None chooses a 1-2-5 value that lifts the largest
            vertical displacement in the window to about a third of the body's height.
        speed, fps: playback speed (simulated s per s) and frames per second, for the caption.
        start_s, end_s: the simulated window animated (s); None for the run's ends.
    """

    def __init__(
        self,
        result: Result,
        *,
        size_px: tuple[int, int] = (960, 540),
        factor: float | None = None,
        speed: float = 1.0,
        fps: float = 25.0,
        start_s: float | None = None,
        end_s: float | None = None,
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if len(result) == 0:
            raise ConfigError("the run has no samples to animate")
        self.result = result
        self.robot = Robot.from_params(result.params)
        self.t = np.asarray(result["t_s"], dtype=float)
        self.speed, self.fps = float(speed), float(fps)
        self.start_s = float(self.t[0]) if start_s is None else float(start_s)
        self.end_s = float(self.t[-1]) if end_s is None else float(end_s)
        i0, i1 = self._window()
        self._i0 = i0
        self._x, self._z = np.asarray(result["x_m"], float), np.asarray(result["z_m"], float)
        self._theta = np.asarray(result["theta_rad"], float)
        self._motor_angle = np.asarray(result["motor_angle_rad"], float)
        zeros = np.zeros_like(self.t)
        self._motor_speed = (
            np.asarray(result["motor_speed_rad_s"], float)
            if "motor_speed_rad_s" in result
            else zeros
        )
        self._forces = force_columns(result)
        self._tips = tip_columns(result)
        self._law = result.params.contact.law
        self._anchored = self._law == "anchored"
        if self._anchored and self._tips is None:
            raise ConfigError(
                "the run has no per-cilium tips: the anchored law's tips are tracked by the core "
                "and recorded with the forces (`simulate --forces`, `record_forces=True`)",
                key="record_forces",
            )
        # on a terrain, heights are drawn from the ground under the centre of mass
        self._terrain = not is_flat(result.params)
        self._ground = (
            np.asarray(
                _core.terrain_profile(result.params.to_core_dict(), self._x.tolist())["z_m"],
                dtype=float,
            )
            if self._terrain
            else np.zeros_like(self._x)
        )
        excursion = vertical_excursion_m(
            self.robot, self._z[i0:i1] - self._ground[i0:i1], self._theta[i0:i1]
        )
        body_height = float(np.ptp(self.robot.outline_m[:, 1]))
        if factor is None and self._terrain:
            factor = 1.0  # the terrain's relief and the climb over it at their true scale
        elif factor is None:
            factor = _nice(body_height / 3 / excursion) if excursion > 0 else 1.0
            factor = min(max(factor, 1.0), 1e6)
        self.factor = float(factor)

        width, height = size_px
        self.size_px = (int(width), int(height))
        dpi = 100.0
        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self._font = max(6.0, 10.0 * height / 540.0)
        self._background: Any = None
        self._build(i0, i1, excursion)

    # -- layout --------------------------------------------------------------------------------

    def _window(self) -> tuple[int, int]:
        i0 = int(np.searchsorted(self.t, self.start_s - 1e-12, side="left"))
        i1 = int(np.searchsorted(self.t, self.end_s + 1e-12, side="right"))
        return min(i0, len(self.t) - 1), max(i1, i0 + 1)

    def _build(self, i0: int, i1: int, excursion: float) -> None:
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Polygon

        fig, robot, font = self.figure, self.robot, self._font
        fig.patch.set_facecolor("white")
        scene_box = (0.04, 0.315, 0.92, 0.545)  # left, bottom, width, height (figure fraction)
        ax = fig.add_axes(scene_box)
        strip = fig.add_axes((0.08, 0.08, 0.88, 0.14))
        self.ax, self.strip = ax, strip

        # The scene's window: the same scale in x and z (the exaggeration is in the points).
        w_px, h_px = self.size_px[0] * scene_box[2], self.size_px[1] * scene_box[3]
        outline_x = robot.outline_m[:, 0]
        tips_x = robot.rest_tip_m[:, 0]
        left = min(float(outline_x.min()), float(tips_x.min()))
        right = max(float(outline_x.max()), float(tips_x.max()))
        length = right - left
        top_rest = robot.rest_height_m + float(robot.outline_m[:, 1].max())
        drawn_top = top_rest + self.factor * excursion
        ground = 0.12 * top_rest
        needed_h = ground + 1.12 * drawn_top
        # a robot thrown far off the surface is followed rather than shrunk to a dot
        shown_h = min(needed_h, 2.5 * (ground + 1.12 * top_rest))
        span_x = float(np.ptp(self._x[i0:i1])) + length
        view_w = max(1.5 * length, shown_h * w_px / h_px)
        self.follow_x = span_x + 0.2 * length > view_w * 1.6
        if not self.follow_x:
            view_w = max(view_w, span_x + 0.3 * length)
        view_h = view_w * h_px / w_px
        self.view = (view_w, view_h)
        self._robot_centre = 0.5 * (left + right)
        self._x_fixed = float(self._x[i0:i1].min() + self._x[i0:i1].max()) / 2 + self._robot_centre
        self._bottom = -ground
        self.follow_z = needed_h > view_h * (1 + 1e-9)
        if self._terrain and np.ptp(self._ground[i0:i1]) > 0:
            self.follow_z = True  # the view rides on the ground under the robot
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("C")
        ax.tick_params(labelsize=font * 0.8, left=False, labelleft=False)
        ax.xaxis.set_major_formatter(_millimetre_ticks())
        ax.set_xlabel("X (mm, true scale)", fontsize=font * 0.8, labelpad=1)
        for side in ("top", "right", "left"):
            ax.spines[side].set_visible(False)
        reach = max(view_w, length)
        x_lo, x_hi = float(self._x[i0:i1].min()), float(self._x[i0:i1].max())
        draw_ground(ax, self.result.params, x_lo - reach, x_hi + reach, labels=False)

        n = robot.count
        self.trail = Line2D([], [], color=TRAIL_COLOUR, linewidth=1.4, zorder=9)
        ax.add_line(self.trail)
        self.body = Polygon(
            robot.outline_m,
            closed=True,
            facecolor=BODY_COLOUR,
            edgecolor="#34495e",
            linewidth=1.2,
            zorder=3,
        )
        ax.add_patch(self.body)
        self.cilia = LineCollection(
            [np.zeros((2, 2)) for _ in range(n)], linewidths=2.2, zorder=4, capstyle="round"
        )
        ax.add_collection(self.cilia)
        self.root_dots = Line2D(
            [], [], linestyle="none", marker="o", markersize=font * 0.35, color="#34495e", zorder=5
        )
        ax.add_line(self.root_dots)
        self.orbit = Circle(
            (0, 0),
            robot.eccentric_radius_m,
            fill=False,
            edgecolor="#5d6d7e",
            linewidth=0.8,
            linestyle=(0, (2, 2)),
            zorder=6,
        )
        ax.add_patch(self.orbit)
        self.arm = Line2D([], [], color="black", linewidth=1.2, zorder=7)
        self.mass = Line2D(
            [], [], linestyle="none", marker="o", markersize=font * 0.7, color="black", zorder=8
        )
        ax.add_line(self.arm)
        ax.add_line(self.mass)
        self.com = Line2D(
            [],
            [],
            linestyle="none",
            marker="+",
            markersize=font * 0.9,
            markeredgewidth=1.2,
            color="#34495e",
            zorder=8,
        )
        ax.add_line(self.com)

        # Forces: one scale for the whole window, so that arrows compare across frames.
        self.metres_per_newton = 0.0
        self.quiver = None
        handles = [
            Line2D([], [], color=FREE_COLOUR, linewidth=2.2, label="cilium in the air"),
            Line2D(
                [],
                [],
                color=CONTACT_COLOUR,
                linewidth=2.2,
                label="tip on the surface, stuck"
                if self._anchored
                else "cilium in contact (p$_{iz}$ ≤ 0)",
            ),
        ]
        if self._anchored:
            handles.append(Line2D([], [], color=SLIP_COLOUR, linewidth=2.2, label="tip sliding"))
        if self._forces is not None:
            fx, fz = self._forces
            magnitude = float(np.max(np.hypot(fx[i0:i1], fz[i0:i1]))) if i1 > i0 else 0.0
            if magnitude > 0:
                reference = _nice(magnitude)
                self.metres_per_newton = 0.22 * view_h / magnitude
                self.force_reference_n = reference
                self.quiver = ax.quiver(
                    np.zeros(n),
                    np.zeros(n),
                    np.zeros(n),
                    np.zeros(n),
                    angles="xy",
                    scale_units="xy",
                    scale=1.0 / self.metres_per_newton,
                    color=FORCE_COLOUR,
                    width=0.0035,
                    headwidth=3.5,
                    headlength=4.0,
                    minlength=0.0,
                    zorder=9,
                )
                handles.append(
                    Line2D(
                        [],
                        [],
                        color=FORCE_COLOUR,
                        linewidth=2.0,
                        marker=">",
                        markersize=font * 0.5,
                        label="contact force on the robot",
                    )
                )
        handles += [
            Line2D([], [], color=TRAIL_COLOUR, linewidth=1.0, label="path of the COM +"),
            Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                color="black",
                markersize=font * 0.6,
                label="eccentric mass, angle Ω+θ",
            ),
        ]
        fig.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, 0.935),
            ncol=len(handles),
            fontsize=font * 0.75,
            frameon=False,
            handlelength=1.6,
            columnspacing=1.2,
        )

        # Scale bars, placed in the view's top-right corner at each frame.
        bar_true = _nice(0.14 * view_h / self.factor)
        self.bar_true_m = bar_true
        self.scale_text = ax.text(
            0,
            0,
            f"{_length_text(bar_true)}\nvertical\nmotion",
            fontsize=font * 0.7,
            ha="right",
            va="center",
            zorder=10,
        )
        self.scale_bar = Line2D([], [], color="black", linewidth=1.5, zorder=10)
        ax.add_line(self.scale_bar)
        self.force_bar = None
        if self.quiver is not None:
            self.force_bar = Line2D([], [], color=FORCE_COLOUR, linewidth=2.0, zorder=10)
            ax.add_line(self.force_bar)
            self.force_text = ax.text(
                0,
                0,
                _force_text(self.force_reference_n) + "\nforce",
                fontsize=font * 0.7,
                color=FORCE_COLOUR,
                ha="right",
                va="center",
                zorder=10,
            )
        elif self._forces is None:
            ax.text(
                0.99,
                0.02,
                "forces not recorded",
                transform=ax.transAxes,
                ha="right",
                va="bottom",
                fontsize=font * 0.7,
                color="#555555",
            )

        # Captions: the clock, the playback, the exaggeration.
        step = self.speed / self.fps
        self._digits = min(9, max(2, 1 - math.floor(math.log10(step)))) if step > 0 else 3
        self.clock = fig.text(
            0.015,
            0.975,
            "",
            fontsize=font * 1.35,
            weight="bold",
            va="top",
            ha="left",
            family="monospace",
        )
        fig.text(
            0.30,
            0.975,
            f"{self._law} law, playback {self.speed:g}× real time, {self.fps:g} frames/s",
            fontsize=font * 0.85,
            va="top",
            ha="left",
        )
        fig.text(
            0.985,
            0.975,
            f"vertical motion and deflection ×{self.factor:g}",
            fontsize=font * 0.95,
            va="top",
            ha="right",
            weight="bold",
            color="#8e44ad",
        )
        self.motor_text = ax.text(
            0.01,
            0.02,
            "",
            transform=ax.transAxes,
            ha="left",
            va="bottom",
            fontsize=font * 0.7,
            color="#555555",
        )

        # The strip chart: true height of the lowest tip, contact shaded, a cursor at t.
        t = self.t[i0:i1]
        if "clearance_m" in self.result:
            clearance = np.asarray(self.result["clearance_m"], float)[i0:i1]
        else:
            clearance = self._lowest_tips(i0, i1)
        stride = max(1, len(t) // 20000)
        scale, unit = (1e3, "mm") if float(np.max(np.abs(clearance))) > 5e-3 else (1e6, "µm")
        strip.plot(t[::stride], clearance[::stride] * scale, color=TRAIL_COLOUR, linewidth=0.8)
        strip.axhline(0.0, color="#6b5a3a", linewidth=0.8)
        if "contacts" in self.result:
            touching = np.asarray(self.result["contacts"])[i0:i1] > 0
            low = min(0.0, float(clearance.min()) * scale)
            high = max(float(clearance.max()) * scale, 1e-3)
            strip.fill_between(
                t[::stride],
                low,
                high,
                where=touching[::stride],
                color=CONTACT_COLOUR,
                alpha=0.25,
                linewidth=0,
                step="mid",
            )
        strip.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1e-9)
        strip.set_ylabel(f"lowest tip\n({unit}, true)", fontsize=font * 0.7)
        strip.set_xlabel("t (s); shaded: in contact", fontsize=font * 0.7, labelpad=1)
        strip.tick_params(labelsize=font * 0.7)
        strip.grid(True, linewidth=0.3)
        self.cursor = strip.axvline(float(t[0]), color="black", linewidth=1.0)

    def _lowest_tips(self, i0: int, i1: int) -> npt.NDArray[np.float64]:
        """The lowest tip's height at samples i0..i1 (m)."""
        if self._tips is not None:
            return self._tips[0][i0:i1, :, 1].min(axis=1)  # the core's tips above the surface
        z, theta = self._z[i0:i1], self._theta[i0:i1]
        return cilia_geometry(self.robot, np.zeros_like(z), z, theta)["tip_z_m"].min(axis=1)

    # -- frames --------------------------------------------------------------------------------

    def index_at(self, t_s: float) -> int:
        """The sample nearest to time t_s."""
        j = int(np.searchsorted(self.t, t_s))
        if j <= 0:
            return 0
        if j >= len(self.t):
            return len(self.t) - 1
        return j if self.t[j] - t_s < t_s - self.t[j - 1] else j - 1

    def draw(self, state: State) -> None:
        """Move every artist to `state` and render the canvas."""
        i = self.index_at(state.t_s)
        ground = float(self._ground[i])
        geometry = scene(self.robot, state, self.factor, ground)
        ax, view_w, view_h = self.ax, *self.view
        centre = state.x_m + self._robot_centre if self.follow_x else self._x_fixed
        bottom = self._bottom + ground
        if self.follow_z:
            bottom = max(bottom, float(geometry.com[1]) - 0.5 * view_h)
        ax.set_xlim(centre - view_w / 2, centre + view_w / 2)
        ax.set_ylim(bottom, bottom + view_h)

        self.body.set_xy(geometry.outline)
        segments = np.stack([geometry.roots, geometry.tips], axis=1)
        self.cilia.set_segments(list(segments))
        self.cilia.set_colors(
            [
                SLIP_COLOUR if slip else CONTACT_COLOUR if c else FREE_COLOUR
                for c, slip in zip(geometry.in_contact, geometry.sliding, strict=True)
            ]
        )
        self.root_dots.set_data(geometry.roots[:, 0], geometry.roots[:, 1])
        self.orbit.set_center(tuple(geometry.shaft))
        self.arm.set_data(
            [geometry.shaft[0], geometry.mass[0]], [geometry.shaft[1], geometry.mass[1]]
        )
        self.mass.set_data([geometry.mass[0]], [geometry.mass[1]])
        self.com.set_data([geometry.com[0]], [geometry.com[1]])
        if self.quiver is not None:
            force = (
                geometry.force_n
                if geometry.force_n is not None
                else np.zeros((self.robot.count, 2))
            )
            self.quiver.set_offsets(geometry.tips)
            self.quiver.set_UVC(force[:, 0], force[:, 1])

        # the COM's drawn path up to now
        j0 = self._i0
        stride = max(1, (i + 1 - j0) // 4000)
        xs = self._x[j0 : i + 1 : stride]
        rest = self.robot.rest_height_m + self._ground[j0 : i + 1 : stride]
        zs = rest + self.factor * (self._z[j0 : i + 1 : stride] - rest)
        self.trail.set_data(np.append(xs, state.x_m), np.append(zs, geometry.com[1]))

        # scale bars, pinned to the view's top-right corner
        x_bar = centre + view_w / 2 - 0.02 * view_w
        z_top = bottom + 0.97 * view_h
        drawn = self.bar_true_m * self.factor
        self.scale_bar.set_data([x_bar, x_bar], [z_top - drawn, z_top])
        self.scale_text.set_position((x_bar - 0.008 * view_w, z_top - drawn / 2))
        if self.force_bar is not None:
            x_f = x_bar - 0.11 * view_w
            length = self.force_reference_n * self.metres_per_newton
            self.force_bar.set_data([x_f, x_f], [z_top - length, z_top])
            self.force_text.set_position((x_f - 0.008 * view_w, z_top - length / 2))

        self.clock.set_text(f"t = {state.t_s:.{self._digits}f} s")
        turns = abs(state.motor_speed_rad_s) * self.speed / self.fps / (2 * math.pi)
        self.motor_text.set_text(
            f"motor {abs(state.motor_speed_rad_s) / (2 * math.pi):.0f} Hz: {turns:.1f} turns "
            "between frames, the mass's drawn angle is aliased (slow the playback to see it turn)"
            if turns > 0.25
            else ""
        )
        self.cursor.set_xdata([state.t_s, state.t_s])
        self._blit()

    def _moving(self) -> list[Any]:
        moving = [
            self.trail,
            self.body,
            self.cilia,
            self.root_dots,
            self.orbit,
            self.arm,
            self.mass,
            self.com,
            self.scale_bar,
            self.scale_text,
            self.motor_text,
        ]
        if self.quiver is not None:
            moving.append(self.quiver)
        if self.force_bar is not None:
            moving += [self.force_bar, self.force_text]
        # drawn one by one, so in the order of their zorder as a full draw would
        return [*sorted(moving, key=lambda a: a.get_zorder()), self.clock, self.cursor]

    def _blit(self) -> None:
        # Text is most of the drawing time: the legend, captions, strip chart and (with a fixed
        # camera) the scene's axes are drawn once, and each frame draws only what moves on a
        # copy of them.
        moving = self._moving()
        follow = self.follow_x or self.follow_z
        if self._background is None:
            for artist in moving:
                artist.set_animated(True)
            self.ax.set_visible(not follow)
            self.canvas.draw()
            self.ax.set_visible(True)
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        self.canvas.restore_region(self._background)
        if follow:
            self.figure.draw_artist(self.ax)  # ticks and ground move with the camera
        for artist in moving:
            self.figure.draw_artist(artist)

    def pixels(self) -> npt.NDArray[np.uint8]:
        """The last drawn frame, (height, width, 3) uint8 RGB."""
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def state(self, index: int) -> State:
        """The state of sample `index` (from arrays held once, not per frame)."""
        return State(
            t_s=float(self.t[index]),
            x_m=float(self._x[index]),
            z_m=float(self._z[index]),
            theta_rad=float(self._theta[index]),
            motor_angle_rad=float(self._motor_angle[index]),
            motor_speed_rad_s=float(self._motor_speed[index]),
            force_x_n=None if self._forces is None else self._forces[0][index],
            force_z_n=None if self._forces is None else self._forces[1][index],
            tip_m=None if self._tips is None else self._tips[0][index],
            mode=None if self._tips is None else self._tips[1][index],
        )

    def render(self, index: int) -> npt.NDArray[np.uint8]:
        """Draw sample `index` and return its pixels."""
        self.draw(self.state(index))
        return self.pixels()

    def frames(self, times_s: npt.NDArray[np.float64]) -> Iterator[npt.NDArray[np.uint8]]:
        """The frames at the given simulated times, rendered one at a time."""
        for t_s in times_s:
            yield self.render(self.index_at(float(t_s)))

    def to_pixels(self, x_m: float, z_m: float) -> tuple[float, float]:
        """Pixel (column, row from the top) of a drawn world point in the last frame."""
        col, row_up = self.ax.transData.transform((x_m, z_m))
        return float(col), float(self.size_px[1] - row_up)


def _millimetre_ticks() -> Any:
    """Axis ticks of metres shown in mm."""
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda value, _pos: f"{value * 1e3:g}")


# ---------------------------------------------------------------------------------------------
# Writers.


class FrameWriter(Protocol):
    def write(self, frame: npt.NDArray[np.uint8]) -> None: ...

    def close(self) -> None: ...


class GifWriter:
    """An animated GIF written frame by frame: a global palette taken from the first frame
    (which shows every colour, in its legend), and each later frame stored as the rectangle
    that changed, its unchanged pixels transparent over the previous frame."""

    _TRANSPARENT = 255

    def __init__(self, path: Path, size_px: tuple[int, int], fps: float) -> None:
        self.file = open(path, "wb")  # noqa: SIM115 - held open across frames, closed by close()
        self.size_px = size_px
        self.fps = fps
        self.count = 0
        self._palette: Any = None
        self._previous: npt.NDArray[np.uint8] | None = None

    def _delay_cs(self, k: int) -> int:
        # whole hundredths of a second, rounded so that the total keeps to the frame rate
        return max(2, round(100 * (k + 1) / self.fps) - round(100 * k / self.fps))

    def write(self, frame: npt.NDArray[np.uint8]) -> None:
        from PIL import GifImagePlugin, Image

        image = Image.fromarray(np.ascontiguousarray(frame), "RGB")
        if self._palette is None:
            self._start(image)
        indexed = image.quantize(palette=self._palette, dither=Image.Dither.NONE)
        pixels = np.asarray(indexed)
        offset = (0, 0)
        info: dict[str, Any] = {"duration": 10 * self._delay_cs(self.count), "disposal": 1}
        if self._previous is not None:
            changed = pixels != self._previous
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if rows.size == 0:
                rows, cols = np.array([0]), np.array([0])  # keep the frame: its delay counts
            r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
            patch = pixels[r0:r1, c0:c1].copy()
            patch[~changed[r0:r1, c0:c1]] = self._TRANSPARENT
            indexed = Image.fromarray(patch, "P")
            indexed.putpalette(self._palette_bytes)
            offset = (c0, r0)
            info["transparency"] = self._TRANSPARENT
        self._previous = pixels
        for chunk in GifImagePlugin.getdata(indexed, offset, **info):
            self.file.write(chunk)
        self.count += 1

    def _start(self, first: Any) -> None:
        from PIL import Image

        sample = first.quantize(colors=self._TRANSPARENT, method=Image.Quantize.MEDIANCUT)
        colours = (sample.getpalette() or [0, 0, 0])[: 3 * self._TRANSPARENT]
        while len(colours) < 3 * self._TRANSPARENT:
            colours += colours[:3]
        # the transparent slot holds a colour no frame uses, so quantize never picks it
        self._palette_bytes = bytes([*colours, 255, 0, 255])
        self._palette = Image.new("P", (1, 1))
        self._palette.putpalette(self._palette_bytes)
        w, h = self.size_px
        header = (
            b"GIF89a"
            + w.to_bytes(2, "little")
            + h.to_bytes(2, "little")
            + bytes([0xF7, 0, 0])  # global table of 256 colours
            + self._palette_bytes
            + b"!\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"  # loop forever
        )
        self.file.write(header)

    def close(self) -> None:
        if not self.file.closed:
            self.file.write(b";")
            self.file.close()


class Mp4Writer:
    """An H.264 MP4 (yuv420p, playable in browsers) piped frame by frame to the ffmpeg binary
    shipped by imageio-ffmpeg."""

    def __init__(self, path: Path, size_px: tuple[int, int], fps: float) -> None:
        import imageio_ffmpeg

        self.count = 0
        self._writer = imageio_ffmpeg.write_frames(
            str(path),
            size_px,
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=2,  # yuv420p needs even sizes only; no rescaling
            ffmpeg_log_level="error",
            # the path may be a temporary name without the .mp4 extension
            output_params=["-f", "mp4", "-crf", "23", "-movflags", "+faststart"],
        )
        self._writer.send(None)

    def write(self, frame: npt.NDArray[np.uint8]) -> None:
        self._writer.send(np.ascontiguousarray(frame))
        self.count += 1

    def close(self) -> None:
        self._writer.close()


def open_writer(path: Path, fmt: str, size_px: tuple[int, int], fps: float) -> FrameWriter:
    """A frame writer for `fmt` (".gif" or ".mp4") writing to `path`."""
    if fmt == ".gif":
        return GifWriter(path, size_px, fps)
    if fmt == ".mp4":
        return Mp4Writer(path, size_px, fps)
    raise ConfigError(f'"{fmt}" is not an animation format; use {" or ".join(FORMATS)}')


# ---------------------------------------------------------------------------------------------
# The whole animation.


def check_animation(
    *,
    fmt: str,
    speed: float,
    fps: float,
    size_px: tuple[int, int],
    start_s: float | None,
    end_s: float | None,
    run_s: tuple[float, float],
) -> tuple[float, float, int]:
    """Refuse, before any simulation or rendering, arguments that cannot make a sensible
    animation of a run spanning `run_s` = (first, last sample time); returns the window
    (start_s, end_s) and the number of frames."""
    for name, value, unit in (("speed", speed, "simulated s per s"), ("fps", fps, "frames/s")):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(
                f"`{name}` = {value!r}: must be a finite number > 0 ({unit})", key=name
            )
    if fmt not in FORMATS:
        raise ConfigError(
            f'`format` = "{fmt}": not an animation format; use {" or ".join(FORMATS)}', key="format"
        )
    if fmt == ".gif" and fps > GIF_MAX_FPS:
        raise ConfigError(
            f"`fps` = {fps:g}: a GIF plays at most {GIF_MAX_FPS:g} frames/s (its delays are whole "
            "hundredths of a second, and browsers slow shorter ones); use an MP4 or a lower rate",
            key="fps",
        )
    width, height = size_px
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ConfigError(
            f"`size` = {width}x{height}: each side must be 16 to 4096 pixels", key="size"
        )
    if fmt == ".mp4" and (width % 2 or height % 2):
        raise ConfigError(
            f"`size` = {width}x{height}: an MP4 (yuv420p) needs even width and height", key="size"
        )
    first, last = run_s
    start = first if start_s is None else float(start_s)
    end = last if end_s is None else float(end_s)
    for name, value in (("start_s", start), ("end_s", end)):
        if not (math.isfinite(value) and first - 1e-12 <= value <= last + 1e-12):
            raise ConfigError(
                f"`{name}` = {value:g}: must lie within the run, {first:g} to {last:g} s", key=name
            )
    if end < start:
        raise ConfigError(f"`end_s` = {end:g}: before `start_s` = {start:g} s", key="end_s")
    count = frame_count(start, end, speed, fps)
    if count > MAX_FRAMES:
        minutes = count / fps / 60
        raise ConfigError(
            f"`speed` = {speed:g}: {end - start:g} s of the run at {fps:g} frames/s makes "
            f"{count:,} frames ({minutes:.1f} min of video), more than {MAX_FRAMES:,}; raise the "
            "speed or animate a shorter window",
            key="speed",
        )
    return start, end, count


def run_span_s(result: Result) -> tuple[float, float]:
    """The times of a run's first and last samples (s)."""
    if len(result) == 0:
        raise ConfigError("the run has no samples to animate")
    t = result["t_s"]
    return float(t[0]), float(t[-1])


def write_animation(
    result: Result,
    path: str | os.PathLike[str],
    *,
    speed: float = 1.0,
    fps: float = 25.0,
    size_px: tuple[int, int] = (960, 540),
    factor: float | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> AnimationInfo:
    """Write an animation of a run, GIF or MP4 by the extension of `path`, rendering each frame
    as it is written. The file appears only once complete (written under a temporary name).

    Args:
        result: the run; per-cilium forces are drawn when it recorded them.
        path: the .gif or .mp4 to write.
        speed: simulated seconds per second of playback (1 real time; 0.01 shows the 141 Hz
            vibration). fps: frames per second of playback (GIF: at most 50).
        size_px: (width, height) of the frames (even for MP4).
        factor: vertical exaggeration (see `scene`); None picks one from the motion.
        start_s, end_s: the simulated window to animate (s); None for the run's ends.
        progress: called with (frames written, total) after each frame.

    Returns:
        An `AnimationInfo`: the frame count, size, exaggeration and window.
    """
    target = Path(path)
    fmt = target.suffix.lower()
    start, end, total = check_animation(
        fmt=fmt,
        speed=speed,
        fps=fps,
        size_px=size_px,
        start_s=start_s,
        end_s=end_s,
        run_s=run_span_s(result),
    )
    if factor is not None and not (math.isfinite(factor) and factor >= 1):
        raise ConfigError(f"`factor` = {factor!r}: must be a finite number ≥ 1", key="factor")
    times = frame_times(start, end, speed, fps)
    renderer = FrameRenderer(
        result, size_px=size_px, factor=factor, speed=speed, fps=fps, start_s=start, end_s=end
    )
    count = 0
    with atomic_path(target) as tmp:
        writer = open_writer(tmp, fmt, renderer.size_px, fps)
        try:
            for frame in renderer.frames(times):
                writer.write(frame)
                count += 1
                if progress is not None:
                    progress(count, total)
        finally:
            writer.close()
    rate = result.rate_hz if result.rate_hz > 0 else 1.0
    return AnimationInfo(
        path=target,
        frames=count,
        size_px=renderer.size_px,
        fps=float(fps),
        speed=float(speed),
        factor=renderer.factor,
        start_s=start,
        end_s=end,
        samples_per_frame=rate * speed / fps,
    )

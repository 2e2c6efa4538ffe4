"""`ciliahop animate`, `report`: the robot drawn hopping, and a one-page HTML report of a run."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click
from click.core import ParameterSource

from .._io import partial_path
from ..errors import ConfigError
from ._common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    check_output_path,
    config_options,
    fail,
    load_from_options,
    make_parent,
    reports_errors,
    simulate_with_progress,
    stderr_console,
    stdout_console,
)

F = TypeVar("F", bound=Callable[..., Any])

# Defaults, shared by the options and their help.
DURATION_S = 10.0
SPEED = 1.0


def _number(
    option: str,
    text: str | None,
    *,
    minimum: float | None = None,
    strict: bool = True,
    unit: str = "",
) -> float | None:
    """The float of an option's text, or one line on stderr and exit 2."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        fail(f"{option} {text!r}: not a number{unit}")
    bound = "" if minimum is None else (f" > {minimum:g}" if strict else f" ≥ {minimum:g}")
    ok = math.isfinite(value) and (
        minimum is None or (value > minimum if strict else value >= minimum)
    )
    if not ok:
        fail(f"{option} {text}: must be a finite number{bound}{unit}")
    return value


def _size(text: str) -> tuple[int, int]:
    width, x, height = text.lower().partition("x")
    if not (x and width.strip().isdigit() and height.strip().isdigit()):
        fail(f"--size {text!r}: not of the form WIDTHxHEIGHT in pixels (e.g. 960x540)")
    return int(width), int(height)


def _factor(text: str) -> float | None:
    if text.strip().lower() == "auto":
        return None
    return _number("--exaggerate", text, minimum=1.0, strict=False, unit=" (or auto)")


def animation_options(*, fps: float, size: str) -> Callable[[F], F]:
    """The run and playback options shared by `animate` and `report`."""

    def decorate(command: F) -> F:
        options = [
            click.option(
                "--duration",
                "duration",
                metavar="SECONDS",
                default=None,
                help=f"Simulated time (s). [default: {DURATION_S:g}]",
            ),
            click.option(
                "--from",
                "source",
                metavar="FILE.parquet",
                type=click.Path(path_type=Path),
                help=(
                    "Use a run saved by `ciliahop simulate --output FILE.parquet` (its "
                    "parameters come from the file) instead of simulating one; not with "
                    "--config, --set, --preset or --duration."
                ),
            ),
            click.option(
                "--speed",
                "speed",
                metavar="FACTOR",
                default=str(SPEED),
                show_default=True,
                help=(
                    "Playback speed, simulated seconds per second of video: 1 is real time and "
                    "shows the hops (about a second each); 0.01 slows the 141 Hz vibration "
                    "enough to see the eccentric mass turn (use it with a short --duration or "
                    "--start/--end window). Frames sample the run every speed/fps seconds."
                ),
            ),
            click.option(
                "--fps",
                "fps",
                metavar="FRAMES/S",
                default=f"{fps:g}",
                show_default=True,
                help="Frames per second of the video (at most 50 for a GIF).",
            ),
            click.option(
                "--exaggerate",
                "exaggerate",
                metavar="FACTOR|auto",
                default="auto",
                show_default=True,
                help=(
                    "Scale every point's vertical displacement from its rest height by FACTOR "
                    "(the hop, the pitch and the cilia deflection; x stays true), shown on each "
                    "frame. auto lifts the largest displacement in the window to a third of the "
                    "body's height, rounded to 1, 2 or 5 × 10^k."
                ),
            ),
            click.option(
                "--start",
                "start",
                metavar="SECONDS",
                default=None,
                help="Animate from this simulated time (s). [default: the run's start]",
            ),
            click.option(
                "--end",
                "end",
                metavar="SECONDS",
                default=None,
                help="Animate up to this simulated time (s). [default: the run's end]",
            ),
            click.option(
                "--size",
                "size",
                metavar="WxH",
                default=size,
                show_default=True,
                help="Frame size in pixels (even for MP4).",
            ),
        ]
        for option in reversed(options):
            command = option(command)
        return config_options(command)

    return decorate


def _load_run(
    *,
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duration: str | None,
    source: Path | None,
    speed: float,
    fps: float,
    check: Callable[[tuple[float, float]], None],
    record_forces: bool = True,
) -> tuple[Any, str, str | None]:
    """The run to show: read from --from, or simulated at a rate fitting the frames. Returns
    (result, source label, failure message or None)."""
    from ..visual.animate import read_run, sampling_rate_hz

    ctx = click.get_current_context()
    if source is not None:
        given = [
            f"--{name}"
            for name in ("preset", "config", "set", "duration")
            if ctx.get_parameter_source(name if name != "set" else "sets")
            == ParameterSource.COMMANDLINE
        ]
        if given:
            fail(
                f"--from {source}: the run and its parameters come from the file; "
                f"{', '.join(given)} cannot be combined with it"
            )
        if source.suffix.lower() != ".parquet":
            shown = f'"{source.suffix}"' if source.suffix else "no extension"
            fail(
                f"--from {source}: {shown} is not a run file; give the .parquet written by "
                "`ciliahop simulate --output FILE.parquet` (a CSV has no parameters)"
            )
        try:
            result = read_run(source)
        except ConfigError as err:
            fail(f"--from {err}")
        check(_span(result))
        return result, source.name, None

    duration_s = _number("--duration", duration, minimum=0.0, unit=" (s)")
    duration_s = DURATION_S if duration_s is None else duration_s
    check((0.0, duration_s))
    params = load_from_options(preset, config, sets)
    rate_hz = sampling_rate_hz(speed, fps)
    result, failure = simulate_with_progress(
        params, duration_s, rate_hz=rate_hz, record_forces=record_forces
    )
    if failure is not None:
        code = EXIT_INTERRUPTED if failure.kind == "Interrupted" else EXIT_FAILED
        if len(result) < 2:
            fail(str(failure), code=code)
        return result, "simulated", str(failure)
    return result, "simulated", None


def _span(result: Any) -> tuple[float, float]:
    from ..visual.animate import run_span_s

    try:
        return run_span_s(result)
    except ConfigError as err:
        fail(str(err))


def _clip_window(opts: dict[str, Any], result: Any, failure: str) -> None:
    """After a numerical failure, animate what was computed: the window ends at the last
    sample."""
    last = float(result["t_s"][-1])
    if opts["start_s"] is not None and opts["start_s"] > last:
        fail(f"{failure} (nothing computed after --start {opts['start_s']:g} s)")
    if opts["end_s"] is not None:
        opts["end_s"] = min(opts["end_s"], last)


def _frame_progress(label: str) -> Callable[[int, int], None]:
    """A rich progress bar of frames on stderr, on a terminal only."""
    console = stderr_console()
    state: dict[str, Any] = {}

    def update(done: int, total: int) -> None:
        if not console.is_terminal:
            return
        if "bar" not in state:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            state["bar"] = Progress(
                TextColumn(label),
                BarColumn(),
                MofNCompleteColumn(),
                console=console,
                transient=True,
            )
            state["bar"].start()
            state["task"] = state["bar"].add_task(label, total=total)
        state["bar"].update(state["task"], completed=done)
        if done >= total:
            state["bar"].stop()

    return update


def _rate_note(result: Any, speed: float, fps: float) -> None:
    per_frame = fps / speed
    if result.rate_hz < per_frame * (1 - 1e-9):
        click.echo(
            f"note: the run is sampled at {result.rate_hz:g} Hz, fewer than the {per_frame:g} "
            f"frames per simulated second of --speed {speed:g} at --fps {fps:g}, so frames "
            f"repeat samples; re-run `ciliahop simulate` with --rate {per_frame:g} or more",
            err=True,
        )


def _options(
    speed: str, fps: str, exaggerate: str, start: str | None, end: str | None, size: str
) -> dict[str, Any]:
    return {
        "speed": _number("--speed", speed, minimum=0.0, unit=" (simulated s per s)"),
        "fps": _number("--fps", fps, minimum=0.0, unit=" (frames/s)"),
        "factor": _factor(exaggerate),
        "start_s": _number("--start", start, unit=" (s)"),
        "end_s": _number("--end", end, unit=" (s)"),
        "size_px": _size(size),
    }


# the library's argument names and the options that set them
_FLAGS = {
    "speed": "--speed",
    "fps": "--fps",
    "size": "--size",
    "start_s": "--start",
    "end_s": "--end",
    "format": "--output",
}


def _checker(fmt: str, opts: dict[str, Any]) -> Callable[[tuple[float, float]], None]:
    """Check the playback options against a run spanning run_s = (first, last time), before
    any simulation or rendering."""
    from ..visual.animate import check_animation

    def check(run_s: tuple[float, float]) -> None:
        try:
            check_animation(
                fmt=fmt,
                speed=opts["speed"],
                fps=opts["fps"],
                size_px=opts["size_px"],
                start_s=opts["start_s"],
                end_s=opts["end_s"],
                run_s=run_s,
            )
        except ConfigError as err:
            message = err.message
            for key, flag in _FLAGS.items():
                message = message.replace(f"`{key}` = ", f"{flag} ").replace(f"`{key}`", flag)
            fail(message)

    return check


@click.command("animate")
@animation_options(fps=25.0, size="960x540")
@click.option(
    "--output",
    "-o",
    "output",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.gif|FILE.mp4",
    help=(
        "The animation to write; the extension chooses GIF (Pillow) or MP4 (H.264, with the "
        "ffmpeg of imageio-ffmpeg). Frames are rendered as they are written."
    ),
)
@reports_errors
def animate(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duration: str | None,
    source: Path | None,
    speed: str,
    fps: str,
    exaggerate: str,
    start: str | None,
    end: str | None,
    size: str,
    output: Path | None,
) -> None:
    """Animate the robot hopping: a GIF or MP4 of the X–Z plane.

    Each frame draws the body (a schematic box), each cilium deflected (h*, φ*), red while its
    tip touches the surface, the contact forces as green arrows, the eccentric mass at its
    angle, the path of the centre of mass, a clock, and beneath, the true height of the
    lowest tip over time. Hops are micrometres: vertical displacements are exaggerated by the
    factor printed on the frame.

    The run is simulated (the options of `simulate`, sampled at a whole multiple of fps/speed,
    at least 1000 Hz) or read with --from.

    \b
    Examples:
      ciliahop animate -o hops.gif
      ciliahop animate --duration 0.2 --speed 0.01 -o vibration.mp4
      ciliahop animate --from run.parquet --start 2.9 --end 3.1 --speed 0.02 -o touch.gif
    """
    from ..visual.animate import FORMATS, write_animation

    if output is None:
        fail("--output FILE.gif|FILE.mp4 is required: the animation to write")
    fmt = check_output_path(output, "--output", FORMATS)
    opts = _options(speed, fps, exaggerate, start, end, size)
    result, _label, failure = _load_run(
        preset=preset,
        config=config,
        sets=sets,
        duration=duration,
        source=source,
        speed=opts["speed"],
        fps=opts["fps"],
        check=_checker(fmt or "", opts),
    )
    if failure is not None:
        _clip_window(opts, result, failure)
    if source is not None:
        _rate_note(result, opts["speed"], opts["fps"])
    make_parent(output)
    # what a failed or interrupted run computed goes beside --output, never over it
    target = output if failure is None else partial_path(output)
    info = write_animation(result, target, progress=_frame_progress("rendering"), **opts)
    frames = f"{info.frames} frame{'s' if info.frames != 1 else ''}"
    stdout_console().print(
        f"wrote {frames} ({info.size_px[0]}x{info.size_px[1]}, {info.fps:g} frames/s, "
        f"{info.frames / info.fps:.1f} s of video) of t = {info.start_s:g} to {info.end_s:g} s "
        f"at {info.speed:g}× real time, vertical ×{info.factor:g}, to {target}"
    )
    if failure is not None:
        fail(
            f"{failure} (animated up to t = {info.end_s:g} s in {target})",
            code=_failure_code(failure),
        )


@click.command("report")
@animation_options(fps=20.0, size="768x432")
@click.option(
    "--animation",
    "animation",
    type=click.Choice(("gif", "mp4", "none")),
    default="gif",
    show_default=True,
    help="How to embed the animation: GIF plays everywhere; MP4 (H.264) is smaller.",
)
@click.option(
    "--output",
    "-o",
    "output",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.html",
    help="The report to write: one HTML file that opens without a network.",
)
@reports_errors
def report(
    preset: str,
    config: Path | None,
    sets: tuple[str, ...],
    duration: str | None,
    source: Path | None,
    speed: str,
    fps: str,
    exaggerate: str,
    start: str | None,
    end: str | None,
    size: str,
    animation: str,
    output: Path | None,
) -> None:
    """Write a one-page HTML report of a run, in one self-contained file.

    The page holds the run's status, the animation (as `animate` draws it), the figures (X, Z,
    θ and ω over time; the contact forces; the energy), the summary metrics, the solver
    statistics and every resolved parameter with its unit. A simulated run records the
    contact forces; a --from file has them only if it was written with `simulate --forces`.

    \b
    Examples:
      ciliahop report -o run.html
      ciliahop report --from run.parquet --animation mp4 -o run.html
    """
    from ..visual.report import write_report

    if output is None:
        fail("--output FILE.html is required: the report to write")
    check_output_path(output, "--output", (".html",))
    opts = _options(speed, fps, exaggerate, start, end, size)
    fmt = f".{animation}"
    check = _checker(fmt, opts) if animation != "none" else (lambda run_s: None)
    result, label, failure = _load_run(
        preset=preset,
        config=config,
        sets=sets,
        duration=duration,
        source=source,
        speed=opts["speed"],
        fps=opts["fps"],
        check=check,
    )
    if failure is not None:
        _clip_window(opts, result, failure)
    if source is not None and animation != "none":
        _rate_note(result, opts["speed"], opts["fps"])
    make_parent(output)
    target = output if failure is None else partial_path(output)
    _, info = write_report(
        result,
        target,
        source=label,
        animation=animation,
        progress=_frame_progress("rendering"),
        **opts,
    )
    size_mb = target.stat().st_size / 1e6 if target.is_file() else 0.0
    movie = (
        "" if info is None else f"; animation of {info.frames} frames, vertical ×{info.factor:g}"
    )
    stdout_console().print(f"wrote the report ({size_mb:.1f} MB{movie}) to {target}")
    if failure is not None:
        fail(f"{failure} (the partial report is {target})", code=_failure_code(failure))


def _failure_code(failure: str) -> int:
    return EXIT_INTERRUPTED if failure.startswith("simulation interrupted") else EXIT_FAILED


COMMANDS: list[click.Command] = [animate, report]

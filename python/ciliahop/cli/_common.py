"""What every command shares: the --preset/--config/--set options, the one-line error report,
units read from column names, and the summary table."""

from __future__ import annotations

import functools
import math
import os
import signal
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import click
from rich.console import Console
from rich.table import Table
from rich.text import Text

from .._plain import json_text
from ..api import Result
from ..config import (
    DEFAULT_PRESET,
    PRESET_DESCRIPTIONS,
    PRESETS,
    SECTIONS,
    Params,
    load_params,
    parse_assignments,
)
from ..errors import CiliahopError, SimulationError
from ..state import HybridState
from ..units import format_number, unit_of

F = TypeVar("F", bound=Callable[..., Any])

EXIT_BAD_INPUT = 2
EXIT_FAILED = 2
EXIT_INTERRUPTED = 130


def config_options(command: F) -> F:
    """Add --preset, --config and --set (in that order in the help) to a command. The command
    receives `preset`, `config` and `sets`; pass them to `load_from_options`."""
    command = click.option(
        "--set",
        "sets",
        multiple=True,
        metavar="KEY=VALUE",
        help=(
            "Override one parameter, e.g. --set motor.duty=0.5, --set "
            "contact.friction_law=smooth, --set 'cilia.root_x_m=[0.03,0.01,-0.01,-0.03]'. "
            "The value is read as TOML (a bare word is a string). Repeatable; applied after "
            "--config. `ciliahop params` lists the keys and their units."
        ),
    )(command)
    command = click.option(
        "--config",
        "config",
        type=click.Path(dir_okay=False, path_type=Path),
        metavar="FILE.toml",
        help=(
            f"TOML config file with {', '.join(f'[{name}]' for name in SECTIONS)} sections; "
            "its keys replace the preset's (`ciliahop params --toml` writes a complete one)."
        ),
    )(command)
    command = click.option(
        "--preset",
        type=click.Choice(PRESETS),
        default=DEFAULT_PRESET,
        show_default=True,
        help="Base parameter set: "
        + "; ".join(f"{name}: {text}" for name, text in PRESET_DESCRIPTIONS.items())
        + ".",
    )(command)
    return command


def load_from_options(preset: str, config: Path | None, sets: Sequence[str]) -> Params:
    """Resolve the parameters of --preset, --config and --set (raises ConfigError)."""
    return load_params(preset=preset, config=config, overrides=parse_assignments(sets))


class _NamedPath(click.Path):
    """click's Path that refuses an empty name by its option (``--toml ""``), before the
    command would try to write ".", and a name that is only spaces."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if isinstance(value, str) and not value.strip():
            self.fail("an empty file name; give a file", param, ctx)
        return super().convert(value, param, ctx)


def name_every_path(command: click.Command) -> None:
    """Make every file option and argument of `command` and its subcommands refuse an empty
    name (`_NamedPath`): one place for every command, so that none is missed."""
    for param in command.params:
        if type(param.type) is click.Path:
            param.type.__class__ = _NamedPath
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            name_every_path(sub)


def reports_errors(command: F) -> F:
    """Turn ciliahop's errors (and unwritable files) into one line on stderr and exit code 2:
    the user sees what to fix, never a traceback."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt:
            fail("interrupted (Ctrl-C)", code=EXIT_INTERRUPTED)
        except SimulationError as err:
            fail(str(err), code=EXIT_INTERRUPTED if err.kind == "Interrupted" else EXIT_FAILED)
        except CiliahopError as err:
            fail(str(err))
        except OSError as err:
            where = f"{err.filename}: " if err.filename else ""
            fail(f"{where}{err.strerror or err}")

    return wrapper  # type: ignore[return-value]


def fail(message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    """Print "error: message" on one line of stderr and exit."""
    click.echo("error: " + " ".join(str(message).split()), err=True)
    sys.exit(code)


def positive_finite(ctx: click.Context, param: click.Parameter, value: float) -> float:
    """click callback: a finite number > 0."""
    if value is None or not (math.isfinite(value) and value > 0.0):
        raise click.BadParameter(f"{value} is not a finite number > 0")
    return value


def check_output_path(path: Path | None, option: str, suffixes: Sequence[str]) -> str | None:
    """Refuse, before any work, an output path whose extension is not one of `suffixes`, that
    cannot be a file (a directory, under a file, a socket or block device), whose directory
    could not be created (see `make_parent`) or that cannot be written. Returns the extension
    (lower case). A symlink is written through and a character device or FIFO (/dev/null,
    /dev/stdout) in place, in the first format of `suffixes` unless its name has another."""
    if path is None:
        return None
    suffix = path.suffix.lower()
    if suffix not in suffixes and _is_stream(path):
        return suffixes[0]
    if suffix not in suffixes:
        valid = " or ".join(suffixes)
        shown = f'"{path.suffix}"' if path.suffix else "no extension"
        fail(f"{option} {path}: {shown} is not a known format; use {valid}")
    if path.is_dir():
        fail(f"{option} {path}: is a directory")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            fail(f"{option} {path}: {parent} is a file, not a directory")
    if path.exists():
        mode = path.stat().st_mode
        if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
            if not os.access(path, os.W_OK):
                fail(f"{option} {path}: the device is not writable")
            return suffix
        if not stat.S_ISREG(mode):
            fail(f"{option} {path}: is not a regular file (nor a character device)")
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    directory = target.parent
    if not directory.exists():
        _check_creatable(directory, option, path)
        directory = directory.parent
    _probe_writable(directory, option, path)
    return suffix


def _is_stream(path: Path) -> bool:
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _check_creatable(directory: Path, option: str, path: Path) -> None:
    """`make_parent` creates one missing directory level, never at the file system's root."""
    parent = directory.parent
    if not parent.is_dir():
        fail(
            f"{option} {path}: the directory {parent} does not exist (one missing directory "
            "level is created, not more)"
        )
    if parent == Path(parent.anchor or "/") and parent.is_absolute():
        fail(
            f"{option} {path}: the directory {directory} does not exist and is not created at "
            "the root of the file system"
        )


def _probe_writable(directory: Path, option: str, path: Path) -> None:
    """Create and remove a file in `directory`: permissions, read-only mounts and quotas
    show here, before the run rather than after it."""
    try:
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".ciliahop-probe-"):
            pass
    except OSError as err:
        fail(f"{option} {path}: cannot write in {directory}: {err.strerror or err}")


def make_parent(path: Path | None) -> None:
    """Create the directory of an output file (`--output out/run.parquet`): one missing
    level, never at the root of the file system (`check_output_path` has checked it)."""
    if path is not None and not path.parent.exists():
        option = "output"
        _check_creatable(path.parent, option, path)
        path.parent.mkdir(exist_ok=True)


@contextmanager
def finishing_writes(what: str) -> Iterator[dict[str, bool]]:
    """Let a write in progress finish on the first Ctrl-C (reported once it is done: the
    returned dict's "interrupted" is set); a second Ctrl-C abandons it (KeyboardInterrupt, the
    file under its temporary name removed, the old file untouched)."""
    state = {"interrupted": False}
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def handler(signum: int, frame: Any) -> None:
        if state["interrupted"]:
            raise KeyboardInterrupt
        state["interrupted"] = True
        click.echo(f"interrupt: finishing {what} (Ctrl-C again to abandon it)", err=True)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)


def stdout_console() -> Console:
    # created per call, so that click's test runner (which swaps sys.stdout) sees the output;
    # piped output gets 100 columns rather than rich's 80, so the tables do not fold
    width = None if sys.stdout.isatty() else 100
    return Console(file=sys.stdout, highlight=False, soft_wrap=False, width=width)


def stderr_console() -> Console:
    return Console(file=sys.stderr, highlight=False)


def summary_table(title: str, groups: Mapping[str, Mapping[str, Any]]) -> Table:
    """A quantity / value / unit table, one section per group (a summary or stats dict)."""
    table = Table(title=title, title_justify="left")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for i, values in enumerate(groups.values()):
        if i:
            table.add_section()
        for name, value in values.items():
            table.add_row(Text(name), Text(format_number(value)), Text(unit_of(name)))
    return table


def print_json(payload: Mapping[str, Any]) -> None:
    click.echo(json_text(payload))


class ProgressBar:
    """A rich progress bar on stderr, fed by the core's progress callback (simulated time).

    It appears only once a run has taken `delay_s` of wall time, and only on a terminal, so
    that short runs and redirected output stay clean."""

    def __init__(self, duration_s: float, *, delay_s: float = 1.0) -> None:
        self.duration_s = duration_s
        self.delay_s = delay_s
        self.console = stderr_console()
        self.started = time.perf_counter()
        self._progress: Any = None
        self._task: Any = None

    def __call__(self, t_s: float) -> None:
        if self._progress is None:
            if not self.console.is_terminal or time.perf_counter() - self.started < self.delay_s:
                return
            from rich.progress import (
                BarColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("simulating"),
                BarColumn(),
                TaskProgressColumn(),
                TextColumn("t = {task.completed:.2f} of {task.total:g} s"),
                TimeRemainingColumn(),
                console=self.console,
                transient=True,
            )
            self._progress.start()
            self._task = self._progress.add_task("simulate", total=self.duration_s, completed=t_s)
        self._progress.update(self._task, completed=min(t_s, self.duration_s))

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()


def simulate_with_progress(
    params: Params,
    duration_s: float,
    *,
    rate_hz: float,
    record_forces: bool = False,
    max_wall_s: float | None = None,
    stream_to: Path | None = None,
    initial_state: HybridState | None = None,
) -> tuple[Result, SimulationError | None]:
    """One run under a progress bar. A numerical failure or Ctrl-C does not raise: the partial
    result comes back with the error, so that the caller can still write what was computed.
    With `stream_to` (a Parquet file) the samples go there as they are computed
    (`simulate_to_parquet`; a failed run's to its partial path) and the result holds none."""
    from ..api import simulate, simulate_to_parquet

    run = simulate if stream_to is None else functools.partial(simulate_to_parquet, stream_to)
    with ProgressBar(duration_s) as progress:
        try:
            result = run(
                duration_s,
                preset=None,
                config=params,
                rate_hz=rate_hz,
                record_forces=record_forces,
                progress=progress,
                max_wall_s=max_wall_s,
                initial_state=initial_state,
            )
        except SimulationError as err:
            return err.result, err
    return result, None


def backend_options(command: F) -> F:
    """--scheduler, --cluster, --workers, --batch-size and --connect-timeout: where batches of
    runs execute (`backend_from_options`), for the design commands and the experiments."""
    options = [
        click.option(
            "--scheduler",
            metavar="tcp://HOST:PORT",
            help=(
                "Send batches to the Dask scheduler at this address (workers need ciliahop "
                "installed). Default: run in this process on every core."
            ),
        ),
        click.option(
            "--cluster",
            type=click.Choice(["local"]),
            help="Start a local Dask cluster of single-threaded worker processes for the run.",
        ),
        click.option(
            "--workers",
            type=click.IntRange(min=1),
            metavar="N",
            help="Worker processes of --cluster local (default: one per core).",
        ),
        click.option(
            "--batch-size",
            type=click.IntRange(min=1),
            default=256,
            show_default=True,
            metavar="RUNS",
            help="Runs per batch (one Dask task); smaller when there are few runs.",
        ),
        click.option(
            "--connect-timeout",
            "connect_timeout_s",
            type=click.FloatRange(min=0.1),
            default=10.0,
            show_default=True,
            metavar="SECONDS",
            help="Give up on a scheduler that does not answer, or has no workers, after this.",
        ),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def backend_from_options(
    scheduler: str | None, cluster: str | None, workers: int | None, timeout_s: float
) -> Any:
    """The back end the options name (in this process unless --scheduler or --cluster);
    close it after use."""
    from ..design.backends import make_backend

    if workers is not None and cluster is None:
        fail("--workers applies to --cluster local; a scheduler's workers are its own")
    return make_backend(
        scheduler=scheduler, cluster=cluster, workers=workers, connect_timeout_s=timeout_s
    )

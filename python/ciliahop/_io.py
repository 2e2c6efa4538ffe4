"""Writing files safely: a write goes to a temporary file renamed onto its target only when it
succeeds (`atomic_path`), and a failed or interrupted run's data go beside the target
(`partial_path`)."""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ConfigError
from .limits import MAX_TEXT_FILE_BYTES, not_a_regular_file

__all__ = [
    "atomic_path",
    "partial_path",
    "read_text_file",
    "temporary_beside",
    "write_error",
    "written_in_place",
]


def partial_path(path: Path) -> Path:
    """Where a failed or interrupted run's data go: ``run.csv`` → ``run.partial.csv`` beside a
    regular file (its extension kept); a device or a FIFO (``/dev/stdout``) takes them itself,
    and nothing is created beside it."""
    path = Path(path)
    if written_in_place(path):
        return path
    return path.with_name(f"{path.stem}.partial{path.suffix}")


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path next to `path`, renamed onto it when the block succeeds, removed when
    it fails: a failed write never leaves half a file, and never touches the file already
    there. A symlink is written through (its target is replaced, the link kept); a device or a
    FIFO (``/dev/null``, ``/dev/stdout``) is written in place. A write error is an OSError
    naming `path`."""
    path = Path(path)
    if written_in_place(path):
        try:
            yield path
        except OSError as err:
            raise write_error(path, err) from None
        return
    target, tmp = temporary_beside(path)
    try:
        yield tmp
        os.replace(tmp, target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise write_error(path, err) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def written_in_place(path: Path) -> bool:
    """A device or a FIFO (``/dev/null``, ``/dev/stdout``): written in place, never renamed over."""
    return path.exists() and not path.is_file() and not path.is_dir()


def temporary_beside(path: Path) -> tuple[Path, Path]:
    """The file a write to `path` replaces (a symlink's target: the link is kept) and a fresh
    temporary name beside it (not mkstemp, so that the file gets the usual umask permissions)."""
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    return target, target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"


def write_error(path: Path, err: OSError) -> OSError:
    reason = err.strerror or (str(err).splitlines()[0] if str(err) else type(err).__name__)
    return OSError(err.errno, f"cannot write it: {reason}", str(path))


def read_text_file(
    path: Path,
    what: str,
    *,
    shown: Path | None = None,
    error: type[ConfigError] = ConfigError,
    encoding: str = "utf-8",
) -> str:
    """The text of the file at `path`, named `what` in messages ("config file", "spec file",
    "trajectory"); an `error` naming the file (`shown` when given) when it is not a regular file
    or is too large, is missing, or cannot be read or decoded."""
    shown = path if shown is None else shown
    problem = not_a_regular_file(path, f"a {what}", MAX_TEXT_FILE_BYTES)
    if problem is not None:
        raise error(problem, file=shown)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"no such {what}", file=shown) from None
    except IsADirectoryError:
        raise error(f"is a directory, not a {what}", file=shown) from None
    except OSError as err:
        raise error(f"cannot read the {what}: {err.strerror}", file=shown) from None
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as err:
        raise error(f"not UTF-8 text ({err.reason})", file=shown) from None
    # universal newlines, as a file opened in text mode reads
    return text.replace("\r\n", "\n").replace("\r", "\n")

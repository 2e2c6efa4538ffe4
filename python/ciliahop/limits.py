"""Resource limits checked before any work: memory estimated before it is allocated.

The memory limit is `DEFAULT_MEMORY_LIMIT` (4 GiB, or half the physical memory if that is
less), or the environment variable ``CILIAHOP_MEMORY_LIMIT`` (bytes, or a size such as
``512MiB``, ``16GiB``, ``2GB``). An operation whose estimate exceeds it is refused with the
estimate and the limit (`ConfigError`), rather than dying of an allocation failure halfway.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path

from .errors import ConfigError

__all__ = [
    "BYTES_PER_SWEEP_POINT",
    "DEFAULT_MEMORY_LIMIT",
    "ENV_MEMORY_LIMIT",
    "MAX_TEXT_FILE_BYTES",
    "check_memory",
    "format_bytes",
    "memory_limit",
    "not_a_regular_file",
    "run_bytes",
    "special_kind",
]

ENV_MEMORY_LIMIT = "CILIAHOP_MEMORY_LIMIT"

MAX_TEXT_FILE_BYTES = 256 * 2**20
"""The largest TOML config, sweep spec or measurement file read (checked before it is opened):
a config of the most explicit rocks (100,000) is about 7 MiB."""
DEFAULT_MEMORY_LIMIT = 4 * 2**30

# what a sweep keeps per point while it runs: the run id in the set of seen and done ids, and
# its index in the set still to do (CPython sets of short strings and ints), with headroom
BYTES_PER_SWEEP_POINT = 400

_UNITS = {
    "": 1,
    "b": 1,
    "k": 10**3,
    "kb": 10**3,
    "kib": 2**10,
    "m": 10**6,
    "mb": 10**6,
    "mib": 2**20,
    "g": 10**9,
    "gb": 10**9,
    "gib": 2**30,
    "t": 10**12,
    "tb": 10**12,
    "tib": 2**40,
}


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit() -> int:
    """The limit in bytes: CILIAHOP_MEMORY_LIMIT, else 4 GiB or half the physical memory."""
    text = os.environ.get(ENV_MEMORY_LIMIT, "").strip()
    if text:
        match = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([a-zA-Z]*)", text)
        unit = match.group(2).lower() if match else ""
        if match is None or unit not in _UNITS:
            raise ConfigError(
                f"{ENV_MEMORY_LIMIT}={text!r}: give a size in bytes or with a unit "
                "(e.g. 512MiB, 16GiB, 2GB)",
                key=ENV_MEMORY_LIMIT,
                value=text,
            )
        return int(float(match.group(1)) * _UNITS[unit])
    physical = _physical_memory()
    return min(DEFAULT_MEMORY_LIMIT, physical // 2) if physical else DEFAULT_MEMORY_LIMIT


def format_bytes(n: float) -> str:
    if not math.isfinite(n):
        return "unbounded"
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(estimate: float, what: str, *, key: str | None = None, hint: str = "") -> None:
    """Refuse `what` when its estimated memory exceeds the limit."""
    limit = memory_limit()
    if estimate > limit:
        tail = f"; {hint}" if hint else ""
        raise ConfigError(
            f"{what} would need about {format_bytes(estimate)} of memory, more than the limit "
            f"of {format_bytes(limit)} (raise it with {ENV_MEMORY_LIMIT}, e.g. "
            f"{ENV_MEMORY_LIMIT}=16GiB){tail}",
            key=key,
        )


def run_columns(cilia: int, *, record_forces: bool, record_accelerations: bool) -> int:
    """Columns a run records: time, 11 state and derived columns, and the optional groups."""
    columns = 16
    if record_forces:
        columns += 3 * cilia
    if record_accelerations:
        columns += 3
    return columns


def run_bytes(samples: float, columns: int) -> float:
    """Memory of a run's samples: 8 bytes a value, twice (the core's buffers, then a table
    built from them for writing)."""
    return 2.0 * 8.0 * samples * columns


_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def special_kind(path: str | os.PathLike[str]) -> str | None:
    """What `path` is when it exists and is not a regular file ("a FIFO (named pipe)", "a
    character device", ...), found by `os.stat` without opening it; None otherwise."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def not_a_regular_file(path: str | Path, what: str, max_bytes: int | None = None) -> str | None:
    """Why `path` cannot be read as `what` ("a CSV of x, z"), found by `os.stat` before it is
    opened, so that a FIFO or a device never blocks the read: "is a FIFO (named pipe), not a",
    or larger than `max_bytes`; None for a regular file within the bound (or a missing one,
    which the read reports)."""
    kind = special_kind(path)
    if kind is not None:
        return f"is {kind}, not {what}; give a regular file"
    if max_bytes is not None:
        try:
            size = os.stat(path).st_size
        except (OSError, ValueError):
            return None
        if size > max_bytes:
            return (
                f"{format_bytes(size)}, larger than the {format_bytes(max_bytes)} a file of "
                f"{what} may hold"
            )
    return None

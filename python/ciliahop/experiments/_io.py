"""Reading measurement tables: small CSV files with a header row, refused with the file, line,
column and value of the first problem.

Lines that are blank or start with ``#`` are skipped anywhere in the file, so a file may carry
its provenance as comment lines (the shipped example data do). Columns not asked for are
ignored; their order does not matter.
"""

from __future__ import annotations

import csv
import difflib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .._io import read_text_file
from ..errors import MeasurementError
from ..formatting import format_value

__all__ = ["MeasurementError", "Table", "read_table"]


@dataclass
class Table:
    """The columns of a measurement file.

    Attributes:
        path: the file read.
        text: the raw text of each requested column, by name.
        lines: the 1-based line number in the file of each data row.
    """

    path: Path
    text: dict[str, list[str]] = field(default_factory=dict)
    lines: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __len__(self) -> int:
        return int(self.lines.shape[0])

    def has(self, name: str) -> bool:
        return name in self.text

    def error(
        self,
        message: str,
        *,
        row: int | None = None,
        column: str | None = None,
        value: object = None,
    ) -> MeasurementError:
        """An error pointing at data row `row` (0-based) of this file."""
        line = None if row is None else int(self.lines[row])
        return MeasurementError(message, key=column, value=value, file=self.path, line=line)

    def numbers(
        self,
        name: str,
        *,
        unit: str = "",
        low: float | None = None,
        high: float | None = None,
        reason: str = "",
    ) -> npt.NDArray[np.float64]:
        """Column `name` as finite floats within [low, high] when given; the first entry that
        is not refuses the file (its line, the column and the value)."""
        values = np.empty(len(self), dtype=np.float64)
        shown_unit = f" ({unit})" if unit else ""
        for row, raw in enumerate(self.text[name]):
            try:
                x = float(raw)
            except ValueError:
                shown = f'"{raw}"' if raw else "an empty field"
                raise self.error(
                    f"column `{name}`: {shown} is not a number{shown_unit}",
                    row=row,
                    column=name,
                    value=raw,
                ) from None
            if not math.isfinite(x):
                raise self.error(
                    f"column `{name}` = {format_value(x)}: must be a finite number{shown_unit}",
                    row=row,
                    column=name,
                    value=x,
                )
            if (low is not None and x < low) or (high is not None and x > high):
                why = f" ({reason})" if reason else ""
                raise self.error(
                    f"column `{name}` = {format_value(x)}: outside the plausible range "
                    f"[{low:g}, {high:g}]{shown_unit}{why}",
                    row=row,
                    column=name,
                    value=x,
                )
            values[row] = x
        return values


def read_table(
    path: str | os.PathLike[str],
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    what: str = "measurement file",
    min_rows: int = 1,
) -> Table:
    """Read the `required` and `optional` columns of a CSV file with a header row.

    Args:
        path: the CSV file.
        required: column names that must be present.
        optional: column names read when present.
        what: how the file is named in messages ("trajectory", "slope-test angles", ...).
        min_rows: the fewest data rows accepted.

    Raises:
        MeasurementError: naming the file, and the line and column where it applies.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise MeasurementError(
            f"`path` must be a file name, not {type(path).__name__}", key="path", value=path
        )
    file = Path(path)
    text = read_text_file(file, what, error=MeasurementError, encoding="utf-8-sig")

    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            fields = next(csv.reader([line], skipinitialspace=True))
        except csv.Error as err:
            raise MeasurementError(f"malformed CSV: {err}", file=file, line=number) from None
        rows.append((number, [f.strip() for f in fields]))
    if not rows:
        raise MeasurementError(
            f"empty {what}: expected a header row with the columns {', '.join(required)}",
            file=file,
        )

    header_line, header = rows[0]
    seen: set[str] = set()
    for name in header:
        if not name:
            raise MeasurementError(
                "the header has an empty column name", file=file, line=header_line
            )
        if name in seen:
            raise MeasurementError(
                f"the header names column `{name}` twice", key=name, file=file, line=header_line
            )
        seen.add(name)
    for name in required:
        if name not in header:
            close = difflib.get_close_matches(name, header, n=1, cutoff=0.6)
            hint = f"; is `{close[0]}` meant?" if close else ""
            raise MeasurementError(
                f"missing column `{name}`{hint} (the header has: {', '.join(header)}; "
                f"a {what} needs {', '.join(required)})",
                key=name,
                file=file,
                line=header_line,
            )

    wanted = [n for n in (*required, *optional) if n in header]
    index = {name: header.index(name) for name in wanted}
    table = Table(path=file, text={name: [] for name in wanted})
    lines: list[int] = []
    for number, fields in rows[1:]:
        if len(fields) != len(header):
            raise MeasurementError(
                f"{len(fields)} fields, but the header has {len(header)} ({', '.join(header)})",
                file=file,
                line=number,
            )
        for name in wanted:
            table.text[name].append(fields[index[name]])
        lines.append(number)
    table.lines = np.asarray(lines, dtype=np.int64)
    if len(table) < min_rows:
        rows_text = "no data rows" if not len(table) else f"only {len(table)} data rows"
        raise MeasurementError(
            f"{rows_text}; a {what} needs at least {min_rows}", file=file, line=header_line
        )
    return table

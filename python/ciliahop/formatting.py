"""Numbers and values written for people: in messages (`format_value`, `format_short`), in tables
(`format_number`) and in ranges (`format_bound`). A leaf: it imports nothing of ciliahop but
the converter to plain Python."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

from ._plain import plain

__all__ = ["format_bound", "format_number", "format_short", "format_value"]

_SHOWN_ITEMS = 2


_SHOWN_CHARS = 160


def format_value(value: Any, *, full: bool = False) -> str:
    """A value as it would be written in TOML, numbers short (for messages and tables). For a
    message (not `full`) a list of more than eight entries is cut with a count ("[a, b, ...
    and 990 more]") and a long string with an ellipsis, so that it stays one short line."""
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        # str() of an integer beyond 4300 digits raises; a huge one is named by its size
        return str(value) if abs(value) < 10**21 else f"an integer of {value.bit_length()} bits"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if len(text) <= 12 else f"{value:.10g}"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        return text if full or len(text) <= _SHOWN_CHARS else f'{text[: _SHOWN_CHARS - 5]}..."'
    if isinstance(value, (list, tuple)):
        cut = not full and len(value) > 8
        shown = [format_value(v, full=full) for v in (value[:_SHOWN_ITEMS] if cut else value)]
        if cut:
            shown.append(f"... and {len(value) - _SHOWN_ITEMS:,} more")
        return "[" + ", ".join(shown) + "]"
    if isinstance(value, Mapping):
        return (
            "{" + ", ".join(f"{k} = {format_value(v, full=full)}" for k, v in value.items()) + "}"
        )
    if isinstance(value, BaseModel):
        return format_value(plain(value), full=full)
    return repr(value)


def format_number(value: Any) -> str:
    """A table cell: integers with thousands separators, floats to 6 significant digits."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:.6g}"
    if value is None:
        return "–"
    return str(value)


def format_bound(x: float) -> str:
    """A range bound as docs/config.md writes it: 2^63 - 1, 1,000,000, 1e-06, inf."""
    if isinstance(x, int) and not isinstance(x, bool):
        return "2^63 - 1" if x == 2**63 - 1 else f"{x:,}" if abs(x) >= 1e6 else str(x)
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.3g}"
    return f"{x:.6g}"


def format_short(x: Any) -> str:
    """A value for a range refusal, 6 significant digits, short even for a 4000-digit integer."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return (
            str(x)
            if abs(x) < 10**21
            else f"{float(x):.3g}"
            if abs(x) < 10**300
            else "a huge integer"
        )
    if isinstance(x, float):
        return repr(x) if len(repr(x)) <= 12 else f"{x:.6g}"
    return repr(x)

"""TOML parsing with limits: integers within 64 bits (as the TOML specification asks) and
tables and arrays nested at most `MAX_DEPTH` deep, so that a 5000-digit integer or an array
nested thousands deep is one clean error with its line, never a traceback.

`loads` raises `tomllib.TOMLDecodeError` whose message ends in "(at line L, column C)", the
form tomllib itself uses, so that every caller reports it as it reports a syntax error.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

__all__ = ["INT_MAX", "INT_MIN", "MAX_DEPTH", "is_limit_error", "loads", "reason"]

INT_MAX = 2**63 - 1
INT_MIN = -(2**63)
MAX_DEPTH = 32
"""Deepest nesting of tables and arrays accepted; a config needs 3 (a duty schedule)."""

# an integer literal longer than 19 digits cannot be a 64-bit integer
_LONG_INTEGER = re.compile(r"(?<![\w.])[+-]?\d(?:_?\d){19,}(?![\w.])")


def _position(text: str, index: int) -> tuple[int, int]:
    line = text.count("\n", 0, index) + 1
    column = index - (text.rfind("\n", 0, index) + 1) + 1
    return line, column


def _error(message: str, text: str, index: int | None) -> tomllib.TOMLDecodeError:
    if index is None:
        return tomllib.TOMLDecodeError(message)
    line, column = _position(text, index)
    return tomllib.TOMLDecodeError(f"{message} (at line {line}, column {column})")


def _first_long_integer(text: str) -> int | None:
    match = _LONG_INTEGER.search(text)
    return None if match is None else match.start()


def _first_deep_bracket(text: str) -> int | None:
    """The index of the first bracket that opens level MAX_DEPTH + 1 (strings and comments are
    not skipped: this is only used to place an error tomllib has already raised)."""
    depth = 0
    for i, ch in enumerate(text):
        if ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                return i
        elif ch in "]}":
            depth = max(0, depth - 1)
    return None


def _check(value: Any, depth: int) -> str | None:
    """Why `value` exceeds a limit, or None."""
    if depth > MAX_DEPTH:
        return f"tables or arrays nested deeper than {MAX_DEPTH} levels"
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        if not INT_MIN <= value <= INT_MAX:
            return "an integer beyond the 64-bit range of TOML (±9.2e18)"
        return None
    if isinstance(value, dict):
        for item in value.values():
            reason = _check(item, depth + 1)
            if reason:
                return reason
    elif isinstance(value, list):
        for item in value:
            reason = _check(item, depth + 1)
            if reason:
                return reason
    return None


_LIMITS = ("beyond the 64-bit range", "nested deeper than")


def is_limit_error(err: tomllib.TOMLDecodeError) -> bool:
    """True for an error of `loads`'s limits (not a syntax error)."""
    return any(limit in str(err) for limit in _LIMITS)


def reason(err: tomllib.TOMLDecodeError) -> str:
    """The message of `err` without its position."""
    return re.sub(r"\s*\(at line \d+, column \d+\)$", "", str(err))


def loads(text: str) -> dict[str, Any]:
    """`tomllib.loads` with 64-bit integers and at most `MAX_DEPTH` levels of nesting."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        raise
    except RecursionError:
        raise _error(
            f"tables or arrays nested deeper than {MAX_DEPTH} levels",
            text,
            _first_deep_bracket(text),
        ) from None
    except ValueError:
        # Python's limit on the digits of an integer (4300) is hit inside tomllib
        raise _error(
            "an integer beyond the 64-bit range of TOML (±9.2e18)",
            text,
            _first_long_integer(text),
        ) from None
    reason = _check(data, 0)
    if reason is not None:
        index = _first_long_integer(text) if "integer" in reason else _first_deep_bracket(text)
        raise _error(reason, text, index)
    return data


def position(err: tomllib.TOMLDecodeError) -> tuple[str, int | None, int | None]:
    """(what is wrong, line, column) of a decode error: tomllib (3.11) puts the position only
    in the message, "... (at line 3, column 7)"."""
    msg = str(err)
    m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
    if m is None:
        return msg, None, None
    return msg[: m.start()].strip(), int(m.group(1)), int(m.group(2))

"""Overrides: dotted keys from Python, "key=value" strings from the command line."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

from .. import _toml
from .._plain import plain
from ..errors import ConfigError
from .keys import KEYS, _model_at, unknown_key_message


def _nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """{"cilia.angle_deg": 60} → {"cilia": {"angle_deg": 60}}; nested sections pass through."""
    nested: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str):
            raise ConfigError(f"override key {key!r} is not a string", key=str(key))
        value = plain(value)
        table = _model_at(key)
        if table is not None:  # a whole section or sub-table: {"terrain.rock_field": {...}}
            if not isinstance(value, Mapping):
                raise ConfigError(
                    f"`{key}` is a section: give a key inside it, e.g. "
                    f"`{key}.{next(iter(table.model_fields))}`",
                    key=key,
                    value=value,
                )
            _nested_table(nested, key).update(value)
            continue
        if key not in KEYS:
            what = "key" if "." not in key else None
            raise ConfigError(unknown_key_message(key, what), key=key, value=value)
        parent, _, name = key.rpartition(".")
        _nested_table(nested, parent)[name] = value
    return nested


def _nested_table(nested: dict[str, Any], path: str) -> dict[str, Any]:
    """The dict of the table at dotted `path` in `nested`, created on the way."""
    target = nested
    for part in path.split("."):
        target = target.setdefault(part, {})
        if not isinstance(target, dict):
            raise ConfigError(f"`{path}` is given both as a value and as a section", key=path)
    return target


_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.+-]*")


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a command-line "key=value": the value is read as a TOML value (``0.5``, ``true``,
    ``[0.03, 0.01]``, ``"smooth"``), and a bare word that is not TOML is taken as a string
    (``contact.friction_law=smooth``)."""
    if any(ord(ch) < 32 and ch != "\t" for ch in text):
        bad = text.partition("=")[0].strip()
        raise ConfigError(
            f"`{bad}`: the value {text.partition('=')[2]!r} holds a newline or control "
            "character; give one value on one line",
            key=bad or None,
            value=text,
        )
    key, eq, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not eq or not key:
        raise ConfigError(
            f'"{text}" is not of the form key=value (e.g. motor.duty=0.5)', key=key or None
        )
    try:
        value = _toml.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError as err:
        if _toml.is_limit_error(err):
            raise ConfigError(f"`{key}`: {_toml.reason(err)}", key=key) from None
        if not _BARE_WORD.fullmatch(raw):
            shown = raw if len(raw) <= 60 else raw[:40] + "…"
            raise ConfigError(
                f'`{key}`: the value "{shown}" is not a TOML value '
                '(numbers: 0.5, 1e-3; lists: [0.03, 0.01]; strings: "smooth" or smooth)',
                key=key,
                value=raw,
            ) from None
        value = raw
    return key, value


def parse_assignments(texts: Sequence[str]) -> dict[str, Any]:
    """Parse several "key=value" strings into an overrides dict; a later one wins."""
    overrides: dict[str, Any] = {}
    for text in texts:
        key, value = parse_assignment(text)
        overrides[key] = value
    return overrides

"""Values to plain Python: what JSON, TOML and the compiled core take."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

__all__ = ["json_text", "jsonable", "plain"]


def plain(value: Any) -> Any:
    """NumPy scalars and arrays to Python numbers and lists, tuples to lists, tables (models)
    to dicts without their unset keys, recursively."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, BaseModel):
        return {name: plain(v) for name, v in value if v is not None}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    return value


def jsonable(value: Any) -> Any:
    """Strict JSON: `plain`, with every key a string and non-finite floats as None."""
    return _strict(plain(value))


def json_text(value: Any) -> str:
    """`value` as the commands print it with --json: strict JSON, indented by two."""
    return json.dumps(jsonable(value), indent=2, allow_nan=False)


def _strict(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value

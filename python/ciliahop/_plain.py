"""Values to plain Python: what JSON, TOML and the compiled core take."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

__all__ = ["plain"]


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

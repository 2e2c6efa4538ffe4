"""The key table: every dotted key of the sections, in table order, and what each means (unit,
symbol, doc, default, plausible range)."""

from __future__ import annotations

import difflib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from ._values import _Section
from .ranges import RANGES, Range
from .sections import SECTIONS


def _subsection(field: Any) -> type[_Section] | None:
    """The model of a field that is a table of keys itself (`terrain.rock_field`), or None."""
    annotation = field.annotation
    if isinstance(annotation, type) and issubclass(annotation, _Section):
        return annotation
    return None


def _leaf_keys(model: type[_Section], prefix: str) -> Iterator[str]:
    for name, field in model.model_fields.items():
        sub = _subsection(field)
        if sub is None:
            yield f"{prefix}.{name}"
        else:
            yield from _leaf_keys(sub, f"{prefix}.{name}")


KEYS: tuple[str, ...] = tuple(
    key for section, model in SECTIONS.items() for key in _leaf_keys(model, section)
)
"""Every config key, dotted, in table order (sub-tables give three parts:
``terrain.rock_field.seed``)."""


SUBSECTIONS: tuple[str, ...] = tuple(
    f"{section}.{name}"
    for section, model in SECTIONS.items()
    for name, field in model.model_fields.items()
    if _subsection(field) is not None
)
"""The tables inside sections (``terrain.rock_field``, ``terrain.roughness``)."""


RESOLVED_KEYS: frozenset[str] = frozenset(
    k
    for k in KEYS
    if k in ("environment.site", "body.start")
    or k.startswith("sensors.")
    or (
        k.startswith("terrain.")
        and k not in ("terrain.points_m", "terrain.rocks", "terrain.friction_patches")
    )
)
"""The keys resolved before the core sees them: the site into gravity and escape speed, the
terrain's parts into the one polyline (`terrain.points_m`), the rocks and the patches the core
takes (`ciliahop.terrain.compose`); the sensors read the run after it (`ciliahop.sensors`)."""


def _tables_in_order() -> list[str]:
    """Every section, each followed by its sub-tables: [terrain], [terrain.rock_field], ..."""
    return [
        table
        for section in SECTIONS
        for table in (section, *(t for t in SUBSECTIONS if t.startswith(f"{section}.")))
    ]


def _model_at(path: str) -> type[_Section] | None:
    """The model of a section or sub-table ("terrain", "terrain.rock_field"), or None."""
    head, *rest = path.split(".")
    model: type[_Section] | None = SECTIONS.get(head)
    for part in rest:
        if model is None or part not in model.model_fields:
            return None
        model = _subsection(model.model_fields[part])
    return model


@dataclass(frozen=True)
class KeyInfo:
    """What a config key means: for tables, help texts and error messages. `range` is its
    plausible range (`ranges.RANGES`, None for a key without one)."""

    key: str
    unit: str
    symbol: str
    doc: str
    default: Any
    range: Range | None = None


def key_info(key: str) -> KeyInfo:
    """The unit, symbol, doc and default of a dotted config key (KeyError for another)."""
    parent, _, name = key.rpartition(".")
    model = _model_at(parent)
    if model is None or name not in model.model_fields or key not in KEYS:
        raise KeyError(key)
    field = model.model_fields[name]
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    doc = " ".join((field.description or "").split())
    unit, symbol = str(extra.get("unit", "")), str(extra.get("symbol", ""))
    return KeyInfo(key, unit, symbol, doc, field.default, RANGES.get(key))


def unknown_key_message(key: str, what: str | None = None) -> str:
    candidates = list(SECTIONS) if "." not in key else list(KEYS)
    close = difflib.get_close_matches(key, candidates, n=1, cutoff=0.6)
    if not close:
        # a key given without its section, or in the wrong one: match on the last part
        name = key.rsplit(".", 1)[-1]
        by_name = {k.rsplit(".", 1)[-1]: k for k in KEYS}
        match = difflib.get_close_matches(name, list(by_name), n=1, cutoff=0.75)
        close = [by_name[match[0]]] if match else []
    what = what or ("section" if "." not in key else "key")
    hint = f"; did you mean `{close[0]}`?" if close else ""
    return f"unknown {what} `{key}`{hint} (`ciliahop params` lists every key)"


def _unit_suffix(key: str) -> str:
    try:
        unit = key_info(key).unit
    except KeyError:
        return ""
    return f" ({unit})" if unit and unit not in ("–", "state units") else ""

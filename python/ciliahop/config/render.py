"""Writing the parameters out: a `Params` as a commented TOML config, and the config reference
page (docs/config.md) from the sections."""

from __future__ import annotations

import json
import math
import textwrap
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from pydantic import BeforeValidator

from .._plain import plain
from ..formatting import format_value
from ._values import _field_unit, _Tables
from .keys import _model_at, _subsection, _tables_in_order, key_info
from .ranges import RANGES, range_text

if TYPE_CHECKING:
    from .params import Params


def params_toml(params: Params) -> str:
    """A TOML config with every key, its unit and meaning as comments; loading it with
    ``load_params(config=path)`` gives back identical parameters."""
    lines = [
        "# ciliahop parameters (SI units; angles in degrees only where a key ends in _deg).",
        "# Load with `ciliahop simulate --config FILE` or `ciliahop.load_params(config=FILE)`.",
    ]
    for table in _tables_in_order():
        model = _model_at(table)
        assert model is not None
        lines += ["", f"[{table}]"]
        if model.__doc__ and "." in table:
            lines += _comment(" ".join(model.__doc__.split()))
        for name, field in model.model_fields.items():
            key = f"{table}.{name}"
            if _subsection(field) is not None:
                continue  # its own [table] below: TOML puts sub-tables after the keys
            info = key_info(key)
            lines += _comment(info.doc)
            value = params.get(key)
            if key in params._from_site:
                lines.append(f"# {name} = {_toml_value(value)}  (from environment.site)")
            elif key == "cilia.root_x_m" and value is None:
                # left to its default: a commented line keeps the round trip exact
                lines.append(f"# {name} = {_toml_value(params.cilia.values(name))}")
            elif value is None:
                lines.append(f"# {name} = (unset)")
            else:
                lines.append(f"{name} = {_toml_value(plain(value))}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    """A value in TOML syntax that reads back to the identical Python value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # the shortest repr reads back bit for bit
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML form for {value!r}")


def _comment(doc: str, width: int = 96) -> list[str]:
    return ["# " + line for line in textwrap.wrap(doc, width - 2)]


def _table_keys_doc(field: Any) -> str:
    """For a list of tables (`terrain.rocks`), the keys of one table with their units."""
    check = next((m.func for m in field.metadata if isinstance(m, BeforeValidator)), None)
    if not isinstance(check, _Tables):
        return ""
    parts = []
    for name, sub in check.model.model_fields.items():
        unit = _field_unit(sub)
        default = "" if sub.is_required() else f", default {format_value(sub.default)}"
        allowed = RANGES.get(f"{check.key}.{name}")
        default += f", in {allowed.text()}" if allowed is not None else ""
        shown = f" ({unit}{default})" if unit != "–" else f" ({default.lstrip(', ')})"
        doc = " ".join((sub.description or "").split())
        parts.append(f"`{name}`{shown.replace(' ()', '')}: {doc}")
    return " Each table: " + "; ".join(parts)


def reference_markdown() -> str:
    """The config reference of docs/config.md: every key with its symbol, default, unit and
    meaning, generated from the models above so that the document cannot drift."""
    lines = [
        "# Config reference",
        "",
        "Every key of a TOML config (`[section]` then `key = value`) and of",
        "`--set section.key=value`. Values are SI; an angle is in degrees only where its key ends",
        "in `_deg`. Per-cilium keys take one number for all bundles or a list of `cilia.count`",
        "numbers. This page is generated from `ciliahop.config`",
        "(`ciliahop.config.reference_markdown()`); a test keeps it current.",
        "",
        "Each numeric key is checked against its plausible range (`ciliahop.ranges`) before any",
        "work, and so are the time scales of the dynamics (contact period, damper, motor time",
        "constants, no-load revolution: each ≥ 1e-6 s, and rk4's fixed step ≤ 1/10 of the",
        "shortest), a numeric `body.z0_m` (the centre of mass and every cilium root at z ≥ 0, no",
        "tip pressed in by more than half its length) and `motor.eccentric_mass_kg` <",
        "`body.mass_kg`. TOML integers must fit in 64 bits and tables and arrays may nest 32 deep.",
        "",
        "An integer key is checked as an integer (a seed of 2^63 - 1 is inside its range). Every",
        "list-valued key has a size bound, checked before its entries, and the numbers inside it",
        "a range: the points and outline vertices in the range column, the keys of each table",
        "(steps, rocks, friction patches) beside their meaning. The bounds hold what can be read",
        "and built in seconds: explicit rocks are read and checked table by table in Python",
        "(100,000 take about 3 s, a million would take a minute), so a denser field is",
        "`terrain.rock_field` (up to 1e6 rocks, 1.4 s); a profile longer than 100,000 points is",
        "a `terrain.points_file` (1e7 lines in about 7 s). Before a terrain is built its memory",
        "is estimated (about 220 B a profile point and 200 B a rock) and checked against the",
        "limit of `ciliahop.limits` (docs/performance.md).",
        "",
    ]
    for section in _tables_in_order():
        model = _model_at(section)
        assert model is not None
        lines += [f"## [{section}]", "", " ".join((model.__doc__ or "").split()), ""]
        lines += [
            "| key | symbol | default | unit | plausible range | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for name, field in model.model_fields.items():
            if _subsection(field) is not None:
                continue  # its own table below
            info = key_info(f"{section}.{name}")
            if info.default is None:
                default = "computed" if info.key == "cilia.root_x_m" else "unset"
            else:
                default = format_value(info.default, full=True)
            doc = (info.doc + _table_keys_doc(field)).replace("|", "\\|")
            lines.append(
                f"| `{section}.{name}` | {info.symbol} | `{default}` | {info.unit} | "
                f"{range_text(info.key, info.unit)} | {doc} |"
            )
        lines.append("")
    return "\n".join(lines)

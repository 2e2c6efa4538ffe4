"""`ciliahop params`: the resolved parameters with their units, as a table or a TOML config."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import click
from rich.table import Table
from rich.text import Text

from .. import _core
from .._io import atomic_path
from ..config import Params, format_value
from ._common import config_options, load_from_options, reports_errors, stdout_console


@click.command("params")
@config_options
@click.option(
    "--toml",
    "toml_path",
    type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
    metavar="FILE",
    help=(
        "Write the resolved parameters as a TOML config, every key with its unit and meaning "
        "as comments; --config FILE reads it back to the same parameters. '-' writes to stdout "
        "(and skips the table)."
    ),
)
@reports_errors
def params(preset: str, config: Path | None, sets: tuple[str, ...], toml_path: Path | None) -> None:
    """Print the parameters a run would use, with units.

    They are resolved as for `ciliahop simulate`: --preset, then --config, then each --set,
    and validated the same way.
    """
    resolved = load_from_options(preset, config, sets)
    if toml_path is not None and str(toml_path) == "-":
        click.echo(resolved.to_toml(), nl=False)
        return
    console = stdout_console()
    # the meanings need room; on a narrow terminal they are left to `--toml` and the docs
    console.print(params_table(resolved, meanings=console.width >= 110))
    if toml_path is not None:
        with atomic_path(toml_path) as tmp:
            tmp.write_text(resolved.to_toml(), encoding="utf-8")
        click.echo(f"wrote the parameters to {toml_path}", err=True)


def params_table(params: Params, *, meanings: bool = True) -> Table:
    """Key / value / unit / symbol (/ meaning), section by section."""
    table = Table(title="Parameters", title_justify="left")
    table.add_column("key", no_wrap=True)
    table.add_column("value", overflow="fold", min_width=12)
    table.add_column("unit", no_wrap=True)
    table.add_column("symbol", no_wrap=True)
    if meanings:
        table.add_column("meaning", ratio=1, min_width=30)
    section = None
    for key, value, info in params.rows():
        current = key.split(".")[0]
        if current != section:
            if section is not None:
                table.add_section()
            section = current
        # Text cells: values and docs contain brackets that rich would read as markup
        cells = [key, _value_text(params, key, value), info.unit, info.symbol]
        if meanings:
            cells.append(_meaning(info.doc, info.unit))
        table.add_row(*(Text(c) for c in cells))
    return table


def _value_text(params: Params, key: str, value: Any) -> str:
    if key == "cilia.root_x_m" and value is None:
        return format_value(params.cilia.values("root_x_m"), full=True) + " (default)"
    if key == "body.z0_m" and value == "equilibrium":
        height = _equilibrium_height(params)
        return "equilibrium" if height is None else f"equilibrium = {height:.9g}"
    return format_value(value, full=True)


def _equilibrium_height(params: Params) -> float | None:
    try:
        return float(_core.equilibrium_height(params.to_core_dict()))
    except (ValueError, RuntimeError):
        return None


def _meaning(doc: str, unit: str) -> str:
    """The first sentence of a key's doc, without the unit the table already shows."""
    # a sentence ends at ". " before a capital: "eq. 7" does not end one
    head = re.split(r"(?<=\.)\s+(?=[A-Z])", doc, maxsplit=1)[0]
    return head.replace(f" ({unit})", "")

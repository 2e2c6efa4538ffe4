"""Loading: presets, TOML files, dicts and overrides resolved in layers (each replacing the keys
it names), the site and the points file resolved, then the whole checked (`checks`). Every
refusal from a file names its line."""

from __future__ import annotations

import difflib
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from .. import _toml
from .._io import read_text_file
from .._plain import plain
from ..errors import ConfigError
from ..formatting import format_value
from ..sites import SITES
from ._values import _UNIT, _Invalid, _Section
from .checks import _check_anchored_placement, _check_consistency, check_ranges
from .keys import KEYS, _subsection, _unit_suffix, unknown_key_message
from .overrides import _nest
from .params import Params
from .sections import SECTIONS

PRESET_DESCRIPTIONS: dict[str, str] = {
    "table1": "Table I with the anchored contact law, from the quasi-static rest",
    "paper": "Table I with the printed law (eqs. 1-7), from Σ F_iz = M g",
    "paper-literal": "the printed law from the printed Z_G0 = 0.0345 m (cilia pressed in)",
}
"""What each preset is (the help of --preset is made from it)."""


PRESETS: tuple[str, ...] = tuple(PRESET_DESCRIPTIONS)
"""Preset names: Table I with the anchored law and its rest start, Table I with the printed
law, and the printed law from the printed start height (``body.z0_m = 0.0345``)."""


DEFAULT_PRESET = "table1"


@dataclass
class _Layer:
    """One source of values: where it came from (for error messages) and its nested dict."""

    label: str
    data: dict[str, Any]
    file: Path | None = None
    text: str | None = None
    rank: int = 0

    def locate(self, err: ConfigError) -> ConfigError:
        if self.file is None or err.file is not None:
            return err  # an error in a file the config names (a CSV) points there already
        line = _find_line(self.text or "", err.key) if err.key else None
        return err.located(self.file, line)


def preset_path(name: str) -> Path:
    """The TOML file of preset `name` (one of `PRESETS`)."""
    if name not in PRESETS:
        close = difflib.get_close_matches(str(name), PRESETS, n=1)
        hint = f'; did you mean "{close[0]}"?' if close else ""
        valid = ", ".join(f'"{p}"' for p in PRESETS)
        raise ConfigError(
            f'unknown preset "{name}" (valid: {valid}){hint}', key="preset", value=name
        )
    return Path(str(resources.files("ciliahop") / "presets" / f"{name}.toml"))


def load_params(
    preset: str | None = DEFAULT_PRESET,
    config: str | os.PathLike[str] | Mapping[str, Any] | Params | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Params:
    """Resolve and validate a parameter set.

    Args:
        preset: a name from `PRESETS` ("table1" by default), or None for the model defaults
            alone (which equal "table1").
        config: a TOML file (path), a nested dict in the same layout, or a `Params`; its keys
            replace the preset's.
        overrides: a dict of dotted keys (``{"cilia.angle_deg": 60}``) or sections
            (``{"cilia": {"angle_deg": 60}}``) replacing both. NumPy scalars and arrays are
            accepted as numbers and lists.

    Returns:
        The resolved `Params`.

    Raises:
        ConfigError: for the first invalid key or value, naming it, its value and what would be
            valid, with the file and line when it came from a TOML file.
    """
    layers: list[_Layer] = []
    if preset is not None:
        path = preset_path(preset)
        layers.append(_read_toml(path, label=f'preset "{preset}"', file=None))
    if isinstance(config, Params):
        layers.append(_Layer("config", config.to_dict()))
    elif isinstance(config, Mapping):
        layers.append(_Layer("config", plain(dict(config))))
    elif isinstance(config, (str, os.PathLike)):
        path = Path(config)
        layers.append(_read_toml(path, label=str(path), file=path))
    elif config is not None:
        raise ConfigError(
            f"`config` = {config!r:.40}: must be a TOML file name, a dict of sections or a "
            f"Params, not {type(config).__name__}",
            key="config",
            value=config,
        )
    if overrides:
        if not isinstance(overrides, Mapping):
            raise ConfigError(
                f"overrides must be a dict of dotted keys, not {type(overrides).__name__}",
                key="overrides",
            )
        layers.append(_Layer("overrides", _nest(overrides)))
    for rank, layer in enumerate(layers):
        layer.rank = rank
    return _resolve(layers)


def _read_toml(path: Path, *, label: str, file: Path | None) -> _Layer:
    shown = file if file is not None else path
    text = read_text_file(path, "config file", shown=shown)
    try:
        data = _toml.loads(text)
    except tomllib.TOMLDecodeError as err:
        what, line, column = _toml.position(err)
        col = f" at column {column}" if column is not None else ""
        raise ConfigError(f"invalid TOML{col}: {what}", file=shown, line=line) from None
    return _Layer(label, data, file=file, text=text)


def _resolve(layers: list[_Layer]) -> Params:
    merged: dict[str, dict[str, Any]] = {}
    origin: dict[str, _Layer] = {}
    for layer in layers:
        for section, values in layer.data.items():
            if section not in SECTIONS:
                kind = "section" if isinstance(values, Mapping) else "key"
                raise layer.locate(
                    ConfigError(unknown_key_message(section, kind), key=section, value=values)
                )
            if not isinstance(values, Mapping):
                raise layer.locate(_not_a_table(section, values, SECTIONS[section]))
            _merge(
                SECTIONS[section], section, values, merged.setdefault(section, {}), layer, origin
            )

    def locate(err: ConfigError) -> ConfigError:
        base = (err.key or "").split("[")[0]
        layer = origin.get(base)
        return layer.locate(err) if layer is not None else err

    from_site = _apply_site(merged, origin)
    _resolve_points_file(merged, origin)
    try:
        params = Params.model_validate(merged)
    except ValidationError as exc:
        raise locate(_translate(exc)) from None
    params._from_site = from_site
    try:
        _check_consistency(params)
        check_ranges(params, origin)
        _check_anchored_placement(params)
    except ConfigError as err:
        raise locate(err) from None
    return params


def _not_a_table(key: str, value: Any, model: type[_Section]) -> ConfigError:
    """A section or sub-table given as a value."""
    return ConfigError(
        f"`{key}` = {format_value(value)}: must be a table of keys "
        f"(e.g. `{key}.{next(iter(model.model_fields))}`)",
        key=key,
        value=value,
    )


def _merge(
    model: type[_Section],
    prefix: str,
    values: Mapping[str, Any],
    target: dict[str, Any],
    layer: _Layer,
    origin: dict[str, _Layer],
) -> None:
    """Merge one layer's `values` of the table `prefix` into `target`, key by key (a sub-table
    key by key too), recording which layer gave each key."""
    for name, value in values.items():
        key = f"{prefix}.{name}"
        if name not in model.model_fields:
            raise layer.locate(ConfigError(unknown_key_message(key), key=key, value=value))
        sub = _subsection(model.model_fields[name])
        if sub is None:
            target[name] = value
            origin[key] = layer
            continue
        if not isinstance(value, Mapping):
            raise layer.locate(_not_a_table(key, value, sub))
        _merge(sub, key, value, target.setdefault(name, {}), layer, origin)


def _apply_site(merged: dict[str, Any], origin: Mapping[str, _Layer]) -> frozenset[str]:
    """Set gravity and escape speed from `environment.site`, each unless given in the site's
    layer or a later one; returns the keys set. An unknown site is left to the validation."""
    env = merged.get("environment")
    if not isinstance(env, dict) or not isinstance(env.get("site"), str):
        return frozenset()
    site = SITES.get(env["site"])
    if site is None:
        return frozenset()
    rank = origin["environment.site"].rank
    values = {"gravity_m_s2": site.gravity_m_s2, "escape_speed_m_s": site.escape_speed_m_s}
    set_here = set()
    for name, value in values.items():
        given = origin.get(f"environment.{name}")
        if given is None or given.rank < rank:
            env[name] = value
            set_here.add(f"environment.{name}")
    return frozenset(set_here)


def _resolve_points_file(merged: dict[str, Any], origin: Mapping[str, _Layer]) -> None:
    """`terrain.points_file` relative to the config file that names it."""
    terrain = merged.get("terrain")
    if not isinstance(terrain, dict):
        return
    name = terrain.get("points_file")
    layer = origin.get("terrain.points_file")
    if isinstance(name, str) and name and layer is not None and layer.file is not None:
        path = Path(name)
        if not path.is_absolute():
            terrain["points_file"] = str(layer.file.parent / path)


def _translate(exc: ValidationError) -> ConfigError:
    """The first pydantic error as one sentence: key, value, what is valid, unit."""
    error = exc.errors()[0]
    loc = [str(p) for p in error["loc"]]
    # the longest prefix of the location that is a key (sub-tables give three parts)
    key = next(
        (".".join(loc[:n]) for n in range(len(loc), 1, -1) if ".".join(loc[:n]) in KEYS),
        ".".join(loc[:2]),
    )
    value = error.get("input")
    cause = (error.get("ctx") or {}).get("error")
    if isinstance(cause, _Invalid):
        requirement = cause.requirement
        if cause.index is not None:
            shown_key, value = f"{key}[{cause.index}]{cause.suffix}", cause.value
        else:
            shown_key = key
    else:
        shown_key, requirement = key, error["msg"]
    return ConfigError(
        f"`{shown_key}` = {format_value(value)}: {requirement.replace(_UNIT, _unit_suffix(key))}",
        key=shown_key,
        value=value,
    )


_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\s*(#.*)?$")


_ARRAY_HEADER = re.compile(r"^\s*\[\[\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]\s*(#.*)?$")


_ASSIGN = re.compile(r"^\s*([A-Za-z0-9_.\-\"' ]+?)\s*=")


def _find_line(text: str, key: str) -> int | None:
    """The 1-based line of `key` (dotted; an index suffix is ignored) in TOML `text`: under its
    [section] header, as a dotted key, or inside an inline table; the header itself for a
    section-level key."""
    base = key.split("[")[0]
    section, _, name = base.partition(".")
    current = ""
    inline_line = None
    tables: dict[str, int] = {}  # [[array.of.tables]] seen so far, by name
    for number, line in enumerate(text.splitlines(), start=1):
        array = _ARRAY_HEADER.match(line)
        if array:
            table = _unquote(array.group(1))
            tables[table] = tables.get(table, -1) + 1
            current = f"{table}[{tables[table]}]"  # `terrain.rocks[2]`: keys inside it follow
            if key == current or (base == table and tables[table] == 0 and inline_line is None):
                inline_line = number
            continue
        header = _HEADER.match(line)
        if header:
            current = _unquote(header.group(1))
            if not name and current == section:
                return number
            continue
        assign = _ASSIGN.match(line)
        if not assign:
            continue
        lhs = _unquote(assign.group(1))
        full = f"{current}.{lhs}" if current else lhs
        if full in (key, base):
            return number
        if not name and full.split(".")[0] == section:
            return number
        if base.startswith(f"{full}.") and inline_line is None:
            inline_line = number  # `cilia = { angle_deg = 80 }`, `rock_field = { seed = 3 }`
    return inline_line


def _unquote(dotted: str) -> str:
    return ".".join(part.strip().strip("\"'") for part in dotted.split("."))

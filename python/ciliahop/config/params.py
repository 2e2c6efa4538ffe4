"""The resolved parameters: `Params`, one validated, immutable parameter set."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

from .._plain import plain
from ..errors import ConfigError
from .keys import KEYS, SUBSECTIONS, KeyInfo, key_info, unknown_key_message
from .sections import (
    SECTIONS,
    BodySection,
    CiliaSection,
    ContactSection,
    ControlSection,
    EnvironmentSection,
    MotorSection,
    RunSection,
    SensorsSection,
    SolverSection,
    TerrainSection,
)


class Params(BaseModel):
    """A resolved, validated, immutable parameter set. Build it with `load_params`.

    Values are kept as they were given (a per-cilium scalar stays a scalar, an unset
    `cilia.root_x_m` stays None); `to_core_dict` expands them for the core.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    body: BodySection = Field(default_factory=BodySection)
    environment: EnvironmentSection = Field(default_factory=EnvironmentSection)
    cilia: CiliaSection = Field(default_factory=CiliaSection)
    motor: MotorSection = Field(default_factory=MotorSection)
    contact: ContactSection = Field(default_factory=ContactSection)
    terrain: TerrainSection = Field(default_factory=TerrainSection)
    run: RunSection = Field(default_factory=RunSection)
    control: ControlSection = Field(default_factory=ControlSection)
    solver: SolverSection = Field(default_factory=SolverSection)
    sensors: SensorsSection = Field(default_factory=SensorsSection)

    # the keys `environment.site` set (not given): left out of `to_dict`, so that a later
    # layer naming another site sets them again
    _from_site: frozenset[str] = PrivateAttr(default=frozenset())

    def get(self, key: str) -> Any:
        """The value of a dotted key as given (``params.get("cilia.angle_deg")``)."""
        if key not in KEYS:
            raise ConfigError(unknown_key_message(key), key=key)
        value: Any = self
        for part in key.split("."):
            value = getattr(value, part)
        return value

    def with_overrides(self, overrides: Mapping[str, Any]) -> Params:
        """A new parameter set: these values with `overrides` (dotted keys) applied on top."""
        from .load import load_params

        return load_params(preset=None, config=self, overrides=overrides)

    def duty_schedule(self) -> list[list[float]]:
        """The duty as [t_s, duty] points; a constant duty d is [[0.0, d]]."""
        duty = self.motor.duty
        if isinstance(duty, tuple):
            return [[t, d] for t, d in duty]
        return [[0.0, duty]]

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict of the values as given, in config-file layout (lists, not tuples;
        unset keys and the values `environment.site` set are left out; sub-tables nested).
        `load_params(config=d)` reads it back."""
        out: dict[str, dict[str, Any]] = {}
        for section in SECTIONS:
            values = plain(getattr(self, section))
            for key in self._from_site:
                if key.startswith(f"{section}."):
                    values.pop(key.partition(".")[2], None)
            out[section] = values
        return out

    def flat(self) -> dict[str, Any]:
        """Every key that is set, dotted, with its value as `to_dict` gives it."""
        flat: dict[str, Any] = {}

        def walk(prefix: str, values: Mapping[str, Any]) -> None:
            for name, value in values.items():
                key = f"{prefix}.{name}"
                if key in SUBSECTIONS:
                    walk(key, value)
                else:
                    flat[key] = value

        for section, values in self.to_dict().items():
            walk(section, values)
        return flat

    def to_core_dict(self) -> dict[str, dict[str, Any]]:
        """The nested dict `ciliahop._core` takes (`ciliahop.lowering.core_dict`): every
        per-cilium field a list of length `cilia.count`, the terrain composed, the site
        resolved."""
        from ..lowering import core_dict  # above config and terrain: the composition is there

        return core_dict(self)

    def to_toml(self) -> str:
        """A TOML config with every key, its unit and meaning as comments; loading it with
        ``load_params(config=path)`` gives back identical parameters (`render.params_toml`)."""
        from .render import params_toml

        return params_toml(self)

    def rows(self) -> Iterator[tuple[str, Any, KeyInfo]]:
        """(dotted key, value as given, KeyInfo) for every key in table order."""
        for key in KEYS:
            yield key, self.get(key), key_info(key)

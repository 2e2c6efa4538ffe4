"""Parameters of the robot and the solver: presets, TOML config files, overrides and validation.

The key names, units and defaults are those of the config table in docs/model.md (Table I of
Nagaoka & Yoshida, IROS 2013, with its errata resolved). Values are resolved in layers, each
replacing the keys it names:

    model defaults < preset (``"table1"`` unless told) < config file or dict < overrides

and the result is validated as a whole before any work is done. Every refusal is a
`ConfigError` naming the key, the value and what would be valid, with the file and line when
the value came from a TOML file.

Example::

    params = load_params(overrides={"cilia.angle_deg": 60, "motor.duty": 0.5})
    params.cilia.angle_deg                 # 60.0
    params.to_core_dict()["cilia"]["root_x_m"]   # [0.035, 0.025, ..., -0.035]

The package, one job a module (docs/design.md, "The config package"):

- `_values`: the value checks (coercers) the keys are declared with;
- `ranges`: each key's plausible range and each list's size bound (key metadata);
- `sections`: the sections, one model a `[section]`, each key with default, unit and doc;
- `keys`: the key table (`KEYS`, `key_info`) and unknown-key messages;
- `params`: the resolved model, `Params`;
- `checks`: the rules across keys, ranges and time scales;
- `overrides`: dotted keys and `--set key=value`;
- `load`: presets, layers, files and their line numbers (`load_params`);
- `render`: a `Params` as TOML, and the reference page.
"""

from __future__ import annotations

from ..formatting import format_value
from .keys import KEYS, RESOLVED_KEYS, SUBSECTIONS, KeyInfo, key_info, unknown_key_message
from .load import DEFAULT_PRESET, PRESET_DESCRIPTIONS, PRESETS, load_params, preset_path
from .overrides import parse_assignment, parse_assignments
from .params import Params
from .render import reference_markdown
from .sections import (
    PER_CILIUM_FIELDS,
    SECTIONS,
    BodySection,
    CiliaSection,
    ContactSection,
    ControlSection,
    EnvironmentSection,
    FrictionPatchTable,
    MotorSection,
    RockFieldSection,
    RockTable,
    RoughnessSection,
    RunSection,
    SolverSection,
    StepTable,
    TerrainSection,
    default_root_x_m,
)

__all__ = [
    "DEFAULT_PRESET",
    "KEYS",
    "PER_CILIUM_FIELDS",
    "PRESETS",
    "PRESET_DESCRIPTIONS",
    "RESOLVED_KEYS",
    "SECTIONS",
    "SUBSECTIONS",
    "BodySection",
    "CiliaSection",
    "ContactSection",
    "ControlSection",
    "EnvironmentSection",
    "FrictionPatchTable",
    "KeyInfo",
    "MotorSection",
    "Params",
    "RockFieldSection",
    "RockTable",
    "RoughnessSection",
    "RunSection",
    "SolverSection",
    "StepTable",
    "TerrainSection",
    "default_root_x_m",
    "format_value",
    "key_info",
    "load_params",
    "parse_assignment",
    "parse_assignments",
    "preset_path",
    "reference_markdown",
    "unknown_key_message",
]

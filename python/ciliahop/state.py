"""The hybrid state of a run, saved and resumed (docs/results.md, "Resuming a run").

`Result.final_state` is a `HybridState`: the continuous state, every tip's mode, anchor and
airborne shape, and the step controller's memory at the last step point the run reached.
``simulate(duration_s, initial_state=state)`` goes on from it as if the first run had never
stopped: its samples, events and final state are those of the uninterrupted run, bit for bit.
A state is plain data: `save` writes it as JSON (floats in their shortest exact form), `load`
reads it back, and a Parquet file written by ciliahop carries its run's final state too.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ConfigError

if TYPE_CHECKING:
    from .config import Params

__all__ = ["HybridState", "load_state"]

FORMAT = "ciliahop-state"
VERSION = 1
# the Parquet metadata key that holds a run's final state
METADATA_KEY = "ciliahop.final_state"


@dataclass(frozen=True)
class HybridState:
    """A run's state at one instant, as the core saved it.

    Attributes:
        raw: the core's dict of plain numbers and lists: ``t_s``, ``y`` (the continuous
            state, the core's layout), ``law`` ("anchored" or "printed"), ``modes`` (per
            cilium, codes of `Result.modes`), the law's ``pieces`` and, under the anchored
            law, ``flights`` ([lift-off time, length, bend, bend at the reference time] per cilium),
            ``reference_s`` and ``finished_flight_loss_j``; ``step`` (the controller's
            ``h_s``, ``err_previous``, ``rejected_last``), ``recorded_until_s`` and
            ``energy_reference_j`` (the audit's reference energy, J); ``control`` (the
            controller's and the PWM carrier's memory, docs/control.md: ``updates``,
            ``duty``, ``integral_m``, ``last_x_m``, ``speed_m_s``, ``arrived``,
            ``pwm_periods``, ``pwm_duty``, ``pwm_on``).
        params: the parameters of the run that saved it (saved with it, so that a resumed
            run is the same robot unless told otherwise), or None.
    """

    raw: Mapping[str, Any]
    params: Params | None = None

    @property
    def t_s(self) -> float:
        """Where the integration stands (s), at or just before `recorded_until_s`."""
        return float(self.raw["t_s"])

    @property
    def recorded_until_s(self) -> float:
        """The end of the run that saved it (s): a resumed run records after it and ends
        `duration_s` later."""
        return float(self.raw["recorded_until_s"])

    @property
    def contact_law(self) -> str:
        """The contact law the state belongs to (`"anchored"` or `"printed"`)."""
        return str(self.raw["law"])

    def to_dict(self) -> dict[str, Any]:
        """The state as JSON-ready data, with its format, version and parameters (TOML)."""
        params = {} if self.params is None else {"params": self.params.to_toml()}
        return {"format": FORMAT, "version": VERSION, **self.raw, **params}

    def to_json(self) -> str:
        """The state and its parameters as JSON, every float exact (`load_state` reads it)."""
        # NaN and infinities (a step of 0, a flight never begun) as JSON's non-standard
        # literals, which json.loads reads back exactly
        return json.dumps(self.to_dict(), allow_nan=True)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the state to `path` as JSON (atomically: a temporary file renamed)."""
        from ._io import atomic_path

        target = Path(path)
        with atomic_path(target) as tmp:
            tmp.write_text(self.to_json() + "\n", encoding="utf-8")
        return target

    @staticmethod
    def from_dict(data: Mapping[str, Any], *, source: str = "initial_state") -> HybridState:
        """A state from `to_dict`'s data (or the core's dict); ConfigError naming `source`
        when it is not one."""
        if not isinstance(data, Mapping):
            raise ConfigError(
                f"`{source}` must be a saved state (a HybridState, its dict or a JSON file), "
                f"not {type(data).__name__}",
                key=source,
            )
        if "format" in data and data["format"] != FORMAT:
            raise ConfigError(f"`{source}`: format {data['format']!r} is not {FORMAT!r}")
        if data.get("version", VERSION) != VERSION:
            raise ConfigError(
                f"`{source}`: version {data.get('version')!r}; this ciliahop reads version "
                f"{VERSION}"
            )
        missing = [k for k in ("t_s", "y", "law", "modes", "step") if k not in data]
        if missing:
            raise ConfigError(f"`{source}` is not a saved state: it lacks {', '.join(missing)}")
        raw = {k: v for k, v in data.items() if k not in ("format", "version", "params")}
        params = None
        if isinstance(data.get("params"), str):
            params = _params_from_toml(data["params"], source)
        return HybridState(raw, params)


def load_state(path: str | os.PathLike[str]) -> HybridState:
    """Read a state saved by `HybridState.save` (JSON) or the final state in the metadata of
    a Parquet file written by ciliahop; ConfigError naming the file otherwise."""
    from .limits import not_a_regular_file

    file = Path(path)
    if not file.exists():
        raise ConfigError("no such file", file=file)
    problem = not_a_regular_file(file, "a saved state")
    if problem is not None:
        raise ConfigError(problem, file=file)
    if file.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            meta = pq.read_schema(file).metadata or {}
        except (pa.ArrowException, OSError) as err:
            raise ConfigError(f"cannot read it as Parquet ({err})", file=file) from None
        text = meta.get(METADATA_KEY.encode())
        if text is None:
            raise ConfigError(
                f"has no `{METADATA_KEY}` metadata: written by a ciliahop without resumable "
                "runs, or not by ciliahop",
                file=file,
            )
        content = text.decode()
        saved_params = meta.get(b"ciliahop.params")
    else:
        saved_params = None
        try:
            content = file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"cannot read it ({err})", file=file) from None
    try:
        data = json.loads(content)
    except json.JSONDecodeError as err:
        raise ConfigError(
            f"is not a saved state (JSON error at line {err.lineno}, column {err.colno})",
            file=file,
        ) from None
    if saved_params is not None and isinstance(data, dict):
        data = {**data, "params": saved_params.decode()}
    try:
        return HybridState.from_dict(data, source=str(file))
    except ConfigError as err:
        raise ConfigError(err.message, file=file) from None


def _params_from_toml(text: str, source: str) -> Params:
    import tomllib

    from .config import load_params

    try:
        return load_params(preset=None, config=tomllib.loads(text))
    except (tomllib.TOMLDecodeError, ConfigError) as err:
        raise ConfigError(f"`{source}`: the parameters saved with it are invalid: {err}") from None

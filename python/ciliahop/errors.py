"""The exceptions ciliahop raises: one base class, one subclass per kind of failure.

`ConfigError` means the input was refused before any work was done; `SimulationError` means the
integration itself failed, and carries what was computed up to the failure.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .api import Result

__all__ = ["CiliahopError", "ConfigError", "MeasurementError", "SimulationError"]


class CiliahopError(Exception):
    """Base class of every error ciliahop raises on purpose."""


class ConfigError(CiliahopError, ValueError):
    """An invalid parameter, config file, preset or argument.

    Attributes:
        key: the dotted config key (``"cilia.angle_deg"``) or argument name (``"duration_s"``)
            at fault, or None when the whole input is at fault (a TOML syntax error).
        value: the offending value as given (None when there is none).
        file: the TOML file the value came from, or None for presets, dicts and overrides.
        line: the 1-based line in `file`, when it could be found.
        message: the explanation without the file and line prefix.
    """

    def __init__(
        self,
        message: str,
        *,
        key: str | None = None,
        value: Any = None,
        file: str | Path | None = None,
        line: int | None = None,
    ) -> None:
        self.message = message
        self.key = key
        self.value = value
        self.file = None if file is None else str(file)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        if self.file is not None and self.line is not None:
            return f"{self.file}:{self.line}: {self.message}"
        if self.file is not None:
            return f"{self.file}: {self.message}"
        return self.message

    def __reduce__(self) -> tuple[Any, ...]:
        # keyword-only attributes would be lost by Exception's default pickling (args only)
        return (
            _rebuild_config_error,
            (type(self), self.message, self.key, self.value, self.file, self.line),
        )

    def located(self, file: str | Path | None, line: int | None) -> ConfigError:
        """A copy of this error pointing at `file` and `line`."""
        return ConfigError(self.message, key=self.key, value=self.value, file=file, line=line)

    def prefixed(self, prefix: str) -> ConfigError:
        """A copy whose message starts with `prefix` (e.g. the index of a batch entry)."""
        return ConfigError(
            f"{prefix}{self.message}",
            key=self.key,
            value=self.value,
            file=self.file,
            line=self.line,
        )


class MeasurementError(ConfigError):
    """A measurement file refused: unreadable, malformed, a column missing, or a value that
    no measurement can have. `file`, `line` (1-based, counting every line of the file), `key`
    (the column) and `value` locate it; ``str(err)`` reads ``"file:line: message"``."""


class SimulationError(CiliahopError, RuntimeError):
    """A numerical failure of the integration (non-finite state, step size too small, too many
    steps) or an interruption (Ctrl-C).

    Attributes:
        result: the partial `Result`, with every sample recorded before the failure and
            ``result.status == "failed"``.
        kind: "NonFinite", "StepSizeTooSmall", "TooManySteps" or "Interrupted".
        time_s: the simulated time of the failure (s).
    """

    def __init__(self, message: str, *, result: Result, kind: str, time_s: float) -> None:
        self.result = result
        self.kind = kind
        self.time_s = time_s
        super().__init__(message)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild_simulation_error, (str(self), self.result, self.kind, self.time_s))


def _rebuild_config_error(
    cls: type[ConfigError],
    message: str,
    key: str | None,
    value: Any,
    file: str | None,
    line: int | None,
) -> ConfigError:
    return cls(message, key=key, value=value, file=file, line=line)


def _rebuild_simulation_error(
    message: str, result: Result, kind: str, time_s: float
) -> SimulationError:
    return SimulationError(message, result=result, kind=kind, time_s=time_s)

"""The plausible ranges of the config keys (`ciliahop.config.ranges`, key metadata) and their
check (`ciliahop.config.checks.check_ranges`), under the name they have always had."""

from __future__ import annotations

from .config.checks import check_ranges
from .config.ranges import (
    MAX_ENTRIES,
    MIN_TIMESCALE_S,
    RANGES,
    RK4_STEPS_PER_TIMESCALE,
    Range,
    entries_text,
    range_text,
)

__all__ = [
    "MAX_ENTRIES",
    "MIN_TIMESCALE_S",
    "RANGES",
    "RK4_STEPS_PER_TIMESCALE",
    "Range",
    "check_ranges",
    "entries_text",
    "range_text",
]

"""The plausible ranges of the config keys (`ciliahop.config.ranges`, key metadata) and their
check (`ciliahop.config.checks.check_ranges`), under the name they have always had."""

from __future__ import annotations

from .config.checks import check_ranges
from .config.ranges import *  # noqa: F403
from .config.ranges import __all__ as _RANGES_NAMES

__all__ = [*_RANGES_NAMES, "check_ranges"]

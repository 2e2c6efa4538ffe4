"""Units read from names and numbers written for tables: every column, summary figure and config
key of ciliahop ends in its unit (`mean_velocity_m_s`, `normal_force_n_3`), so tables and plots
label themselves."""

from __future__ import annotations

import re

from .formatting import format_number

__all__ = ["format_number", "unit_of"]

# Longest suffixes first, so that "_m_s" wins over "_s".
_SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_kg_m2", "kg·m²"),
    ("_j_m", "J/m"),
    ("_rad_s2", "rad/s²"),
    ("_m_s2", "m/s²"),
    ("_rad_s", "rad/s"),
    ("_m_s", "m/s"),
    ("_n_m", "N·m"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_kg", "kg"),
    ("_hz", "Hz"),
    ("_m", "m"),
    ("_s", "s"),
    ("_j", "J"),
    ("_w", "W"),
    ("_n", "N"),
    ("_v", "V"),
    ("_a", "A"),
)


def unit_of(name: str) -> str:
    """The unit a column or summary name ends with ("x_final_m" → "m"), or ""."""
    # per-cilium columns end in their index: normal_force_n_3, fz_n[3]
    lowered = re.sub(r"(_\d+|\[\d+\])$", "", name.lower())
    for suffix, unit in _SUFFIX_UNITS:
        if lowered.endswith(suffix):
            return unit
    return ""

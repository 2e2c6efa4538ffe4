"""Lowering a `Params` to the nested dict the compiled core takes. Above both `ciliahop.config`
and `ciliahop.terrain`: the terrain is composed (rocks sampled, roughness synthesised) here, not
in the data model."""

from __future__ import annotations

from typing import Any

from ._plain import plain
from .config.params import Params
from .config.sections import PER_CILIUM_FIELDS
from .terrain import composed_arrays

__all__ = ["core_dict"]


def core_dict(params: Params) -> dict[str, dict[str, Any]]:
    """The nested dict `ciliahop._core` takes: every section, every per-cilium field a list
    of length `cilia.count`, the duty a list of [t_s, duty] points, the terrain composed
    (`ciliahop.terrain.compose`; the points and rocks as arrays), the site resolved into
    gravity and escape speed."""
    # the terrain section is replaced by its composition below (not walked: 1e5 rock
    # tables take seconds to copy)
    out = {name: {} if name == "terrain" else plain(section) for name, section in params}
    out.pop("sensors", None)  # read off the run's samples in Python (ciliahop.sensors)
    out["environment"].pop("site", None)
    out["body"].pop("start", None)  # resolved in Python: a state handed to the core
    out["body"]["outline_m"] = plain(params.body.outline_m) or []  # []: the core's default
    out["cilia"] = {"count": params.cilia.count}
    for name in PER_CILIUM_FIELDS:
        out["cilia"][name] = params.cilia.values(name)
    out["motor"]["duty"] = params.duty_schedule()
    points, rocks, patches = composed_arrays(params)
    out["terrain"] = {"points_m": points, "rocks": rocks, "friction_patches": patches}
    return out

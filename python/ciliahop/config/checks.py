"""The checks of a parameter set as a whole, run by `load.load_params` after each key has passed
its own: per-cilium list lengths and the terrain's parts, the plausible ranges, then the
core's rules across keys (the anchored law, eq. 7, the outline, the drive; `_core.validate`,
mapped to the keys as written) and the start on a terrain, then the start height and the time
scales of the dynamics.

Every refusal is a `ConfigError` naming the key (and the cilium index), the value and what
would be valid."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core
from ..errors import ConfigError
from ..formatting import format_short, format_value
from ..lowering import core_dict
from ..terrain import composed_arrays, is_flat
from .keys import key_info
from .params import Params
from .ranges import MIN_TIMESCALE_S, RANGES, RK4_STEPS_PER_TIMESCALE
from .sections import PER_CILIUM_FIELDS

if TYPE_CHECKING:
    from .load import _Layer


def _check_consistency(params: Params) -> None:
    """Per-cilium list lengths and the terrain's parts: what the core's dict needs."""
    cilia = params.cilia
    n = cilia.count
    for name in PER_CILIUM_FIELDS:
        value = getattr(cilia, name)
        if isinstance(value, tuple) and len(value) != n:
            key = f"cilia.{name}"
            raise ConfigError(
                f"`{key}` = {format_value(value)} has {len(value)} values but `cilia.count` = {n}: "
                f"give {n} values (one per cilium) or a single number",
                key=key,
                value=list(value),
            )
    composed_arrays(params)  # every part of the terrain checked by the config's own rules


def _check_core_rules(params: Params, origin: Mapping[str, _Layer]) -> None:
    """The core's rules across keys (the anchored law's options, eq. 7 where it is in use, the
    outline, the drive), written once in `Params::validate` and the laws' `validate`, refused
    naming the keys as written; then the start on a terrain."""
    try:
        _core.validate(core_dict(params))
    except ValueError as err:
        raise _core_refusal(str(err), params, origin) from None
    _check_terrain_start(params)


def _check_terrain_start(params: Params) -> None:
    """The core's start on a terrain: the equilibrium start needs level ground under every tip."""
    if is_flat(params) or params.body.z0_m != "equilibrium":
        return  # a numeric start is placed by `_check_anchored_placement`
    try:
        _core.start_state(core_dict(params))
    except ValueError as err:
        text = str(err).removeprefix("invalid parameter ")
        raise ConfigError(
            f"`body.x0_m` = {format_value(params.body.x0_m)}: no start on this terrain ({text}); "
            "start the robot on level ground, or move the terrain's features "
            "(`terrain.x_min_m`)",
            key="body.x0_m",
            value=params.body.x0_m,
        ) from None


_NAMED_KEY = re.compile(r"`([a-z_0-9]+)\.([a-z_0-9]+)(?:\[(\d+)\])?`")


def _core_refusal(
    text: str, params: Params, origin: Mapping[str, _Layer] | None = None
) -> ConfigError:
    """The core's "`key`: = value: why" as a ConfigError. A per-cilium key given as one number
    loses its index (``cilia.angle_deg``, not ``cilia.angle_deg[3]``); a refusal naming several
    keys blames, and points at, the one set last (a config's μ0 over the preset's angle)."""
    named = re.match(r"(?:invalid parameter )?`([^`]+)`:? ?(.*)", text, re.S)
    if not named:
        return ConfigError(f"the core refused the parameters: {text}")

    def lookup(match: re.Match[str]) -> tuple[str, Any]:
        section, name, index = match[1], match[2], match[3]
        value = getattr(getattr(params, section, None), name, None)
        if index is not None and isinstance(value, (tuple, list)) and int(index) < len(value):
            return f"{section}.{name}[{index}]", value[int(index)]
        return f"{section}.{name}", value

    message = _NAMED_KEY.sub(lambda m: f"`{lookup(m)[0]}`", f"`{named[1]}` {named[2]}")
    keys = [lookup(m) for m in _NAMED_KEY.finditer(f"`{named[1]}` {named[2]}")]
    if not keys:
        return ConfigError(message, key=named[1])

    def rank(key: str) -> int:
        layer = (origin or {}).get(key.split("[")[0])
        return -1 if layer is None else layer.rank

    key, value = max(keys, key=lambda entry: rank(entry[0]))  # the first of the latest
    return ConfigError(message, key=key, value=value)


def _check_anchored_placement(params: Params) -> None:
    """A numeric start under the anchored law must not put a tip below the surface: the core's
    own placement check (the equilibrium is solved per run)."""
    if params.contact.law != "anchored" or params.body.z0_m == "equilibrium":
        return
    try:
        _core.start_state(core_dict(params))
    except ValueError as err:
        text = str(err).removeprefix("invalid parameter ").removeprefix("`body.z0_m`: ")
        raise ConfigError(f"`body.z0_m` {text}", key="body.z0_m", value=params.body.z0_m) from None


def _unit(key: str) -> str:
    try:
        return key_info(key).unit
    except KeyError:
        return "m" if key.endswith("_m") else ""


def _refuse(key: str, value: Any, message: str) -> ConfigError:
    return ConfigError(f"`{key}` = {format_short(value)}: {message}", key=key, value=value)


def _values(value: Any, shown: str, rest: list[str]) -> Any:
    """(shown key, number) for every number under `value`: a list's entries by index
    (``cilia.angle_deg[2]``, ``terrain.points_m[4]`` for both coordinates of a point), a table
    of a list by its key (``terrain.rocks[3].radius_m``)."""
    if rest:
        if isinstance(value, (list, tuple)):
            for i, entry in enumerate(value):
                yield from _values(
                    getattr(entry, rest[0], None), f"{shown}[{i}].{rest[0]}", rest[1:]
                )
        else:
            yield from _values(getattr(value, rest[0], None), f"{shown}.{rest[0]}", rest[1:])
    elif isinstance(value, (list, tuple)):
        for i, entry in enumerate(value):
            for item in entry if isinstance(entry, (list, tuple)) else (entry,):
                yield f"{shown}[{i}]", item
    else:
        yield shown, value


def check_ranges(params: Any, origin: Mapping[str, _Layer] | None = None) -> None:
    """Refuse the first value outside its plausible range, then the core's rules across keys
    (blaming the key set last in `origin`'s layers), the start height and the time scales."""
    for key, allowed in RANGES.items():
        if key == "motor.duty":
            continue  # a constant or a schedule, checked by the config itself
        head, *rest = key.split(".")
        for shown, item in _values(getattr(params, head, None), head, rest):
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                continue  # a string choice, "equilibrium", None: not a magnitude
            # an integer compared as an integer: 2^63 - 1 is not rounded up to 2^63
            x = (
                item
                if isinstance(item, int) or abs(item) < 1e308
                else math.copysign(math.inf, item)
            )
            if allowed.contains(x):
                continue
            reason = f" ({allowed.reason})" if allowed.reason else ""
            raise _refuse(
                shown,
                item,
                f"outside the plausible range {allowed.text(_unit(key))}{reason}",
            )
    _check_core_rules(params, origin or {})
    _check_start_height(params)
    _check_timescales(params)


def _per_cilium(params: Any, name: str) -> list[float]:
    return list(params.cilia.values(name))


def _check_start_height(params: Any) -> None:
    """A numeric `body.z0_m` must start the body above the surface: the centre of mass and
    every cilium root at z ≥ 0, and no undeformed tip pressed in by more than half its length
    (Table I's printed 0.0345 m presses them in by 0.5 mm of 16 mm: allowed, preset
    "paper-literal")."""
    z0 = params.body.z0_m
    if isinstance(z0, str):
        return
    cilia = _core.cilia_geometry(
        core_dict(params),
        np.zeros(1),
        np.full(1, float(z0)),
        np.full(1, float(params.body.theta0_rad)),
    )
    lengths = _per_cilium(params, "length_m")
    roots, tips = cilia["root_z_m"][0], cilia["tip_z_m"][0]  # eq. 4
    for i, (root, tip, h) in enumerate(zip(roots.tolist(), tips.tolist(), lengths, strict=True)):
        if root < 0.0:
            raise _refuse(
                "body.z0_m",
                z0,
                f"starts the root of cilium {i} at z = {root:.6g} m, below the surface (z < 0); "
                f'give a height ≥ {z0 - root:.6g} m or "equilibrium"',
            )
        sin_tilt = abs(root - tip) / h  # |sin(θ + φ_i)|: the tip is h below the root
        pressed = -tip / max(sin_tilt, 1e-12)
        if tip < 0.0 and pressed > 0.5 * h:
            need = z0 - tip - 0.5 * h * sin_tilt
            raise _refuse(
                "body.z0_m",
                z0,
                f"starts the tip of cilium {i} at z = {tip:.6g} m, pressed into the surface by "
                f"more than half its length ({h:.6g} m); give a height ≥ {need:.6g} m or "
                '"equilibrium"',
            )


def _check_timescales(params: Any) -> None:
    """The fastest time scale of the dynamics must be ≥ MIN_TIMESCALE_S (and resolved by rk4's
    fixed step): a stiffness whose contact period the integrator cannot resolve is refused by
    the stiffness key, and likewise the damping and the motor's constants."""
    mass = params.body.mass_kg
    k_sum = sum(_per_cilium(params, "stiffness_n_m"))
    c_sum = sum(_per_cilium(params, "damping_n_s_m"))
    m = params.motor
    scales: list[tuple[str, Any, str, float]] = []
    if k_sum > 0:
        period = 2 * math.pi * math.sqrt(mass / k_sum)
        scales.append(
            (
                "cilia.stiffness_n_m",
                params.cilia.stiffness_n_m,
                "the contact period 2π√(M/Σk_h)",
                period,
            )
        )
    if c_sum > 0:
        scales.append(
            (
                "cilia.damping_n_s_m",
                params.cilia.damping_n_s_m,
                "the damper time M/Σc_h",
                mass / c_sum,
            )
        )
    if m.inductance_h > 0:
        scales.append(
            (
                "motor.inductance_h",
                m.inductance_h,
                "the electrical time constant L_M/R_M",
                m.inductance_h / m.resistance_ohm,
            )
        )
    if m.back_emf_v_s_rad * m.torque_constant_n_m_a > 0:
        scales.append(
            (
                "motor.rotor_inertia_kg_m2",
                m.rotor_inertia_kg_m2,
                "the motor's mechanical time constant J_M R_M/(K_E K_τ)",
                m.rotor_inertia_kg_m2
                * m.resistance_ohm
                / (m.back_emf_v_s_rad * m.torque_constant_n_m_a),
            )
        )
    if m.back_emf_v_s_rad > 0 and m.supply_voltage_v != 0:
        scales.append(
            (
                "motor.supply_voltage_v",
                m.supply_voltage_v,
                "the no-load revolution 2π K_E/|V|",
                2 * math.pi * m.back_emf_v_s_rad / abs(m.supply_voltage_v),
            )
        )
    rk4 = getattr(params.solver, "method", None) == "rk4"
    for key, value, what, scale in scales:
        if scale < MIN_TIMESCALE_S:
            raise _refuse(
                key,
                value,
                f"makes {what} = {scale:.3g} s, shorter than {MIN_TIMESCALE_S:g} s: the "
                "integrator cannot resolve it in a reasonable number of steps",
            )
        if rk4 and params.solver.fixed_step_s > scale / RK4_STEPS_PER_TIMESCALE:
            raise _refuse(
                "solver.fixed_step_s",
                params.solver.fixed_step_s,
                f"rk4 cannot resolve {what} = {scale:.3g} s (set by `{key}`) with this step; "
                f"give a step ≤ {scale / RK4_STEPS_PER_TIMESCALE:.3g} s",
            )
    if m.eccentric_mass_kg >= mass:
        raise _refuse(
            "motor.eccentric_mass_kg",
            m.eccentric_mass_kg,
            f"must be less than `body.mass_kg` = {format_short(mass)} kg (the eccentric mass is "
            "part of the robot)",
        )

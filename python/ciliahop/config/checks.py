"""The checks of a parameter set as a whole, run by `load.load_params` after each key has passed
its own: per-cilium list lengths, the drive, the anchored law, the outline, eq. 7, the terrain
and the start on it, then the plausible ranges and the time scales of the dynamics.

Every refusal is a `ConfigError` naming the key (and the cilium index), the value and what
would be valid."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core
from .._plain import plain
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


def _check_consistency(params: Params, origin: Mapping[str, _Layer]) -> None:
    """Checks across keys: per-cilium list lengths, r_m > 0 for the paper's reaction torque,
    and eq. 7's μ0·|tan φ| < 1."""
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

    if params.contact.law == "anchored":
        _check_anchored(params, origin)
    _check_outline(params)
    _check_terrain(params)

    _check_drive(params)
    if params.motor.reaction_torque == "paper" and not params.motor.shaft_offset_m > 0.0:
        raise ConfigError(
            f"`motor.shaft_offset_m` = {format_value(params.motor.shaft_offset_m)}: must be > 0 "
            'with `motor.reaction_torque` = "paper", which divides the torque by it (m)',
            key="motor.shaft_offset_m",
            value=params.motor.shaft_offset_m,
        )

    def rank(key: str) -> int:
        layer = origin.get(key)
        return -1 if layer is None else layer.rank

    if not params.contact.uses_eq7:
        return
    angles, mus = cilia.values("angle_deg"), cilia.values("friction_mu0")
    per_angle = isinstance(cilia.angle_deg, tuple)
    per_mu = isinstance(cilia.friction_mu0, tuple)
    for i, (phi, mu0) in enumerate(zip(angles, mus, strict=True)):
        product = mu0 * abs(math.tan(math.radians(phi)))
        if product < 1.0:
            continue
        shown = f"{product:.2f}" if product < 100 else f"{product:.3g}"
        limit = math.degrees(math.atan(1.0 / mu0))
        phi_text, mu_text = f"{phi:.10g}", f"{mu0:.10g}"
        if rank("cilia.friction_mu0") > rank("cilia.angle_deg"):
            key = f"cilia.friction_mu0[{i}]" if per_mu else "cilia.friction_mu0"
            angle_key = f"cilia.angle_deg[{i}]" if per_angle else "cilia.angle_deg"
            mu_max = 1.0 / abs(math.tan(math.radians(phi)))
            raise ConfigError(
                f"`{key}` = {mu_text} makes μ0·|tanφ| = {shown} ≥ 1 at `{angle_key}` = "
                f"{phi_text} (eq. 7 needs μ0 < {mu_max:.3g} at {phi_text}°)",
                key=key,
                value=mu0,
            )
        key = f"cilia.angle_deg[{i}]" if per_angle else "cilia.angle_deg"
        modulo = "" if abs(phi) <= 180.0 else " modulo 180°"
        raise ConfigError(
            f"`{key}` = {phi_text} makes μ0·|tanφ| = {shown} ≥ 1 (eq. 7 undefined for |φ| "
            f"between {limit:.1f}° and {180.0 - limit:.1f}°{modulo} at μ0 = {mu_text})",
            key=key,
            value=phi,
        )


def _check_drive(params: Params) -> None:
    """The coupled drive's own requirements: a rotor with inertia of its own, no separate
    reaction or load torque (both are part of the coupling)."""
    m = params.motor
    if m.eccentric != "coupled":
        return
    centrifugal = 'or set `motor.eccentric` = "centrifugal" (eqs. 8 and 11 as printed)'
    rotor = m.rotor_inertia_kg_m2 - m.eccentric_mass_kg * m.eccentric_radius_m**2
    if not rotor > 0.0:
        raise ConfigError(
            f"`motor.rotor_inertia_kg_m2` = {format_value(m.rotor_inertia_kg_m2)} is not more than "
            f"`motor.eccentric_mass_kg` · `motor.eccentric_radius_m`² = "
            f"{format_value(m.eccentric_mass_kg * m.eccentric_radius_m**2)}: the coupled drive "
            f"needs J_r = J_M − m r_e² > 0 (J_M includes the eccentric mass) {centrifugal}",
            key="motor.rotor_inertia_kg_m2",
            value=m.rotor_inertia_kg_m2,
        )
    if m.reaction_torque != "physical":
        raise ConfigError(
            f'`motor.reaction_torque` = "{m.reaction_torque}": the coupled drive applies the '
            f'physical reaction as part of the coupling; use "physical" {centrifugal}',
            key="motor.reaction_torque",
            value=m.reaction_torque,
        )
    if m.gravity_load_torque:
        raise ConfigError(
            "`motor.gravity_load_torque` = true: the coupled drive has the eccentric mass's "
            f"weight in it already; use false {centrifugal}",
            key="motor.gravity_load_torque",
            value=True,
        )


def _check_anchored(params: Params, origin: Mapping[str, _Layer]) -> None:
    """The anchored law's own requirements: axial damping, Coulomb friction, unilateral contact."""
    del origin
    printed = 'or set `contact.law` = "printed"'
    for i, c_h in enumerate(params.cilia.values("damping_n_s_m")):
        if not c_h > 0.0:
            per = isinstance(params.cilia.damping_n_s_m, tuple)
            key = f"cilia.damping_n_s_m[{i}]" if per else "cilia.damping_n_s_m"
            raise ConfigError(
                f"`{key}` = {format_value(c_h)}: the anchored law needs an axial damping > 0 "
                f"(a massless tip slides at the rate its damper allows); give a value > 0 (N·s/m) "
                f"{printed}",
                key=key,
                value=c_h,
            )
    if params.contact.friction_law != "coulomb":
        raise ConfigError(
            f'`contact.friction_law` = "{params.contact.friction_law}" is a printed-law option: '
            f'the anchored law has Coulomb friction; use "coulomb" {printed}',
            key="contact.friction_law",
            value=params.contact.friction_law,
        )
    if not params.contact.unilateral:
        raise ConfigError(
            "`contact.unilateral` = false is a printed-law option: an anchored tip can only push; "
            f"use true {printed}",
            key="contact.unilateral",
            value=False,
        )


def _check_outline(params: Params) -> None:
    """The body outline runs counter-clockwise (a positive area), as the core's contact needs."""
    outline = params.body.outline_m
    if not outline:
        return
    area = 0.5 * sum(
        x0 * z1 - x1 * z0
        for (x0, z0), (x1, z1) in zip(outline, (*outline[1:], outline[0]), strict=True)
    )
    if not area > 0.0:
        turn = "clockwise" if area < 0 else "without area"
        raise ConfigError(
            f"`body.outline_m` = {format_value(outline)}: the vertices run {turn}; give them "
            "counter-clockwise in the body frame (x forward, z up)",
            key="body.outline_m",
            value=plain(outline),
        )


def _check_terrain(params: Params) -> None:
    """Compose the terrain (every part's checks), then the core's own checks of it and of the
    start on it: the equilibrium start needs level ground under every tip."""
    composed_arrays(params)
    if is_flat(params):
        return
    core = core_dict(params)
    try:
        _core.validate(core)
    except ValueError as err:
        raise _core_refusal(str(err)) from None
    if params.body.z0_m != "equilibrium":
        return  # placed by `_check_anchored_placement`
    try:
        _core.start_state(core)
    except ValueError as err:
        text = str(err).removeprefix("invalid parameter ")
        raise ConfigError(
            f"`body.x0_m` = {format_value(params.body.x0_m)}: no start on this terrain ({text}); "
            "start the robot on level ground, or move the terrain's features "
            "(`terrain.x_min_m`)",
            key="body.x0_m",
            value=params.body.x0_m,
        ) from None


def _core_refusal(text: str) -> ConfigError:
    """The core's "invalid parameter `key`: ..." as a ConfigError naming the key."""
    named = re.match(r"(?:invalid parameter )?`([^`]+)`:? ?(.*)", text, re.S)
    if named:
        return ConfigError(f"`{named[1]}` {named[2]}", key=named[1])
    return ConfigError(f"the core refused the parameters: {text}")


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


def check_ranges(params: Any) -> None:
    """Refuse the first value outside its plausible range, then the cross-key checks."""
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
    try:
        cilia = _core.cilia_geometry(
            core_dict(params),
            np.zeros(1),
            np.full(1, float(z0)),
            np.full(1, float(params.body.theta0_rad)),
        )
    except ValueError as err:
        raise _core_refusal(str(err)) from None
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

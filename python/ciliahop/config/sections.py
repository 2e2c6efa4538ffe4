"""The sections of the model page's config table: one pydantic model a `[section]`, each key
with its default, unit, symbol and doc."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field

from .. import _core
from ..sites import SITES
from ._values import (
    DutySchedule,
    Finite,
    NonNegative,
    PerCiliumFinite,
    PerCiliumNonNegative,
    PerCiliumPositive,
    Points,
    Positive,
    _Boolean,
    _check,
    _Choice,
    _Duty,
    _field,
    _Integer,
    _OptionalChoice,
    _Points,
    _Real,
    _required,
    _Section,
    _StartHeight,
    _Tables,
    _Text,
)


class BodySection(_Section):
    """The rigid body and its initial state (paper eqs. 1-3)."""

    mass_kg: Positive = _field(1.4, "kg", "M")
    """Robot mass M (kg). Table I: 1.4 kg."""

    inertia_kg_m2: Positive = _field(0.02, "kg·m²", "J")
    """Moment of inertia J about the centre of mass (kg·m²). Table I: 0.02."""

    x0_m: Finite = _field(0.05, "m", "X_G0")
    """Initial horizontal position X_G0 of the centre of mass (m). Table I: 0.05 m."""

    z0_m: Annotated[float | Literal["equilibrium"], _check(_StartHeight())] = _field(
        "equilibrium", "m", "Z_G0"
    )
    """Initial height Z_G0 of the centre of mass (m), or "equilibrium": the contact law's rest
    at θ = θ0 (anchored law: the quasi-static rest reached by lowering the robot until the tips
    touch and ramping the weight onto the anchored tips; printed law: Σ F_iz = M g). Under the
    anchored law a number places undeformed cilia that have never touched and must not put a
    tip below the surface. Table I prints 0.0345 m, which presses every cilium 0.5 mm into the
    surface and throws the robot off it (preset "paper-literal", printed law)."""

    theta0_rad: Finite = _field(0.0, "rad", "θ0")
    """Initial pitch θ0, counter-clockwise positive (rad). Table I: 0."""

    vx0_m_s: Finite = _field(0.0, "m/s", "Ẋ_G0")
    """Initial horizontal velocity of the centre of mass (m/s): 0 starts at rest; a launch
    (with `environment.stop_at_escape`) tests the escape speed."""

    vz0_m_s: Finite = _field(0.0, "m/s", "Ż_G0")
    """Initial vertical velocity of the centre of mass (m/s), away from the ground positive."""

    start: Annotated[Literal["rest", "gait"], _check(_Choice("rest", "gait"))] = _field(
        "rest", "–", ""
    )
    """How a run starts: "rest" (the start of z0_m, x0_m, θ0 and the velocities above) or
    "gait" (on the robot's steady gait on flat ground at x0_m, found first by `ciliahop gait`:
    a run before a rock field that does not spend its first minutes reaching its speed)."""

    outline_m: Annotated[
        Points | None, _check(_Points(increasing=False, key="body.outline_m", min_count=3))
    ] = _field(None, "m", "")
    """The body's outline for its collisions with the terrain: [x, z] vertices in the body
    frame (m), counter-clockwise, at least 3 and at most 16 (the core tests every vertex
    against the terrain at every evaluation). Unset: the rectangle x from the smallest to the
    largest root x (and 0), z from the lowest root z (and 0) to as far above the centre of mass
    (or up to the highest root, if higher)."""

    contact_stiffness_n_m: NonNegative = _field(1.0e3, "N/m", "k_b")
    """Stiffness k_b of the body's penalty contact with the terrain (N/m): a vertex pressed
    1 mm into the ground feels 1 N at the default, ~140 times the robot's weight at g = 5e-4."""

    contact_damping_s_m: NonNegative = _field(50.0, "s/m", "β")
    """Hunt–Crossley damping β of the body's contact (s/m): the normal force is
    k_b d (1 + β ḋ) for a penetration d, so that it vanishes at touch and at release."""

    contact_friction_mu: NonNegative = _field(0.5, "–", "μ_b")
    """Coulomb friction coefficient μ_b between the body and the terrain."""

    contact_slip_speed_m_s: Positive = _field(1.0e-4, "m/s", "v_b")
    """Slip speed v_b of the body's friction (m/s): F_t = −μ_b F_n tanh(v_t / v_b)."""


class EnvironmentSection(_Section):
    """The surface's gravity field and the body it belongs to."""

    site: Annotated[str | None, _check(_OptionalChoice(*SITES))] = _field(None, "–", "")
    """The body the robot works on (docs/sites.md): "testbed" (the paper's, g = 5e-4 m/s²),
    "ryugu", "bennu", "itokawa", "didymos", "dimorphos", "eros" or "phobos". It sets
    `gravity_m_s2` and `escape_speed_m_s` from the body's published mass and mean radius
    (g = GM/R², v_esc = √(2GM/R)) unless they are given beside it or in a later layer (a config
    file after the preset, --set after both). Unset: the test bed's values."""

    gravity_m_s2: NonNegative = _field(5.0e-4, "m/s²", "g")
    """Gravitational acceleration g towards the surface (m/s²). Table I: 5.0e-4, the in-plane
    component of the tilted air-floating test bed."""

    escape_speed_m_s: Annotated[float, _check(_Real(gt=0.0, allow_inf=True))] = _field(
        math.inf, "m/s", "v_esc"
    )
    """Escape speed of the body (m/s): the summary's `escape_speed_ratio` is the largest body
    speed over it. inf (the test bed): nothing escapes."""

    stop_at_escape: Annotated[bool, _check(_Boolean())] = _field(False, "–", "")
    """Stop the run with the reason "escaped" once every tip is off the ground and the centre
    of mass moves faster than `escape_speed_m_s`."""

    slope_deg: Annotated[float, _check(_Real(gt=-90.0, lt=90.0))] = _field(0.0, "deg", "α")
    """Tilt α of the surface (deg): gravity is (g sin α, −g cos α) in the surface frame, so a
    positive slope runs downhill toward +X. 0 is the paper's flat surface; the slope test of
    Fig. 8 raises it."""

    drag_n_s_m: NonNegative = _field(0.0, "N·s/m", "c_d")
    """Linear viscous drag c_d at the centre of mass (N·s/m), no torque: the air bearing of the
    test bed. Its dissipation is `dissipated_drag_j` in the energy audit. 0: none."""


class CiliaSection(_Section):
    """The cilia bundles (eqs. 4-7). Every key but `count` takes a single number for all
    bundles or a list with one value per bundle."""

    count: Annotated[int, _check(_Integer(ge=1))] = _field(8, "–", "n")
    """Number of cilia bundles n. Table I: 8."""

    length_m: PerCiliumPositive = _field(0.01596, "m", "h_i")
    """Free length h_i of a bundle (m). Table I: 0.01596 m."""

    angle_deg: PerCiliumFinite = _field(70.0, "deg", "φ_i")
    """Cilia angle φ_i from the body's x axis (degrees). Table I: 70°. Eq. 7 needs
    μ0·|tan φ_i| < 1 (|φ_i| below 77.0° or above 103.0° at μ0 = 0.23)."""

    root_x_m: PerCiliumFinite | None = _field(None, "m", "r_ix")
    """x offset r_ix of each root from the centre of mass, body frame (m). Default (unset):
    0.035 − 0.01 i for i = 0…count−1, i.e. 0.035, 0.025, …, −0.035 m for 8 bundles."""

    root_z_m: PerCiliumFinite = _field(-0.02, "m", "r_iz")
    """z offset r_iz of the roots from the centre of mass, body frame (m). −0.02 m: Table I
    prints +0.02, with which no cilium could reach the surface."""

    stiffness_n_m: PerCiliumNonNegative = _field(2.0e3, "N/m", "k_h")
    """Axial stiffness k_h of a bundle (N/m). Table I: 2e3."""

    damping_n_s_m: PerCiliumNonNegative = _field(0.1, "N·s/m", "c_h")
    """Axial damping c_h of a bundle (N·s/m). Table I: 0.1."""

    rot_stiffness_n_m_rad: PerCiliumNonNegative = _field(1.0e-5, "N·m/rad", "k_φ")
    """Rotational stiffness k_φ of a bundle (N·m/rad). Table I: 1e-5."""

    rot_damping_n_m_s_rad: PerCiliumNonNegative = _field(1.0e-5, "N·m·s/rad", "c_φ")
    """Rotational damping c_φ of a bundle (N·m·s/rad). Table I: 1e-5."""

    friction_mu0: PerCiliumNonNegative = _field(0.23, "–", "μ0")
    """Friction coefficient μ0 of the anisotropic friction law, eq. 7. Table I: 0.23."""

    def values(self, name: str) -> list[float]:
        """The per-cilium field `name` expanded to `count` values (root_x_m with its default)."""
        value = getattr(self, name)
        if name == "root_x_m" and value is None:
            return default_root_x_m(self.count)
        if isinstance(value, tuple):
            return list(value)
        return [value] * self.count


PER_CILIUM_FIELDS: tuple[str, ...] = tuple(f for f in CiliaSection.model_fields if f != "count")


class MotorSection(_Section):
    """The DC motor with its eccentric mass (eqs. 8-12) and its feed-forward PWM drive."""

    eccentric_mass_kg: NonNegative = _field(0.0012, "kg", "m")
    """Eccentric mass m (kg). Table I: 0.0012 kg. 0 switches the centrifugal force off."""

    eccentric_radius_m: NonNegative = _field(0.003, "m", "r_e")
    """Eccentricity r_e of the mass (m). Not in Table I: 3 mm assumed (docs/model.md)."""

    shaft_offset_m: NonNegative = _field(0.003, "m", "r_m")
    """Distance r_m from the centre of mass to the motor shaft (m). Table I: 0.003 m. Used only
    by reaction_torque = "paper", which needs it > 0."""

    force_point_x_m: Finite = _field(0.0, "m", "g_mx")
    """x of the point where the centrifugal force acts, body frame (m). Table I: 0."""

    force_point_z_m: Finite = _field(0.0, "m", "g_mz")
    """z of the point where the centrifugal force acts, body frame (m). Table I: 0."""

    back_emf_v_s_rad: NonNegative = _field(3.39e-3, "V·s/rad", "K_E")
    """Back-EMF constant K_E (V·s/rad). Table I: 3.39e-3."""

    torque_constant_n_m_a: NonNegative = _field(3.39e-3, "N·m/A", "K_τ")
    """Torque constant K_τ (N·m/A). Not in Table I: equal to K_E in SI units."""

    resistance_ohm: Positive = _field(11.0, "Ω", "R_M")
    """Armature resistance R_M (Ω). Table I: 11 Ω."""

    inductance_h: NonNegative = _field(0.0, "H", "L_M")
    """Armature inductance L_M (H). 0: the first-order motor model (current algebraic);
    > 0 makes the current a state."""

    rotor_inertia_kg_m2: Positive = _field(3.06e-8, "kg·m²", "J_M")
    """Rotor moment of inertia J_M (kg·m²). Table I: 3.06e-8."""

    viscous_damping_n_m_s_rad: NonNegative = _field(0.0, "N·m·s/rad", "ν_M")
    """Viscous friction ν_M of the rotor (N·m·s/rad). 0 as in the paper."""

    initial_angle_rad: Finite = _field(0.0, "rad", "Ω0")
    """Initial motor angle Ω0 (rad). 0: the eccentric mass along +X."""

    supply_voltage_v: Finite = _field(3.0, "V", "")
    """Supply voltage (V); the motor sees V_M = duty × supply. Not in the paper: 3 V assumed.
    Positive turns the rotor counter-clockwise; negative reverses the motor."""

    duty: Annotated[float | DutySchedule, _check(_Duty())] = _field(1.0, "–", "")
    """PWM duty cycle in [0, 1]: a constant, or a schedule [[t_s, duty], ...] of points with
    times ≥ 0 s strictly increasing, linear between points and held at the first and last
    duty outside them. Default 1.0 (the paper's experiment)."""

    reaction_torque: Annotated[
        Literal["physical", "paper", "off"], _check(_Choice("physical", "paper", "off"))
    ] = _field("physical", "–", "τ_m")
    """Motor reaction torque on the body: "physical" applies τ_m = K_τ I − ν_M ω, "paper" the
    printed τ / r_m, "off" none."""

    gravity_load_torque: Annotated[bool, _check(_Boolean())] = _field(False, "–", "τ_r")
    """Load the rotor with the eccentric mass's gravity torque τ_r = m g r_e cos(Ω+θ).
    Off in the paper (τ_r = 0). Only with eccentric = "centrifugal": the coupled drive has the
    mass's weight in it."""

    eccentric: Annotated[
        Literal["coupled", "centrifugal"], _check(_Choice("coupled", "centrifugal"))
    ] = _field("coupled", "–", "")
    """How the eccentric mass drives the body: "coupled" (carrier, rotor and eccentric mass as
    one system with the mass matrix of their kinetic energy: momentum and energy conserved from
    the supply to the ground; the default) or "centrifugal" (eqs. 8 and 11 as printed: the
    centrifugal force alone, the rotor spun as if the body did not move; the paper presets)."""

    pwm_hz: NonNegative = _field(0.0, "Hz", "")
    """PWM carrier frequency (Hz). 0: the averaged, "pseudo-constant" voltage duty × supply
    (the paper's drive). A frequency switches the supply on for the fraction |duty| of each
    period (latched at the period's start; the sign of the duty is the direction) and off
    otherwise; each edge ends a step, unless `pwm_edges` averages them (docs/control.md)."""

    pwm_edges: Annotated[
        Literal["auto", "resolved", "averaged"], _check(_Choice("auto", "resolved", "averaged"))
    ] = _field("auto", "–", "")
    """How a carrier's edges are treated: "resolved" (each a time event: the switched supply
    as it is), "averaged" (the motion under the period-averaged supply, the ripple's extra
    winding loss added to the energy drawn and dissipated in closed form: the cost of the
    averaged drive) or "auto" (averaged where the carrier's predicted relative ripple of the
    rotor speed, 1 / (pwm_hz · τ_m), is at most 1e-3, else resolved; docs/control.md)."""


class ControlSection(_Section):
    """Who sets the duty: the feed-forward `motor.duty`, or a controller updated at `rate_hz`
    whose duty is held between updates (docs/control.md). A Python callable
    ``controller(t_s, observation) -> duty`` passed to `simulate` replaces `kind`."""

    kind: Annotated[
        Literal["feedforward", "speed", "goto"], _check(_Choice("feedforward", "speed", "goto"))
    ] = _field("feedforward", "–", "")
    """"feedforward" (`motor.duty` and its schedule, the default), "speed" (PI on the sensed
    forward speed to target_speed_m_s) or "goto" (a speed profile to `run.target_x_m`, then the
    motor off; the run goes on to its duration)."""

    rate_hz: Positive = _field(1000.0, "Hz", "")
    """Controller updates per second (each a time event; zero-order hold between them)."""

    target_speed_m_s: Finite = _field(1.0e-3, "m/s", "")
    """The forward speed the "speed" controller holds (m/s)."""

    kp_s_m: NonNegative = _field(200.0, "1/(m/s)", "K_p")
    """Proportional gain: duty per m/s of speed error."""

    ki_1_m: NonNegative = _field(40.0, "1/m", "K_i")
    """Integral gain: duty per metre of integrated speed error."""

    duty_min: Annotated[float, _check(_Real(ge=-1.0, le=1.0))] = _field(0.0, "–", "")
    """Least duty a controller commands, in [−1, 1] (negative: the motor reversed)."""

    duty_max: Annotated[float, _check(_Real(ge=-1.0, le=1.0))] = _field(1.0, "–", "")
    """Largest duty a controller commands, in [−1, 1]; the integrator stops at the limits
    (anti-windup)."""

    speed_filter_s: Positive = _field(0.2, "s", "")
    """Time constant of the low-pass filter on the differenced sensed position (s): the
    forward speed oscillates at the rotor's frequency by more than its mean."""

    goto_speed_m_s: Positive = _field(1.0e-3, "m/s", "")
    """Cruise speed of the "goto" profile (m/s)."""

    goto_decel_m_s2: Positive = _field(1.1e-4, "m/s²", "")
    """Deceleration of the coast with the motor off (m/s²): about μ0 g on the flat (1.1e-4
    stops Table I within 0.5 mm of targets 10 and 20 mm away, docs/control.md). "goto"
    switches the motor off for good where the predicted coast v̂²/(2 goto_decel_m_s2)
    reaches the target less goto_stop_short_m."""

    goto_stop_short_m: NonNegative = _field(0.0, "m", "")
    """A margin short of the target for the "goto" cut-off (m)."""

    goto_band_m: Positive = _field(5.0e-4, "m", "")
    """The band around the target of the "goto" summary's settling time (m)."""


class ContactSection(_Section):
    """Contact and friction options (eqs. 5-7; docs/model.md explains both laws)."""

    law: Annotated[Literal["anchored", "printed"], _check(_Choice("anchored", "printed"))] = _field(
        "anchored", "–", ""
    )
    """Contact law: "anchored" (massless cilia whose tips stick to the surface or slide on it;
    energy-consistent, the default) or "printed" (eqs. 1-7 as printed: the tip projected from a
    vertical penetration; its F_ix creates energy)."""

    tip_friction: Annotated[Literal["isotropic", "eq7"], _check(_Choice("isotropic", "eq7"))] = (
        _field("isotropic", "–", "")
    )
    """Friction at an anchored tip: "isotropic" (μ0 both ways; the slanted cilium supplies the
    anisotropy) or "eq7" (eq. 7's μ+ and μ− at the tip). Anchored law only."""

    friction_law: Annotated[Literal["coulomb", "smooth"], _check(_Choice("coulomb", "smooth"))] = (
        _field("coulomb", "–", "")
    )
    """Friction law of the printed law: "coulomb" uses sgn(ṗ_ix) as printed (with stick at zero
    slip), "smooth" uses tanh(ṗ_ix / smooth_velocity_m_s). The anchored law is Coulomb only."""

    smooth_velocity_m_s: Positive = _field(1.0e-4, "m/s", "v_s")
    """Slip velocity scale v_s of the smooth friction law (m/s)."""

    unilateral: Annotated[bool, _check(_Boolean())] = _field(True, "–", "")
    """A cilium in contact transmits no force while eq. 6 gives F_iz < 0 (it cannot pull on the
    surface). false applies eq. 6 as printed (printed law only; an anchored tip only pushes)."""

    @property
    def uses_eq7(self) -> bool:
        """Eq. 7 (and so its μ0·|tanφ| < 1) is in use: the printed law, or anchored tips with
        `tip_friction = "eq7"`; the isotropic anchored law has no such limit. The core's rule
        (`Contact::uses_eq7`, which `Params::validate` applies); the design boxes read it to cut
        their corners."""
        return _core.uses_eq7(self.law, self.tip_friction)


class SolverSection(_Section):
    """The integrator (docs/numerics.md)."""

    method: Annotated[
        Literal["dopri5", "dop853", "rk4", "segmented"],
        _check(_Choice("dopri5", "dop853", "rk4", "segmented")),
    ] = _field("segmented", "–", "")
    """Integrator: "segmented" (the default: DOP853 on long steps, DOPRI5 on the short segments
    between switches; 1.3x faster than "dop853" on the anchored law, and closer to the converged
    run; docs/numerics.md), "dop853" (Dormand-Prince 8(5,3), adaptive, 7th-order dense output;
    the reference, and the printed-law presets'), "dopri5" (Dormand-Prince 5(4), adaptive) or
    "rk4" (classical, fixed step of fixed_step_s, a reference)."""

    rtol: Positive = _field(1.0e-10, "–", "")
    """Relative tolerance of the adaptive step control. 1e-10 by default, where the anchored
    law's energy balance closes to about 1e-7 of the work done (docs/numerics.md); the presets
    "paper" and "paper-literal" keep the earlier 1e-8."""

    atol: NonNegative = _field(1.0e-13, "state units", "")
    """Absolute tolerance of the adaptive step control (in each state's unit: m, rad, m/s,
    rad/s, A)."""

    max_step_s: Annotated[float, _check(_Real(gt=0.0, allow_inf=True))] = _field(math.inf, "s", "")
    """Largest step (s); inf for no bound. Bounds the step where two crossings of one event
    within a step would go unseen."""

    first_step_s: NonNegative = _field(0.0, "s", "")
    """First step (s); 0 chooses it automatically."""

    max_steps: Annotated[int, _check(_Integer(ge=1))] = _field(100_000_000, "–", "")
    """Number of steps after which the run fails (a guard against a stalled integration)."""

    fixed_step_s: Positive = _field(1.0e-5, "s", "")
    """Step of the rk4 method (s)."""

    event_tolerance_s: Positive = _field(1.0e-12, "s", "")
    """Width to which the time of a contact or slip event is located (s)."""


class StepTable(_Section):
    """A step: a ramp that raises (or, negative, lowers) all the ground beyond it."""

    x_m: Finite = _required("m")
    """Where the ramp starts (m)."""

    height_m: Finite = _required("m")
    """The rise (m); negative: a step down."""

    width_m: Positive = _field(1.0e-4, "m", "")
    """The ramp's horizontal length (m); the ground rises linearly from x_m to x_m + width_m."""


class RockTable(_Section):
    """A rock: a circular cap of a sphere standing out of the ground."""

    x_m: Finite = _required("m")
    """The x of the cap's centre (m)."""

    radius_m: Positive = _required("m")
    """The radius of the cap's circle (m)."""

    height_m: Positive = _required("m")
    """How far the top stands above the ground under the centre (m), less than radius_m."""


class FrictionPatchTable(_Section):
    """A stretch of ground with its own tip friction coefficient."""

    x_from_m: Finite = _required("m")
    """Where the patch begins (m)."""

    x_to_m: Finite = _required("m")
    """Where it ends (m), beyond x_from_m."""

    mu0: NonNegative = _required("–")
    """The friction coefficient μ0 of the cilia tips on the patch, in place of
    `cilia.friction_mu0`."""


class RockFieldSection(_Section):
    """Rocks sampled along the track (`terrain.x_min_m` to `terrain.x_max_m`): a Poisson
    number of them at uniform positions, diameters D from the cumulative power law
    N(>D) ∝ D^−α truncated to [d_min_m, d_max_m]. Published exponents of boulders: α ≈ 2.65
    on Ryugu, 3.05 on Itokawa, 3.25 on Eros (Michikami & Hagermann 2021, Icarus 357:114282).
    Each rock is a cap of radius D/2 standing out `height_ratio`·D."""

    per_metre: NonNegative = _field(0.0, "1/m", "N₀")
    """Rocks larger than d_min_m per metre of track, N(>d_min); 0: no rock field."""

    alpha: Annotated[float, _check(_Real(gt=1.0))] = _field(2.65, "–", "α")
    """Exponent α of the cumulative size law N(>D) ∝ D^−α; 2.65 is Ryugu's. It must exceed 1:
    below, the length of track the rocks cover grows with the largest size (∫ D dN diverges),
    so the field would be set by d_max_m rather than by the law."""

    d_min_m: Positive = _field(0.005, "m", "D_min")
    """Smallest rock diameter sampled (m)."""

    d_max_m: Positive = _field(0.05, "m", "D_max")
    """Largest rock diameter sampled (m), above d_min_m."""

    height_ratio: Annotated[float, _check(_Real(gt=0.0, lt=0.5))] = _field(0.25, "–", "h/D")
    """Height a rock stands out over its diameter, h/D in (0, 0.5): 0.25 is a boulder half
    buried, its cap of radius D/2 standing out D/4 (boulders on Itokawa and Ryugu are about
    half as high as they are long: Michikami et al. 2019, Icarus 331:179)."""

    seed: Annotated[int, _check(_Integer(ge=0))] = _field(0, "–", "")
    """Seed of the rock field's random numbers: equal seeds give equal rocks."""


class RoughnessSection(_Section):
    """A self-affine rough profile added to the ground between `terrain.x_min_m` and
    `terrain.x_max_m`: spectral synthesis with a power spectrum ∝ k^−(1+2H) between the
    wavelengths, sampled every wavelength_min_m / 8, scaled to rms_m and tapered to zero over
    4 shortest wavelengths (at most a tenth of the track) at both ends."""

    rms_m: NonNegative = _field(0.0, "m", "σ")
    """RMS height of the profile (m); 0: no roughness."""

    hurst: Annotated[float, _check(_Real(gt=0.0, lt=1.0))] = _field(0.8, "–", "H")
    """Hurst exponent H in (0, 1): the profile's RMS height difference grows as (Δx)^H. 0.8 is
    typical of natural rocky ground (Shepard et al. 2001, JGR 106:32777)."""

    wavelength_min_m: Positive = _field(0.002, "m", "λ_min")
    """Shortest wavelength of the profile (m)."""

    wavelength_max_m: Positive = _field(0.2, "m", "λ_max")
    """Longest wavelength of the profile (m), above wavelength_min_m."""

    seed: Annotated[int, _check(_Integer(ge=0))] = _field(0, "–", "")
    """Seed of the profile's random phases and amplitudes."""


class TerrainSection(_Section):
    """The ground under the robot (flat by default), composed by `ciliahop.terrain`: a base
    profile (points_m or points_file) plus the steps plus the roughness, summed into one
    polyline level beyond its ends; the rocks (explicit and sampled) on it; the upper envelope
    of all, a height field, evaluated by the core (docs/model.md, "Terrain"). The sampled
    features lie between x_min_m and x_max_m, clear of the default robot's start at
    `body.x0_m` = 0.05 m (the equilibrium start needs level ground under every tip)."""

    points_m: Annotated[Points | None, _check(_Points(increasing=True, key="terrain.points_m"))] = (
        _field(None, "m", "")
    )
    """A base profile: [x, z] points (m) with x strictly increasing, linear between them and
    level beyond the first and the last. Unset: level at z = 0."""

    points_file: Annotated[str | None, _check(_Text())] = _field(None, "–", "")
    """The base profile from a CSV file of x, z in metres (a header line is optional; # starts a
    comment; a UTF-8 byte-order mark is skipped), relative to the config file that names it;
    instead of points_m. A regular file of at most 1 GiB (a FIFO, a device or a directory is
    refused before it is opened), read once by pandas' compiled reader: 1e7 lines take about
    7 s and 2 GiB (docs/performance.md)."""

    steps: Annotated[tuple[StepTable, ...], _check(_Tables(StepTable, "terrain.steps"))] = _field(
        (), "m", ""
    )
    """Steps, a list of at most 10,000 tables."""

    rocks: Annotated[tuple[RockTable, ...], _check(_Tables(RockTable, "terrain.rocks"))] = _field(
        (), "m", ""
    )
    """Rocks placed explicitly, a list of at most 100,000 tables (each is read and checked in
    Python, about 3 s at the bound; a denser field: `terrain.rock_field`, up to 1e6 rocks)."""

    friction_patches: Annotated[
        tuple[FrictionPatchTable, ...],
        _check(_Tables(FrictionPatchTable, "terrain.friction_patches")),
    ] = _field((), "m", "")
    """Friction patches, a list of at most 10,000 disjoint tables."""

    x_min_m: Finite = _field(0.15, "m", "")
    """Where the sampled features (rock_field, roughness) begin (m)."""

    x_max_m: Finite = _field(1.15, "m", "")
    """Where they end (m), beyond x_min_m: by default a metre of track."""

    rock_field: RockFieldSection = Field(default_factory=RockFieldSection)
    roughness: RoughnessSection = Field(default_factory=RoughnessSection)


class RunSection(_Section):
    """When a run stops before its duration; the reason is `stats["stop_reason"]`
    ("duration", "target reached", "stuck", "flipped" at |θ| > 90°, "escaped")."""

    target_x_m: Annotated[float, _check(_Real(allow_inf=True))] = _field(math.inf, "m", "X_target")
    """Stop with "target reached" once X_G ≥ this (m); the summary's `traverse_time_s` is the
    time it took. inf: no target."""

    stuck_window_s: NonNegative = _field(30.0, "s", "")
    """With a target: stop with "stuck" when X_G gains less than stuck_progress_m over this
    window (s). 0: never stuck."""

    stuck_progress_m: NonNegative = _field(1.0e-3, "m", "")
    """The progress (m) that counts as not stuck within stuck_window_s."""


# [sensors]: the sensors whose readings a run records as columns (ciliahop.sensors reads them
# off the run's samples; the core never sees this section)

_Seed = Annotated[int, _check(_Integer(ge=0))]


class MocapSensorSection(_Section):
    """The body's position as a motion-capture system sees it (the paper's Fig. 4): columns
    ``mocap.x_m``, ``mocap.z_m``, ``mocap.theta_rad``."""

    rate_hz: NonNegative = _field(0.0, "Hz", "")
    """Readings per second, at t = k / rate_hz; 0: not recorded."""

    sigma_x_m: NonNegative = _field(0.0, "m", "")
    """White-noise standard deviation of X_G (m)."""

    sigma_z_m: NonNegative = _field(0.0, "m", "")
    """White-noise standard deviation of Z_G (m)."""

    sigma_theta_rad: NonNegative = _field(0.0, "rad", "")
    """White-noise standard deviation of θ (rad)."""

    bias_x_m: Finite = _field(0.0, "m", "")
    """Constant bias of X_G (m)."""

    bias_z_m: Finite = _field(0.0, "m", "")
    """Constant bias of Z_G (m)."""

    bias_theta_rad: Finite = _field(0.0, "rad", "")
    """Constant bias of θ (rad)."""

    delay_s: NonNegative = _field(0.0, "s", "")
    """A reading at t reports the truth at t − delay_s (s)."""

    seed: _Seed = _field(0, "–", "")
    """Seed of the noise: equal seeds give equal readings."""


class ImuSensorSection(_Section):
    """An IMU on the body, body frame: the accelerometer's specific force R(θ)ᵀ(a − g⃗) and the
    gyro's pitch rate: columns ``imu.accel_x_m_s2``, ``imu.accel_z_m_s2``, ``imu.gyro_rad_s``.
    On, it makes the run record its accelerations."""

    rate_hz: NonNegative = _field(0.0, "Hz", "")
    """Readings per second, at t = k / rate_hz; 0: not recorded."""

    sigma_accel_m_s2: NonNegative = _field(0.0, "m/s²", "")
    """White-noise standard deviation of each accelerometer axis (m/s²)."""

    sigma_gyro_rad_s: NonNegative = _field(0.0, "rad/s", "")
    """White-noise standard deviation of the gyro (rad/s)."""

    bias_accel_x_m_s2: Finite = _field(0.0, "m/s²", "")
    """Constant bias of the accelerometer's body-x axis (m/s²)."""

    bias_accel_z_m_s2: Finite = _field(0.0, "m/s²", "")
    """Constant bias of the accelerometer's body-z axis (m/s²)."""

    bias_gyro_rad_s: Finite = _field(0.0, "rad/s", "")
    """Constant bias of the gyro (rad/s)."""

    delay_s: NonNegative = _field(0.0, "s", "")
    """A reading at t reports the truth at t − delay_s (s)."""

    seed: _Seed = _field(0, "–", "")
    """Seed of the noise: equal seeds give equal readings."""


class MotorSensorSection(_Section):
    """The rotor's speed as its encoder reports it: column ``motor.motor_speed_rad_s``."""

    rate_hz: NonNegative = _field(0.0, "Hz", "")
    """Readings per second, at t = k / rate_hz; 0: not recorded."""

    sigma_rad_s: NonNegative = _field(0.0, "rad/s", "")
    """White-noise standard deviation (rad/s)."""

    bias_rad_s: Finite = _field(0.0, "rad/s", "")
    """Constant bias (rad/s)."""

    delay_s: NonNegative = _field(0.0, "s", "")
    """A reading at t reports the truth at t − delay_s (s)."""

    seed: _Seed = _field(0, "–", "")
    """Seed of the noise: equal seeds give equal readings."""


class SensorsSection(_Section):
    """Sensors whose readings a run records as columns ``sensor.channel`` beside the truth,
    each at every sample the latest reading taken at or before it (zero-order hold; NaN before
    the first): white noise, bias and delay, reproducible from the seed and independent of the
    integrator's steps (docs/control.md, "Sensors"). All off by default. `ciliahop compare
    --sensor mocap` compares a measurement with the simulated motion capture."""

    mocap: MocapSensorSection = Field(default_factory=MocapSensorSection)
    imu: ImuSensorSection = Field(default_factory=ImuSensorSection)
    motor: MotorSensorSection = Field(default_factory=MotorSensorSection)


SECTIONS: dict[str, type[_Section]] = {
    "body": BodySection,
    "environment": EnvironmentSection,
    "cilia": CiliaSection,
    "motor": MotorSection,
    "contact": ContactSection,
    "terrain": TerrainSection,
    "run": RunSection,
    "control": ControlSection,
    "solver": SolverSection,
    "sensors": SensorsSection,
}


def default_root_x_m(count: int) -> list[float]:
    """r_ix = 0.035 − 0.01 i m for i = 0…count−1 (docs/model.md: symmetric about the centre of mass
    for 8 bundles). Computed in millimetres so that each value is the double nearest to its
    decimal (0.025, not 0.025000000000000001)."""
    return [(35 - 10 * i) / 1000 for i in range(count)]

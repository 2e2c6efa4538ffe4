//! Resolved model parameters: immutable data, SI units in every name.
//!
//! Defaults are Table I of the paper with the model page's errata and missing values resolved
//! (`Params::table1`). Validation here is a second line of defence; the Python front refuses
//! bad configs first, naming the config key.

use std::fmt;

use crate::ground::Surface;

/// The most cilia bundles a robot may have.
pub const MAX_CILIA: usize = 64;

/// The most vertices an outline may have (`body.outline_m`): they live on the stack.
pub const MAX_OUTLINE_VERTICES: usize = 16;

/// Eq. 7's (μ+, μ−) for a tip friction μ0 and the fixed cilia angle φ_i (docs/model.md):
/// cached in `Cilium` at construction, and for friction patches by `model::friction::eq7`.
#[inline]
pub fn eq7_coefficients(mu0: f64, tan_angle: f64) -> (f64, f64) {
    (mu0 / (1.0 + mu0 * tan_angle), mu0 / (1.0 - mu0 * tan_angle))
}

/// Where the body starts vertically.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InitialHeight {
    /// Σ F_iz = M g at θ = θ0 with all rates zero (the model page's default).
    Equilibrium,
    /// A literal Z_G0 (m); Table I prints 0.0345.
    Fixed(f64),
}

/// Rigid body (eqs. 1-3).
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub x0_m: f64,
    pub z0: InitialHeight,
    pub theta0_rad: f64,
    /// Initial velocity of the COM (m/s): a launch, or a robot thrown onto terrain. 0: at rest.
    pub vx0_m_s: f64,
    pub vz0_m_s: f64,
}

/// One cilia bundle (eqs. 4-7). Derived trigonometry is cached at construction.
#[derive(Clone, Debug, PartialEq)]
pub struct Cilium {
    pub length_m: f64,
    pub angle_rad: f64,
    pub root_x_m: f64,
    pub root_z_m: f64,
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
    pub rot_stiffness_n_m_rad: f64,
    pub rot_damping_n_m_s_rad: f64,
    pub friction_mu0: f64,
    pub sin_angle: f64,
    pub cos_angle: f64,
    /// μ+ of eq. 7: apparent friction when the tip slides toward +X.
    pub mu_forward: f64,
    /// μ− of eq. 7: apparent friction when the tip slides toward −X.
    pub mu_backward: f64,
}

impl Cilium {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        length_m: f64,
        angle_deg: f64,
        root_x_m: f64,
        root_z_m: f64,
        stiffness_n_m: f64,
        damping_n_s_m: f64,
        rot_stiffness_n_m_rad: f64,
        rot_damping_n_m_s_rad: f64,
        friction_mu0: f64,
    ) -> Self {
        let angle_rad = angle_deg.to_radians();
        let (sin_angle, cos_angle) = angle_rad.sin_cos();
        let tan_angle = sin_angle / cos_angle;
        // Eq. 7 with the fixed cilia angle φ_i (docs/model.md).
        let (mu_forward, mu_backward) = eq7_coefficients(friction_mu0, tan_angle);
        Cilium {
            length_m,
            angle_rad,
            root_x_m,
            root_z_m,
            stiffness_n_m,
            damping_n_s_m,
            rot_stiffness_n_m_rad,
            rot_damping_n_m_s_rad,
            friction_mu0,
            sin_angle,
            cos_angle,
            mu_forward,
            mu_backward,
        }
    }
}

impl Cilium {
    /// The same bundle at another angle φ (deg), its eq. 7 coefficients recomputed.
    pub fn with_angle_deg(&self, angle_deg: f64) -> Self {
        Cilium::new(
            self.length_m,
            angle_deg,
            self.root_x_m,
            self.root_z_m,
            self.stiffness_n_m,
            self.damping_n_s_m,
            self.rot_stiffness_n_m_rad,
            self.rot_damping_n_m_s_rad,
            self.friction_mu0,
        )
    }
}

/// Reaction of the motor torque on the body in eq. 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReactionTorque {
    /// τ_m = K_τ I − ν_M ω: what the bearings and windings pass to the stator.
    Physical,
    /// τ_m = τ / r_m as printed (dimensionally inconsistent; kept for comparison).
    Paper,
    /// No reaction torque.
    Off,
}

/// Duty as a piecewise-linear function of time, held at the end values outside its points.
#[derive(Clone, Debug, PartialEq)]
pub struct DutySchedule {
    /// (t_s, duty) with strictly increasing times.
    pub points: Vec<(f64, f64)>,
}

impl DutySchedule {
    pub fn constant(duty: f64) -> Self {
        DutySchedule { points: vec![(0.0, duty)] }
    }

    #[inline]
    pub fn at(&self, t_s: f64) -> f64 {
        let p = &self.points;
        if p.len() == 1 || t_s <= p[0].0 {
            return p[0].1;
        }
        let last = p[p.len() - 1];
        if t_s >= last.0 {
            return last.1;
        }
        // Few points: a linear scan beats a binary search and keeps the code obvious.
        let k = p.iter().position(|&(tk, _)| tk > t_s).unwrap_or(p.len() - 1);
        let (t0, d0) = p[k - 1];
        let (t1, d1) = p[k];
        d0 + (d1 - d0) * (t_s - t0) / (t1 - t0)
    }

    /// Times where the slope changes: the integrator ends a step on each.
    pub fn breakpoints(&self) -> impl Iterator<Item = f64> + '_ {
        self.points.iter().map(|&(t, _)| t)
    }
}

/// DC motor with eccentric mass (eqs. 8-12).
#[derive(Clone, Debug, PartialEq)]
pub struct Motor {
    pub eccentric_mass_kg: f64,
    pub eccentric_radius_m: f64,
    pub shaft_offset_m: f64,
    pub force_point_x_m: f64,
    pub force_point_z_m: f64,
    pub back_emf_v_s_rad: f64,
    pub torque_constant_n_m_a: f64,
    pub resistance_ohm: f64,
    /// 0 selects the first-order model of eq. 11.
    pub inductance_h: f64,
    pub rotor_inertia_kg_m2: f64,
    pub viscous_damping_n_m_s_rad: f64,
    pub initial_angle_rad: f64,
    /// May be negative: the motor turns the other way.
    pub supply_voltage_v: f64,
    pub duty: DutySchedule,
    pub reaction_torque: ReactionTorque,
    /// τ_r = m g r_e cos(Ω+θ) when true (the paper drops it).
    pub gravity_load_torque: bool,
    pub eccentric: Eccentric,
    /// The PWM carrier (Hz): 0 applies the averaged voltage duty × supply; a frequency
    /// switches the supply on for the fraction |duty| of each period (docs/control.md).
    pub pwm_hz: f64,
    /// Whether the carrier's edges are time events or averaged away (docs/control.md).
    pub pwm_edges: PwmEdges,
}

/// How a run treats the carrier's edges (docs/control.md, "Switched PWM").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PwmEdges {
    /// `Averaged` where the carrier is far above the motor's bandwidth
    /// (`control::averages_edges`), else `Resolved`.
    Auto,
    /// Every edge a time event.
    Resolved,
    /// The period-averaged supply, the ripple's winding loss added to the energy in closed form.
    Averaged,
}

/// Who sets the duty (docs/control.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlKind {
    /// `motor.duty` and its schedule, as the paper drives the motor.
    Feedforward,
    /// PI on the sensed forward speed to `Control::target_speed_m_s`.
    Speed,
    /// A speed profile to `Stops::target_x_m`, then the motor off.
    Goto,
    /// A law outside the core, asked through `Observer::control` at each update.
    External,
}

impl ControlKind {
    pub fn name(self) -> &'static str {
        match self {
            ControlKind::Feedforward => "feedforward",
            ControlKind::Speed => "speed",
            ControlKind::Goto => "goto",
            ControlKind::External => "external",
        }
    }
}

/// The controller in the loop: updated at `rate_hz`, its duty held between updates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Control {
    pub kind: ControlKind,
    pub rate_hz: f64,
    pub target_speed_m_s: f64,
    /// PI gains on the speed error: duty per m/s, and duty per m (of integrated error).
    pub kp_s_m: f64,
    pub ki_1_m: f64,
    /// The duty's limits; the integrator stops at them (anti-windup).
    pub duty_min: f64,
    pub duty_max: f64,
    /// Time constant of the low-pass filter on the differenced sensed position (s): the
    /// forward speed oscillates at the rotor's frequency with more than its mean.
    pub speed_filter_s: f64,
    /// Go-to: the cruise speed (m/s), the deceleration of the coast with the motor off
    /// (m/s²; about μ0 g on the flat) and a margin short of the target (m): the motor goes
    /// off for good where the predicted coast v̂²/(2a) reaches the target less the margin.
    pub goto_speed_m_s: f64,
    pub goto_decel_m_s2: f64,
    pub goto_stop_short_m: f64,
    /// Go-to: the band around the target of the settling time (m).
    pub goto_band_m: f64,
}

impl Default for Control {
    fn default() -> Self {
        Control {
            kind: ControlKind::Feedforward,
            rate_hz: 1000.0,
            target_speed_m_s: 1e-3,
            kp_s_m: 200.0,
            ki_1_m: 40.0,
            duty_min: 0.0,
            duty_max: 1.0,
            speed_filter_s: 0.2,
            goto_speed_m_s: 1e-3,
            goto_decel_m_s2: 1.1e-4,
            goto_stop_short_m: 0.0,
            goto_band_m: 5e-4,
        }
    }
}

/// How the eccentric mass drives the body (docs/model.md, "The coupled eccentric drive").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Eccentric {
    /// Carrier, rotor and eccentric mass as one system: momentum and energy conserved.
    Coupled,
    /// Eqs. 8 and 11 as printed: the centrifugal force alone, the rotor spun as if the body
    /// did not move.
    Centrifugal,
}

impl Eccentric {
    pub fn name(self) -> &'static str {
        match self {
            Eccentric::Coupled => "coupled",
            Eccentric::Centrifugal => "centrifugal",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrictionLaw {
    /// sgn(ṗ_ix) as printed, with Filippov stick at zero slip (docs/numerics.md).
    Coulomb,
    /// tanh(ṗ_ix / v_s) in place of sgn.
    Smooth { velocity_m_s: f64 },
}

/// Which contact law the cilia follow (docs/model.md explains both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactLawKind {
    /// Eqs. 1-7 as printed: the tip projected from a vertical penetration (creates energy).
    Printed,
    /// Massless cilia whose tips anchor on the surface: energy-consistent (the default).
    Anchored,
}

impl ContactLawKind {
    pub fn name(self) -> &'static str {
        match self {
            ContactLawKind::Printed => "printed",
            ContactLawKind::Anchored => "anchored",
        }
    }
}

/// Friction coefficients at an anchored tip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TipFriction {
    /// μ+ = μ− = μ0: the incline of the cilium supplies the anisotropy.
    Isotropic,
    /// Eq. 7's μ+ and μ− at the tip (counts the incline twice; for comparison).
    Eq7,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub law: ContactLawKind,
    pub tip_friction: TipFriction,
    /// Printed law only.
    pub friction_law: FrictionLaw,
    /// Printed law only: a cilium whose eq. 6 normal force is negative transmits nothing.
    pub unilateral: bool,
}

impl Contact {
    /// Eq. 7's coefficients are in use, and with them its μ0·|tanφ| < 1: the printed law, or
    /// anchored tips with `contact.tip_friction = "eq7"` (the isotropic anchored law has no
    /// such limit).
    pub fn uses_eq7(&self) -> bool {
        self.law != ContactLawKind::Anchored || self.tip_friction == TipFriction::Eq7
    }

    /// The anchored law with isotropic tip friction (the model page's default).
    pub fn anchored() -> Self {
        Contact {
            law: ContactLawKind::Anchored,
            tip_friction: TipFriction::Isotropic,
            friction_law: FrictionLaw::Coulomb,
            unilateral: true,
        }
    }

    /// Eqs. 1-7 as printed, Coulomb friction, unilateral contact.
    pub fn printed() -> Self {
        Contact { law: ContactLawKind::Printed, ..Contact::anchored() }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Dormand–Prince 5(4), adaptive, with 4th-order dense output.
    Dopri5,
    /// Dormand–Prince 8(5,3), adaptive, with 7th-order dense output.
    Dop853,
    /// Classical Runge–Kutta, fixed step, a reference.
    Rk4,
    /// DOP853 on long steps, DOPRI5 on the short segments between switches
    /// (`integrate::Segmented`): the default; `Params::paper()` keeps DOP853.
    Segmented,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    pub method: Method,
    pub rtol: f64,
    pub atol: f64,
    /// Upper bound of the step (s); infinity for none.
    pub max_step_s: f64,
    /// 0 picks the first step automatically (Hairer's rule).
    pub first_step_s: f64,
    pub max_steps: u64,
    /// Step of the fixed-step method (s).
    pub fixed_step_s: f64,
    /// Width to which an event time is bracketed (s).
    pub event_tolerance_s: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            method: Method::Segmented,
            rtol: 1e-10,
            atol: 1e-13,
            max_step_s: f64::INFINITY,
            first_step_s: 0.0,
            max_steps: 100_000_000,
            fixed_step_s: 1e-5,
            event_tolerance_s: 1e-12,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub body: Body,
    pub gravity_m_s2: f64,
    /// Tilt of the surface (rad): gravity is (g sin α, −g cos α) in the surface frame, so a
    /// positive slope runs downhill toward +X (the slope test of the paper's Fig. 8).
    pub slope_rad: f64,
    /// c_d: linear viscous drag of the air bearing at the COM (N·s/m), no torque.
    pub drag_n_s_m: f64,
    pub cilia: Vec<Cilium>,
    pub motor: Motor,
    pub contact: Contact,
    pub solver: SolverOptions,
    /// The ground in the surface frame: flat, or a terrain (docs/model.md, "Terrain").
    pub surface: Surface,
    /// The body's own contact with the ground.
    pub body_contact: BodyContact,
    pub stops: Stops,
    pub control: Control,
}

/// The penalty contact of the body's outline with the ground (docs/model.md, "Terrain"):
/// F_n = k d (1 + β ḋ) at depth d, Coulomb friction regularised over a slip speed.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyContact {
    /// Vertices of the outline in the body frame (m), counter-clockwise.
    pub outline_m: Vec<[f64; 2]>,
    pub stiffness_n_m: f64,
    /// β of Hunt and Crossley (s/m).
    pub damping_s_m: f64,
    pub friction_mu: f64,
    /// F_t = −μ F_n tanh(v_t / v_s).
    pub slip_speed_m_s: f64,
}

impl BodyContact {
    /// The defaults, with the rectangle that encloses the cilia roots (and the COM).
    pub fn around(cilia: &[Cilium]) -> Self {
        let xs = cilia.iter().map(|c| c.root_x_m);
        let (x_lo, x_hi) = xs.fold((0.0f64, 0.0f64), |(lo, hi), x| (lo.min(x), hi.max(x)));
        let z_lo = cilia.iter().map(|c| c.root_z_m).fold(0.0f64, f64::min);
        // Symmetric about the COM, and up to roots above it: a box with area for any roots off z = 0.
        let z_hi = cilia.iter().map(|c| c.root_z_m).fold(-z_lo, f64::max);
        BodyContact {
            outline_m: vec![[x_lo, z_lo], [x_hi, z_lo], [x_hi, z_hi], [x_lo, z_hi]],
            stiffness_n_m: 1e3,
            damping_s_m: 50.0,
            friction_mu: 0.5,
            slip_speed_m_s: 1e-4,
        }
    }
}

/// Where a run ends before its duration, with a stop reason (docs/results.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stops {
    /// "target reached" once X_G ≥ this (m); infinite: no target.
    pub target_x_m: f64,
    /// With a target: "stuck" when X_G gains less than `stuck_progress_m` over this window (s);
    /// 0: never.
    pub stuck_window_s: f64,
    pub stuck_progress_m: f64,
    /// The body's escape speed (m/s), for the summary; infinite: none.
    pub escape_speed_m_s: f64,
    /// "escaped" once every tip is off the ground and the COM moves faster than the escape speed.
    pub stop_at_escape: bool,
}

impl Default for Stops {
    fn default() -> Self {
        Stops {
            target_x_m: f64::INFINITY,
            stuck_window_s: 30.0,
            stuck_progress_m: 1e-3,
            escape_speed_m_s: f64::INFINITY,
            stop_at_escape: false,
        }
    }
}

/// A parameter that fails validation: the field and why.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidParameter {
    pub field: String,
    pub message: String,
}

impl fmt::Display for InvalidParameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for InvalidParameter {}

/// A number for a message as a config file would write it: at most 10 significant digits, with
/// an exponent below 1e-4 and from 1e16 up.
pub fn shown(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "nan".into()
        } else if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let rounded = significant(v, 10);
    if rounded != 0.0 && !(1e-4..1e16).contains(&rounded.abs()) {
        format!("{rounded:e}")
    } else {
        format!("{rounded}")
    }
}

/// `v` rounded to `digits` significant digits.
fn significant(v: f64, digits: usize) -> f64 {
    format!("{:.*e}", digits - 1, v).parse().unwrap_or(v)
}

/// The way out of the coupled drive's refusals.
const CENTRIFUGAL: &str = "or set `motor.eccentric` = \"centrifugal\" (eqs. 8 and 11 as printed)";

impl Params {
    /// Table I with the printed contact law (the `paper` preset): eqs. 1-7 as printed.
    /// The tolerances are the earlier defaults (rtol 1e-8, atol 1e-11), so that its runs
    /// equal those of earlier versions bit for bit.
    pub fn paper() -> Self {
        let mut p = Params { contact: Contact::printed(), ..Params::table1() };
        // The printed law switches 43 times a second: the segmented integrator gains nothing
        // there, and the preset's stored reference output is DOP853's.
        p.solver.method = Method::Dop853;
        p.solver.rtol = 1e-8;
        p.solver.atol = 1e-11;
        p.motor.eccentric = Eccentric::Centrifugal;
        p
    }

    /// Table I with the model page's resolutions, the anchored law and the coupled drive: roots
    /// at r_iz = −0.02 m, r_ix = 0.035 − 0.01 i (i = 0..7), K_τ = K_E, r_e = 3 mm, 3 V supply at
    /// full duty, equilibrium start.
    pub fn table1() -> Self {
        let cilia = (0..8)
            .map(|i| {
                // (35 − 10 i) / 1000: exact decimals, an exactly symmetric set.
                Cilium::new(0.01596, 70.0, (35.0 - 10.0 * i as f64) / 1000.0, -0.02, 2e3, 0.1, 1e-5, 1e-5, 0.23)
            })
            .collect::<Vec<_>>();
        Params {
            body: Body {
                mass_kg: 1.4,
                inertia_kg_m2: 0.02,
                x0_m: 0.05,
                z0: InitialHeight::Equilibrium,
                theta0_rad: 0.0,
                vx0_m_s: 0.0,
                vz0_m_s: 0.0,
            },
            gravity_m_s2: 5.0e-4,
            slope_rad: 0.0,
            drag_n_s_m: 0.0,
            motor: Motor {
                eccentric_mass_kg: 0.0012,
                eccentric_radius_m: 0.003,
                shaft_offset_m: 0.003,
                force_point_x_m: 0.0,
                force_point_z_m: 0.0,
                back_emf_v_s_rad: 3.39e-3,
                torque_constant_n_m_a: 3.39e-3,
                resistance_ohm: 11.0,
                inductance_h: 0.0,
                rotor_inertia_kg_m2: 3.06e-8,
                viscous_damping_n_m_s_rad: 0.0,
                initial_angle_rad: 0.0,
                supply_voltage_v: 3.0,
                duty: DutySchedule::constant(1.0),
                reaction_torque: ReactionTorque::Physical,
                gravity_load_torque: false,
                eccentric: Eccentric::Coupled,
                pwm_hz: 0.0,
                pwm_edges: PwmEdges::Auto,
            },
            body_contact: BodyContact::around(&cilia),
            cilia,
            contact: Contact::anchored(),
            solver: SolverOptions::default(),
            surface: Surface::Flat,
            stops: Stops::default(),
            control: Control::default(),
        }
    }

    /// Refuse non-finite or non-physical values, naming the config key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        fn bad(field: &str, message: String) -> Result<(), InvalidParameter> {
            Err(InvalidParameter { field: field.to_string(), message })
        }
        fn positive(field: &str, v: f64) -> Result<(), InvalidParameter> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(field, format!("= {v}: must be a finite number > 0"))
            }
        }
        fn non_negative(field: &str, v: f64) -> Result<(), InvalidParameter> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(field, format!("= {v}: must be a finite number ≥ 0"))
            }
        }
        fn finite(field: &str, v: f64) -> Result<(), InvalidParameter> {
            if v.is_finite() {
                Ok(())
            } else {
                bad(field, format!("= {v}: must be finite"))
            }
        }
        let b = &self.body;
        positive("body.mass_kg", b.mass_kg)?;
        positive("body.inertia_kg_m2", b.inertia_kg_m2)?;
        finite("body.x0_m", b.x0_m)?;
        finite("body.theta0_rad", b.theta0_rad)?;
        finite("body.vx0_m_s", b.vx0_m_s)?;
        finite("body.vz0_m_s", b.vz0_m_s)?;
        if let InitialHeight::Fixed(z) = b.z0 {
            finite("body.z0_m", z)?;
        }
        non_negative("environment.gravity_m_s2", self.gravity_m_s2)?;
        if !(self.slope_rad.abs() < std::f64::consts::FRAC_PI_2) {
            return bad(
                "environment.slope_deg",
                format!("= {}: must lie strictly between −90 and 90", self.slope_rad.to_degrees()),
            );
        }
        non_negative("environment.drag_n_s_m", self.drag_n_s_m)?;
        let eq7_used = self.contact.uses_eq7();
        if self.cilia.is_empty() || self.cilia.len() > MAX_CILIA {
            return bad("cilia.count", format!("= {}: must be an integer from 1 to {MAX_CILIA}", self.cilia.len()));
        }
        for (i, c) in self.cilia.iter().enumerate() {
            let key = |k: &str| format!("cilia.{k}[{i}]");
            positive(&key("length_m"), c.length_m)?;
            finite(&key("angle_deg"), c.angle_rad)?;
            finite(&key("root_x_m"), c.root_x_m)?;
            finite(&key("root_z_m"), c.root_z_m)?;
            non_negative(&key("stiffness_n_m"), c.stiffness_n_m)?;
            non_negative(&key("damping_n_s_m"), c.damping_n_s_m)?;
            non_negative(&key("rot_stiffness_n_m_rad"), c.rot_stiffness_n_m_rad)?;
            non_negative(&key("rot_damping_n_m_s_rad"), c.rot_damping_n_m_s_rad)?;
            non_negative(&key("friction_mu0"), c.friction_mu0)?;
            let tan_angle = (c.sin_angle / c.cos_angle).abs();
            let q = c.friction_mu0 * tan_angle;
            if eq7_used && (q >= 1.0 || !q.is_finite()) {
                // Eq. 7's μ± = μ0 / (1 ± μ0 tan φ): undefined from μ0 |tan φ| = 1 on.
                let degrees = c.angle_rad.to_degrees();
                let (phi, mu) = (shown(degrees), shown(c.friction_mu0));
                let limit_deg = (1.0 / c.friction_mu0).atan().to_degrees();
                let modulo = if degrees.abs() <= 180.0 { "" } else { " modulo 180°" };
                let product = if q < 100.0 { format!("{q:.2}") } else { shown(significant(q, 3)) };
                return bad(
                    &key("angle_deg"),
                    format!(
                        "= {phi} makes μ0·|tanφ| = {product} ≥ 1 at `cilia.friction_mu0[{i}]` = {mu} (eq. 7 \
                         undefined for |φ| between {limit_deg:.1}° and {:.1}°{modulo} at μ0 = {mu}; at {phi}° it \
                         needs μ0 < {})",
                        180.0 - limit_deg,
                        shown(significant(1.0 / tan_angle, 3))
                    ),
                );
            }
        }
        let bc = &self.body_contact;
        let most = MAX_OUTLINE_VERTICES;
        if !(3..=most).contains(&bc.outline_m.len()) || bc.outline_m.iter().flatten().any(|v| !v.is_finite()) {
            return bad("body.outline_m", format!("= {:?}: give 3 to {most} finite [x, z] vertices", bc.outline_m));
        }
        let n = bc.outline_m.len();
        let twice_area: f64 = (0..n)
            .map(|k| {
                let (a, b) = (bc.outline_m[k], bc.outline_m[(k + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        if !(twice_area > 0.0) {
            return bad(
                "body.outline_m",
                format!(
                    "= {:?}: the vertices run {}; give them counter-clockwise in the body frame (x forward, \
                     z up)",
                    bc.outline_m,
                    if twice_area < 0.0 { "clockwise" } else { "without area" }
                ),
            );
        }
        for k in 0..n {
            let (a, b, c) = (bc.outline_m[k], bc.outline_m[(k + 1) % n], bc.outline_m[(k + 2) % n]);
            let turn = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            if !(turn > 0.0) {
                return bad(
                    "body.outline_m",
                    format!(
                        "= {:?}: the outline is not convex (at vertex {} it turns clockwise or runs \
                         straight); give the vertices of a convex polygon counter-clockwise in the body frame",
                        bc.outline_m,
                        (k + 1) % n
                    ),
                );
            }
        }
        non_negative("body.contact_stiffness_n_m", bc.stiffness_n_m)?;
        non_negative("body.contact_damping_s_m", bc.damping_s_m)?;
        non_negative("body.contact_friction_mu", bc.friction_mu)?;
        positive("body.contact_slip_speed_m_s", bc.slip_speed_m_s)?;
        let st = &self.stops;
        if st.target_x_m.is_nan() {
            return bad("run.target_x_m", "= NaN: give a position in metres (inf: no target)".into());
        }
        non_negative("run.stuck_window_s", st.stuck_window_s)?;
        non_negative("run.stuck_progress_m", st.stuck_progress_m)?;
        if !(st.escape_speed_m_s > 0.0) {
            return bad(
                "environment.escape_speed_m_s",
                format!("= {}: must be > 0 (inf: no escape speed)", st.escape_speed_m_s),
            );
        }
        if eq7_used {
            if let Surface::Terrain(t) = &self.surface {
                for (k, patch) in t.friction_patches().iter().enumerate() {
                    for c in &self.cilia {
                        let q = patch.mu0 * (c.sin_angle / c.cos_angle).abs();
                        if q >= 1.0 {
                            return bad(
                                &format!("terrain.friction_patches[{k}].mu0"),
                                format!(
                                    "= {}: with cilia at {:.3}° μ0·|tanφ| = {q:.3} ≥ 1, where eq. 7 is undefined",
                                    patch.mu0,
                                    c.angle_rad.to_degrees()
                                ),
                            );
                        }
                    }
                }
            }
        }
        let m = &self.motor;
        non_negative("motor.eccentric_mass_kg", m.eccentric_mass_kg)?;
        non_negative("motor.eccentric_radius_m", m.eccentric_radius_m)?;
        finite("motor.force_point_x_m", m.force_point_x_m)?;
        finite("motor.force_point_z_m", m.force_point_z_m)?;
        non_negative("motor.back_emf_v_s_rad", m.back_emf_v_s_rad)?;
        non_negative("motor.torque_constant_n_m_a", m.torque_constant_n_m_a)?;
        positive("motor.resistance_ohm", m.resistance_ohm)?;
        non_negative("motor.inductance_h", m.inductance_h)?;
        positive("motor.rotor_inertia_kg_m2", m.rotor_inertia_kg_m2)?;
        non_negative("motor.viscous_damping_n_m_s_rad", m.viscous_damping_n_m_s_rad)?;
        finite("motor.initial_angle_rad", m.initial_angle_rad)?;
        finite("motor.supply_voltage_v", m.supply_voltage_v)?;
        if m.eccentric == Eccentric::Coupled {
            let eccentric_inertia = m.eccentric_mass_kg * m.eccentric_radius_m * m.eccentric_radius_m;
            if !(m.rotor_inertia_kg_m2 - eccentric_inertia > 0.0) {
                return bad(
                    "motor.rotor_inertia_kg_m2",
                    format!(
                        "= {} is not more than `motor.eccentric_mass_kg` · `motor.eccentric_radius_m`² = {}: \
                         the coupled drive needs J_r = J_M − m r_e² > 0 (J_M includes the eccentric mass) \
                         {CENTRIFUGAL}",
                        shown(m.rotor_inertia_kg_m2),
                        shown(eccentric_inertia)
                    ),
                );
            }
            let reaction = match m.reaction_torque {
                ReactionTorque::Physical => None,
                ReactionTorque::Paper => Some("paper"),
                ReactionTorque::Off => Some("off"),
            };
            if let Some(name) = reaction {
                return bad(
                    "motor.reaction_torque",
                    format!(
                        "= \"{name}\": the coupled drive applies the physical reaction as part of the \
                         coupling; use \"physical\" {CENTRIFUGAL}"
                    ),
                );
            }
            if m.gravity_load_torque {
                return bad(
                    "motor.gravity_load_torque",
                    format!(
                        "= true: the coupled drive has the eccentric mass's weight in it already; use false \
                         {CENTRIFUGAL}"
                    ),
                );
            }
        }
        if m.reaction_torque == ReactionTorque::Paper && !(m.shaft_offset_m.is_finite() && m.shaft_offset_m > 0.0) {
            return bad(
                "motor.shaft_offset_m",
                format!(
                    "= {}: must be > 0 with `motor.reaction_torque` = \"paper\", which divides the torque \
                     by it (m)",
                    shown(m.shaft_offset_m)
                ),
            );
        }
        if m.duty.points.is_empty() {
            return bad("motor.duty", "is empty: give a number or [[t_s, duty], ...]".into());
        }
        let mut previous_t = f64::NEG_INFINITY;
        for &(t, d) in &m.duty.points {
            if !(t.is_finite() && t >= 0.0 && t > previous_t) {
                return bad("motor.duty", format!("time {t}: times must be ≥ 0 and strictly increasing"));
            }
            if !(0.0..=1.0).contains(&d) {
                return bad("motor.duty", format!("= {d}: duty must lie in [0, 1]"));
            }
            previous_t = t;
        }
        non_negative("motor.pwm_hz", m.pwm_hz)?;
        let c = &self.control;
        positive("control.rate_hz", c.rate_hz)?;
        finite("control.target_speed_m_s", c.target_speed_m_s)?;
        non_negative("control.kp_s_m", c.kp_s_m)?;
        non_negative("control.ki_1_m", c.ki_1_m)?;
        for (key, d) in [("control.duty_min", c.duty_min), ("control.duty_max", c.duty_max)] {
            if !(-1.0..=1.0).contains(&d) {
                return bad(key, format!("= {d}: a duty must lie in [-1, 1] (its sign is the direction)"));
            }
        }
        if !(c.duty_min <= c.duty_max) {
            return bad("control.duty_min", format!("= {}: must be ≤ control.duty_max = {}", c.duty_min, c.duty_max));
        }
        positive("control.speed_filter_s", c.speed_filter_s)?;
        positive("control.goto_speed_m_s", c.goto_speed_m_s)?;
        positive("control.goto_decel_m_s2", c.goto_decel_m_s2)?;
        non_negative("control.goto_stop_short_m", c.goto_stop_short_m)?;
        positive("control.goto_band_m", c.goto_band_m)?;
        if c.kind == ControlKind::Goto && !self.stops.target_x_m.is_finite() {
            return bad("control.kind", "= \"goto\": needs a finite run.target_x_m to go to".into());
        }
        if let FrictionLaw::Smooth { velocity_m_s } = self.contact.friction_law {
            positive("contact.smooth_velocity_m_s", velocity_m_s)?;
        }
        let s = &self.solver;
        positive("solver.rtol", s.rtol)?;
        non_negative("solver.atol", s.atol)?;
        if !(s.max_step_s > 0.0) {
            return bad("solver.max_step_s", format!("= {}: must be > 0", s.max_step_s));
        }
        non_negative("solver.first_step_s", s.first_step_s)?;
        if s.max_steps == 0 {
            return bad("solver.max_steps", "= 0: must be ≥ 1".into());
        }
        positive("solver.fixed_step_s", s.fixed_step_s)?;
        positive("solver.event_tolerance_s", s.event_tolerance_s)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_is_valid_and_has_the_resolved_values() {
        let p = Params::table1();
        p.validate().unwrap();
        let roots: Vec<f64> = p.cilia.iter().map(|c| c.root_x_m).collect();
        for (r, want) in roots.iter().zip([0.035, 0.025, 0.015, 0.005, -0.005, -0.015, -0.025, -0.035]) {
            assert!((r - want).abs() < 1e-15);
        }
        // docs/model.md: μ+ ≈ 0.141, μ− ≈ 0.625 at 70°.
        assert!((p.cilia[0].mu_forward - 0.1411).abs() < 1e-3);
        assert!((p.cilia[0].mu_backward - 0.6248).abs() < 1e-3);
    }

    #[test]
    fn friction_law_undefined_angle_is_refused() {
        let mut p = Params::paper();
        p.cilia[3] = Cilium::new(0.01596, 77.1, 0.005, -0.02, 2e3, 0.1, 1e-5, 1e-5, 0.23);
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "cilia.angle_deg[3]");
        p.cilia[3] = Cilium::new(0.01596, 76.9, 0.005, -0.02, 2e3, 0.1, 1e-5, 1e-5, 0.23);
        p.validate().unwrap();
        // The isotropic anchored law has no such limit; eq. 7 at the tip has it again.
        let mut q = Params::table1();
        q.cilia[3] = Cilium::new(0.01596, 85.0, 0.005, -0.02, 2e3, 0.1, 1e-5, 1e-5, 0.23);
        q.validate().unwrap();
        q.contact.tip_friction = TipFriction::Eq7;
        assert_eq!(q.validate().unwrap_err().field, "cilia.angle_deg[3]");
    }

    #[test]
    fn refusals_name_the_value_the_other_key_and_what_is_valid() {
        let mut p = Params::paper();
        p.cilia[3] = Cilium::new(0.01596, 80.0, 0.005, -0.02, 2e3, 0.1, 1e-5, 1e-5, 0.23);
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "`cilia.angle_deg[3]`: = 80 makes μ0·|tanφ| = 1.30 ≥ 1 at `cilia.friction_mu0[3]` = 0.23 (eq. 7 \
             undefined for |φ| between 77.0° and 103.0° at μ0 = 0.23; at 80° it needs μ0 < 0.176)"
        );
        let mut q = Params::table1();
        q.motor.rotor_inertia_kg_m2 = 1e-8;
        let e = q.validate().unwrap_err();
        assert_eq!(e.field, "motor.rotor_inertia_kg_m2");
        assert!(
            e.message.starts_with(
                "= 1e-8 is not more than `motor.eccentric_mass_kg` · `motor.eccentric_radius_m`² = 1.08e-8"
            ),
            "{e}"
        );
        assert_eq!(
            (shown(77.100_000_000_000_01), shown(0.0), shown(2.5e16)),
            ("77.1".into(), "0".into(), "2.5e16".into())
        );
    }

    #[test]
    fn duty_schedule_is_piecewise_linear_and_held() {
        let d = DutySchedule { points: vec![(0.5, 0.2), (1.5, 1.0)] };
        assert_eq!(d.at(0.0), 0.2);
        assert!((d.at(1.0) - 0.6).abs() < 1e-15);
        assert_eq!(d.at(9.0), 1.0);
    }
}

//! The printed contact law: eqs. 4-7 with the tip projected from a vertical penetration,
//! unilateral contact and the Filippov stick group of docs/numerics.md. Kept exactly as the
//! paper's equations behave, including the energy its F_ix creates (docs/model.md).

use super::start::{level_ground_under_tips, StartReport};
use super::{ContactLaw, Decide, Law, LawState, System, TipRecord};
use crate::events::EventKind;
use crate::ground::{Ground, Surface};
use crate::model::cilia::{self, Pose};
use crate::model::friction::{self, StickGroup};
use crate::model::{idx, BodyLoad};
use crate::params::{Cilium, ContactLawKind, FrictionLaw, InitialHeight, InvalidParameter, Params};

/// What one evaluation leaves behind for one cilium.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CiliumForces {
    /// p_iz of the undeformed tip above the surface (m, eq. 4).
    pub tip_height_m: f64,
    /// ṗ_ix (m/s); not computed in the air, where nothing depends on it.
    pub tip_slip_m_s: f64,
    /// F_iz of eq. 6 before the unilateral rule (N); 0 in the air.
    pub normal_raw_n: f64,
    /// Transmitted normal force F_iz (N).
    pub normal_n: f64,
    /// Transmitted tangential force F_ix + f_i (N).
    pub tangential_n: f64,
    /// f_i (N).
    pub friction_n: f64,
    /// Eq. 7's μ+ and μ− at the tip (a friction patch's μ0, or the cilium's).
    pub mu_forward: f64,
    pub mu_backward: f64,
}

/// Eq. 4's undeformed tip in the frame of the ground under it (docs/model.md, "Terrain"): the
/// penetration along the local normal, the slip along the tangent, the tilt from the tangent.
/// On flat ground (t = (1, 0)) every value is the flat one bit for bit.
#[inline(always)]
fn local_tip(tip: &cilia::Tip, ground: &Ground) -> cilia::Tip {
    let [tx, tz] = ground.tangent;
    cilia::Tip {
        pz_m: (tip.pz_m - ground.height_m) * tx,
        vx_m_s: tip.vx_m_s * tx + tip.vz_m_s * tz,
        vz_m_s: tip.vz_m_s * tx - tip.vx_m_s * tz,
        sin_tilt: tip.sin_tilt * tx - tip.cos_tilt * tz,
        cos_tilt: tip.cos_tilt * tx + tip.sin_tilt * tz,
        ..*tip
    }
}

/// A local (tangential, normal) vector in the surface frame.
#[inline(always)]
fn to_surface_frame(ground: &Ground, tangential: f64, normal: f64) -> [f64; 2] {
    let [tx, tz] = ground.tangent;
    [tangential * tx - normal * tz, tangential * tz + normal * tx]
}

/// μ+ and μ− of cilium c on a piece of ground (eq. 7 with a friction patch's μ0).
#[inline]
fn coefficients(c: &Cilium, surface: &Surface, piece: usize) -> (f64, f64) {
    if surface.is_flat() {
        return (c.mu_forward, c.mu_backward);
    }
    let mu0 = surface.mu0_on(piece);
    if mu0.is_nan() {
        (c.mu_forward, c.mu_backward)
    } else {
        friction::eq7(mu0, c)
    }
}

/// Event slots: three per cilium, then the stick group's two bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// −p_iz in contact, p_iz in the air.
    Contact(usize),
    /// ±F_iz: the unilateral rule.
    Load(usize),
    /// ±ṗ_ix: slip reversal.
    Slip(usize),
    /// ρ + min μ+ and min μ− − ρ of the stuck group.
    StickBound,
}

/// The state of one cilium's contact. The right-hand side is smooth within a mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// p_iz > 0: eq. 5, no force.
    Air,
    /// In contact, but eq. 6 gives F_iz < 0 (unilateral contact): no force.
    Unloaded,
    /// Sliding toward +X: f = −μ+ F_iz.
    Forward,
    /// Sliding toward −X: f = +μ− F_iz.
    Backward,
    /// Zero slip; friction from the stick group (coulomb law only).
    Stick,
    /// Loaded, smooth friction law.
    Smooth,
}

impl Mode {
    pub const ALL: [Mode; 6] = [Mode::Air, Mode::Unloaded, Mode::Forward, Mode::Backward, Mode::Stick, Mode::Smooth];

    /// The mode of a `mode_code`, if the printed law has it.
    pub fn from_code(code: u8) -> Option<Mode> {
        Self::ALL.into_iter().find(|m| m.code() == code)
    }

    /// The code of the per-cilium `mode` output column.
    pub fn code(self) -> u8 {
        use crate::contact::mode_code::*;
        match self {
            Mode::Air => AIR,
            Mode::Unloaded => UNLOADED,
            Mode::Forward => SLIP_FORWARD,
            Mode::Backward => SLIP_BACKWARD,
            Mode::Stick => STICK,
            Mode::Smooth => SMOOTH,
        }
    }

    pub fn in_contact(self) -> bool {
        self != Mode::Air
    }

    /// Transmits the eq. 6 force.
    pub fn loaded(self) -> bool {
        !matches!(self, Mode::Air | Mode::Unloaded)
    }
}

/// The printed law's discrete state: the modes, and the terrain piece under each tip (the next
/// lookup's guess).
#[derive(Clone, Debug, PartialEq)]
pub struct PrintedState {
    pub modes: Vec<Mode>,
    pub pieces: Vec<usize>,
}

pub struct PrintedLaw {
    pub modes: Vec<Mode>,
    pub cilia: Vec<CiliumForces>,
    /// ρ of the stuck group (friction per unit load); 0 without a group.
    pub stick_ratio: f64,
    pub stick_group: StickGroup,
    /// Each is ≥ 0 while the current mode holds; the layout is `Slot`'s.
    pub events: Vec<f64>,
    /// The terrain piece under each tip at the last evaluation: the next lookup's guess.
    pieces: Vec<usize>,
}

impl PrintedLaw {
    pub fn new(params: &Params) -> Self {
        let n = params.cilia.len();
        PrintedLaw {
            modes: vec![Mode::Air; n],
            cilia: vec![CiliumForces::default(); n],
            stick_ratio: 0.0,
            stick_group: StickGroup::default(),
            events: vec![f64::INFINITY; 3 * n + 2],
            pieces: vec![0; n],
        }
    }

    pub fn printed_state(&self) -> PrintedState {
        PrintedState { modes: self.modes.clone(), pieces: self.pieces.clone() }
    }

    pub fn restore_printed(&mut self, s: &PrintedState) -> Result<(), String> {
        let n = self.modes.len();
        if s.modes.len() != n || s.pieces.len() != n {
            return Err(format!("the state has {} cilia; these parameters have cilia.count = {n}", s.modes.len()));
        }
        self.modes.clone_from(&s.modes);
        self.pieces.clone_from(&s.pieces);
        Ok(())
    }

    pub fn slot(&self, k: usize) -> Slot {
        let n = self.modes.len();
        if k >= 3 * n {
            return Slot::StickBound;
        }
        match k % 3 {
            0 => Slot::Contact(k / 3),
            1 => Slot::Load(k / 3),
            _ => Slot::Slip(k / 3),
        }
    }

    pub fn index(&self, slot: Slot) -> usize {
        match slot {
            Slot::Contact(i) => 3 * i,
            Slot::Load(i) => 3 * i + 1,
            Slot::Slip(i) => 3 * i + 2,
            Slot::StickBound => 3 * self.modes.len(),
        }
    }

    /// The cilium (−1 for the group) and the kind of the event in slot `k`.
    pub fn describe_slot(&self, k: usize) -> (i32, EventKind) {
        match self.slot(k) {
            Slot::Contact(i) => (i as i32, EventKind::Contact),
            Slot::Load(i) => (i as i32, EventKind::Load),
            Slot::Slip(i) => (i as i32, EventKind::Slip),
            Slot::StickBound => (-1, EventKind::Stick),
        }
    }

    /// Eqs. 1-3's cilia terms: F_ix + f_i, F_iz and their torques, into `load`.
    #[inline]
    pub fn contribute_forces(&mut self, p: &Params, surface: &Surface, pose: &Pose, load: &mut BodyLoad) {
        let unilateral = p.contact.unilateral;
        let n = p.cilia.len();
        let mut group = StickGroup::default();
        for ((((c, &mode), e), out), piece) in p
            .cilia
            .iter()
            .zip(self.modes.iter())
            .zip(self.events.chunks_exact_mut(3))
            .zip(self.cilia.iter_mut())
            .zip(self.pieces.iter_mut())
        {
            if !mode.in_contact() {
                // Only the height matters in the air (the touch-down event).
                let height = if surface.is_flat() {
                    cilia::tip_height(c, pose)
                } else {
                    let x = pose.x_m + cilia::tip_x_offset(c, pose);
                    *piece = surface.piece_near(x, *piece);
                    cilia::tip_height(c, pose) - surface.height_on(*piece, x)
                };
                e[0] = height;
                e[1] = f64::INFINITY;
                e[2] = f64::INFINITY;
                *out = CiliumForces { tip_height_m: height, ..CiliumForces::default() };
                continue;
            }
            let world_tip = cilia::tip(c, pose);
            let x_tip = pose.x_m + world_tip.a_m;
            *piece = surface.piece_near(x_tip, *piece);
            let ground = surface.ground_on(*piece, x_tip);
            let tip = local_tip(&world_tip, &ground);
            let (mu_forward, mu_backward) = coefficients(c, surface, *piece);
            e[0] = -tip.pz_m;
            e[2] = f64::INFINITY;
            let cf = cilia::contact_force(c, pose, &tip);
            *out = CiliumForces {
                tip_height_m: tip.pz_m,
                tip_slip_m_s: tip.vx_m_s,
                normal_raw_n: cf.fz_n,
                mu_forward,
                mu_backward,
                ..CiliumForces::default()
            };
            e[1] = if !unilateral {
                f64::INFINITY
            } else if mode.loaded() {
                cf.fz_n
            } else {
                -cf.fz_n
            };
            if !mode.loaded() {
                continue;
            }
            let friction = match mode {
                Mode::Forward => {
                    e[2] = tip.vx_m_s;
                    -mu_forward * cf.fz_n
                }
                Mode::Backward => {
                    e[2] = -tip.vx_m_s;
                    mu_backward * cf.fz_n
                }
                Mode::Smooth => match p.contact.friction_law {
                    FrictionLaw::Smooth { velocity_m_s } => {
                        friction::smooth(mu_forward, mu_backward, tip.vx_m_s, cf.fz_n, velocity_m_s)
                    }
                    FrictionLaw::Coulomb => 0.0,
                },
                _ => 0.0,
            };
            if mode == Mode::Stick {
                group.add(mu_forward, mu_backward, cf.fz_n, tip.a_m, tip.b_m, ground.tangent);
            } else {
                load.combined_dissipation_w += (friction * tip.vx_m_s).abs();
                load.friction_power_w -= friction * tip.vx_m_s;
            }
            load.combined_dissipation_w += cf.damper_power_w;
            load.damper_power_w += cf.damper_power_w;
            let tangential = cf.fx_n + friction;
            out.normal_n = cf.fz_n;
            out.tangential_n = tangential;
            out.friction_n = friction;
            let [fx, fz] = to_surface_frame(&ground, tangential, cf.fz_n);
            load.force_x_n += fx;
            load.force_z_n += fz;
            load.torque_n_m += tip.a_m * fz - tip.b_m * fx;
        }

        // The stuck group's friction, shared by load (docs/numerics.md).
        let (ev_lo, ev_hi) = (3 * n, 3 * n + 1);
        if group.members > 0 {
            let body = &p.body;
            let rho = if surface.is_flat() {
                group.ratio(load.force_x_n, load.torque_n_m, pose.theta_dot_rad_s, body.mass_kg, body.inertia_kg_m2)
            } else {
                group.ratio_on_terrain(
                    load.force_x_n,
                    load.force_z_n,
                    load.torque_n_m,
                    pose.theta_dot_rad_s,
                    body.mass_kg,
                    body.inertia_kg_m2,
                )
            };
            self.events[ev_lo] = rho + group.mu_forward_min;
            self.events[ev_hi] = group.mu_backward_min - rho;
            self.stick_ratio = rho;
            if group.load_n > 0.0 {
                if surface.is_flat() {
                    load.force_x_n += rho * group.load_n;
                    load.torque_n_m -= rho * group.load_b_n_m;
                } else {
                    load.force_x_n += rho * group.along_x_n;
                    load.force_z_n += rho * group.along_z_n;
                    load.torque_n_m += rho * group.lever_n_m;
                }
                for (out, &mode) in self.cilia.iter_mut().zip(self.modes.iter()) {
                    if mode == Mode::Stick {
                        let f = rho * out.normal_n;
                        out.friction_n = f;
                        out.tangential_n += f;
                        // The group's friction works on each member's own small slip.
                        load.friction_power_w -= f * out.tip_slip_m_s;
                    }
                }
            }
        } else {
            self.events[ev_lo] = f64::INFINITY;
            self.events[ev_hi] = f64::INFINITY;
            self.stick_ratio = 0.0;
        }
        self.stick_group = group;
    }

    /// ½k_h(h − h*)² + ½k_φ(φ − φ*)² with the projected h*, φ* of every tip at or below the
    /// surface (0 above it).
    pub fn pressed_energy_j(&self, p: &Params, surface: &Surface, y: &[f64]) -> f64 {
        let pose = Pose::of_state(y);
        p.cilia
            .iter()
            .map(|c| {
                let world_tip = cilia::tip(c, &pose);
                let tip = local_tip(&world_tip, &surface.ground(pose.x_m + world_tip.a_m));
                let depth = tip.pz_m;
                if depth > 0.0 {
                    return 0.0;
                }
                let axial = depth * tip.sin_tilt;
                let bend = depth * tip.cos_tilt / c.length_m;
                0.5 * c.stiffness_n_m * axial * axial + 0.5 * c.rot_stiffness_n_m_rad * bend * bend
            })
            .sum()
    }

    pub fn projected_tips(&self, p: &Params, pose: &Pose, out: &mut Vec<TipRecord>) {
        out.clear();
        for ((c, f), &mode) in p.cilia.iter().zip(&self.cilia).zip(&self.modes) {
            let tip = cilia::tip(c, pose);
            out.push(TipRecord {
                mode: mode.code(),
                tip_x_m: pose.x_m + tip.a_m,
                tip_z_m: tip.pz_m,
                anchor_m: f64::NAN,
                normal_n: f.normal_n,
                tangential_n: f.tangential_n,
                friction_n: f.friction_n,
            });
        }
    }
}

/// Σ F_iz at rest (all rates zero, ω = 0) at height z and pitch θ: eq. 6 statically.
pub fn static_normal_force_n(params: &Params, z_m: f64, theta_rad: f64) -> f64 {
    let (sin_theta, cos_theta) = theta_rad.sin_cos();
    let pose = Pose { x_m: 0.0, z_m, sin_theta, cos_theta, vx_m_s: 0.0, vz_m_s: 0.0, theta_dot_rad_s: 0.0 };
    params
        .cilia
        .iter()
        .map(|c| {
            let tip = cilia::tip(c, &pose);
            if tip.pz_m > 0.0 {
                return 0.0;
            }
            let fz = cilia::contact_force(c, &pose, &tip).fz_n;
            if params.contact.unilateral {
                fz.max(0.0)
            } else {
                fz
            }
        })
        .sum()
}

/// The height at which the cilia carry the weight at rest (`body.z0_m = "equilibrium"` under
/// the printed law), found by bisection to adjacent floating-point numbers. With g = 0, the
/// lowest tip touches. On a slope the cilia carry the normal part of the weight, M g cos α.
/// Refused when the cilia cannot carry it before they are pressed in by half their length
/// (the small-deflection model of eq. 6 means nothing deeper).
pub fn equilibrium_height_m(params: &Params) -> Result<f64, InvalidParameter> {
    let theta = params.body.theta0_rad;
    let touch = touch_height_m(params);
    let weight = params.body.mass_kg * params.gravity_m_s2 * params.slope_rad.cos();
    if weight <= 0.0 {
        return Ok(touch);
    }
    let excess = |z: f64| static_normal_force_n(params, z, theta) - weight;
    // Bracket: above `touch` nothing pushes; below it the springs take up the load.
    let deepest_m = 0.5 * params.cilia.iter().map(|c| c.length_m).fold(f64::INFINITY, f64::min);
    let mut hi = touch;
    let mut depth = 1e-9;
    let mut lo = touch - depth;
    let mut most_n: f64 = 0.0;
    while excess(lo) < 0.0 {
        most_n = most_n.max(excess(lo) + weight);
        if depth >= deepest_m {
            return Err(InvalidParameter {
                field: "body.z0_m".into(),
                message: format!(
                    "= \"equilibrium\": the cilia cannot carry the weight M g cos α = {weight:.4} N \
                     (pressed in by half their length they carry {most_n:.4} N); stiffen or add \
                     cilia, lower the gravity, or give a height in metres"
                ),
            });
        }
        depth = (depth * 2.0).min(deepest_m);
        lo = touch - depth;
    }
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if excess(mid) >= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(if excess(hi).abs() < excess(lo).abs() { hi } else { lo })
}

/// The COM height at which the lowest undeformed tip just touches the flat surface at θ0.
pub fn touch_height_m(params: &Params) -> f64 {
    let theta = params.body.theta0_rad;
    let (st, ct) = theta.sin_cos();
    params
        .cilia
        .iter()
        .map(|c| {
            let tilt = (theta + c.angle_rad).sin();
            -(c.root_x_m * st + c.root_z_m * ct - c.length_m * tilt)
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

fn law(system: &mut dyn System) -> &mut PrintedLaw {
    match system.parts().2 {
        ContactLaw::Printed(l) => l,
        _ => unreachable!("the printed law's mode decision on another law"),
    }
}

/// Decide every cilium's mode at (t, y) after the slots in `fired` crossed (or afresh when
/// `initial`), then settle which zero-slip cilia stick (docs/numerics.md). Leaves the law's
/// diagnostics evaluated in the new modes.
pub fn decide_modes(model: &mut dyn System, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
    let (coulomb, unilateral, n) = {
        let p = model.parts().0;
        (p.contact.friction_law == FrictionLaw::Coulomb, p.contact.unilateral, p.cilia.len())
    };
    let mut dy = vec![0.0; model.dimension()];
    // Kinematics and the raw eq. 6 forces of every cilium, as if all touched.
    let old: Vec<Mode> = law(model).modes.clone();
    law(model).modes.fill(Mode::Unloaded);
    model.evaluate(t_s, y, &mut dy);
    let mut candidate = vec![false; n];
    let stick_fired = fired.len() > 3 * n && (fired[3 * n] || fired[3 * n + 1]);
    let l = law(model);
    for i in 0..n {
        let c = l.cilia[i];
        let (height, slip, normal) = (c.tip_height_m, c.tip_slip_m_s, c.normal_raw_n);
        let was = old[i];
        let touching = if initial {
            height <= 0.0
        } else if fired[3 * i] {
            !was.in_contact()
        } else {
            was.in_contact()
        };
        if !touching {
            l.modes[i] = Mode::Air;
            continue;
        }
        let loaded = if !unilateral {
            true
        } else if initial || !was.in_contact() || fired[3 * i + 1] {
            normal >= 0.0
        } else {
            was.loaded()
        };
        if !loaded {
            l.modes[i] = Mode::Unloaded;
            continue;
        }
        if !coulomb {
            l.modes[i] = Mode::Smooth;
            continue;
        }
        let kept = was.loaded() && !initial && !fired[3 * i] && !fired[3 * i + 1];
        l.modes[i] = match was {
            Mode::Forward | Mode::Backward if kept && !fired[3 * i + 2] => was,
            Mode::Forward | Mode::Backward if kept => {
                candidate[i] = true;
                Mode::Stick
            }
            Mode::Stick if kept || stick_fired => {
                candidate[i] = true;
                Mode::Stick
            }
            _ => {
                // New to the load: the slip decides; exactly zero slip may stick.
                if slip > 0.0 {
                    Mode::Forward
                } else if slip < 0.0 {
                    Mode::Backward
                } else {
                    candidate[i] = true;
                    Mode::Stick
                }
            }
        };
    }
    // Active set: while a member's bound is violated, the worst violator slides.
    loop {
        model.evaluate(t_s, y, &mut dy);
        let l = law(model);
        if l.stick_group.members == 0 {
            break;
        }
        let rho = l.stick_ratio;
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..n {
            if l.modes[i] != Mode::Stick {
                continue;
            }
            let violation = (-l.cilia[i].mu_forward - rho).max(rho - l.cilia[i].mu_backward);
            if violation > 0.0 && worst.is_none_or(|(_, v)| violation > v) {
                worst = Some((i, violation));
            }
        }
        match worst {
            None => break,
            Some((i, _)) => {
                l.modes[i] = if rho < -l.cilia[i].mu_forward { Mode::Forward } else { Mode::Backward };
            }
        }
    }
}

impl Law for PrintedLaw {
    fn kind(&self) -> ContactLawKind {
        ContactLawKind::Printed
    }

    fn state(&self) -> LawState {
        LawState::Printed(self.printed_state())
    }

    fn restore(&mut self, state: &LawState) -> Option<Result<(), String>> {
        match state {
            LawState::Printed(s) => Some(self.restore_printed(s)),
            _ => None,
        }
    }

    /// The given height, or the rest of docs/numerics.md ("Initial state") over level ground;
    /// every cilium in the air until the first decision.
    fn start(&mut self, params: &Params, y: &mut [f64]) -> Result<StartReport, InvalidParameter> {
        let n = params.cilia.len();
        let (z, touch) = match params.body.z0 {
            InitialHeight::Equilibrium => {
                let ground = if params.surface.is_flat() { 0.0 } else { level_ground_under_tips(params)? };
                (equilibrium_height_m(params)? + ground, touch_height_m(params) + ground)
            }
            InitialHeight::Fixed(z) => (z, f64::NAN),
        };
        y[idx::Z] = z;
        Ok(StartReport {
            x_m: y[idx::X],
            z_m: z,
            theta_rad: y[idx::THETA],
            touch_z_m: touch,
            anchors_m: vec![f64::NAN; n],
            modes: vec![super::mode_code::AIR; n],
            residual: 0.0,
        })
    }

    fn decider(&self) -> Decide {
        decide_modes
    }

    #[inline]
    fn events(&self) -> &[f64] {
        &self.events
    }

    fn describe(&self, k: usize) -> (i32, EventKind) {
        self.describe_slot(k)
    }

    #[inline]
    fn contribute(
        &mut self,
        p: &Params,
        surface: &Surface,
        _t_s: f64,
        _y: &[f64],
        pose: &Pose,
        load: &mut BodyLoad,
        _dy: &mut [f64],
    ) {
        self.contribute_forces(p, surface, pose, load)
    }

    fn contacts(&self) -> usize {
        self.modes.iter().filter(|m| m.in_contact()).count()
    }

    fn elastic_energy_j(&self, p: &Params, surface: &Surface, _t_s: f64, y: &[f64]) -> f64 {
        self.pressed_energy_j(p, surface, y)
    }

    fn tips_need_evaluation(&self) -> bool {
        false
    }

    fn tip_records(&self, p: &Params, y: &[f64], out: &mut Vec<TipRecord>) {
        self.projected_tips(p, &Pose::of_state(y), out)
    }

    /// The undeformed tips' height above the ground (negative while pressed in).
    fn clearance_m(&self, p: &Params, surface: &Surface, y: &[f64], _tips: &[TipRecord]) -> f64 {
        let pose = Pose::of_state(y);
        p.cilia
            .iter()
            .map(|c| {
                let x = pose.x_m + cilia::tip_x_offset(c, &pose);
                cilia::tip_height(c, &pose) - surface.height_m(x)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

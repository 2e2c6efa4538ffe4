//! The anchored law (docs/model.md, "The anchored law"): massless cilia whose tips stick to the
//! surface or slide on it under Coulomb friction, each tip's anchor ξ_i a state while it is on
//! the surface, and the closed-form relaxation of a bent cilium in the air. Every force is an
//! elastic gradient, a damper or friction, so the energy balance closes.

use super::{Surface, TipRecord};
use crate::events::EventKind;
use crate::model::cilia::{self, AnchoredShape, Pose};
use crate::model::{BodyLoad, Model, BASE};
use crate::params::{Cilium, Params, TipFriction};

/// A switch leaves the new mode's functions at 0; they fire below −ε (docs/model.md): lengths,
/// forces, and the slip denominators relative to the dampers.
pub const EPS_M: f64 = 1e-15;
pub const EPS_N: f64 = 1e-12;
const EPS_DENOMINATOR: f64 = 1e-12;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TipMode {
    Air,
    Stick,
    SlipForward,
    SlipBackward,
    /// Stuck with the force outside the cone: a massless tip cannot slide that way.
    Jam,
}

impl TipMode {
    pub fn code(self) -> u8 {
        match self {
            TipMode::Air => super::mode_code::AIR,
            TipMode::Stick => super::mode_code::STICK,
            TipMode::SlipForward => super::mode_code::SLIP_FORWARD,
            TipMode::SlipBackward => super::mode_code::SLIP_BACKWARD,
            TipMode::Jam => super::mode_code::JAM,
        }
    }
}

/// A cilium's shape when it left the surface, from which it relaxes in the air.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flight {
    pub lift_off_s: f64,
    pub length_m: f64,
    pub bend_rad: f64,
    /// The bend at the law's reference time (`AnchoredLaw::begin_step`): within a step the
    /// slow bend relaxation (k_φ/c_φ, 1 /s for Table I) is this times e^(−(t − t_ref)k_φ/c_φ),
    /// a short series instead of an exp from the lift-off.
    pub bend_at_reference_rad: f64,
}

impl Flight {
    pub fn new(lift_off_s: f64, length_m: f64, bend_rad: f64) -> Self {
        Flight { lift_off_s, length_m, bend_rad, bend_at_reference_rad: bend_rad }
    }
}

/// What each of a cilium's three event slots watches in each mode.
pub fn slot_kind(mode: TipMode, slot: usize) -> EventKind {
    use EventKind::*;
    match (mode, slot) {
        (TipMode::Air, _) => TouchDown,
        (TipMode::Stick, 0 | 1) => SlipStart,
        (TipMode::Stick, _) => LiftOff,
        (TipMode::SlipForward | TipMode::SlipBackward, 0) => SlipStop,
        (TipMode::SlipForward | TipMode::SlipBackward, 1) => LiftOff,
        (TipMode::SlipForward | TipMode::SlipBackward, _) => Jam,
        (TipMode::Jam, 1) => LiftOff,
        (TipMode::Jam, _) => Unjam,
    }
}

/// One cilium as the last evaluation left it.
#[derive(Clone, Copy, Debug, Default)]
pub struct TipState {
    pub tip_x_m: f64,
    pub tip_z_m: f64,
    /// Force of the surface on the tip, passed to the body (N).
    pub force_n: [f64; 2],
    /// ξ̇ (m/s).
    pub slip_m_s: f64,
}

/// What `evaluate` returns for one cilium.
#[derive(Clone, Copy, Debug, Default)]
struct CiliumEval {
    events: [f64; 3],
    force: [f64; 2],
    torque_n_m: f64,
    damper_power_w: f64,
    friction_power_w: f64,
    tip: TipState,
}

pub struct AnchoredLaw {
    pub modes: Vec<TipMode>,
    pub flights: Vec<Flight>,
    pub mu_forward: Vec<f64>,
    pub mu_backward: Vec<f64>,
    /// Three slots per cilium, meaning `slot_kind(mode, slot)`, each ≥ 0 while the mode holds.
    pub events: Vec<f64>,
    pub tips: Vec<TipState>,
    /// Elastic energy the dampers dissipated in flights that have ended (J).
    pub finished_flight_loss_j: f64,
    pub jams: u64,
    /// The time each flight's `bend_at_reference_rad` refers to (s).
    pub reference_s: f64,
}

/// Index of cilium i's anchor in the state.
#[inline]
pub fn anchor_index(i: usize) -> usize {
    BASE + i
}

impl AnchoredLaw {
    pub fn new(params: &Params) -> Self {
        let n = params.cilia.len();
        let (mu_forward, mu_backward) = params
            .cilia
            .iter()
            .map(|c| match params.contact.tip_friction {
                TipFriction::Isotropic => (c.friction_mu0, c.friction_mu0),
                TipFriction::Eq7 => (c.mu_forward, c.mu_backward),
            })
            .unzip();
        AnchoredLaw {
            modes: vec![TipMode::Air; n],
            flights: params.cilia.iter().map(|c| Flight::new(0.0, c.length_m, 0.0)).collect(),
            mu_forward,
            mu_backward,
            events: vec![f64::INFINITY; 3 * n],
            tips: vec![TipState::default(); n],
            finished_flight_loss_j: 0.0,
            jams: 0,
            reference_s: 0.0,
        }
    }

    pub fn describe(&self, k: usize) -> (i32, EventKind) {
        let i = k / 3;
        (i as i32, slot_kind(self.modes[i], k % 3))
    }

    /// Move the reference time of the airborne bends to t (the start of a step).
    pub fn begin_step(&mut self, p: &Params, t_s: f64) {
        for (i, c) in p.cilia.iter().enumerate() {
            if self.modes[i] == TipMode::Air {
                let f = &mut self.flights[i];
                f.bend_at_reference_rad = cilia::relaxed_shape(c, f.length_m, f.bend_rad, t_s - f.lift_off_s).1;
            }
        }
        self.reference_s = t_s;
    }

    /// Shape of an airborne cilium at t: the relaxed shape and the tip.
    #[inline(always)]
    fn airborne(&self, c: &Cilium, i: usize, pose: &Pose, root: &cilia::Root, t_s: f64) -> (f64, f64, [f64; 2]) {
        let f = &self.flights[i];
        let length = cilia::relaxed_length(c, f.length_m, t_s - f.lift_off_s);
        let rate = cilia::relaxation_rate(c.rot_stiffness_n_m_rad, c.rot_damping_n_m_s_rad);
        let bend = if rate.is_finite() {
            f.bend_at_reference_rad * crate::trig::exp_small(-(t_s - self.reference_s) * rate)
        } else {
            0.0
        };
        // ψ* = θ + φ + bend.
        let (sb, cb) = crate::trig::sin_cos(bend);
        let (st, ct) = (pose.sin_theta, pose.cos_theta);
        let (s0, c0) = (st * c.cos_angle + ct * c.sin_angle, ct * c.cos_angle - st * c.sin_angle);
        let (sin_psi, cos_psi) = (s0 * cb + c0 * sb, c0 * cb - s0 * sb);
        (length, bend, [root.x_m - length * cos_psi, root.z_m - length * sin_psi])
    }

    /// The anchored shape of cilium i with its tip at its anchor.
    #[inline]
    fn anchored(c: &Cilium, pose: &Pose, root: &cilia::Root, surface: &Surface, anchor_m: f64) -> AnchoredShape {
        cilia::anchored_shape(c, pose, root, anchor_m, surface.height_m(anchor_m))
    }

    /// ξ̇ and the slip denominator D of a sliding tip (docs/model.md): F_x = ∓μ F_z on the edge.
    #[inline]
    fn slip_rate(&self, i: usize, mode: TipMode, s: &AnchoredShape) -> (f64, f64) {
        match mode {
            TipMode::SlipForward => {
                let mu = self.mu_forward[i];
                let d = s.f1[0] + mu * s.f1[1];
                (-(s.f0[0] + mu * s.f0[1]) / d, d)
            }
            TipMode::SlipBackward => {
                let mu = self.mu_backward[i];
                let d = s.f1[0] - mu * s.f1[1];
                (-(s.f0[0] - mu * s.f0[1]) / d, d)
            }
            _ => (0.0, f64::INFINITY),
        }
    }

    /// One cilium at (t, y): its event functions, force, slip rate and powers. The event
    /// functions depend only on the body's state and this cilium's anchor, which makes event
    /// location cheap.
    #[inline]
    fn evaluate(&self, i: usize, c: &Cilium, surface: &Surface, t_s: f64, y: &[f64], pose: &Pose) -> CiliumEval {
        let mode = self.modes[i];
        let root = cilia::root(c, pose);
        let mut e = [f64::INFINITY; 3];
        if mode == TipMode::Air {
            let (_, _, tip) = self.airborne(c, i, pose, &root, t_s);
            e[0] = tip[1] - surface.height_m(tip[0]) + EPS_M;
            return CiliumEval {
                events: e,
                tip: TipState { tip_x_m: tip[0], tip_z_m: tip[1], ..TipState::default() },
                ..CiliumEval::default()
            };
        }
        let anchor = y[anchor_index(i)];
        let s = Self::anchored(c, pose, &root, surface, anchor);
        let (mu_f, mu_b) = (self.mu_forward[i], self.mu_backward[i]);
        let (f0x, f0z) = (s.f0[0], s.f0[1]);
        let (slip, denominator) = self.slip_rate(i, mode, &s);
        let force = s.force(slip);
        let eps_d = EPS_DENOMINATOR * (c.damping_n_s_m + c.rot_damping_n_m_s_rad / (s.length_m * s.length_m));
        match mode {
            TipMode::Stick => {
                e[0] = f0x + mu_f * f0z + EPS_N;
                e[1] = mu_b * f0z - f0x + EPS_N;
                e[2] = f0z + EPS_N;
            }
            TipMode::SlipForward => {
                e[0] = -(f0x + mu_f * f0z) + EPS_N;
                e[1] = force[1] + EPS_N;
                e[2] = denominator + eps_d;
            }
            TipMode::SlipBackward => {
                e[0] = f0x - mu_b * f0z + EPS_N;
                e[1] = force[1] + EPS_N;
                e[2] = denominator + eps_d;
            }
            TipMode::Jam => {
                // Ends when F⁰ re-enters the cone, the tip lifts, or a slip becomes possible.
                e[0] = -(f0x + mu_f * f0z).min(mu_b * f0z - f0x) + EPS_N;
                e[1] = f0z + EPS_N;
                e[2] = -slip_possibility(&s, mu_f, mu_b) + EPS_N;
            }
            TipMode::Air => unreachable!(),
        }
        let ground = surface.height_m(anchor);
        let (length_rate, bend_rate) = s.rates(slip);
        CiliumEval {
            events: e,
            force,
            torque_n_m: (anchor - pose.x_m) * force[1] - (ground - pose.z_m) * force[0],
            damper_power_w: c.damping_n_s_m * length_rate * length_rate
                + c.rot_damping_n_m_s_rad * bend_rate * bend_rate,
            friction_power_w: -force[0] * slip,
            tip: TipState { tip_x_m: anchor, tip_z_m: ground, force_n: force, slip_m_s: slip },
        }
    }

    /// Event slot k at (t, y) alone.
    pub fn slot_value(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64], k: usize) -> f64 {
        let i = k / 3;
        self.evaluate(i, &p.cilia[i], surface, t_s, y, &Model::pose(y)).events[k % 3]
    }

    /// The cilia terms of eqs. 1-3, the anchors' rates, the events and the powers.
    #[allow(clippy::too_many_arguments)]
    pub fn contribute(
        &mut self,
        p: &Params,
        surface: &Surface,
        t_s: f64,
        y: &[f64],
        pose: &Pose,
        load: &mut BodyLoad,
        dy: &mut [f64],
    ) {
        for (i, c) in p.cilia.iter().enumerate() {
            let ev = self.evaluate(i, c, surface, t_s, y, pose);
            self.events[3 * i..3 * i + 3].copy_from_slice(&ev.events);
            self.tips[i] = ev.tip;
            dy[anchor_index(i)] = ev.tip.slip_m_s;
            load.force_x_n += ev.force[0];
            load.force_z_n += ev.force[1];
            load.torque_n_m += ev.torque_n_m;
            load.damper_power_w += ev.damper_power_w;
            load.friction_power_w += ev.friction_power_w;
            load.combined_dissipation_w += ev.damper_power_w + ev.friction_power_w;
        }
    }

    /// The mode of a tip on the surface whose stuck force is F⁰ (the model page's rule): stick inside
    /// the cone (within ε of an edge counts), else the slip that the dampers allow with F_z ≥ 0
    /// (both: the direction `prefer`), else lift-off when F⁰ pulls, else a jam.
    fn classify(&self, i: usize, s: &AnchoredShape, prefer: f64) -> TipMode {
        let (mu_f, mu_b) = (self.mu_forward[i], self.mu_backward[i]);
        let [fx, fz] = s.f0;
        let forward_edge = fx + mu_f * fz;
        let backward_edge = mu_b * fz - fx;
        if fz >= -EPS_N && forward_edge >= -EPS_N && backward_edge >= -EPS_N {
            return TipMode::Stick;
        }
        let d_f = s.f1[0] + mu_f * s.f1[1];
        let d_b = s.f1[0] - mu_b * s.f1[1];
        // F_z·D of each slip, continuous in the state (F_z = F⁰_z + ξ̇ F¹_z).
        let forward = forward_edge < 0.0 && d_f > 0.0 && fz * d_f - forward_edge * s.f1[1] >= 0.0;
        let backward = backward_edge < 0.0 && d_b > 0.0 && fz * d_b + backward_edge * s.f1[1] >= 0.0;
        match (forward, backward) {
            (true, true) => {
                if prefer >= 0.0 {
                    TipMode::SlipForward
                } else {
                    TipMode::SlipBackward
                }
            }
            (true, false) => TipMode::SlipForward,
            (false, true) => TipMode::SlipBackward,
            (false, false) if fz < 0.0 => TipMode::Air,
            (false, false) => TipMode::Jam,
        }
    }

    /// New modes at (t, y) for the cilia whose slots crossed (`fired`), or for every cilium
    /// on the surface at the start (`initial`). Touch-downs write the anchor into y.
    pub fn decide(&mut self, p: &Params, surface: &Surface, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
        let pose = Model::pose(y);
        for (i, c) in p.cilia.iter().enumerate() {
            let slots = &fired[3 * i..3 * i + 3];
            let mode = self.modes[i];
            if !initial && !slots.iter().any(|&f| f) {
                continue;
            }
            if initial && mode == TipMode::Air {
                continue;
            }
            let root = cilia::root(c, &pose);
            let mut prefer = 0.0;
            if mode == TipMode::Air {
                // Touch-down: anchor where the relaxed tip reached the surface.
                let (length, bend, tip) = self.airborne(c, i, &pose, &root, t_s);
                let f = self.flights[i];
                self.finished_flight_loss_j +=
                    cilia::elastic_energy_j(c, f.length_m, f.bend_rad) - cilia::elastic_energy_j(c, length, bend);
                y[anchor_index(i)] = tip[0];
                prefer = self.airborne_tip_velocity_x(c, i, &pose, &root, t_s);
            }
            let s = Self::anchored(c, &pose, &root, surface, y[anchor_index(i)]);
            let lifts = match mode {
                TipMode::Stick | TipMode::Jam => slots[if mode == TipMode::Stick { 2 } else { 1 }] && !initial,
                TipMode::SlipForward | TipMode::SlipBackward => slots[1] && !initial,
                TipMode::Air => false,
            };
            let new = if lifts {
                TipMode::Air
            } else {
                if mode == TipMode::Stick {
                    prefer = if slots[0] { 1.0 } else { -1.0 };
                } else if mode == TipMode::SlipForward {
                    prefer = 1.0;
                } else if mode == TipMode::SlipBackward {
                    prefer = -1.0;
                }
                self.classify(i, &s, prefer)
            };
            if new == TipMode::Air {
                // Its bend at the reference time, so that at t it is the lift-off bend.
                let rate = cilia::relaxation_rate(c.rot_stiffness_n_m_rad, c.rot_damping_n_m_s_rad);
                let back = if rate.is_finite() { crate::trig::exp_small((t_s - self.reference_s) * rate) } else { 0.0 };
                self.flights[i] =
                    Flight { bend_at_reference_rad: s.bend_rad * back, ..Flight::new(t_s, s.length_m, s.bend_rad) };
            }
            if new == TipMode::Jam && mode != TipMode::Jam {
                self.jams += 1;
            }
            self.modes[i] = new;
        }
    }

    /// Ṫ_x of an airborne tip: the root's velocity and the relaxation of the shape.
    fn airborne_tip_velocity_x(&self, c: &Cilium, i: usize, pose: &Pose, root: &cilia::Root, t_s: f64) -> f64 {
        let (length, bend, _) = self.airborne(c, i, pose, root, t_s);
        let rate = |stiffness: f64, damping: f64| if damping > 0.0 { stiffness / damping } else { 0.0 };
        let length_rate = -rate(c.stiffness_n_m, c.damping_n_s_m) * (length - c.length_m);
        let psi_rate = pose.theta_dot_rad_s - rate(c.rot_stiffness_n_m_rad, c.rot_damping_n_m_s_rad) * bend;
        let psi = pose.sin_theta.atan2(pose.cos_theta) + c.angle_rad + bend;
        let (sp, cp) = psi.sin_cos();
        // T_x = R_x − h* cos ψ*.
        root.vx_m_s - length_rate * cp + length * sp * psi_rate
    }

    /// Elastic energy of every cilium (J), on the surface and in the air.
    pub fn elastic_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64 {
        let pose = Model::pose(y);
        p.cilia
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let root = cilia::root(c, &pose);
                if self.modes[i] == TipMode::Air {
                    let (length, bend, _) = self.airborne(c, i, &pose, &root, t_s);
                    cilia::elastic_energy_j(c, length, bend)
                } else {
                    let s = Self::anchored(c, &pose, &root, surface, y[anchor_index(i)]);
                    cilia::elastic_energy_j(c, s.length_m, s.bend_rad)
                }
            })
            .sum()
    }

    /// What the dampers dissipated in the air (J): ended flights and those under way at t.
    pub fn airborne_loss_j(&self, p: &Params, t_s: f64) -> f64 {
        let mut loss = self.finished_flight_loss_j;
        for (i, c) in p.cilia.iter().enumerate() {
            if self.modes[i] == TipMode::Air {
                let f = &self.flights[i];
                let (length, bend) = cilia::relaxed_shape(c, f.length_m, f.bend_rad, t_s - f.lift_off_s);
                loss += cilia::elastic_energy_j(c, f.length_m, f.bend_rad) - cilia::elastic_energy_j(c, length, bend);
            }
        }
        loss
    }

    pub fn tip_records(&self, y: &[f64], out: &mut Vec<TipRecord>) {
        out.clear();
        for (i, (t, &mode)) in self.tips.iter().zip(&self.modes).enumerate() {
            out.push(TipRecord {
                mode: mode.code(),
                tip_x_m: t.tip_x_m,
                tip_z_m: t.tip_z_m,
                anchor_m: if mode == TipMode::Air { f64::NAN } else { y[anchor_index(i)] },
                normal_n: t.force_n[1],
                tangential_n: t.force_n[0],
                friction_n: t.force_n[0],
            });
        }
    }
}

/// min(D, F_z·D) of the better slip direction: ≥ 0 once a jammed tip could slide with F_z ≥ 0.
fn slip_possibility(s: &AnchoredShape, mu_f: f64, mu_b: f64) -> f64 {
    let [fx, fz] = s.f0;
    let d_f = s.f1[0] + mu_f * s.f1[1];
    let d_b = s.f1[0] - mu_b * s.f1[1];
    let forward_edge = fx + mu_f * fz;
    let backward_edge = mu_b * fz - fx;
    let forward = if forward_edge < 0.0 { d_f.min(fz * d_f - forward_edge * s.f1[1]) } else { f64::NEG_INFINITY };
    let backward = if backward_edge < 0.0 { d_b.min(fz * d_b + backward_edge * s.f1[1]) } else { f64::NEG_INFINITY };
    forward.max(backward)
}

//! The anchored law (docs/model.md, "The anchored law"): massless cilia whose tips stick to the
//! surface or slide on it under Coulomb friction, each tip's anchor ξ_i a state while it is on
//! the surface, and the closed-form relaxation of a bent cilium in the air. Every force is an
//! elastic gradient, a damper or friction, so the energy balance closes. On terrain the cone and
//! the slip are in the frame of the ground under the tip (docs/model.md, "Terrain").

use super::start::{anchored_equilibrium, anchored_placed, StartReport};
use super::{ContactLaw, Decide, Law, LawState, System, TipRecord};
use crate::events::EventKind;
use crate::ground::{Ground, Surface};
use crate::model::cilia::{self, AnchoredShape, Pose};
use crate::model::{idx, BodyLoad, BASE};
use crate::params::{Cilium, ContactLawKind, FrictionLaw, InitialHeight, InvalidParameter, Params, TipFriction};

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
    pub const ALL: [TipMode; 5] =
        [TipMode::Air, TipMode::Stick, TipMode::SlipForward, TipMode::SlipBackward, TipMode::Jam];

    /// The mode of a `mode_code`, if the anchored law has it.
    pub fn from_code(code: u8) -> Option<TipMode> {
        Self::ALL.into_iter().find(|m| m.code() == code)
    }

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

/// Event slots per cilium.
pub const SLOTS: usize = 4;

/// What each of a cilium's event slots watches in each mode.
pub fn slot_kind(mode: TipMode, slot: usize) -> EventKind {
    use EventKind::*;
    match (mode, slot) {
        (_, 3) => Kink,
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
    /// Its components normal and tangential to the ground under the tip (N).
    pub normal_n: f64,
    pub tangential_n: f64,
    /// ξ̇ (m/s).
    pub slip_m_s: f64,
}

/// The force's rest part F⁰ and slip part F¹ in the ground's frame: (tangential, normal).
#[derive(Clone, Copy, Debug)]
struct Local {
    f0: [f64; 2],
    f1: [f64; 2],
}

impl Local {
    #[inline(always)]
    fn new(ground: &Ground, s: &AnchoredShape) -> Self {
        let (f0t, f0n) = ground.components(s.f0);
        let (f1t, f1n) = ground.components(s.f1);
        Local { f0: [f0t, f0n], f1: [f1t, f1n] }
    }
}

/// What `evaluate` returns for one cilium.
#[derive(Clone, Copy, Debug, Default)]
struct CiliumEval {
    events: [f64; SLOTS],
    force: [f64; 2],
    torque_n_m: f64,
    damper_power_w: f64,
    friction_power_w: f64,
    tip: TipState,
}

pub struct AnchoredLaw {
    pub modes: Vec<TipMode>,
    pub flights: Vec<Flight>,
    /// The cilia's own μ+ and μ− (friction patches override them piece by piece).
    pub mu_forward: Vec<f64>,
    pub mu_backward: Vec<f64>,
    /// The terrain pieces an anchored tip uses for backward and forward slip: one piece, or the
    /// two sides of the boundary a stuck tip sits on.
    pub pieces: Vec<[usize; 2]>,
    /// `SLOTS` slots per cilium, meaning `slot_kind(mode, slot)`, each ≥ 0 while the mode holds.
    pub events: Vec<f64>,
    pub tips: Vec<TipState>,
    /// Elastic energy the dampers dissipated in flights that have ended (J).
    pub finished_flight_loss_j: f64,
    pub jams: u64,
    /// The time each flight's `bend_at_reference_rad` refers to (s).
    pub reference_s: f64,
}

/// The anchored law's discrete state (its anchors are in the continuous state).
#[derive(Clone, Debug, PartialEq)]
pub struct AnchoredState {
    pub modes: Vec<TipMode>,
    pub flights: Vec<Flight>,
    pub pieces: Vec<[usize; 2]>,
    pub reference_s: f64,
    pub finished_flight_loss_j: f64,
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
            pieces: vec![[0, 0]; n],
            events: vec![f64::INFINITY; SLOTS * n],
            tips: vec![TipState::default(); n],
            finished_flight_loss_j: 0.0,
            jams: 0,
            reference_s: 0.0,
        }
    }

    pub fn anchored_state(&self) -> AnchoredState {
        AnchoredState {
            modes: self.modes.clone(),
            flights: self.flights.clone(),
            pieces: self.pieces.clone(),
            reference_s: self.reference_s,
            finished_flight_loss_j: self.finished_flight_loss_j,
        }
    }

    pub fn restore_anchored(&mut self, s: &AnchoredState) -> Result<(), String> {
        let n = self.modes.len();
        if s.modes.len() != n || s.flights.len() != n || s.pieces.len() != n {
            return Err(format!("the state has {} cilia; these parameters have cilia.count = {n}", s.modes.len()));
        }
        self.modes.clone_from(&s.modes);
        self.flights.clone_from(&s.flights);
        self.pieces.clone_from(&s.pieces);
        self.reference_s = s.reference_s;
        self.finished_flight_loss_j = s.finished_flight_loss_j;
        Ok(())
    }

    pub fn describe_slot(&self, k: usize) -> (i32, EventKind) {
        let i = k / SLOTS;
        (i as i32, slot_kind(self.modes[i], k % SLOTS))
    }

    /// Re-express every flight from t: its shape at t as the lift-off shape, and the loss so
    /// far among the finished flights' (the same motion; a section state reads it directly).
    pub fn rebase_flights(&mut self, p: &Params, t_s: f64) {
        for (i, c) in p.cilia.iter().enumerate() {
            if self.modes[i] == TipMode::Air {
                let f = self.flights[i];
                let (length, bend) = cilia::relaxed_shape(c, f.length_m, f.bend_rad, t_s - f.lift_off_s);
                self.finished_flight_loss_j +=
                    cilia::elastic_energy_j(c, f.length_m, f.bend_rad) - cilia::elastic_energy_j(c, length, bend);
                self.flights[i] = Flight::new(t_s, length, bend);
            }
        }
        self.reference_s = t_s;
    }

    /// Move the reference time of the airborne bends to t (the start of a step).
    pub fn rebase_bends(&mut self, p: &Params, t_s: f64) {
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

    /// The anchored shape of cilium i with its tip at its anchor on `piece`, and that ground.
    #[inline]
    fn anchored(
        c: &Cilium,
        pose: &Pose,
        root: &cilia::Root,
        surface: &Surface,
        piece: usize,
        anchor_m: f64,
    ) -> (AnchoredShape, Ground) {
        let ground = surface.ground_on(piece, anchor_m);
        (cilia::anchored_shape(c, pose, root, anchor_m, ground.height_m, ground.along), ground)
    }

    /// μ+ and μ− of cilium i on a piece: a friction patch's μ0, or the cilium's own.
    #[inline]
    fn mu_on(&self, p: &Params, surface: &Surface, i: usize, piece: usize) -> (f64, f64) {
        let mu0 = surface.mu0_on(piece);
        if mu0.is_nan() {
            return (self.mu_forward[i], self.mu_backward[i]);
        }
        match p.contact.tip_friction {
            TipFriction::Isotropic => (mu0, mu0),
            TipFriction::Eq7 => crate::model::friction::eq7(mu0, &p.cilia[i]),
        }
    }

    /// The tip's frames and coefficients for forward and backward slip: (local, μ) on the
    /// forward piece, then on the backward piece. Off a boundary both are the same piece. On a
    /// boundary `s` is the shape on the piece ahead; a backward slip moves the tip along the
    /// piece behind, so its F¹ is taken with that piece's tangent (F⁰ is the same force).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn frames(
        &self,
        p: &Params,
        surface: &Surface,
        i: usize,
        c: &Cilium,
        pose: &Pose,
        root: &cilia::Root,
        s: &AnchoredShape,
        ground: &Ground,
        anchor_m: f64,
    ) -> ((Local, f64), (Local, f64)) {
        let [back, front] = self.pieces[i];
        let local = Local::new(ground, s);
        if back == front {
            let (mu_f, mu_b) = self.mu_on(p, surface, i, front);
            return ((local, mu_f), (local, mu_b));
        }
        let (behind_shape, behind_ground) = Self::anchored(c, pose, root, surface, back, anchor_m);
        let behind = Local::new(&behind_ground, &AnchoredShape { f0: s.f0, ..behind_shape });
        ((local, self.mu_on(p, surface, i, front).0), (behind, self.mu_on(p, surface, i, back).1))
    }

    /// ξ̇ and the slip denominator D of a sliding tip (docs/model.md): F_t = ∓μ F_n on the edge.
    #[inline]
    fn slip_rate(mode: TipMode, forward: &(Local, f64), backward: &(Local, f64)) -> (f64, f64) {
        match mode {
            TipMode::SlipForward => {
                let (l, mu) = forward;
                let d = l.f1[0] + mu * l.f1[1];
                (-(l.f0[0] + mu * l.f0[1]) / d, d)
            }
            TipMode::SlipBackward => {
                let (l, mu) = backward;
                let d = l.f1[0] - mu * l.f1[1];
                (-(l.f0[0] - mu * l.f0[1]) / d, d)
            }
            _ => (0.0, f64::INFINITY),
        }
    }

    /// One cilium at (t, y): its event functions, force, slip rate and powers. The event
    /// functions depend only on the body's state and this cilium's anchor, which makes event
    /// location cheap.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        &self,
        p: &Params,
        i: usize,
        c: &Cilium,
        surface: &Surface,
        t_s: f64,
        y: &[f64],
        pose: &Pose,
    ) -> CiliumEval {
        let mode = self.modes[i];
        let root = cilia::root(c, pose);
        let mut e = [f64::INFINITY; SLOTS];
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
        let (s, ground) = Self::anchored(c, pose, &root, surface, self.pieces[i][1], anchor);
        let (forward, backward) = self.frames(p, surface, i, c, pose, &root, &s, &ground, anchor);
        let (slip, denominator) = Self::slip_rate(mode, &forward, &backward);
        let force = s.force(slip);
        let (tangential, normal) = ground.components(force);
        let eps_d = EPS_DENOMINATOR * (c.damping_n_s_m + c.rot_damping_n_m_s_rad / (s.length_m * s.length_m));
        // The stuck force's edges: F⁰_t + μ+F⁰_n ≥ 0 (forward frame), μ−F⁰_n − F⁰_t ≥ 0 (backward).
        let forward_edge = forward.0.f0[0] + forward.1 * forward.0.f0[1];
        let backward_edge = backward.1 * backward.0.f0[1] - backward.0.f0[0];
        let pressing = forward.0.f0[1].max(backward.0.f0[1]);
        match mode {
            TipMode::Stick => {
                e[0] = forward_edge + EPS_N;
                e[1] = backward_edge + EPS_N;
                e[2] = pressing + EPS_N;
            }
            TipMode::SlipForward | TipMode::SlipBackward => {
                let (lo, hi) = surface.piece_bounds(self.pieces[i][1]);
                if mode == TipMode::SlipForward {
                    e[0] = -forward_edge + EPS_N;
                    e[3] = hi - anchor + EPS_M;
                } else {
                    e[0] = -backward_edge + EPS_N;
                    e[3] = anchor - lo + EPS_M;
                }
                e[1] = normal + EPS_N;
                e[2] = denominator + eps_d;
            }
            TipMode::Jam => {
                // Ends when F⁰ re-enters the cone, the tip lifts, or a slip becomes possible.
                e[0] = -forward_edge.min(backward_edge) + EPS_N;
                e[1] = pressing + EPS_N;
                e[2] = -slip_possibility(&forward, &backward) + EPS_N;
            }
            TipMode::Air => unreachable!(),
        }
        let (length_rate, bend_rate) = s.rates(slip);
        // The tip moves at ξ̇ (1, dz/dx): friction's power is −ξ̇ F·(1, dz/dx).
        let along = force[0] * ground.along[0] + force[1] * ground.along[1];
        CiliumEval {
            events: e,
            force,
            torque_n_m: (anchor - pose.x_m) * force[1] - (ground.height_m - pose.z_m) * force[0],
            damper_power_w: c.damping_n_s_m * length_rate * length_rate
                + c.rot_damping_n_m_s_rad * bend_rate * bend_rate,
            friction_power_w: -along * slip,
            tip: TipState {
                tip_x_m: anchor,
                tip_z_m: ground.height_m,
                force_n: force,
                normal_n: normal,
                tangential_n: tangential,
                slip_m_s: slip,
            },
        }
    }

    /// Event slot k at (t, y) alone.
    pub fn slot_alone(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64], k: usize) -> f64 {
        let i = k / SLOTS;
        self.evaluate(p, i, &p.cilia[i], surface, t_s, y, &Pose::of_state(y)).events[k % SLOTS]
    }

    /// The cilia terms of eqs. 1-3, the anchors' rates, the events and the powers.
    #[allow(clippy::too_many_arguments)]
    pub fn contribute_tips(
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
            let ev = self.evaluate(p, i, c, surface, t_s, y, pose);
            self.events[SLOTS * i..SLOTS * (i + 1)].copy_from_slice(&ev.events);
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
    /// the cone (within ε of an edge counts), else the slip that the dampers allow with F_n ≥ 0
    /// (both: the direction `prefer`), else lift-off when F⁰ pulls, else a jam. At a piece
    /// boundary the forward slip is judged on the piece ahead and the backward on the one behind.
    fn classify(forward: &(Local, f64), backward: &(Local, f64), prefer: f64) -> TipMode {
        let ((lf, mu_f), (lb, mu_b)) = (forward, backward);
        let forward_edge = lf.f0[0] + mu_f * lf.f0[1];
        let backward_edge = mu_b * lb.f0[1] - lb.f0[0];
        let pressing = lf.f0[1].max(lb.f0[1]);
        if pressing >= -EPS_N && forward_edge >= -EPS_N && backward_edge >= -EPS_N {
            return TipMode::Stick;
        }
        let d_f = lf.f1[0] + mu_f * lf.f1[1];
        let d_b = lb.f1[0] - mu_b * lb.f1[1];
        // F_n·D of each slip, continuous in the state (F_n = F⁰_n + ξ̇ F¹_n).
        let forward = forward_edge < 0.0 && d_f > 0.0 && lf.f0[1] * d_f - forward_edge * lf.f1[1] >= 0.0;
        let backward = backward_edge < 0.0 && d_b > 0.0 && lb.f0[1] * d_b + backward_edge * lb.f1[1] >= 0.0;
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
            (false, false) if pressing < 0.0 => TipMode::Air,
            (false, false) => TipMode::Jam,
        }
    }

    /// New modes at (t, y) for the cilia whose slots crossed (`fired`), or for every cilium
    /// on the surface at the start (`initial`). Touch-downs write the anchor into y; a sliding
    /// tip at the end of its piece sits on the boundary and is judged there.
    pub fn decide(&mut self, p: &Params, surface: &Surface, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
        let pose = Pose::of_state(y);
        for (i, c) in p.cilia.iter().enumerate() {
            let slots = &fired[SLOTS * i..SLOTS * (i + 1)];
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
                let piece = surface.piece_toward(tip[0], prefer);
                self.pieces[i] = [piece, piece];
            } else if initial {
                let piece = surface.piece_toward(y[anchor_index(i)], 1.0);
                self.pieces[i] = [piece, piece];
            }
            let sliding = matches!(mode, TipMode::SlipForward | TipMode::SlipBackward);
            let at_kink = sliding && slots[3] && !initial;
            if at_kink {
                // Onto the boundary, between the piece left and the one ahead.
                let piece = self.pieces[i][1];
                let (lo, hi) = surface.piece_bounds(piece);
                if mode == TipMode::SlipForward {
                    y[anchor_index(i)] = hi;
                    self.pieces[i] = [piece, piece + 1];
                } else {
                    y[anchor_index(i)] = lo;
                    self.pieces[i] = [piece - 1, piece];
                }
            }
            let anchor = y[anchor_index(i)];
            let (s, ground) = Self::anchored(c, &pose, &root, surface, self.pieces[i][1], anchor);
            let (forward, backward) = self.frames(p, surface, i, c, &pose, &root, &s, &ground, anchor);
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
                Self::classify(&forward, &backward, prefer)
            };
            // A slip leaves a boundary onto the piece in its direction.
            let [back, front] = self.pieces[i];
            match new {
                TipMode::SlipForward => self.pieces[i] = [front, front],
                TipMode::SlipBackward => self.pieces[i] = [back, back],
                _ => {}
            }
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
    pub fn bent_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64 {
        let pose = Pose::of_state(y);
        p.cilia
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let root = cilia::root(c, &pose);
                if self.modes[i] == TipMode::Air {
                    let (length, bend, _) = self.airborne(c, i, &pose, &root, t_s);
                    cilia::elastic_energy_j(c, length, bend)
                } else {
                    let (s, _) = Self::anchored(c, &pose, &root, surface, self.pieces[i][1], y[anchor_index(i)]);
                    cilia::elastic_energy_j(c, s.length_m, s.bend_rad)
                }
            })
            .sum()
    }

    /// What the dampers dissipated in the air (J): ended flights and those under way at t.
    pub fn flights_loss_j(&self, p: &Params, t_s: f64) -> f64 {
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

    pub fn tracked_tips(&self, y: &[f64], out: &mut Vec<TipRecord>) {
        out.clear();
        for (i, (t, &mode)) in self.tips.iter().zip(&self.modes).enumerate() {
            out.push(TipRecord {
                mode: mode.code(),
                tip_x_m: t.tip_x_m,
                tip_z_m: t.tip_z_m,
                anchor_m: if mode == TipMode::Air { f64::NAN } else { y[anchor_index(i)] },
                normal_n: t.normal_n,
                tangential_n: t.tangential_n,
                friction_n: t.tangential_n,
            });
        }
    }
}

/// min(D, F_n·D) of the better slip direction: ≥ 0 once a jammed tip could slide with F_n ≥ 0.
fn slip_possibility(forward: &(Local, f64), backward: &(Local, f64)) -> f64 {
    let ((lf, mu_f), (lb, mu_b)) = (forward, backward);
    let d_f = lf.f1[0] + mu_f * lf.f1[1];
    let d_b = lb.f1[0] - mu_b * lb.f1[1];
    let forward_edge = lf.f0[0] + mu_f * lf.f0[1];
    let backward_edge = mu_b * lb.f0[1] - lb.f0[0];
    let forward =
        if forward_edge < 0.0 { d_f.min(lf.f0[1] * d_f - forward_edge * lf.f1[1]) } else { f64::NEG_INFINITY };
    let backward =
        if backward_edge < 0.0 { d_b.min(lb.f0[1] * d_b + backward_edge * lb.f1[1]) } else { f64::NEG_INFINITY };
    forward.max(backward)
}

fn law(system: &mut dyn System) -> (&Params, &Surface, &mut AnchoredLaw) {
    match system.parts() {
        (p, surface, ContactLaw::Anchored(l)) => (p, surface, l),
        _ => unreachable!("the anchored law's mode decision on another law"),
    }
}

fn decide_modes(system: &mut dyn System, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
    let (p, surface, l) = law(system);
    l.decide(p, surface, t_s, y, fired, initial);
}

impl Law for AnchoredLaw {
    fn kind(&self) -> ContactLawKind {
        ContactLawKind::Anchored
    }

    fn state(&self) -> LawState {
        LawState::Anchored(self.anchored_state())
    }

    fn restore(&mut self, state: &LawState) -> Option<Result<(), String>> {
        match state {
            LawState::Anchored(s) => Some(self.restore_anchored(s)),
            _ => None,
        }
    }

    /// The quasi-static rest of docs/numerics.md ("Initial state"), or the given height with
    /// the tips that touch anchored where they are; those tips stuck, the others in the air.
    fn start(&mut self, params: &Params, y: &mut [f64]) -> Result<StartReport, InvalidParameter> {
        let solved = match params.body.z0 {
            InitialHeight::Equilibrium => anchored_equilibrium(params)?,
            InitialHeight::Fixed(z) => anchored_placed(params, z)?,
        };
        y[idx::X] = solved.x_m;
        y[idx::Z] = solved.z_m;
        y[idx::THETA] = solved.theta_rad;
        for (i, c) in params.cilia.iter().enumerate() {
            let on_surface = solved.modes[i] != super::mode_code::AIR;
            self.modes[i] = if on_surface { TipMode::Stick } else { TipMode::Air };
            self.flights[i] = Flight::new(0.0, c.length_m, 0.0);
            y[anchor_index(i)] = if on_surface { solved.anchors_m[i] } else { 0.0 };
        }
        Ok(solved)
    }

    fn decider(&self) -> Decide {
        decide_modes
    }

    /// The printed law's options are refused, and a tip needs an axial damper to slide.
    fn validate(&self, params: &Params) -> Result<(), InvalidParameter> {
        let bad = |field: String, message: String| Err(InvalidParameter { field, message });
        const PRINTED: &str = "or set `contact.law` = \"printed\"";
        if matches!(params.contact.friction_law, FrictionLaw::Smooth { .. }) {
            return bad(
                "contact.friction_law".into(),
                format!(
                    "= \"smooth\" is a printed-law option: the anchored law has Coulomb friction; use \
                     \"coulomb\" {PRINTED}"
                ),
            );
        }
        if !params.contact.unilateral {
            return bad(
                "contact.unilateral".into(),
                format!("= false is a printed-law option: an anchored tip can only push; use true {PRINTED}"),
            );
        }
        for (i, c) in params.cilia.iter().enumerate() {
            if !(c.damping_n_s_m > 0.0) {
                return bad(
                    format!("cilia.damping_n_s_m[{i}]"),
                    format!(
                        "= {}: the anchored law needs an axial damping > 0 (a massless tip slides at the rate \
                         its damper allows); give a value > 0 (N·s/m) {PRINTED}",
                        crate::params::shown(c.damping_n_s_m)
                    ),
                );
            }
        }
        Ok(())
    }

    fn extra_states(&self) -> usize {
        self.modes.len()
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
        t_s: f64,
        y: &[f64],
        pose: &Pose,
        load: &mut BodyLoad,
        dy: &mut [f64],
    ) {
        self.contribute_tips(p, surface, t_s, y, pose, load, dy)
    }

    fn rebase(&mut self, p: &Params, t_s: f64) {
        self.rebase_flights(p, t_s)
    }

    #[inline]
    fn begin_step(&mut self, p: &Params, t_s: f64) {
        self.rebase_bends(p, t_s)
    }

    #[inline]
    fn slot_value(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64], k: usize) -> Option<f64> {
        Some(self.slot_alone(p, surface, t_s, y, k))
    }

    fn slot_inputs(&self, k: usize) -> Option<[usize; 7]> {
        use idx::*;
        Some([X, Z, THETA, VX, VZ, THETA_DOT, anchor_index(k / SLOTS)])
    }

    /// Sliding anchors relax at about k_h/c_h.
    fn sliding(&self) -> usize {
        self.modes.iter().filter(|&&m| matches!(m, TipMode::SlipForward | TipMode::SlipBackward)).count()
    }

    fn contacts(&self) -> usize {
        self.modes.iter().filter(|&&m| m != TipMode::Air).count()
    }

    fn elastic_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64 {
        self.bent_energy_j(p, surface, t_s, y)
    }

    fn airborne_loss_j(&self, p: &Params, t_s: f64) -> f64 {
        self.flights_loss_j(p, t_s)
    }

    fn jams(&self) -> u64 {
        self.jams
    }

    fn tips_need_evaluation(&self) -> bool {
        true
    }

    fn tip_records(&self, _p: &Params, y: &[f64], out: &mut Vec<TipRecord>) {
        self.tracked_tips(y, out)
    }

    /// The tracked tips' height above the ground under them.
    fn clearance_m(&self, _p: &Params, surface: &Surface, _y: &[f64], tips: &[TipRecord]) -> f64 {
        tips.iter().map(|t| t.tip_z_m - surface.height_m(t.tip_x_m)).fold(f64::INFINITY, f64::min)
    }
}

//! Contact laws: each owns its per-cilium state and modes, its forces on the body, its event
//! functions and its mode decisions, and asks a `Surface` for the ground under a tip. The
//! driver and the recording see only `ContactLaw`; a new law is a new variant here.

pub mod anchored;
pub mod printed;
pub mod start;
pub mod surface;
pub mod terrain;

pub use anchored::AnchoredLaw;
pub use printed::PrintedLaw;
pub use surface::Surface;

use crate::events::EventKind;
use crate::model::cilia::Pose;
use crate::model::{BodyLoad, Model};
use crate::params::{ContactLawKind, Params};

/// Codes of the per-cilium `mode` column; `MODE_NAMES[code]` names them.
pub mod mode_code {
    pub const AIR: u8 = 0;
    pub const UNLOADED: u8 = 1;
    pub const SLIP_FORWARD: u8 = 2;
    pub const SLIP_BACKWARD: u8 = 3;
    pub const STICK: u8 = 4;
    pub const SMOOTH: u8 = 5;
    pub const JAM: u8 = 6;
}

pub const MODE_NAMES: [&str; 7] = ["air", "unloaded", "slip_forward", "slip_backward", "stick", "smooth", "jam"];

/// One cilium at a sample, for the per-cilium output columns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TipRecord {
    pub mode: u8,
    /// Where the tip is (m): the anchored law's tracked tip, the printed law's undeformed one.
    pub tip_x_m: f64,
    pub tip_z_m: f64,
    /// ξ_i (m); NaN in the air and under the printed law.
    pub anchor_m: f64,
    /// Transmitted normal (Z) and tangential (X) force (N), and the friction part of the latter.
    pub normal_n: f64,
    pub tangential_n: f64,
    pub friction_n: f64,
}

pub enum ContactLaw {
    Printed(PrintedLaw),
    Anchored(AnchoredLaw),
}

/// A law's discrete state: what, beside the continuous state, the next instant depends on
/// (part of `crate::state::HybridState`). The law's other fields are the last evaluation's.
#[derive(Clone, Debug, PartialEq)]
pub enum LawState {
    Printed(printed::PrintedState),
    Anchored(anchored::AnchoredState),
}

impl LawState {
    /// Each cilium's mode as its `mode_code`.
    pub fn mode_codes(&self) -> Vec<u8> {
        match self {
            LawState::Printed(s) => s.modes.iter().map(|m| m.code()).collect(),
            LawState::Anchored(s) => s.modes.iter().map(|m| m.code()).collect(),
        }
    }
}

impl ContactLaw {
    pub fn new(params: &Params) -> Self {
        match params.contact.law {
            ContactLawKind::Printed => ContactLaw::Printed(PrintedLaw::new(params)),
            ContactLawKind::Anchored => ContactLaw::Anchored(AnchoredLaw::new(params)),
        }
    }

    pub fn kind(&self) -> ContactLawKind {
        match self {
            ContactLaw::Printed(_) => ContactLawKind::Printed,
            ContactLaw::Anchored(_) => ContactLawKind::Anchored,
        }
    }

    /// The law's discrete state.
    pub fn state(&self) -> LawState {
        match self {
            ContactLaw::Printed(l) => LawState::Printed(l.state()),
            ContactLaw::Anchored(l) => LawState::Anchored(l.state()),
        }
    }

    /// Take up a saved discrete state; an error names what does not fit these parameters.
    pub fn restore(&mut self, state: &LawState) -> Result<(), String> {
        match (self, state) {
            (ContactLaw::Printed(l), LawState::Printed(s)) => l.restore(s),
            (ContactLaw::Anchored(l), LawState::Anchored(s)) => l.restore(s),
            (law, _) => Err(format!(
                "the state is of the other contact law; these parameters have contact.law = \"{}\"",
                law.kind().name()
            )),
        }
    }

    /// State components the law appends to the shared ones.
    pub fn extra_states(&self) -> usize {
        match self {
            ContactLaw::Printed(_) => 0,
            ContactLaw::Anchored(l) => l.modes.len(),
        }
    }

    /// The event functions of the last evaluation, each ≥ 0 while its mode holds.
    #[inline]
    pub fn events(&self) -> &[f64] {
        match self {
            ContactLaw::Printed(l) => &l.events,
            ContactLaw::Anchored(l) => &l.events,
        }
    }

    /// Which cilium (−1: the printed law's stuck group) and what the event in slot `k` is, in
    /// the current modes.
    pub fn describe(&self, k: usize) -> (i32, EventKind) {
        match self {
            ContactLaw::Printed(l) => l.describe(k),
            ContactLaw::Anchored(l) => l.describe(k),
        }
    }

    /// Adds the cilia's forces, torques and powers to `load`; writes the law's own rates.
    #[allow(clippy::too_many_arguments)]
    #[inline]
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
        match self {
            ContactLaw::Printed(l) => l.contribute(p, surface, pose, load),
            ContactLaw::Anchored(l) => l.contribute(p, surface, t_s, y, pose, load, dy),
        }
    }

    /// Re-express the law's discrete state from t where it refers to earlier times (the
    /// anchored law's flights): a Poincaré section's state then holds the shapes at t.
    pub fn rebase(&mut self, p: &Params, t_s: f64) {
        if let ContactLaw::Anchored(l) = self {
            l.rebase_flights(p, t_s);
        }
    }

    /// A step starts at t (the anchored law moves its airborne bends' reference time there).
    #[inline]
    pub fn begin_step(&mut self, p: &Params, t_s: f64) {
        if let ContactLaw::Anchored(l) = self {
            l.begin_step(p, t_s);
        }
    }

    /// Event slot k at (t, y) without a whole evaluation, where the law can (None: evaluate).
    #[inline]
    pub fn slot_value(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64], k: usize) -> Option<f64> {
        match self {
            ContactLaw::Printed(_) => None,
            ContactLaw::Anchored(l) => Some(l.slot_value(p, surface, t_s, y, k)),
        }
    }

    /// The state components slot k reads, where `slot_value` can evaluate it alone.
    pub fn slot_inputs(&self, k: usize) -> Option<[usize; 7]> {
        use crate::model::idx::*;
        match self {
            ContactLaw::Printed(_) => None,
            ContactLaw::Anchored(_) => {
                Some([X, Z, THETA, VX, VZ, THETA_DOT, anchored::anchor_index(k / anchored::SLOTS)])
            }
        }
    }

    /// Anchored tips sliding (their anchors relax at about k_h/c_h); 0 under the printed law.
    pub fn sliding(&self) -> usize {
        match self {
            ContactLaw::Printed(_) => 0,
            ContactLaw::Anchored(l) => l
                .modes
                .iter()
                .filter(|&&m| matches!(m, anchored::TipMode::SlipForward | anchored::TipMode::SlipBackward))
                .count(),
        }
    }

    /// Cilia on the surface (the printed law: at or below it).
    pub fn contacts(&self) -> usize {
        match self {
            ContactLaw::Printed(l) => l.modes.iter().filter(|m| m.in_contact()).count(),
            ContactLaw::Anchored(l) => l.modes.iter().filter(|&&m| m != anchored::TipMode::Air).count(),
        }
    }

    pub fn elastic_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64 {
        match self {
            ContactLaw::Printed(l) => l.elastic_energy_j(p, surface, y),
            ContactLaw::Anchored(l) => l.elastic_energy_j(p, surface, t_s, y),
        }
    }

    /// Damper losses of airborne cilia, which no quadrature sees (J).
    pub fn airborne_loss_j(&self, p: &Params, t_s: f64) -> f64 {
        match self {
            ContactLaw::Printed(_) => 0.0,
            ContactLaw::Anchored(l) => l.airborne_loss_j(p, t_s),
        }
    }

    pub fn jams(&self) -> u64 {
        match self {
            ContactLaw::Printed(_) => 0,
            ContactLaw::Anchored(l) => l.jams,
        }
    }

    /// Per-cilium records of the last evaluation.
    pub fn tip_records(&self, p: &Params, y: &[f64], out: &mut Vec<TipRecord>) {
        match self {
            ContactLaw::Printed(l) => l.tip_records(p, &Model::pose(y), out),
            ContactLaw::Anchored(l) => l.tip_records(y, out),
        }
    }
}

/// New modes at (t, y) after the slots in `fired` crossed (afresh when `initial`). The anchored
/// law writes touch-down anchors into y. The caller evaluates the right-hand side next (the
/// printed law's active set has already done so).
pub fn decide_modes(model: &mut Model, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
    match &mut model.law {
        ContactLaw::Printed(_) => printed::decide_modes(model, t_s, y, fired, initial),
        ContactLaw::Anchored(l) => l.decide(model.params, &model.surface, t_s, y, fired, initial),
    }
}

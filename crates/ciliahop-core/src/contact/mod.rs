//! Contact laws. A law is one unit (the `Law` trait): it owns its per-cilium modes and discrete
//! state, its forces on the body, its event functions and their kinds, its start, its mode
//! decisions, its tips and its recording hooks, and asks a `Surface` for the ground under a
//! tip. The driver, the recording and the start see only `ContactLaw`, which dispatches to the
//! law by `each_law!`. A new law is one new file implementing `Law`, one variant of
//! `ContactLaw` and of `LawState`, and one entry in `each_law!` and in `ContactLaw::new`.

pub mod anchored;
pub mod printed;
pub mod start;

pub use anchored::AnchoredLaw;
pub use printed::PrintedLaw;

use crate::events::EventKind;
use crate::ground::Surface;
use crate::model::cilia::Pose;
use crate::model::BodyLoad;
use crate::params::{ContactLawKind, InvalidParameter, Params};
use start::StartReport;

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

/// The assembled system as a law's decision sees it: the law in it, the parameters, the ground
/// and the whole right-hand side (the printed law's active set of stuck tips evaluates it).
pub trait System {
    fn parts(&mut self) -> (&Params, &Surface, &mut ContactLaw);
    fn evaluate(&mut self, t_s: f64, y: &[f64], dy: &mut [f64]);
    fn dimension(&self) -> usize;
}

/// A law's mode decision at (t, y) after the slots in `fired` crossed (afresh when `initial`).
pub type Decide = fn(system: &mut dyn System, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool);

/// A contact law as one unit. The methods with a default are those a law without the feature
/// (airborne shapes, per-slot event functions, slip, jams) need not write.
pub trait Law {
    /// Which law this is.
    fn kind(&self) -> ContactLawKind;

    /// Its discrete state (part of the hybrid state).
    fn state(&self) -> LawState;

    /// Take up a saved discrete state; an error names what does not fit these parameters
    /// (`None` where the state is another law's).
    fn restore(&mut self, state: &LawState) -> Option<Result<(), String>>;

    /// The start: the law's components of y and its initial modes, the body's X, Z, θ where the
    /// law's rest sets them (y holds the shared components from the parameters).
    fn start(&mut self, params: &Params, y: &mut [f64]) -> Result<StartReport, InvalidParameter>;

    /// Its mode decision (see `Decide`).
    fn decider(&self) -> Decide;

    /// The checks of parameters that only this law makes (after `Params::validate`).
    fn validate(&self, _params: &Params) -> Result<(), InvalidParameter> {
        Ok(())
    }

    /// State components the law appends to the shared ones.
    fn extra_states(&self) -> usize {
        0
    }

    /// The event functions of the last evaluation, each ≥ 0 while its mode holds.
    fn events(&self) -> &[f64];

    /// Which cilium (−1: a group) and what the event in slot `k` is, in the current modes.
    fn describe(&self, k: usize) -> (i32, EventKind);

    /// Adds the cilia's forces, torques and powers to `load`; writes the law's own rates.
    #[allow(clippy::too_many_arguments)]
    fn contribute(
        &mut self,
        p: &Params,
        surface: &Surface,
        t_s: f64,
        y: &[f64],
        pose: &Pose,
        load: &mut BodyLoad,
        dy: &mut [f64],
    );

    /// Re-express the discrete state from t where it refers to earlier times (airborne shapes).
    fn rebase(&mut self, _p: &Params, _t_s: f64) {}

    /// A step starts at t.
    fn begin_step(&mut self, _p: &Params, _t_s: f64) {}

    /// Event slot k at (t, y) without a whole evaluation, where the law can (None: evaluate).
    fn slot_value(&self, _p: &Params, _surface: &Surface, _t_s: f64, _y: &[f64], _k: usize) -> Option<f64> {
        None
    }

    /// The state components slot k reads, where `slot_value` can evaluate it alone.
    fn slot_inputs(&self, _k: usize) -> Option<[usize; 7]> {
        None
    }

    /// Tips sliding with a fast relaxation (the step after a switch that adds one is shortened).
    fn sliding(&self) -> usize {
        0
    }

    /// Cilia on the surface.
    fn contacts(&self) -> usize;

    fn elastic_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64;

    /// Damper losses of airborne cilia, which no quadrature sees (J).
    fn airborne_loss_j(&self, _p: &Params, _t_s: f64) -> f64 {
        0.0
    }

    fn jams(&self) -> u64 {
        0
    }

    /// Recording: whether the tips of a sample need an evaluation at it even without the
    /// per-cilium columns (the anchored law's tips are tracked, not projected).
    fn tips_need_evaluation(&self) -> bool;

    /// Per-cilium records of the last evaluation.
    fn tip_records(&self, p: &Params, y: &[f64], out: &mut Vec<TipRecord>);

    /// Recording: min over the tips of their height above the ground (m) at y; `tips` are the
    /// records of an evaluation at y where `tips_need_evaluation`.
    fn clearance_m(&self, p: &Params, surface: &Surface, y: &[f64], tips: &[TipRecord]) -> f64;
}

/// The laws, each a variant holding its state.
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

/// `$body` with `$law` bound to the law inside `$value` (a `ContactLaw`, by value or reference):
/// the one list of the laws that the dispatch reads.
macro_rules! each_law {
    ($value:expr, $law:ident => $body:expr) => {
        match $value {
            ContactLaw::Printed($law) => $body,
            ContactLaw::Anchored($law) => $body,
        }
    };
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
        each_law!(self, l => l.kind())
    }

    /// The law's discrete state.
    pub fn state(&self) -> LawState {
        each_law!(self, l => l.state())
    }

    /// Take up a saved discrete state; an error names what does not fit these parameters.
    pub fn restore(&mut self, state: &LawState) -> Result<(), String> {
        let kind = self.kind();
        each_law!(self, l => l.restore(state)).unwrap_or_else(|| {
            Err(format!(
                "the state is of the other contact law; these parameters have contact.law = \"{}\"",
                kind.name()
            ))
        })
    }

    /// The law's start (see `Law::start`).
    pub fn start(&mut self, params: &Params, y: &mut [f64]) -> Result<StartReport, InvalidParameter> {
        each_law!(self, l => l.start(params, y))
    }

    pub fn extra_states(&self) -> usize {
        each_law!(self, l => l.extra_states())
    }

    pub fn validate(&self, params: &Params) -> Result<(), InvalidParameter> {
        each_law!(self, l => l.validate(params))
    }

    #[inline]
    pub fn events(&self) -> &[f64] {
        each_law!(self, l => l.events())
    }

    pub fn describe(&self, k: usize) -> (i32, EventKind) {
        each_law!(self, l => l.describe(k))
    }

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
        each_law!(self, l => l.contribute(p, surface, t_s, y, pose, load, dy))
    }

    pub fn rebase(&mut self, p: &Params, t_s: f64) {
        each_law!(self, l => l.rebase(p, t_s))
    }

    #[inline]
    pub fn begin_step(&mut self, p: &Params, t_s: f64) {
        each_law!(self, l => l.begin_step(p, t_s))
    }

    #[inline]
    pub fn slot_value(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64], k: usize) -> Option<f64> {
        each_law!(self, l => l.slot_value(p, surface, t_s, y, k))
    }

    pub fn slot_inputs(&self, k: usize) -> Option<[usize; 7]> {
        each_law!(self, l => l.slot_inputs(k))
    }

    pub fn sliding(&self) -> usize {
        each_law!(self, l => l.sliding())
    }

    pub fn contacts(&self) -> usize {
        each_law!(self, l => l.contacts())
    }

    pub fn elastic_energy_j(&self, p: &Params, surface: &Surface, t_s: f64, y: &[f64]) -> f64 {
        each_law!(self, l => l.elastic_energy_j(p, surface, t_s, y))
    }

    pub fn airborne_loss_j(&self, p: &Params, t_s: f64) -> f64 {
        each_law!(self, l => l.airborne_loss_j(p, t_s))
    }

    pub fn jams(&self) -> u64 {
        each_law!(self, l => l.jams())
    }

    pub fn tips_need_evaluation(&self) -> bool {
        each_law!(self, l => l.tips_need_evaluation())
    }

    pub fn tip_records(&self, p: &Params, y: &[f64], out: &mut Vec<TipRecord>) {
        each_law!(self, l => l.tip_records(p, y, out))
    }

    pub fn clearance_m(&self, p: &Params, surface: &Surface, y: &[f64], tips: &[TipRecord]) -> f64 {
        each_law!(self, l => l.clearance_m(p, surface, y, tips))
    }
}

/// Every check of the parameters: `Params::validate`, then the law's own.
pub fn validate(params: &Params) -> Result<(), InvalidParameter> {
    params.validate()?;
    ContactLaw::new(params).validate(params)
}

/// New modes at (t, y) after the slots in `fired` crossed (afresh when `initial`). The anchored
/// law writes touch-down anchors into y. The caller evaluates the right-hand side next (the
/// printed law's active set has already done so).
pub fn decide_modes(system: &mut dyn System, t_s: f64, y: &mut [f64], fired: &[bool], initial: bool) {
    let decide = each_law!(system.parts().2, l => l.decider());
    decide(system, t_s, y, fired, initial);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Contact, FrictionLaw};

    #[test]
    fn printed_law_options_and_zero_damping_are_refused_under_the_anchored_law() {
        let mut p = Params::table1();
        p.contact.unilateral = false;
        assert_eq!(validate(&p).unwrap_err().field, "contact.unilateral");
        let mut p = Params::table1();
        p.contact.friction_law = FrictionLaw::Smooth { velocity_m_s: 1e-4 };
        assert_eq!(validate(&p).unwrap_err().field, "contact.friction_law");
        let mut p = Params::table1();
        p.cilia[2].damping_n_s_m = 0.0;
        let e = validate(&p).unwrap_err();
        assert_eq!(e.field, "cilia.damping_n_s_m[2]");
        assert!(e.message.contains("`contact.law` = \"printed\""), "{e}");
        validate(&Params { contact: Contact::printed(), ..p }).unwrap();
    }
}

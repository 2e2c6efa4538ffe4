//! The hybrid state of a run at one instant, as one value (MuJoCo's mjData beside the model's
//! mjModel): the continuous state, the contact law's discrete state, the step controller's
//! memory and the drive's (controller and PWM carrier). A run is a function of (parameters, state, options): saving this value and starting
//! another run from it continues the first bit for bit (docs/numerics.md, "Resuming a run").

use crate::contact::LawState;
use crate::control::ControlState;
pub use crate::integrate::step_control::{SegmentState, StepState};

#[derive(Clone, Debug, PartialEq)]
pub struct HybridState {
    /// Where the integration stands (s): the last step point a run reached before the step
    /// that its end clipped, so that the run's end does not change what follows.
    pub t_s: f64,
    /// The continuous state at `t_s` (`idx` layout, then the law's components).
    pub y: Vec<f64>,
    pub law: LawState,
    pub step: StepState,
    /// The segmented integrator's memory (unused by the single methods).
    pub segment: SegmentState,
    /// The time up to which the run that saved this state recorded its samples (s), ≥ `t_s`:
    /// a run resumed from it records only later samples and ends `duration_s` after it. NaN
    /// (with `t_s` = 0): nothing recorded yet, the run records from t = 0 (a start on a gait).
    pub recorded_until_s: f64,
    /// The mechanical energy at the first run's start (J): the audit's reference, so that the
    /// cumulative columns of a resumed run stay those of the uninterrupted one. NaN: taken at
    /// this state.
    pub energy_reference_j: f64,
    /// The controller's and the PWM carrier's memory.
    pub control: ControlState,
}

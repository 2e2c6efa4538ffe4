//! A run's types: what the caller asks (`RunOptions`), what it is told on the way
//! (`Observer`), what comes back (`Run`, its statistics and event log) and why a run stops
//! early. Below the driver, which fills them, and `simulate`, which starts it.

use std::fmt;

use crate::contact::start::StartReport;
use crate::control::Observation;
use crate::events::{EventCounts, EventKind};
use crate::model::State;
use crate::params::{ContactLawKind, InvalidParameter};
use crate::record::{Recording, RecordingOptions, Summary};
use crate::state::HybridState;

/// What the caller asks of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    pub duration_s: f64,
    /// Output samples per second, at t = k / rate_hz. The summary's sampled figures use them
    /// whether or not they are kept.
    pub rate_hz: f64,
    /// Keep the sampled columns (false: summary and statistics only, for sweeps).
    pub keep_samples: bool,
    /// Record per-cilium normal, tangential and friction forces.
    pub record_forces: bool,
    /// Record the body's accelerations Ẍ, Z̈, θ̈.
    pub record_accelerations: bool,
    /// Hand the kept samples to `Observer::chunk` whenever this many have gathered (0: keep
    /// them all in `Run::recording`). The last, shorter chunk stays in `Run::recording`.
    pub chunk_samples: usize,
    /// Stop where the rotor's absolute angle ψ = θ + Ω reaches this value (rad), located on
    /// the dense output as an event is: a Poincaré section (the steady gait's revolution map).
    /// The run then ends there, before its duration, with `StopReason::Section`.
    pub stop_at_rotor_angle_rad: Option<f64>,
}

impl RunOptions {
    /// Samples kept, no forces, no accelerations.
    pub fn new(duration_s: f64, rate_hz: f64) -> Self {
        RunOptions {
            duration_s,
            rate_hz,
            keep_samples: true,
            record_forces: false,
            record_accelerations: false,
            chunk_samples: 0,
            stop_at_rotor_angle_rad: None,
        }
    }

    pub fn recording(&self) -> RecordingOptions {
        RecordingOptions {
            keep_samples: self.keep_samples,
            per_cilium: self.record_forces,
            accelerations: self.record_accelerations,
        }
    }
}

/// Why a run stopped early. The samples up to `t_s` are kept.
#[derive(Clone, Debug, PartialEq)]
pub enum SimulationError {
    Invalid(InvalidParameter),
    /// A state component became NaN or infinite.
    NonFinite {
        t_s: f64,
        field: &'static str,
    },
    /// The adaptive step fell below 1e-14·max(1, |t|).
    StepSizeTooSmall {
        t_s: f64,
        h_s: f64,
    },
    TooManySteps {
        t_s: f64,
        steps: u64,
    },
    /// The caller's progress callback asked to stop.
    Interrupted {
        t_s: f64,
    },
}

impl SimulationError {
    pub fn kind(&self) -> &'static str {
        match self {
            SimulationError::Invalid(_) => "InvalidParameter",
            SimulationError::NonFinite { .. } => "NonFinite",
            SimulationError::StepSizeTooSmall { .. } => "StepSizeTooSmall",
            SimulationError::TooManySteps { .. } => "TooManySteps",
            SimulationError::Interrupted { .. } => "Interrupted",
        }
    }

    pub fn time_s(&self) -> f64 {
        match *self {
            SimulationError::Invalid(_) => 0.0,
            SimulationError::NonFinite { t_s, .. }
            | SimulationError::StepSizeTooSmall { t_s, .. }
            | SimulationError::TooManySteps { t_s, .. }
            | SimulationError::Interrupted { t_s } => t_s,
        }
    }
}

impl fmt::Display for SimulationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimulationError::Invalid(e) => write!(f, "invalid parameter {e}"),
            SimulationError::NonFinite { t_s, field } => {
                write!(f, "state component `{field}` became non-finite at t = {t_s:.9} s")
            }
            SimulationError::StepSizeTooSmall { t_s, h_s } => {
                write!(f, "step size {h_s:.3e} s too small at t = {t_s:.9} s (loosen solver.rtol/atol?)")
            }
            SimulationError::TooManySteps { t_s, steps } => {
                write!(f, "more than solver.max_steps = {steps} steps, stopped at t = {t_s:.9} s")
            }
            SimulationError::Interrupted { t_s } => write!(f, "interrupted at t = {t_s:.9} s"),
        }
    }
}

impl std::error::Error for SimulationError {}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps: u64,
    /// Accepted steps of the segmented integrator's short method (`solver.method = "segmented"`).
    pub short_steps: u64,
    pub rejected_steps: u64,
    pub rhs_evaluations: u64,
    /// Instants at which modes changed.
    pub events: u64,
    pub event_counts: EventCounts,
    /// Anchored law: entries into a jam (a tip whose force left the cone but cannot slide).
    pub jams: u64,
    pub stop_reason: StopReason,
}

/// Why a run ended (docs/results.md, "Stops").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StopReason {
    /// It ran for its duration.
    #[default]
    Duration,
    /// X_G reached `run.target_x_m`.
    TargetReached,
    /// X_G gained less than `run.stuck_progress_m` over `run.stuck_window_s`.
    Stuck,
    /// |θ| > 90°.
    Flipped,
    /// No cilium and no part of the body on the ground, faster than the escape speed.
    Escaped,
    /// The rotor reached `RunOptions::stop_at_rotor_angle_rad`.
    Section,
    /// An error ended it (`Run::error`).
    Failed,
}

impl StopReason {
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Duration => "duration",
            StopReason::TargetReached => "target reached",
            StopReason::Stuck => "stuck",
            StopReason::Flipped => "flipped",
            StopReason::Escaped => "escaped",
            StopReason::Section => "section",
            StopReason::Failed => "failed",
        }
    }
}

/// One mode change: when, which cilium (−1 for the stick group's bounds), and what crossed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventRecord {
    pub t_s: f64,
    pub cilium: i32,
    pub kind: EventKind,
}

/// Every mode change of a run, as columns (a long run logs millions; the columns move into the
/// caller's arrays without a copy). Kept only with the samples, and not when they are handed
/// out in chunks (a streamed run's memory stays bounded).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EventLog {
    pub t_s: Vec<f64>,
    pub cilium: Vec<i32>,
    /// `EventKind as u8`.
    pub kind_code: Vec<u8>,
}

impl EventLog {
    pub fn push(&mut self, event: EventRecord) {
        self.t_s.push(event.t_s);
        self.cilium.push(event.cilium);
        self.kind_code.push(event.kind as u8);
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = EventRecord> + '_ {
        (0..self.len()).map(|k| EventRecord {
            t_s: self.t_s[k],
            cilium: self.cilium[k],
            kind: EventKind::ALL[self.kind_code[k] as usize],
        })
    }
}

/// What a run tells its caller while it goes.
pub trait Observer {
    /// Called every 1024 steps with the time reached; false stops the run (`Interrupted`).
    fn progress(&mut self, t_s: f64) -> bool;

    /// A full chunk of samples (`RunOptions::chunk_samples`), moved out of the run; false stops
    /// the run (`Interrupted`).
    fn chunk(&mut self, _samples: Recording) -> bool {
        true
    }

    /// The duty of an external controller (`ControlKind::External`) at an update, from the
    /// sensors' readings; None (no such law here): the motor off.
    fn control(&mut self, _t_s: f64, _observation: &Observation) -> Option<f64> {
        None
    }
}

impl<F: FnMut(f64) -> bool> Observer for F {
    fn progress(&mut self, t_s: f64) -> bool {
        self(t_s)
    }
}

/// A finished (or failed) run.
#[derive(Clone, Debug)]
pub struct Run {
    /// Every mode change, in order (empty when the samples are not kept or go out in chunks).
    pub event_log: EventLog,
    pub recording: Recording,
    pub summary: Summary,
    pub stats: Stats,
    pub error: Option<SimulationError>,
    /// The initial height used (m).
    pub z0_m: f64,
    /// The solved or given start: X, Z, θ, anchors and the equilibrium's set.
    pub start: StartReport,
    pub law: ContactLawKind,
    /// The continuous state where the run ended.
    pub y_end: State,
    /// The hybrid state to resume from (`simulate_from`): the run goes on as if uninterrupted.
    pub final_state: HybridState,
}

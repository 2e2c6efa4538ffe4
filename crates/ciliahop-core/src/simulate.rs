//! Starting a run: the parameters checked, the start solved or a saved state taken up, and the
//! driver with the integrator the parameters name. The run's types are `crate::run`'s; the
//! stepping itself is `crate::driver`.

use crate::contact::start::StartReport;
use crate::control::ControlState;
use crate::driver::Driver;
use crate::integrate::{Dop853, Dopri5, Rk4, Segmented};
use crate::model::{idx, BASE};
use crate::params::{InvalidParameter, Method, Params};
use crate::record::{Recording, Summary};
pub use crate::run::{EventLog, EventRecord, Observer, Run, RunOptions, SimulationError, Stats, StopReason};
use crate::state::{HybridState, SegmentState, StepState};
use crate::system::Model;

/// Run the model from its start, telling `observer` how far it got (a closure `|t_s| -> bool`
/// is an observer of progress alone).
pub fn simulate(params: &Params, options: &RunOptions, observer: &mut dyn Observer) -> Run {
    run(params, options, None, observer)
}

/// Go on from a state another run saved (`Run::final_state`) for `options.duration_s` more:
/// the samples, events and state are those of the uninterrupted run, bit for bit. The summary
/// covers this run alone, from `state.t_s`.
pub fn simulate_from(params: &Params, options: &RunOptions, state: &HybridState, observer: &mut dyn Observer) -> Run {
    run(params, options, Some(state), observer)
}

fn run(params: &Params, options: &RunOptions, resume: Option<&HybridState>, observer: &mut dyn Observer) -> Run {
    if let Err(e) = crate::contact::validate(params) {
        return failed_before_start(params, SimulationError::Invalid(e));
    }
    let mut model = Model::new(params);
    let (state, start) = match resume {
        Some(s) => {
            if let Err(message) = check_state(&model, s).and_then(|_| model.law.restore(&s.law)) {
                let error = InvalidParameter { field: "initial_state".into(), message };
                return failed_before_start(params, SimulationError::Invalid(error));
            }
            (s.clone(), StartReport::default())
        }
        None => match crate::contact::start::initial_state(params, &mut model.law) {
            Ok((y0, start)) => {
                let state = HybridState {
                    t_s: 0.0,
                    y: y0,
                    law: model.law.state(),
                    step: StepState::default(),
                    segment: SegmentState::default(),
                    recorded_until_s: 0.0,
                    energy_reference_j: f64::NAN,
                    control: ControlState::default(),
                };
                (state, start)
            }
            Err(e) => return failed_before_start(params, SimulationError::Invalid(e)),
        },
    };
    let resumed = resume.is_some();
    let dimension = model.dimension();
    macro_rules! drive {
        ($stepper:expr) => {
            Driver::new(model, options, $stepper, &state, resumed).run(state.clone(), start, observer)
        };
    }
    // The smallest compiled size that holds the state (the printed law: BASE; eight anchored
    // cilia: BASE + 8), else the largest.
    macro_rules! sized {
        ($method:ident) => {
            match dimension {
                0..=BASE => drive!($method::<BASE>::new(dimension)),
                d if d <= BASE + 8 => drive!($method::<{ BASE + 8 }>::new(dimension)),
                d if d <= BASE + 16 => drive!($method::<{ BASE + 16 }>::new(dimension)),
                _ => drive!($method::<{ BASE + crate::params::MAX_CILIA }>::new(dimension)),
            }
        };
    }
    match params.solver.method {
        Method::Dopri5 => sized!(Dopri5),
        Method::Dop853 => sized!(Dop853),
        Method::Segmented => sized!(Segmented),
        Method::Rk4 => drive!(Rk4::new(dimension)),
    }
}

/// What a saved state must have to go on under these parameters.
fn check_state(model: &Model, s: &HybridState) -> Result<(), String> {
    let dimension = model.dimension();
    if s.y.len() != dimension {
        return Err(format!(
            "the state has {} components; these parameters need {dimension} (contact.law and cilia.count as when it was saved)",
            s.y.len()
        ));
    }
    if let Some(k) = s.y.iter().position(|v| !v.is_finite()) {
        let name = idx::NAMES.get(k).copied().unwrap_or("anchor_m");
        return Err(format!("component {k} ({name}) of the state is {}: give a state a run saved", s.y[k]));
    }
    let fresh_recording = s.recorded_until_s.is_nan() && s.t_s == 0.0;
    if !(fresh_recording || (s.t_s.is_finite() && s.recorded_until_s >= s.t_s && s.recorded_until_s.is_finite())) {
        return Err(format!(
            "t_s = {} and recorded_until_s = {}: need finite times with recorded_until_s >= t_s \
             (or t_s = 0 and recorded_until_s NaN: a state recorded from its start)",
            s.t_s, s.recorded_until_s
        ));
    }
    for (name, h_s) in [("step", s.step.h_s), ("segment.short", s.segment.short.h_s)] {
        if !(h_s >= 0.0 && h_s.is_finite()) {
            return Err(format!("{name} h_s = {h_s}: need a finite step >= 0 (0: choose one afresh)"));
        }
    }
    Ok(())
}

fn failed_before_start(params: &Params, error: SimulationError) -> Run {
    Run {
        event_log: EventLog::default(),
        recording: Recording::new(0, params.cilia.len(), RunOptions::new(0.0, 1.0).recording()),
        summary: Summary::default(),
        stats: Stats::default(),
        error: Some(error),
        z0_m: f64::NAN,
        start: StartReport::default(),
        law: params.contact.law,
        y_end: vec![f64::NAN; BASE],
        final_state: HybridState {
            t_s: 0.0,
            y: vec![f64::NAN; BASE],
            law: crate::contact::ContactLaw::new(params).state(),
            step: StepState::default(),
            segment: SegmentState::default(),
            recorded_until_s: 0.0,
            energy_reference_j: f64::NAN,
            control: ControlState::default(),
        },
    }
}

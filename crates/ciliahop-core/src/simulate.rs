//! The driver: initial state, stepping, events, sampling and stop reasons.

use std::fmt;

use crate::events::{self, EventCounts, EventKind};
use crate::integrate::{error_norm, Dop853, Dopri5, ErrorScale, Rk4, Stepper};
use crate::model::{self, idx, Model, State, N};
use crate::params::{InitialHeight, InvalidParameter, Method, Params};
use crate::record::{any_contact, Recording, Summary};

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
}

impl RunOptions {
    /// Samples kept, no forces, no accelerations.
    pub fn new(duration_s: f64, rate_hz: f64) -> Self {
        RunOptions { duration_s, rate_hz, keep_samples: true, record_forces: false, record_accelerations: false }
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
    pub rejected_steps: u64,
    pub rhs_evaluations: u64,
    /// Instants at which modes changed.
    pub events: u64,
    pub event_counts: EventCounts,
}

/// One mode change: when, which cilium (−1 for the stick group's bounds), and what crossed.
/// Kept small: a long run logs hundreds of thousands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventRecord {
    pub t_s: f64,
    pub cilium: i32,
    pub kind: EventKind,
}

/// A finished (or failed) run.
#[derive(Clone, Debug)]
pub struct Run {
    /// Every mode change, in order.
    pub event_log: Vec<EventRecord>,
    pub recording: Recording,
    pub summary: Summary,
    pub stats: Stats,
    pub error: Option<SimulationError>,
    /// The initial height used (m).
    pub z0_m: f64,
    pub final_state: State,
}

/// The initial state of MODEL.md: X_G0, Z_G0 (equilibrium by default), θ0, rest, Ω0, ω = 0.
pub fn initial_state(params: &Params) -> Result<State, InvalidParameter> {
    let mut y = [0.0; N];
    y[idx::X] = params.body.x0_m;
    y[idx::Z] = match params.body.z0 {
        InitialHeight::Equilibrium => model::equilibrium_height_m(params)?,
        InitialHeight::Fixed(z) => z,
    };
    y[idx::THETA] = params.body.theta0_rad;
    y[idx::MOTOR_ANGLE] = params.motor.initial_angle_rad;
    Ok(y)
}

/// Run the model. `progress(t)` is called every few thousand steps; returning false stops the
/// run with `Interrupted`.
pub fn simulate(params: &Params, options: &RunOptions, progress: &mut dyn FnMut(f64) -> bool) -> Run {
    let y0 = match params.validate().and_then(|()| initial_state(params)) {
        Ok(y0) => y0,
        Err(e) => return failed_before_start(params, SimulationError::Invalid(e)),
    };
    match params.solver.method {
        Method::Dopri5 => Driver::<Dopri5<N>>::new(params, options, Dopri5::new()).run(y0, progress),
        Method::Dop853 => Driver::<Dop853<N>>::new(params, options, Dop853::new()).run(y0, progress),
        Method::Rk4 => Driver::<Rk4<N>>::new(params, options, Rk4::new()).run(y0, progress),
    }
}

fn failed_before_start(params: &Params, error: SimulationError) -> Run {
    Run {
        event_log: Vec::new(),
        recording: Recording::new(0, params.cilia.len(), &RunOptions::new(0.0, 1.0)),
        summary: Summary::default(),
        stats: Stats::default(),
        error: Some(error),
        z0_m: f64::NAN,
        final_state: [f64::NAN; N],
    }
}

struct Driver<'a, S: Stepper<N>> {
    params: &'a Params,
    options: &'a RunOptions,
    model: Model<'a>,
    stepper: S,
    scale: [ErrorScale; N],
    recording: Recording,
    next_sample: u64,
    last_sample: u64,
    stats: Stats,
    hop_count: u64,
    contact_time_s: f64,
    event_log: Vec<EventRecord>,
}

impl<'a, S: Stepper<N>> Driver<'a, S> {
    fn new(params: &'a Params, options: &'a RunOptions, stepper: S) -> Self {
        let mut scale = [ErrorScale::Relative; N];
        // Only Ω's phase matters; its magnitude grows without bound (docs/numerics.md).
        scale[idx::MOTOR_ANGLE] = ErrorScale::Fixed(std::f64::consts::PI);
        if params.motor.inductance_h <= 0.0 {
            scale[idx::CURRENT] = ErrorScale::Ignore;
        }
        scale[idx::ENERGY_DRAWN] = ErrorScale::Ignore;
        scale[idx::ENERGY_DISSIPATED] = ErrorScale::Ignore;
        let last_sample = (options.duration_s * options.rate_hz * (1.0 + 1e-12)).floor() as u64;
        Driver {
            params,
            options,
            model: Model::new(params),
            stepper,
            scale,
            recording: Recording::new(last_sample as usize + 1, params.cilia.len(), options),
            next_sample: 0,
            last_sample,
            stats: Stats::default(),
            hop_count: 0,
            contact_time_s: 0.0,
            event_log: Vec::new(),
        }
    }

    fn sample_time(&self, k: u64) -> f64 {
        k as f64 / self.options.rate_hz
    }

    /// Record the samples that fall in (t0, t_end] from the last attempted step.
    fn record_until(&mut self, t0: f64, h: f64, t_end: f64) {
        let mut y = [0.0; N];
        if self.next_sample <= self.last_sample && self.sample_time(self.next_sample) <= t_end {
            let model = &mut self.model;
            self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
        }
        while self.next_sample <= self.last_sample {
            let ts = self.sample_time(self.next_sample);
            if ts > t_end {
                break;
            }
            let theta = if h > 0.0 { ((ts - t0) / h).clamp(0.0, 1.0) } else { 1.0 };
            self.stepper.dense(theta, &mut y);
            self.recording.push(&mut self.model, ts, &y);
            self.next_sample += 1;
        }
    }

    fn initial_step(&mut self, t: f64, y: &State, f: &State) -> f64 {
        let s = &self.params.solver;
        if s.first_step_s > 0.0 {
            return s.first_step_s;
        }
        // Hairer, Nørsett & Wanner, Solving ODEs I, §II.4: h from the sizes of y, f and f'.
        let norm = |v: &State, y: &State| error_norm(v, y, y, s.rtol, s.atol, &self.scale);
        let d0 = norm(y, y);
        let d1 = norm(f, y);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
        let mut y1 = [0.0; N];
        for k in 0..N {
            y1[k] = y[k] + h0 * f[k];
        }
        let mut f1 = [0.0; N];
        self.model.derivatives(t + h0, &y1, &mut f1);
        let mut df = [0.0; N];
        for k in 0..N {
            df[k] = (f1[k] - f[k]) / h0;
        }
        let d2 = norm(&df, y);
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / (S::ORDER as f64 + 1.0))
        };
        (100.0 * h0).min(h1)
    }

    fn run(mut self, y0: State, progress: &mut dyn FnMut(f64) -> bool) -> Run {
        let params = self.params;
        let solver = params.solver;
        let t_final = self.options.duration_s;
        let mut t = 0.0;
        let mut y = y0;
        let n_events = self.model.event_count();
        let no_fired = vec![false; n_events];
        events::decide_modes(&mut self.model, t, &y, &no_fired, true);
        let mut f = [0.0; N];
        self.model.derivatives(t, &y, &mut f);
        let mut g_start = self.model.diag.events.clone();
        let mut g_end = vec![0.0; n_events];
        let mut fired = vec![false; n_events];
        self.recording.push(&mut self.model, 0.0, &y);
        self.next_sample = 1;
        let mut touching = any_contact(&self.model.modes);

        let mut stops: Vec<f64> = params.motor.duty.breakpoints().filter(|&b| b > 0.0 && b < t_final).collect();
        stops.push(t_final);
        let mut stop_index = 0;

        let mut h = if S::ADAPTIVE { self.initial_step(t, &y, &f) } else { solver.fixed_step_s };
        let mut err_previous = 1e-4f64;
        let mut rejected_last = false;
        let (mut y1, mut f1) = ([0.0; N], [0.0; N]);
        let mut error = None;
        let mut y_dense = [0.0; N];
        let mut dy = [0.0; N];

        while t < t_final {
            if self.stats.steps + self.stats.rejected_steps >= solver.max_steps {
                error = Some(SimulationError::TooManySteps { t_s: t, steps: solver.max_steps });
                break;
            }
            if self.stats.steps.is_multiple_of(4096) && self.stats.steps > 0 && !progress(t) {
                error = Some(SimulationError::Interrupted { t_s: t });
                break;
            }
            let t_stop = stops[stop_index];
            let mut h_try = h.min(solver.max_step_s);
            let lands_on_stop = t + h_try >= t_stop * (1.0 - 1e-15) - 1e-300 || t + 1.01 * h_try >= t_stop;
            if lands_on_stop {
                h_try = t_stop - t;
            }
            let model = &mut self.model;
            // The stages sample the event functions inside the step: a function that dips below
            // zero and returns within one step shows there.
            model.stage_minima_start();
            self.stepper.attempt(&mut |tt, yy, dd| model.derivatives(tt, yy, dd), t, &y, &f, h_try, &mut y1, &mut f1);
            model.stage_minima_stop();
            let non_finite = y1.iter().position(|v| !v.is_finite());

            if S::ADAPTIVE {
                let e = if non_finite.is_some() {
                    f64::INFINITY
                } else {
                    self.stepper.error(solver.rtol, solver.atol, &self.scale)
                };
                let exponent = 1.0 / (S::ERROR_ORDER as f64 + 1.0);
                if !(e <= 1.0) {
                    self.stats.rejected_steps += 1;
                    let shrink =
                        if e.is_finite() { (0.9 * e.powf(-exponent)).clamp(S::MIN_FACTOR, 1.0) } else { S::MIN_FACTOR };
                    h = h_try * shrink;
                    rejected_last = true;
                    if h < 1e-14 * t.abs().max(1.0) {
                        error = Some(match non_finite {
                            Some(k) => SimulationError::NonFinite { t_s: t, field: idx::NAMES[k] },
                            None => SimulationError::StepSizeTooSmall { t_s: t, h_s: h },
                        });
                        break;
                    }
                    continue;
                }
                // Hairer's PI control for the next step.
                let beta = S::PI_BETA;
                let fac = (e.max(1e-10).powf(exponent - 0.75 * beta) / err_previous.powf(beta) / 0.9)
                    .clamp(1.0 / S::MAX_FACTOR, 1.0 / S::MIN_FACTOR);
                let mut h_next = h_try / fac;
                if rejected_last {
                    h_next = h_next.min(h_try);
                }
                err_previous = e.max(1e-4);
                rejected_last = false;
                // Keep the step the controller wanted when a stop only clipped it.
                h = if lands_on_stop { h_next.max(h) } else { h_next };
            } else if let Some(k) = non_finite {
                error = Some(SimulationError::NonFinite { t_s: t, field: idx::NAMES[k] });
                break;
            }
            self.stats.steps += 1;
            g_end.copy_from_slice(&self.model.diag.events);

            // Events: the earliest crossing among the functions that crossed in this step.
            let mut theta_event = f64::INFINITY;
            let suspect = |k: usize| g_start[k] >= 0.0 && (g_end[k] < 0.0 || self.model.stage_minima[k] < 0.0);
            if (0..n_events).any(suspect) {
                let model = &mut self.model;
                self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
            }
            let width = (solver.event_tolerance_s.max(4.0 * f64::EPSILON * t.abs())) / h_try;
            for k in 0..n_events {
                if !(g_start[k] >= 0.0 && (g_end[k] < 0.0 || self.model.stage_minima[k] < 0.0)) {
                    continue;
                }
                let mut hi = theta_event.min(1.0);
                let mut g_hi = if hi < 1.0 {
                    self.stepper.dense(hi, &mut y_dense);
                    self.model.derivatives(t + hi * h_try, &y_dense, &mut dy);
                    self.model.diag.events[k]
                } else {
                    g_end[k]
                };
                if !events::crossed(g_start[k], g_hi) {
                    // Only a stage went below zero: look for the dip on the dense output.
                    const PROBES: usize = 16;
                    let mut found = false;
                    for j in 1..PROBES {
                        let theta = hi * j as f64 / PROBES as f64;
                        self.stepper.dense(theta, &mut y_dense);
                        self.model.derivatives(t + theta * h_try, &y_dense, &mut dy);
                        if events::crossed(g_start[k], self.model.diag.events[k]) {
                            hi = theta;
                            g_hi = self.model.diag.events[k];
                            found = true;
                            break;
                        }
                    }
                    if !found {
                        continue;
                    }
                }
                let stepper = &self.stepper;
                let model = &mut self.model;
                let root = events::locate(
                    |theta| {
                        let mut ys = [0.0; N];
                        stepper.dense(theta, &mut ys);
                        let mut d = [0.0; N];
                        model.derivatives(t + theta * h_try, &ys, &mut d);
                        model.diag.events[k]
                    },
                    0.0,
                    g_start[k],
                    hi,
                    g_hi,
                    width,
                );
                theta_event = root;
            }

            if theta_event.is_finite() {
                let t_event = if theta_event < 1.0 {
                    t + theta_event * h_try
                } else if lands_on_stop {
                    t_stop
                } else {
                    t + h_try
                };
                if theta_event >= 1.0 {
                    y_dense = y1;
                } else {
                    self.stepper.dense(theta_event, &mut y_dense);
                }
                self.record_until(t, h_try, t_event);
                if touching {
                    self.contact_time_s += t_event - t;
                }
                // Which functions have crossed by the event, in the old modes.
                self.model.derivatives(t_event, &y_dense, &mut dy);
                for k in 0..n_events {
                    fired[k] = events::crossed(g_start[k], self.model.diag.events[k]);
                    if fired[k] {
                        let c = &mut self.stats.event_counts;
                        let kind = events::kind_of(k, params.cilia.len());
                        let cilium = if kind == EventKind::Stick { -1 } else { (k / 3) as i32 };
                        self.event_log.push(EventRecord { t_s: t_event, cilium, kind });
                        match kind {
                            EventKind::Contact => c.contact += 1,
                            EventKind::Load => c.load += 1,
                            EventKind::Slip => c.slip += 1,
                            EventKind::Stick => c.stick += 1,
                        }
                    }
                }
                events::decide_modes(&mut self.model, t_event, &y_dense, &fired, false);
                self.stats.events += 1;
                let now_touching = any_contact(&self.model.modes);
                if touching && !now_touching {
                    self.hop_count += 1;
                }
                touching = now_touching;
                t = t_event;
                y = y_dense;
                if t >= t_stop {
                    stop_index = (stop_index + 1).min(stops.len() - 1);
                }
                self.model.derivatives(t, &y, &mut f);
                g_start.copy_from_slice(&self.model.diag.events);
                if !S::ADAPTIVE {
                    h = solver.fixed_step_s;
                }
            } else {
                let t_new = if lands_on_stop { t_stop } else { t + h_try };
                self.record_until(t, h_try, t_new);
                if touching {
                    self.contact_time_s += t_new - t;
                }
                t = t_new;
                y = y1;
                f = f1;
                g_start.copy_from_slice(&g_end);
                if lands_on_stop {
                    stop_index = (stop_index + 1).min(stops.len() - 1);
                }
                if !S::ADAPTIVE {
                    h = solver.fixed_step_s;
                }
            }
        }
        self.stats.rhs_evaluations = self.model.rhs_evaluations;
        let summary = Summary::from_run(&self.recording, &y0, &y, t, self.hop_count, self.contact_time_s);
        Run {
            event_log: self.event_log,
            recording: self.recording,
            summary,
            stats: self.stats,
            error,
            z0_m: y0[idx::Z],
            final_state: y,
        }
    }
}

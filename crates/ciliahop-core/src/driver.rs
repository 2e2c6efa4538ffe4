//! The driver of a run: the loop of attempted steps (judged by `integrate::StepRule`), event
//! location (the earliest crossing of any event function on the step's dense output, in-step
//! dips included, of the functions `events::Detector` suspects) and bookkeeping (samples, mode
//! switches, counts).

use crate::contact::{self, start::StartReport};
use crate::control::{self as drive, ControlState};
use crate::events::{self, Detector};
use crate::integrate::{error_norm, Dopri5, ErrorScale, Stepper, Verdict};
use crate::model::idx;
use crate::params::Params;
use crate::record::{AuditStart, EnergyAudit, Recording, RunTotals, Summary};
use crate::run::{EventLog, EventRecord, Observer, Run, RunOptions, SimulationError, Stats, StopReason};
use crate::state::{HybridState, SegmentState, StepState};
use crate::stops::StopWatch;
use crate::system::Model;

/// The step after a switch that starts a tip sliding, as a fraction of the controller's: 0.3
/// removes nearly every rejection there (15 % fewer evaluations on Table I).
const AFTER_SLIP_START: f64 = 0.3;

/// The segmented integrator hands the steps back to the long method once its short steps
/// have gone this fraction of the long method's step without a switch.
const HAND_BACK: f64 = 0.5;

/// The long method's first step after a hand-back is at most this many of the short method's:
/// its own step, from the last long stretch (a flight), is mostly rejected in a contact phase
/// (3,196 rejections in 30 s of the default robot without this bound, 6 with it).
const LONG_AFTER_SHORT: f64 = 4.0;

/// Room beyond `RunOptions::chunk_samples` in a chunk's columns: the chunk is handed out at the
/// end of the step that fills it, and a step may add a few samples more.
const CHUNK_SLACK: usize = 64;

/// Outcome of one attempted step.
enum Attempt {
    Accepted,
    Rejected,
    Failed(SimulationError),
}

pub struct Driver<'a, S: Stepper> {
    params: &'a Params,
    options: &'a RunOptions,
    model: Model<'a>,
    stepper: S,
    scale: Vec<ErrorScale>,
    recording: Recording,
    next_sample: u64,
    last_sample: u64,
    stats: Stats,
    hop_count: u64,
    contact_time_s: f64,
    event_log: EventLog,
    control: StepState,
    /// The segmented integrator's short method's memory (`integrate::Segmented`).
    segment: SegmentState,
    /// The PWM carrier's and the controller's memory.
    drive: ControlState,
    /// The next of the drive's time events (s); +∞ without any.
    next_drive_event_s: f64,
    /// The run starts from a saved state: no sample at its start, events logged after
    /// `recorded_until_s` only.
    resumed: bool,
    /// The state continues a recording (else it is recorded from its start, t = 0).
    continues: bool,
    /// Samples at or before this time were recorded by the run that saved the state (s).
    recorded_until_s: f64,
    /// Current time and state, its derivative, the attempted step's end and derivative.
    t: f64,
    y: Vec<f64>,
    f: Vec<f64>,
    y1: Vec<f64>,
    f1: Vec<f64>,
    /// Event functions at the step's start, end and stages, and which fired at an event.
    detector: Detector,
    fired: Vec<bool>,
    y_dense: Vec<f64>,
    y_event: Vec<f64>,
    dy: Vec<f64>,
}

impl<'a, S: Stepper> Driver<'a, S> {
    /// A driver for a run that starts at `start` (`resumed`: a state another run saved).
    pub fn new(model: Model<'a>, options: &'a RunOptions, stepper: S, start: &HybridState, resumed: bool) -> Self {
        let params = model.params;
        let dimension = model.dimension();
        let mut scale = vec![ErrorScale::Relative; dimension];
        // Only Ω's phase matters; its magnitude grows without bound (docs/numerics.md).
        scale[idx::MOTOR_ANGLE] = ErrorScale::Fixed(std::f64::consts::PI);
        if params.motor.inductance_h <= 0.0 {
            scale[idx::CURRENT] = ErrorScale::Ignore;
        }
        // Quadratures: they feed nothing back.
        for k in idx::ENERGY_DRAWN..=idx::DISSIPATED_BODY_CONTACT {
            scale[k] = ErrorScale::Ignore;
        }
        // A state that records nothing yet (NaN) starts its recording at its time t = 0, as a
        // first start does (a run started on a steady gait).
        let continues = resumed && !start.recorded_until_s.is_nan();
        let recorded_until_s = if continues { start.recorded_until_s } else { 0.0 };
        let t_end = recorded_until_s + options.duration_s;
        let last_sample = (t_end * options.rate_hz * (1.0 + 1e-12)).floor() as u64;
        let first_sample = if continues { first_sample_after(recorded_until_s, options.rate_hz) } else { 0 };
        let samples = (last_sample + 1).saturating_sub(first_sample) as usize;
        let events = model.event_count();
        let zeros = || vec![0.0; dimension];
        Driver {
            params,
            options,
            recording: Recording::new(
                if options.chunk_samples > 0 { (options.chunk_samples + CHUNK_SLACK).min(samples) } else { samples },
                params.cilia.len(),
                options.recording(),
            ),
            model,
            stepper,
            scale,
            next_sample: first_sample,
            last_sample,
            stats: Stats::default(),
            hop_count: 0,
            contact_time_s: 0.0,
            event_log: EventLog::default(),
            control: StepState::default(),
            segment: SegmentState::default(),
            drive: ControlState::default(),
            next_drive_event_s: f64::INFINITY,
            resumed,
            continues,
            recorded_until_s,
            t: 0.0,
            y: zeros(),
            f: zeros(),
            y1: zeros(),
            f1: zeros(),
            detector: Detector::new(events),
            fired: vec![false; events],
            y_dense: zeros(),
            y_event: zeros(),
            dy: zeros(),
        }
    }

    fn sample_time(&self, k: u64) -> f64 {
        k as f64 / self.options.rate_hz
    }

    /// Record the samples that fall in (t0, t_end] from the last attempted step.
    fn record_until(&mut self, t0: f64, h: f64, t_end: f64) {
        if self.next_sample <= self.last_sample && self.sample_time(self.next_sample) <= t_end {
            let model = &mut self.model;
            self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
        }
        let mut y = std::mem::take(&mut self.y_dense);
        while self.next_sample <= self.last_sample {
            let ts = self.sample_time(self.next_sample);
            if ts > t_end {
                break;
            }
            let theta = if h > 0.0 { ((ts - t0) / h).clamp(0.0, 1.0) } else { 1.0 };
            self.stepper.dense(theta, &mut y);
            sample(&mut self.model, &mut self.recording, &mut self.dy, ts, &y);
            self.next_sample += 1;
        }
        self.y_dense = y;
    }

    /// The first step of a method of `order` from (t, y, f).
    fn initial_step(&mut self, order: u32) -> f64 {
        let s = &self.params.solver;
        if s.first_step_s > 0.0 {
            return s.first_step_s;
        }
        // Hairer, Nørsett & Wanner, Solving ODEs I, §II.4: h from the sizes of y, f and f'.
        let (t, y, f) = (self.t, &self.y, &self.f);
        let norm = |v: &[f64], y: &[f64]| error_norm(v, y, y, s.rtol, s.atol, &self.scale);
        let d0 = norm(y, y);
        let d1 = norm(f, y);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
        let y1: Vec<f64> = y.iter().zip(f).map(|(a, b)| a + h0 * b).collect();
        let mut f1 = vec![0.0; y.len()];
        self.model.derivatives(t + h0, &y1, &mut f1);
        let df: Vec<f64> = f1.iter().zip(f).map(|(a, b)| (a - b) / h0).collect();
        let d2 = norm(&df, y);
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / (order as f64 + 1.0))
        };
        (100.0 * h0).min(h1)
    }

    /// Step control: attempt `h_try` from (t, y) with the method selected (`short`: the
    /// segmented integrator's short method); on acceptance y1, f1 hold the new point and that
    /// method's memory the next step.
    fn attempt(&mut self, h_try: f64, lands_on_stop: bool, short: bool) -> Attempt {
        let solver = &self.params.solver;
        let (model, detector) = (&mut self.model, &mut self.detector);
        // The stages sample the event functions inside the step: a function that dips below
        // zero and returns within one step shows there.
        detector.begin_stages();
        self.stepper.attempt(
            &mut |tt, yy, dd| {
                model.derivatives(tt, yy, dd);
                detector.observe_stage(model.law.events());
            },
            self.t,
            &self.y,
            &self.f,
            h_try,
            &mut self.y1,
            &mut self.f1,
        );
        let non_finite = self.y1.iter().position(|v| !v.is_finite());
        let name = |k: usize| idx::NAMES.get(k).copied().unwrap_or("anchor_m");
        if !S::ADAPTIVE {
            return match non_finite {
                Some(k) => Attempt::Failed(SimulationError::NonFinite { t_s: self.t, field: name(k) }),
                None => Attempt::Accepted,
            };
        }
        let e = if non_finite.is_some() {
            f64::INFINITY
        } else {
            self.stepper.error(solver.rtol, solver.atol, &self.scale)
        };
        let memory = if short { &mut self.segment.short } else { &mut self.control };
        match self.stepper.rule().judge(memory, h_try, e, lands_on_stop) {
            Verdict::Accepted => Attempt::Accepted,
            Verdict::Rejected => {
                self.stats.rejected_steps += 1;
                let h_s = memory.h_s;
                if h_s < 1e-14 * self.t.abs().max(1.0) {
                    return Attempt::Failed(match non_finite {
                        Some(k) => SimulationError::NonFinite { t_s: self.t, field: name(k) },
                        None => SimulationError::StepSizeTooSmall { t_s: self.t, h_s },
                    });
                }
                Attempt::Rejected
            }
        }
    }

    /// Event location: the earliest crossing in the accepted step, as a fraction θ of it.
    fn first_event(&mut self, h_try: f64) -> Option<f64> {
        let t = self.t;
        let n_events = self.detector.start.len();
        if !self.detector.any_suspect() {
            return None;
        }
        let model = &mut self.model;
        self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
        let width = (self.params.solver.event_tolerance_s.max(4.0 * f64::EPSILON * t.abs())) / h_try;
        let mut theta_event = f64::INFINITY;
        let (y_dense, dy) = (&mut self.y_dense, &mut self.dy);
        for k in 0..n_events {
            if !self.detector.suspect(k) {
                continue;
            }
            let (g0, g1) = (self.detector.start[k], self.detector.end[k]);
            // Slots that read a few components interpolate only those.
            let inputs = self.model.law.slot_inputs(k);
            let stepper = &self.stepper;
            let interpolate = |theta: f64, y: &mut Vec<f64>| match &inputs {
                Some(ix) => stepper.dense_components(theta, ix, y),
                None => stepper.dense(theta, y),
            };
            let mut hi = theta_event.min(1.0);
            let mut g_hi = if hi < 1.0 {
                interpolate(hi, y_dense);
                self.model.event_value(t + hi * h_try, y_dense, k, dy)
            } else {
                g1
            };
            // A function that crosses by the step's end but not by an earlier event crosses after
            // it; the printed law (whole evaluations) still looks for a double crossing there.
            let dips_only = g1 >= 0.0 || inputs.is_none();
            if !events::crossed(g0, g_hi) && !dips_only {
                continue;
            }
            if !events::crossed(g0, g_hi) {
                // Only a stage went below zero: look for the dip on the dense output.
                const PROBES: usize = 16;
                let mut found = false;
                for j in 1..PROBES {
                    let theta = hi * j as f64 / PROBES as f64;
                    interpolate(theta, y_dense);
                    let g = self.model.event_value(t + theta * h_try, y_dense, k, dy);
                    if events::crossed(g0, g) {
                        hi = theta;
                        g_hi = g;
                        found = true;
                        break;
                    }
                }
                if !found {
                    continue;
                }
            }
            let model = &mut self.model;
            let root = events::locate(
                |theta| {
                    interpolate(theta, y_dense);
                    model.event_value(t + theta * h_try, y_dense, k, dy)
                },
                0.0,
                g0,
                hi,
                g_hi,
                width,
            );
            theta_event = root;
        }
        theta_event.is_finite().then_some(theta_event)
    }

    /// Bookkeeping at an event: samples up to it, the slots that fired, the new modes.
    /// Contact time and hops count after `counted_from` only (a resumed run's start).
    fn switch_at(&mut self, h_try: f64, theta_event: f64, t_event: f64, touching: &mut bool, counted_from: f64) {
        let t0 = self.t;
        let mut y_event = std::mem::take(&mut self.y_event);
        if theta_event >= 1.0 {
            y_event.copy_from_slice(&self.y1);
        } else {
            self.stepper.dense(theta_event, &mut y_event);
        }
        self.record_until(t0, h_try, t_event);
        if *touching {
            self.contact_time_s += (t_event - t0.max(counted_from)).max(0.0);
        }
        // Which functions have crossed by the event, in the old modes: one slot at a time
        // where the law can, else one evaluation.
        let per_slot = self.model.law.slot_inputs(0).is_some();
        if !per_slot {
            self.model.derivatives(t_event, &y_event, &mut self.dy);
        }
        for k in 0..self.detector.start.len() {
            let g = if per_slot {
                if self.detector.suspect(k) {
                    self.model.event_value(t_event, &y_event, k, &mut self.dy)
                } else {
                    f64::INFINITY // no crossing anywhere in the step
                }
            } else {
                self.model.law.events()[k]
            };
            self.fired[k] = events::crossed(self.detector.start[k], g);
            if self.fired[k] {
                let (cilium, kind) = self.model.law.describe(k);
                self.stats.event_counts.add(kind);
                if self.options.keep_samples && self.options.chunk_samples == 0 && t_event > self.recorded_until_s {
                    self.event_log.push(EventRecord { t_s: t_event, cilium, kind });
                }
            }
        }
        contact::decide_modes(&mut self.model, t_event, &mut y_event, &self.fired, false);
        self.stats.events += 1;
        let now_touching = self.model.law.contacts() > 0;
        if *touching && !now_touching && t_event > counted_from {
            self.hop_count += 1;
        }
        *touching = now_touching;
        self.t = t_event;
        self.y.copy_from_slice(&y_event);
        self.model.derivatives(self.t, &self.y, &mut self.f);
        self.detector.start.copy_from_slice(self.model.law.events());
        self.y_event = y_event;
    }

    /// Where in the accepted step the rotor's angle ψ = θ + Ω reaches `section` (as a fraction of
    /// the step), if it does.
    fn section_crossing(&mut self, h_try: f64, section: Option<f64>) -> Option<f64> {
        let target = section?;
        let psi = |y: &[f64]| y[idx::THETA] + y[idx::MOTOR_ANGLE];
        let (start, end) = (psi(&self.y), psi(&self.y1));
        let direction = if target >= start { 1.0 } else { -1.0 };
        // g ≥ 0 before the section and < 0 past it, as an event function.
        let g = |p: f64| direction * (target - p);
        let (g0, g1) = (g(start), g(end));
        if !events::crossed(g0, g1) {
            return None;
        }
        let model = &mut self.model;
        self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
        let width = (self.params.solver.event_tolerance_s.max(4.0 * f64::EPSILON * self.t.abs())) / h_try;
        let (stepper, y_dense) = (&self.stepper, &mut self.y_dense);
        let ix = [idx::THETA, idx::MOTOR_ANGLE];
        Some(events::locate(
            |theta| {
                stepper.dense_components(theta, &ix, y_dense);
                g(psi(y_dense))
            },
            0.0,
            g0,
            1.0,
            g1,
            width,
        ))
    }

    /// The hybrid state now, as a resumed run would start from it.
    fn hybrid_state(&self, energy_reference_j: f64) -> HybridState {
        HybridState {
            t_s: self.t,
            y: self.y.clone(),
            law: self.model.law.state(),
            step: self.control,
            segment: self.segment,
            recorded_until_s: self.t,
            energy_reference_j,
            control: self.drive,
        }
    }

    /// The drive's events due now (controller updates, carrier edges): the voltage they set
    /// holds until the next, and with L_M = 0 the current jumps, so the derivative is new.
    fn drive_events(&mut self, observer: &mut dyn Observer) {
        let params = self.params;
        let mut external = |t_s: f64, seen: &drive::Observation| observer.control(t_s, seen).unwrap_or(0.0);
        if self.drive.apply(params, self.t, &self.y, &mut external) {
            self.model.switch = self.drive.switch(params);
            self.model.derivatives(self.t, &self.y, &mut self.f);
            self.detector.start.copy_from_slice(self.model.law.events());
        }
        self.next_drive_event_s = self.drive.next_event_s(params);
    }

    /// Run from `state` (a first start when not `resumed`: the law decides its initial modes)
    /// for `options.duration_s` beyond the samples already recorded.
    pub fn run(mut self, state: HybridState, start: StartReport, observer: &mut dyn Observer) -> Run {
        let params = self.params;
        let solver = params.solver;
        let resumed = self.resumed;
        let t_final = self.recorded_until_s + self.options.duration_s;
        self.t = state.t_s;
        self.y.copy_from_slice(&state.y);
        if !resumed {
            let no_fired = vec![false; self.detector.start.len()];
            contact::decide_modes(&mut self.model, self.t, &mut self.y, &no_fired, true);
        }
        let mut t_start = self.t;
        let mut y_start = self.y.clone();
        if drive::has_events(params) {
            if resumed {
                self.drive = state.control;
            }
            self.model.switch = self.drive.switch(params);
            self.drive_events(observer);
        }
        self.model.derivatives(self.t, &self.y, &mut self.f);
        self.detector.start.copy_from_slice(self.model.law.events());
        let energy_reference =
            if resumed { state.energy_reference_j } else { self.model.mechanical_energy_j(t_start, &self.y) };
        let mut audit_start =
            if resumed { AuditStart::at(&self.model, t_start, &y_start) } else { AuditStart::fresh(energy_reference) };
        // A resumed run's summary starts where the saving run's ended, inside the first step
        // (the state is from before the step that passed that end).
        let counted_from = if self.continues { self.recorded_until_s.max(t_start) } else { t_start };
        let mut counting = counted_from <= t_start;
        self.recording.set_start_energy(energy_reference);
        if !self.continues {
            sample(&mut self.model, &mut self.recording, &mut self.dy, t_start, &y_start);
            self.next_sample = 1;
        }
        let mut touching = self.model.law.contacts() > 0;

        let mut stops: Vec<f64> = params.motor.duty.breakpoints().filter(|&b| b > t_start && b < t_final).collect();
        stops.push(t_final);
        let mut stop_index = 0;

        if resumed && state.step.h_s > 0.0 {
            self.control = state.step;
        } else {
            self.control.h_s = if S::ADAPTIVE { self.initial_step(S::ORDER) } else { solver.fixed_step_s };
        }
        if resumed {
            self.segment = state.segment;
        }
        let mut error = None;
        let mut watch = StopWatch::new(params, t_start, &y_start);
        // The state before the first step that the run's end clips: the uninterrupted run
        // passes through it unchanged, so a run resumed from it goes on bit for bit.
        let mut before_end: Option<HybridState> = None;
        let section = self.options.stop_at_rotor_angle_rad;

        while self.t < t_final {
            if self.stats.steps + self.stats.rejected_steps >= solver.max_steps {
                error = Some(SimulationError::TooManySteps { t_s: self.t, steps: solver.max_steps });
                break;
            }
            if self.stats.steps.is_multiple_of(1024) && self.stats.steps > 0 && !observer.progress(self.t) {
                error = Some(SimulationError::Interrupted { t_s: self.t });
                break;
            }
            let t = self.t;
            let final_stop = stop_index == stops.len() - 1;
            // The drive's events end steps as the schedule's breakpoints do, those after the
            // run's end too: the uninterrupted run's step ends there.
            let drive_stop =
                self.next_drive_event_s < stops[stop_index] || (final_stop && self.next_drive_event_s.is_finite());
            let t_stop = if drive_stop { self.next_drive_event_s } else { stops[stop_index] };
            let short = S::SEGMENTED && self.segment.short_next;
            self.stepper.select_short(short);
            if short && self.segment.short.h_s == 0.0 {
                self.segment.short.h_s = self.initial_step(<Dopri5 as Stepper>::ORDER);
            }
            let h_control = if short { self.segment.short.h_s } else { self.control.h_s };
            let mut h_try = h_control.min(solver.max_step_s);
            // A breakpoint of the duty ends a step; the run's end does not: the step that
            // passes it is the uninterrupted run's, and the end is read off its dense output.
            let lands_on_stop = (drive_stop || !final_stop)
                && (t + h_try >= t_stop * (1.0 - 1e-15) - 1e-300 || t + 1.01 * h_try >= t_stop);
            if lands_on_stop {
                h_try = t_stop - t;
            }
            let passes_end = final_stop && t + h_try >= t_final;
            if passes_end && before_end.as_ref().is_none_or(|s| s.t_s != t) {
                before_end = Some(self.hybrid_state(energy_reference));
            }
            self.model.law.begin_step(params, t);
            match self.attempt(h_try, lands_on_stop, short) {
                Attempt::Rejected => continue,
                Attempt::Failed(e) => {
                    error = Some(e);
                    break;
                }
                Attempt::Accepted => {}
            }
            self.stats.steps += 1;
            if short {
                self.stats.short_steps += 1;
            }
            self.detector.end.copy_from_slice(self.model.law.events());

            let event = self.first_event(h_try).filter(|&theta| !passes_end || t + theta * h_try < t_final);
            // A Poincaré section before the first switch (and the end) ends the run there.
            if let Some(theta_section) = self.section_crossing(h_try, section) {
                let t_section = t + theta_section * h_try;
                if event.is_none_or(|theta| theta > theta_section) && (!passes_end || t_section <= t_final) {
                    self.record_until(t, h_try, t_section);
                    if touching {
                        self.contact_time_s += (t_section - t.max(counted_from)).max(0.0);
                    }
                    let model = &mut self.model;
                    self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
                    self.stepper.dense(theta_section, &mut self.y);
                    self.t = t_section;
                    self.model.law.rebase(params, t_section);
                    watch.step(&self.model, self.t, &self.y);
                    self.stats.stop_reason = StopReason::Section;
                    break;
                }
            }
            if !counting && t + h_try >= counted_from && event.is_none_or(|theta| t + theta * h_try >= counted_from) {
                let model = &mut self.model;
                self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
                self.stepper.dense(((counted_from - t) / h_try).clamp(0.0, 1.0), &mut y_start);
                t_start = counted_from;
                audit_start = AuditStart::at(&self.model, t_start, &y_start);
                watch = StopWatch::new(params, t_start, &y_start);
                counting = true;
            }
            if let Some(theta_event) = event {
                let t_event = if theta_event < 1.0 {
                    t + theta_event * h_try
                } else if lands_on_stop {
                    t_stop
                } else {
                    t + h_try
                };
                let sliding_before = self.model.law.sliding();
                self.switch_at(h_try, theta_event, t_event, &mut touching, counted_from);
                if S::SEGMENTED {
                    // The segment after a switch is short: the short method takes it.
                    self.segment.short_next = true;
                    self.segment.covered_s = 0.0;
                }
                if self.model.law.sliding() > sliding_before {
                    // A tip started sliding: its anchor relaxes at about k_h/c_h, which the error
                    // of the step before did not see; the controller's step would mostly be
                    // rejected (docs/performance.md).
                    let next = if S::SEGMENTED { &mut self.segment.short } else { &mut self.control };
                    next.h_s *= AFTER_SLIP_START;
                }
                if self.t >= stops[stop_index] {
                    stop_index = (stop_index + 1).min(stops.len() - 1);
                }
            } else if passes_end {
                // The end inside this step: the samples and the state there from its dense output.
                self.record_until(t, h_try, t_final);
                if touching {
                    self.contact_time_s += t_final - t.max(counted_from);
                }
                let theta = (t_final - t) / h_try;
                if theta >= 1.0 {
                    std::mem::swap(&mut self.y, &mut self.y1);
                } else {
                    let model = &mut self.model;
                    self.stepper.prepare_dense(&mut |tt, yy, dd| model.derivatives(tt, yy, dd));
                    self.stepper.dense(theta, &mut self.y);
                }
                self.t = t_final;
                if let Some(reason) = watch.step(&self.model, self.t, &self.y) {
                    self.stats.stop_reason = reason;
                }
                break;
            } else {
                let t_new = if lands_on_stop { t_stop } else { t + h_try };
                if short {
                    self.segment.covered_s += t_new - t;
                    if self.segment.covered_s >= HAND_BACK * self.control.h_s {
                        self.segment.short_next = false;
                        self.control.h_s = self.control.h_s.min(LONG_AFTER_SHORT * self.segment.short.h_s);
                    }
                }
                self.record_until(t, h_try, t_new);
                if touching {
                    self.contact_time_s += (t_new - t.max(counted_from)).max(0.0);
                }
                self.t = t_new;
                std::mem::swap(&mut self.y, &mut self.y1);
                std::mem::swap(&mut self.f, &mut self.f1);
                self.detector.advance();
                if self.t >= stops[stop_index] {
                    stop_index = (stop_index + 1).min(stops.len() - 1);
                }
            }
            if self.t >= self.next_drive_event_s {
                self.drive_events(observer);
            }
            if !S::ADAPTIVE {
                self.control.h_s = solver.fixed_step_s;
            }
            if let Some(reason) = watch.step(&self.model, self.t, &self.y) {
                self.stats.stop_reason = reason;
                break;
            }
            let chunk = self.options.chunk_samples;
            if chunk > 0
                && self.recording.len() >= chunk
                && !observer.chunk(self.recording.take_samples(chunk + CHUNK_SLACK))
            {
                error = Some(SimulationError::Interrupted { t_s: self.t });
                break;
            }
        }
        if error.is_some() {
            self.stats.stop_reason = StopReason::Failed;
        }
        self.stats.rhs_evaluations = self.model.rhs_evaluations;
        self.stats.jams = self.model.law.jams();
        let audit = EnergyAudit::at(&self.model, self.t, &self.y, &audit_start);
        let totals = RunTotals {
            t_start_s: t_start,
            t_end_s: self.t,
            hop_count: self.hop_count,
            contact_time_s: self.contact_time_s,
            watched: watch.watched,
        };
        // A run that reached its end goes on from before the step that passed it; one that
        // stopped otherwise (a stop, an error, an interruption) from where it stopped.
        let mut final_state = match before_end {
            Some(s) if error.is_none() && self.stats.stop_reason == StopReason::Duration => s,
            _ => self.hybrid_state(energy_reference),
        };
        final_state.recorded_until_s = self.t;
        let summary =
            Summary::from_run(&self.recording, &y_start, &self.y, totals, audit, params.stops.escape_speed_m_s);
        Run {
            event_log: self.event_log,
            recording: self.recording,
            summary,
            stats: self.stats,
            error,
            z0_m: y_start[idx::Z],
            start,
            law: self.model.law.kind(),
            y_end: self.y,
            final_state,
        }
    }
}

/// The first sample index k with k / rate_hz > t_s.
fn first_sample_after(t_s: f64, rate_hz: f64) -> u64 {
    let mut k = (t_s * rate_hz).floor().max(0.0) as u64;
    while k as f64 / rate_hz <= t_s {
        k += 1;
    }
    while k > 0 && (k - 1) as f64 / rate_hz > t_s {
        k -= 1;
    }
    k
}

/// A sample at (t, y): the model evaluated there where the recording needs it, then recorded.
fn sample(model: &mut Model, recording: &mut Recording, derivative: &mut [f64], t_s: f64, y: &[f64]) {
    if recording.needs_evaluation(&model.law) {
        model.derivatives(t_s, y, derivative);
    }
    recording.push(model, t_s, y, derivative);
}

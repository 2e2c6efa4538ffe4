//! Step-size control apart from the method and the model: Hairer's rule that accepts or rejects
//! an attempted step by its scaled error and chooses the next step (*Solving ODEs I*, §II.4,
//! and the PI controller of DOPRI5 and DOP853).

use super::Stepper;

/// The step controller's memory between steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepState {
    /// The next step the controller will try (s); 0: choose one afresh (Hairer's starting step).
    pub h_s: f64,
    /// The last accepted step's scaled error (PI control's memory).
    pub err_previous: f64,
    /// Whether the last attempt was rejected.
    pub rejected_last: bool,
}

impl Default for StepState {
    fn default() -> Self {
        StepState { h_s: 0.0, err_previous: 1e-4, rejected_last: false }
    }
}

/// The segmented integrator's memory (`integrate::Segmented`): the short method's controller,
/// whether it takes the next step, and how far its steps have reached since the last switch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SegmentState {
    pub short: StepState,
    pub short_next: bool,
    pub covered_s: f64,
}

/// A method's step-control constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRule {
    /// The step-size exponent is 1/(error_order + 1).
    pub error_order: u32,
    /// PI coefficient β (0: the elementary controller).
    pub pi_beta: f64,
    /// Bounds of h_new/h.
    pub min_factor: f64,
    pub max_factor: f64,
}

/// What became of an attempted step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Accepted,
    Rejected,
}

/// The safety factor on every new step.
const SAFETY: f64 = 0.9;

impl StepRule {
    pub fn of<S: Stepper>() -> Self {
        StepRule {
            error_order: S::ERROR_ORDER,
            pi_beta: S::PI_BETA,
            min_factor: S::MIN_FACTOR,
            max_factor: S::MAX_FACTOR,
        }
    }

    /// Judge a step of `h_try` with scaled error `error` (≤ 1 to accept; ∞ or NaN: a non-finite
    /// state) and write the next step into `memory`. `lands_on_stop`: a stop clipped the step,
    /// so the next keeps the longer step the controller wanted before.
    pub fn judge(&self, memory: &mut StepState, h_try: f64, error: f64, lands_on_stop: bool) -> Verdict {
        let exponent = 1.0 / (self.error_order as f64 + 1.0);
        if !(error <= 1.0) {
            let shrink = if error.is_finite() {
                (SAFETY * error.powf(-exponent)).clamp(self.min_factor, 1.0)
            } else {
                self.min_factor
            };
            memory.h_s = h_try * shrink;
            memory.rejected_last = true;
            return Verdict::Rejected;
        }
        // Hairer's PI control for the next step.
        let beta = self.pi_beta;
        let fac = (error.max(1e-10).powf(exponent - 0.75 * beta) / memory.err_previous.powf(beta) / SAFETY)
            .clamp(1.0 / self.max_factor, 1.0 / self.min_factor);
        let mut h_next = h_try / fac;
        if memory.rejected_last {
            h_next = h_next.min(h_try);
        }
        memory.err_previous = error.max(1e-4);
        memory.rejected_last = false;
        memory.h_s = if lands_on_stop { h_next.max(memory.h_s) } else { h_next };
        Verdict::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{Dop853, Dopri5};

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-15 * b.abs()
    }

    #[test]
    fn dop853_accepts_below_one_and_grows_the_step_by_the_eighth_root() {
        let rule = StepRule::of::<Dop853<17>>();
        let mut m = StepState::default();
        // h/(0.5^(1/8)/0.9): β = 0, so the memory of the last error does not enter.
        assert_eq!(rule.judge(&mut m, 1e-3, 0.5, false), Verdict::Accepted);
        assert!(close(m.h_s, 9.81456959398732e-4), "{}", m.h_s);
        assert_eq!((m.err_previous, m.rejected_last), (0.5, false));
        // A tiny error grows the step by the largest factor, 6.
        rule.judge(&mut m, 1e-3, 1e-20, false);
        assert!(close(m.h_s, 6e-3), "{}", m.h_s);
        assert_eq!(m.err_previous, 1e-4);
    }

    #[test]
    fn dop853_rejects_above_one_and_does_not_grow_the_step_after() {
        let rule = StepRule::of::<Dop853<17>>();
        let mut m = StepState::default();
        // 0.9·2^(−1/8) of the step.
        assert_eq!(rule.judge(&mut m, 1e-3, 2.0, false), Verdict::Rejected);
        assert!(close(m.h_s, 8.253036388842042e-4), "{}", m.h_s);
        assert!(m.rejected_last);
        // The next accepted step, even with a tiny error, keeps at most the step it tried.
        assert_eq!(rule.judge(&mut m, 8e-4, 1e-20, false), Verdict::Accepted);
        assert_eq!(m.h_s, 8e-4);
        assert!(!m.rejected_last);
        // A non-finite state shrinks by the smallest factor, 1/3.
        assert_eq!(rule.judge(&mut m, 9e-4, f64::NAN, false), Verdict::Rejected);
        assert!(close(m.h_s, 3e-4), "{}", m.h_s);
    }

    #[test]
    fn dopri5_pi_rule_weighs_the_last_error() {
        let rule = StepRule::of::<Dopri5>();
        let mut m = StepState { h_s: 0.0, err_previous: 1e-2, rejected_last: false };
        // fac = 0.5^(1/5 − 0.75·0.04) / 0.01^0.04 / 0.9 = 1.18736.
        rule.judge(&mut m, 1e-3, 0.5, false);
        assert!(close(m.h_s, 8.422045991422387e-4), "{}", m.h_s);
        // A stop that clipped the step keeps the longer step wanted before.
        let mut clipped = StepState { h_s: 5e-3, err_previous: 1e-2, rejected_last: false };
        rule.judge(&mut clipped, 1e-3, 0.5, true);
        assert_eq!(clipped.h_s, 5e-3);
    }
}

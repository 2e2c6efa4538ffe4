//! The segmented integrator: DOP853 on the long steps of a run, DOPRI5 on the short segments
//! between switches (docs/numerics.md, "An event-driven integrator"). On the default robot the
//! step DOP853 would take is 200 µs where the switches come 18 µs apart (medians): its 12
//! stages and 3 dense-output stages are spent on a step of which one tenth is kept. DOPRI5 takes
//! 6 stages a step and its dense output none, so a segment shorter than its step costs 6
//! evaluations instead of 15. Which method takes the next step is the driver's choice
//! (`Stepper::select_short`); each keeps its own step-control memory.

use super::{Dop853, Dopri5, ErrorScale, StepRule, Stepper};

pub struct Segmented<const N: usize> {
    long: Dop853<N>,
    short: Dopri5<N>,
    /// Whether the last (and next) attempt is DOPRI5's.
    short_active: bool,
}

impl<const N: usize> Segmented<N> {
    pub fn new(dimension: usize) -> Self {
        Segmented { long: Dop853::new(dimension), short: Dopri5::new(dimension), short_active: false }
    }
}

/// One call on the active method.
macro_rules! active {
    ($self:ident, $m:ident => $body:expr) => {
        if $self.short_active {
            let $m = &mut $self.short;
            $body
        } else {
            let $m = &mut $self.long;
            $body
        }
    };
}

impl<const N: usize> Stepper for Segmented<N> {
    // The long method's constants: the run's first step is chosen for it.
    const ORDER: u32 = <Dop853<N> as Stepper>::ORDER;
    const ADAPTIVE: bool = true;
    const ERROR_ORDER: u32 = <Dop853<N> as Stepper>::ERROR_ORDER;
    const PI_BETA: f64 = <Dop853<N> as Stepper>::PI_BETA;
    const MIN_FACTOR: f64 = <Dop853<N> as Stepper>::MIN_FACTOR;
    const MAX_FACTOR: f64 = <Dop853<N> as Stepper>::MAX_FACTOR;
    const SEGMENTED: bool = true;

    fn select_short(&mut self, short: bool) {
        self.short_active = short;
    }

    fn rule(&self) -> StepRule {
        if self.short_active {
            StepRule::of::<Dopri5<N>>()
        } else {
            StepRule::of::<Dop853<N>>()
        }
    }

    fn attempt<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        rhs: &mut F,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        y1: &mut [f64],
        f1: &mut [f64],
    ) {
        active!(self, m => m.attempt(rhs, t, y, f0, h, y1, f1))
    }

    fn error(&self, rtol: f64, atol: f64, scale: &[ErrorScale]) -> f64 {
        if self.short_active {
            self.short.error(rtol, atol, scale)
        } else {
            self.long.error(rtol, atol, scale)
        }
    }

    fn prepare_dense<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, rhs: &mut F) {
        active!(self, m => m.prepare_dense(rhs))
    }

    fn dense(&self, theta: f64, out: &mut [f64]) {
        if self.short_active {
            self.short.dense(theta, out)
        } else {
            self.long.dense(theta, out)
        }
    }

    fn dense_components(&self, theta: f64, indices: &[usize], out: &mut [f64]) {
        if self.short_active {
            self.short.dense_components(theta, indices, out)
        } else {
            self.long.dense_components(theta, indices, out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = −y from (1, 0).
    fn oscillator(_t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }

    /// One step of 0.3 from (1, 0): the new state and derivative, the error, the midpoint.
    fn one_step<S: Stepper>(m: &mut S) -> ([f64; 2], [f64; 2], f64, [f64; 2]) {
        let (y0, mut f0) = ([1.0, 0.0], [0.0; 2]);
        oscillator(0.0, &y0, &mut f0);
        let (mut y1, mut f1, mut mid) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        m.attempt(&mut oscillator, 0.0, &y0, &f0, 0.3, &mut y1, &mut f1);
        m.prepare_dense(&mut oscillator);
        m.dense(0.5, &mut mid);
        (y1, f1, m.error(1e-8, 1e-10, &[ErrorScale::Relative; 2]), mid)
    }

    /// Each selection is exactly its method: same step, same error, same dense output.
    #[test]
    fn a_selected_method_is_that_method() {
        for short in [false, true] {
            let mut seg = Segmented::<2>::new(2);
            seg.select_short(short);
            let got = one_step(&mut seg);
            let want = if short { one_step(&mut Dopri5::<2>::new(2)) } else { one_step(&mut Dop853::<2>::new(2)) };
            assert_eq!(got, want, "short = {short}");
            assert_eq!(seg.rule().error_order, if short { 4 } else { 7 });
            // The midpoint against cos(0.15): DOPRI5's 4th-order interpolant to 1e-6 at h = 0.3,
            // DOP853's 7th-order one to 1e-9.
            let bound = if short { 1e-6 } else { 1e-9 };
            assert!((got.3[0] - 0.15f64.cos()).abs() < bound, "short = {short}: {}", got.3[0]);
        }
    }
}

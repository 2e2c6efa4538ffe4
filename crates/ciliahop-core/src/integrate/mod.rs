//! One-step methods with dense output. They know nothing of the model: a right-hand side is any
//! `FnMut(t, &y, &mut dy)`, so the same code is tested on problems with exact solutions.

pub mod dop853;
pub mod dopri5;
pub mod rk4;
pub mod segmented;
pub mod step_control;

pub use dop853::Dop853;
pub use dopri5::Dopri5;
pub use rk4::Rk4;
pub use segmented::Segmented;
pub use step_control::{SegmentState, StepRule, Verdict};

/// A Runge–Kutta method that attempts one step and then interpolates within it. The state's
/// length is fixed at construction (`new(dimension)`): it follows the contact law.
pub trait Stepper {
    /// Order of the propagated solution.
    const ORDER: u32;
    /// Whether the method estimates its error (and so may adapt its step).
    const ADAPTIVE: bool;
    /// Order of the error estimate: the step-size exponent is 1/(ERROR_ORDER + 1).
    const ERROR_ORDER: u32;
    /// Step control: PI coefficient β and the bounds of h_new/h.
    const PI_BETA: f64;
    const MIN_FACTOR: f64;
    const MAX_FACTOR: f64;
    /// Whether it holds a second, lower-order method for short segments (`select_short`).
    const SEGMENTED: bool = false;

    /// Choose the method of the next attempt: the short segments' (true) or the long steps'.
    fn select_short(&mut self, _short: bool) {}

    /// The step-control constants of the method the next attempt uses.
    fn rule(&self) -> StepRule
    where
        Self: Sized,
    {
        StepRule::of::<Self>()
    }

    /// Attempt a step of size `h` from (t, y) with f0 = f(t, y). Writes the new state to `y1`
    /// and its derivative f(t + h, y1) to `f1`; the last right-hand-side evaluation is always
    /// that one, so that the caller can read what it left behind.
    #[allow(clippy::too_many_arguments)]
    fn attempt<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        rhs: &mut F,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        y1: &mut [f64],
        f1: &mut [f64],
    );

    /// The scaled error of the last attempt (≤ 1 to accept), SciPy's norm (see `error_norm`).
    fn error(&self, rtol: f64, atol: f64, scale: &[ErrorScale]) -> f64;

    /// Extra stages the dense output needs, if any; call before `dense` in each step.
    fn prepare_dense<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, _rhs: &mut F) {}

    /// The state at t + θh, θ ∈ [0, 1], of the last attempted step.
    fn dense(&self, theta: f64, out: &mut [f64]);

    /// Only the components `indices` of `dense` (the others of `out` are left as they are):
    /// event functions that read a few components locate cheaply.
    fn dense_components(&self, theta: f64, indices: &[usize], out: &mut [f64]) {
        let mut all = out.to_vec();
        self.dense(theta, &mut all);
        for &n in indices {
            out[n] = all[n];
        }
    }
}

/// The per-component scale atol + rtol·|y| of SciPy's norm (0 for ignored components).
#[inline]
pub fn tolerance_scale(y0: f64, y1: f64, rtol: f64, atol: f64, scale: ErrorScale) -> Option<f64> {
    match scale {
        ErrorScale::Ignore => None,
        ErrorScale::Relative => Some(atol + rtol * y0.abs().max(y1.abs())),
        ErrorScale::Fixed(m) => Some(atol + rtol * m),
    }
}

/// SciPy's error norm: RMS of e_k / (atol + rtol·max(|y0_k|, |y1_k|)) over the components that
/// take part; `ErrorScale::Fixed(m)` puts m in place of the magnitude (for an angle whose size
/// carries no meaning).
pub fn error_norm(err: &[f64], y0: &[f64], y1: &[f64], rtol: f64, atol: f64, scale: &[ErrorScale]) -> f64 {
    let mut sum = 0.0;
    let mut count = 0usize;
    for k in 0..err.len() {
        if let Some(sc) = tolerance_scale(y0[k], y1[k], rtol, atol, scale[k]) {
            let r = err[k] / sc;
            sum += r * r;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}

/// How a component enters the error norm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ErrorScale {
    Relative,
    Fixed(f64),
    Ignore,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = −y, y(0) = 1, y'(0) = 0 → y = cos t: a smooth problem with an exact answer.
    fn oscillator(_t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }

    fn fixed_step_error<S: Stepper>(stepper: &mut S, steps: usize, t_end: f64) -> (f64, f64) {
        let h = t_end / steps as f64;
        let mut rhs = oscillator;
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut f = [0.0; 2];
        rhs(t, &y, &mut f);
        let (mut y1, mut f1) = ([0.0; 2], [0.0; 2]);
        let mut dense_err: f64 = 0.0;
        for _ in 0..steps {
            stepper.attempt(&mut rhs, t, &y, &f, h, &mut y1, &mut f1);
            stepper.prepare_dense(&mut rhs);
            // Dense output at the middle of each step against the exact solution.
            let mut mid = [0.0; 2];
            stepper.dense(0.5, &mut mid);
            dense_err = dense_err.max((mid[0] - (t + 0.5 * h).cos()).abs());
            t += h;
            y = y1;
            f = f1;
        }
        ((y[0] - t_end.cos()).abs(), dense_err)
    }

    /// Slope of log(error) against log(h) by least squares.
    fn observed_order(errors: &[(f64, f64)]) -> f64 {
        let n = errors.len() as f64;
        let (sx, sy) = errors.iter().fold((0.0, 0.0), |(a, b), &(h, e)| (a + h.ln(), b + e.ln()));
        let (mx, my) = (sx / n, sy / n);
        let (num, den) = errors
            .iter()
            .fold((0.0, 0.0), |(a, b), &(h, e)| (a + (h.ln() - mx) * (e.ln() - my), b + (h.ln() - mx).powi(2)));
        num / den
    }

    fn check_orders<S: Stepper>(mut make: impl FnMut() -> S, want: f64, want_dense: f64) {
        let t_end = 4.0;
        let mut global = vec![];
        let mut dense = vec![];
        for steps in [20, 40, 80, 160] {
            let (e, d) = fixed_step_error(&mut make(), steps, t_end);
            global.push((t_end / steps as f64, e));
            dense.push((t_end / steps as f64, d));
        }
        let order = observed_order(&global);
        let dense_order = observed_order(&dense);
        assert!((order - want).abs() < 0.25, "global order {order}, want {want}");
        assert!(dense_order > want_dense - 0.3, "dense order {dense_order}, want ≥ {want_dense}");
    }

    #[test]
    fn dopri5_converges_at_fifth_order_and_interpolates_at_fourth() {
        // The dense output's local error is O(h^5), so its global-in-the-step error shows order ≥ 4.
        check_orders(|| Dopri5::<2>::new(2), 5.0, 4.0);
    }

    #[test]
    fn dop853_converges_at_eighth_order_and_interpolates_at_seventh() {
        // Coarser steps: at 8th order the finest errors would reach round-off.
        let t_end = 4.0;
        let mut global = vec![];
        let mut dense = vec![];
        for steps in [4, 6, 8, 12] {
            let (e, d) = fixed_step_error(&mut Dop853::<2>::new(2), steps, t_end);
            global.push((t_end / steps as f64, e));
            dense.push((t_end / steps as f64, d));
        }
        let order = observed_order(&global);
        assert!((order - 8.0).abs() < 0.6, "global order {order}");
        assert!(observed_order(&dense) > 6.5, "dense order {}", observed_order(&dense));
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Cubic Hermite interpolation: local O(h^4), so order ≥ 3.
        check_orders(|| Rk4::new(2), 4.0, 3.0);
    }

    #[test]
    fn dopri5_error_estimate_is_of_fourth_order() {
        let mut s = Dopri5::<2>::new(2);
        let mut rhs = oscillator;
        let mut f = [0.0; 2];
        rhs(0.0, &[1.0, 0.0], &mut f);
        let mut est = vec![];
        let scale = [ErrorScale::Fixed(0.0); 2];
        for h in [0.4, 0.2, 0.1, 0.05] {
            let (mut y1, mut f1) = ([0.0; 2], [0.0; 2]);
            s.attempt(&mut rhs, 0.0, &[1.0, 0.0], &f, h, &mut y1, &mut f1);
            est.push((h, s.error(0.0, 1.0, &scale)));
        }
        // The embedded estimate is the local error of the 4th-order solution: O(h^5).
        assert!((observed_order(&est) - 5.0).abs() < 0.3, "{}", observed_order(&est));
    }
}

//! One-step methods with dense output. They know nothing of the model: a right-hand side is any
//! `FnMut(t, &y, &mut dy)`, so the same code is tested on problems with exact solutions.

pub mod dopri5;
pub mod rk4;

pub use dopri5::Dopri5;
pub use rk4::Rk4;

/// A Runge–Kutta method that attempts one step and then interpolates within it.
pub trait Stepper<const N: usize> {
    /// Order of the propagated solution.
    const ORDER: u32;
    /// Whether the method estimates its error (and so may adapt its step).
    const ADAPTIVE: bool;

    /// Attempt a step of size `h` from (t, y) with f0 = f(t, y). Writes the new state to `y1`,
    /// its derivative f(t + h, y1) to `f1` (the last evaluation is always there, so that the
    /// caller can read what it left behind), and the local error estimate to `err`.
    fn attempt<F: FnMut(f64, &[f64; N], &mut [f64; N])>(
        &mut self,
        rhs: &mut F,
        t: f64,
        y: &[f64; N],
        f0: &[f64; N],
        h: f64,
        y1: &mut [f64; N],
        f1: &mut [f64; N],
        err: &mut [f64; N],
    );

    /// The state at t + θh, θ ∈ [0, 1], of the last attempted step.
    fn dense(&self, theta: f64, out: &mut [f64; N]);
}

/// SciPy's error norm: RMS of e_k / (atol + rtol·max(|y0_k|, |y1_k|)) over the components with
/// a positive `weight`; a weight above 1 replaces max(|y0|, |y1|) by that fixed magnitude
/// (for angles whose size carries no meaning), 0 leaves the component out.
pub fn error_norm<const N: usize>(
    err: &[f64; N],
    y0: &[f64; N],
    y1: &[f64; N],
    rtol: f64,
    atol: f64,
    scale: &[ErrorScale; N],
) -> f64 {
    let mut sum = 0.0;
    let mut count = 0usize;
    for k in 0..N {
        let magnitude = match scale[k] {
            ErrorScale::Ignore => continue,
            ErrorScale::Relative => y0[k].abs().max(y1[k].abs()),
            ErrorScale::Fixed(m) => m,
        };
        let r = err[k] / (atol + rtol * magnitude);
        sum += r * r;
        count += 1;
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
    fn oscillator(_t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }

    fn fixed_step_error<S: Stepper<2>>(stepper: &mut S, steps: usize, t_end: f64) -> (f64, f64) {
        let h = t_end / steps as f64;
        let mut rhs = oscillator;
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut f = [0.0; 2];
        rhs(t, &y, &mut f);
        let (mut y1, mut f1, mut e) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        let mut dense_err: f64 = 0.0;
        for _ in 0..steps {
            stepper.attempt(&mut rhs, t, &y, &f, h, &mut y1, &mut f1, &mut e);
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

    fn check_orders<S: Stepper<2>>(mut make: impl FnMut() -> S, want: f64, want_dense: f64) {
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
        check_orders(Dopri5::<2>::new, 5.0, 4.0);
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        // Cubic Hermite interpolation: local O(h^4), so order ≥ 3.
        check_orders(Rk4::<2>::new, 4.0, 3.0);
    }

    #[test]
    fn dopri5_error_estimate_is_of_fourth_order() {
        let mut s = Dopri5::<2>::new();
        let mut rhs = oscillator;
        let mut f = [0.0; 2];
        rhs(0.0, &[1.0, 0.0], &mut f);
        let mut est = vec![];
        for h in [0.4, 0.2, 0.1, 0.05] {
            let (mut y1, mut f1, mut e) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            s.attempt(&mut rhs, 0.0, &[1.0, 0.0], &f, h, &mut y1, &mut f1, &mut e);
            est.push((h, e[0].abs().max(e[1].abs())));
        }
        // The embedded estimate is the local error of the 4th-order solution: O(h^5).
        assert!((observed_order(&est) - 5.0).abs() < 0.3, "{}", observed_order(&est));
    }
}

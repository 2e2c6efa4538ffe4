//! The classical fourth-order Runge–Kutta method at a fixed step, with cubic Hermite dense
//! output: a simple, independent reference for the adaptive method.

use super::{ErrorScale, Stepper};

pub struct Rk4<const N: usize> {
    y0: [f64; N],
    f0: [f64; N],
    y1: [f64; N],
    f1: [f64; N],
    h: f64,
}

impl<const N: usize> Rk4<N> {
    pub fn new() -> Self {
        Rk4 { y0: [0.0; N], f0: [0.0; N], y1: [0.0; N], f1: [0.0; N], h: 0.0 }
    }
}

impl<const N: usize> Default for Rk4<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Stepper<N> for Rk4<N> {
    const ORDER: u32 = 4;
    const ADAPTIVE: bool = false;
    const ERROR_ORDER: u32 = 4;
    const PI_BETA: f64 = 0.0;
    const MIN_FACTOR: f64 = 1.0;
    const MAX_FACTOR: f64 = 1.0;

    fn attempt<F: FnMut(f64, &[f64; N], &mut [f64; N])>(
        &mut self,
        rhs: &mut F,
        t: f64,
        y: &[f64; N],
        f0: &[f64; N],
        h: f64,
        y1: &mut [f64; N],
        f1: &mut [f64; N],
    ) {
        let mut stage = [0.0; N];
        let (mut k2, mut k3, mut k4) = ([0.0; N], [0.0; N], [0.0; N]);
        for n in 0..N {
            stage[n] = y[n] + 0.5 * h * f0[n];
        }
        rhs(t + 0.5 * h, &stage, &mut k2);
        for n in 0..N {
            stage[n] = y[n] + 0.5 * h * k2[n];
        }
        rhs(t + 0.5 * h, &stage, &mut k3);
        for n in 0..N {
            stage[n] = y[n] + h * k3[n];
        }
        rhs(t + h, &stage, &mut k4);
        for n in 0..N {
            y1[n] = y[n] + h / 6.0 * (f0[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]);
        }
        // The next step's first stage, evaluated here so that callers see f at the new point.
        rhs(t + h, y1, f1);
        self.y0 = *y;
        self.f0 = *f0;
        self.y1 = *y1;
        self.f1 = *f1;
        self.h = h;
    }

    fn error(&self, _rtol: f64, _atol: f64, _scale: &[ErrorScale; N]) -> f64 {
        0.0
    }

    fn dense(&self, theta: f64, out: &mut [f64; N]) {
        let (t2, t3) = (theta * theta, theta * theta * theta);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + theta;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        for n in 0..N {
            out[n] = h00 * self.y0[n] + h10 * self.h * self.f0[n] + h01 * self.y1[n] + h11 * self.h * self.f1[n];
        }
    }
}

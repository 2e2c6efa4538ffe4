//! The classical fourth-order Runge–Kutta method at a fixed step, with cubic Hermite dense
//! output: a simple, independent reference for the adaptive method.

use super::{ErrorScale, Stepper};

pub struct Rk4 {
    y0: Vec<f64>,
    f0: Vec<f64>,
    y1: Vec<f64>,
    f1: Vec<f64>,
    stage: Vec<f64>,
    k: [Vec<f64>; 3],
    h: f64,
}

impl Rk4 {
    pub fn new(dimension: usize) -> Self {
        let zeros = || vec![0.0; dimension];
        Rk4 {
            y0: zeros(),
            f0: zeros(),
            y1: zeros(),
            f1: zeros(),
            stage: zeros(),
            k: [zeros(), zeros(), zeros()],
            h: 0.0,
        }
    }
}

impl Stepper for Rk4 {
    const ORDER: u32 = 4;
    const ADAPTIVE: bool = false;
    const ERROR_ORDER: u32 = 4;
    const PI_BETA: f64 = 0.0;
    const MIN_FACTOR: f64 = 1.0;
    const MAX_FACTOR: f64 = 1.0;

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
        let dim = y.len();
        let [k2, k3, k4] = &mut self.k;
        let stage = &mut self.stage;
        for n in 0..dim {
            stage[n] = y[n] + 0.5 * h * f0[n];
        }
        rhs(t + 0.5 * h, stage, k2);
        for n in 0..dim {
            stage[n] = y[n] + 0.5 * h * k2[n];
        }
        rhs(t + 0.5 * h, stage, k3);
        for n in 0..dim {
            stage[n] = y[n] + h * k3[n];
        }
        rhs(t + h, stage, k4);
        for n in 0..dim {
            y1[n] = y[n] + h / 6.0 * (f0[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]);
        }
        // The next step's first stage, evaluated here so that callers see f at the new point.
        rhs(t + h, y1, f1);
        self.y0.copy_from_slice(y);
        self.f0.copy_from_slice(f0);
        self.y1.copy_from_slice(y1);
        self.f1.copy_from_slice(f1);
        self.h = h;
    }

    fn error(&self, _rtol: f64, _atol: f64, _scale: &[ErrorScale]) -> f64 {
        0.0
    }

    fn dense(&self, theta: f64, out: &mut [f64]) {
        let (t2, t3) = (theta * theta, theta * theta * theta);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + theta;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        for n in 0..self.y0.len() {
            out[n] = h00 * self.y0[n] + h10 * self.h * self.f0[n] + h01 * self.y1[n] + h11 * self.h * self.f1[n];
        }
    }
}

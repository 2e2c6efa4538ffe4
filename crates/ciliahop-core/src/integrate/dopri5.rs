//! Dormand–Prince 5(4) (Dormand & Prince 1980) with the 4th-order continuous extension of
//! Shampine (1986), as in Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.5 and II.6 (DOPRI5).

use super::{tolerance_scale, ErrorScale, Stepper};

/// Nodes c_i.
pub const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Coupling coefficients a_ij (row i uses the first i entries).
pub const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];

/// 5th-order weights (equal to the last row of A: first same as last).
pub const B: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];

/// b − b̂: the difference to the embedded 4th-order weights.
pub const E: [f64; 7] =
    [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];

/// Shampine's dense-output coefficients (DOPRI5's d_i).
pub const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// DOPRI5 on states of up to `N` components (the stage buffers inline, as DOP853's); the
/// arithmetic runs over the run's dimension only, in the same order at every size.
pub struct Dopri5<const N: usize = 16> {
    dim: usize,
    /// The 7 stages; k[6] = f(y1).
    k: [[f64; N]; 7],
    y0: [f64; N],
    y1: [f64; N],
    stage: [f64; N],
    h: f64,
    /// Shampine's fifth interpolation term h Σ d_j k_j of the last step, once computed.
    dense_term: [f64; N],
    dense_ready: bool,
}

impl<const N: usize> Dopri5<N> {
    pub fn new(dimension: usize) -> Self {
        assert!(dimension <= N, "DOPRI5<{N}> cannot hold {dimension} components");
        Dopri5 {
            dim: dimension,
            k: [[0.0; N]; 7],
            y0: [0.0; N],
            y1: [0.0; N],
            stage: [0.0; N],
            h: 0.0,
            dense_term: [0.0; N],
            dense_ready: false,
        }
    }

    /// Component n of the dense output at θ.
    #[inline(always)]
    fn interpolate(&self, theta: f64, n: usize) -> f64 {
        debug_assert!(self.dense_ready, "prepare_dense must run before dense");
        let th1 = 1.0 - theta;
        let r2 = self.y1[n] - self.y0[n];
        let r3 = self.h * self.k[0][n] - r2;
        let r4 = r2 - self.h * self.k[6][n] - r3;
        self.y0[n] + theta * (r2 + th1 * (r3 + theta * (r4 + th1 * self.dense_term[n])))
    }
}

impl<const N: usize> Stepper for Dopri5<N> {
    const ORDER: u32 = 5;
    const ADAPTIVE: bool = true;
    const ERROR_ORDER: u32 = 4;
    const PI_BETA: f64 = 0.04;
    const MIN_FACTOR: f64 = 0.2;
    const MAX_FACTOR: f64 = 10.0;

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
        let dim = self.dim;
        self.k[0][..dim].copy_from_slice(f0);
        for i in 1..7 {
            for n in 0..dim {
                let mut acc = 0.0;
                for j in 0..i {
                    acc += A[i][j] * self.k[j][n];
                }
                self.stage[n] = y[n] + h * acc;
            }
            rhs(t + C[i] * h, &self.stage[..dim], &mut self.k[i][..dim]);
        }
        // Stage 7 sits at y1 (FSAL): its derivative is f1.
        y1.copy_from_slice(&self.stage[..dim]);
        f1.copy_from_slice(&self.k[6][..dim]);
        self.y0[..dim].copy_from_slice(y);
        self.y1[..dim].copy_from_slice(y1);
        self.h = h;
        self.dense_ready = false;
    }

    fn error(&self, rtol: f64, atol: f64, scale: &[ErrorScale]) -> f64 {
        let mut sum = 0.0;
        let mut count = 0usize;
        for n in 0..self.dim {
            if let Some(sc) = tolerance_scale(self.y0[n], self.y1[n], rtol, atol, scale[n]) {
                let mut acc = 0.0;
                for j in 0..7 {
                    acc += E[j] * self.k[j][n];
                }
                let r = self.h * acc / sc;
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

    /// Shampine's interpolant needs no stage beyond the seven: only its sums, once a step.
    fn prepare_dense<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, _rhs: &mut F) {
        if self.dense_ready {
            return;
        }
        for n in 0..self.dim {
            let mut r5 = 0.0;
            for j in 0..7 {
                r5 += D[j] * self.k[j][n];
            }
            self.dense_term[n] = r5 * self.h;
        }
        self.dense_ready = true;
    }

    fn dense(&self, theta: f64, out: &mut [f64]) {
        for (n, o) in out.iter_mut().enumerate().take(self.dim) {
            *o = self.interpolate(theta, n);
        }
    }

    fn dense_components(&self, theta: f64, indices: &[usize], out: &mut [f64]) {
        for &n in indices {
            out[n] = self.interpolate(theta, n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableau_invariants() {
        for i in 0..7 {
            let row: f64 = A[i].iter().sum();
            assert!((row - C[i]).abs() < 1e-15, "row {i}: Σa = {row}, c = {}", C[i]);
        }
        assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!(E.iter().sum::<f64>().abs() < 1e-15);
        assert!(D.iter().sum::<f64>().abs() < 1e-12);
        // Order conditions Σ b_i c_i^(q−1) = 1/q for q ≤ 5.
        for q in 1..=5 {
            let s: f64 = (0..7).map(|i| B[i] * C[i].powi(q - 1)).sum();
            assert!((s - 1.0 / q as f64).abs() < 1e-14, "q = {q}: {s}");
        }
    }

    /// y_k' = −λ_k y_k, λ_k = 1 + k/80: ten steps of 0.1 on 17 components in the size N.
    fn decay_run<const N: usize>() -> (Vec<f64>, Vec<f64>, f64) {
        let dimension = 17;
        let mut rhs = |_t: f64, y: &[f64], dy: &mut [f64]| {
            for (k, (d, v)) in dy.iter_mut().zip(y).enumerate() {
                *d = -(1.0 + k as f64 / 80.0) * v;
            }
        };
        let mut s = Dopri5::<N>::new(dimension);
        let (mut y, mut f) = (vec![1.0; dimension], vec![0.0; dimension]);
        rhs(0.0, &y, &mut f);
        let (mut y1, mut f1, mut mid) = (vec![0.0; dimension], vec![0.0; dimension], vec![0.0; dimension]);
        let mut err = 0.0;
        for step in 0..10 {
            s.attempt(&mut rhs, 0.1 * step as f64, &y, &f, 0.1, &mut y1, &mut f1);
            err = s.error(1e-6, 1e-9, &[ErrorScale::Relative; 17]);
            s.prepare_dense(&mut rhs);
            s.dense(0.5, &mut mid);
            std::mem::swap(&mut y, &mut y1);
            std::mem::swap(&mut f, &mut f1);
        }
        (y, mid, err)
    }

    /// Every size `simulate` compiles holds a 17-component state with the arithmetic of the
    /// size that fits it exactly, and integrates it to 5th order.
    #[test]
    fn every_compiled_size_integrates_its_state_alone() {
        let exact = decay_run::<17>();
        for (k, v) in exact.0.iter().enumerate() {
            let want = (-(1.0 + k as f64 / 80.0)).exp();
            assert!((v - want).abs() < 1e-8, "y[{k}] = {v}, exact {want}");
        }
        assert_eq!(decay_run::<25>(), exact);
        assert_eq!(decay_run::<33>(), exact);
        assert_eq!(decay_run::<81>(), exact);
    }
}

//! DOP853: the explicit Runge–Kutta method of order 8 of Dormand & Prince (1981) with the
//! error estimator "5(3)" and the 7th-order dense output of Hairer, Nørsett & Wanner,
//! *Solving ODEs I*, §II.10 (the coefficients of their code DOP853, also used by SciPy).

use super::{tolerance_scale, ErrorScale, Stepper};

const STAGES: usize = 12;
const EXTENDED: usize = 16;

/// Nodes c_i of the 12 stages and the 3 extra stages of the dense output.
pub const C: [f64; EXTENDED] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];

/// Nonzero a_ij as (i, j, a_ij); row 12 is the 8th-order weights b.
const A_ENTRIES: &[(usize, usize, f64)] = &[
    (1, 0, 5.26001519587677318785587544488e-2),
    (2, 0, 1.97250569845378994544595329183e-2),
    (2, 1, 5.91751709536136983633785987549e-2),
    (3, 0, 2.95875854768068491816892993775e-2),
    (3, 2, 8.87627564304205475450678981324e-2),
    (4, 0, 2.41365134159266685502369798665e-1),
    (4, 2, -8.84549479328286085344864962717e-1),
    (4, 3, 9.24834003261792003115737966543e-1),
    (5, 0, 3.7037037037037037037037037037e-2),
    (5, 3, 1.70828608729473871279604482173e-1),
    (5, 4, 1.25467687566822425016691814123e-1),
    (6, 0, 3.7109375e-2),
    (6, 3, 1.70252211019544039314978060272e-1),
    (6, 4, 6.02165389804559606850219397283e-2),
    (6, 5, -1.7578125e-2),
    (7, 0, 3.70920001185047927108779319836e-2),
    (7, 3, 1.70383925712239993810214054705e-1),
    (7, 4, 1.07262030446373284651809199168e-1),
    (7, 5, -1.53194377486244017527936158236e-2),
    (7, 6, 8.27378916381402288758473766002e-3),
    (8, 0, 6.24110958716075717114429577812e-1),
    (8, 3, -3.36089262944694129406857109825),
    (8, 4, -8.68219346841726006818189891453e-1),
    (8, 5, 2.75920996994467083049415600797e1),
    (8, 6, 2.01540675504778934086186788979e1),
    (8, 7, -4.34898841810699588477366255144e1),
    (9, 0, 4.77662536438264365890433908527e-1),
    (9, 3, -2.48811461997166764192642586468),
    (9, 4, -5.90290826836842996371446475743e-1),
    (9, 5, 2.12300514481811942347288949897e1),
    (9, 6, 1.52792336328824235832596922938e1),
    (9, 7, -3.32882109689848629194453265587e1),
    (9, 8, -2.03312017085086261358222928593e-2),
    (10, 0, -9.3714243008598732571704021658e-1),
    (10, 3, 5.18637242884406370830023853209),
    (10, 4, 1.09143734899672957818500254654),
    (10, 5, -8.14978701074692612513997267357),
    (10, 6, -1.85200656599969598641566180701e1),
    (10, 7, 2.27394870993505042818970056734e1),
    (10, 8, 2.49360555267965238987089396762),
    (10, 9, -3.0467644718982195003823669022),
    (11, 0, 2.27331014751653820792359768449),
    (11, 3, -1.05344954667372501984066689879e1),
    (11, 4, -2.00087205822486249909675718444),
    (11, 5, -1.79589318631187989172765950534e1),
    (11, 6, 2.79488845294199600508499808837e1),
    (11, 7, -2.85899827713502369474065508674),
    (11, 8, -8.87285693353062954433549289258),
    (11, 9, 1.23605671757943030647266201528e1),
    (11, 10, 6.43392746015763530355970484046e-1),
    (12, 0, 5.42937341165687622380535766363e-2),
    (12, 5, 4.45031289275240888144113950566),
    (12, 6, 1.89151789931450038304281599044),
    (12, 7, -5.8012039600105847814672114227),
    (12, 8, 3.1116436695781989440891606237e-1),
    (12, 9, -1.52160949662516078556178806805e-1),
    (12, 10, 2.01365400804030348374776537501e-1),
    (12, 11, 4.47106157277725905176885569043e-2),
    (13, 0, 5.61675022830479523392909219681e-2),
    (13, 6, 2.53500210216624811088794765333e-1),
    (13, 7, -2.46239037470802489917441475441e-1),
    (13, 8, -1.24191423263816360469010140626e-1),
    (13, 9, 1.5329179827876569731206322685e-1),
    (13, 10, 8.20105229563468988491666602057e-3),
    (13, 11, 7.56789766054569976138603589584e-3),
    (13, 12, -8.298e-3),
    (14, 0, 3.18346481635021405060768473261e-2),
    (14, 5, 2.83009096723667755288322961402e-2),
    (14, 6, 5.35419883074385676223797384372e-2),
    (14, 7, -5.49237485713909884646569340306e-2),
    (14, 10, -1.08347328697249322858509316994e-4),
    (14, 11, 3.82571090835658412954920192323e-4),
    (14, 12, -3.40465008687404560802977114492e-4),
    (14, 13, 1.41312443674632500278074618366e-1),
    (15, 0, -4.28896301583791923408573538692e-1),
    (15, 5, -4.69762141536116384314449447206),
    (15, 6, 7.68342119606259904184240953878),
    (15, 7, 4.06898981839711007970213554331),
    (15, 8, 3.56727187455281109270669543021e-1),
    (15, 12, -1.39902416515901462129418009734e-3),
    (15, 13, 2.9475147891527723389556272149),
    (15, 14, -9.15095847217987001081870187138),
];

/// b − b̂ of the embedded 3rd-order (bhh) and 5th-order estimates (over the 12 stages).
const BHH: [(usize, f64); 3] = [
    (0, 0.244094488188976377952755905512),
    (8, 0.733846688281611857341361741547),
    (11, 0.220588235294117647058823529412e-1),
];
const E5: [f64; STAGES] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];

/// Dense-output coefficients of the 4th to 7th interpolation terms (rows) over the 16 stages.
const D: [[f64; EXTENDED]; 4] = [
    [
        -0.84289382761090128651353491142e1,
        0.0,
        0.0,
        0.0,
        0.0,
        0.56671495351937776962531783590,
        -0.30689499459498916912797304727e1,
        0.23846676565120698287728149680e1,
        0.21170345824450282767155149946e1,
        -0.87139158377797299206789907490,
        0.22404374302607882758541771650e1,
        0.63157877876946881815570249290,
        -0.88990336451333310820698117400e-1,
        0.18148505520854727256656404962e2,
        -0.91946323924783554000451984436e1,
        -0.44360363875948939664310572000e1,
    ],
    [
        0.10427508642579134603413151009e2,
        0.0,
        0.0,
        0.0,
        0.0,
        0.24228349177525818288430175319e3,
        0.16520045171727028198505394887e3,
        -0.37454675472269020279518312152e3,
        -0.22113666853125306036270938578e2,
        0.77334326684722638389603898808e1,
        -0.30674084731089398182061213626e2,
        -0.93321305264302278729567221706e1,
        0.15697238121770843886131091075e2,
        -0.31139403219565177677282850411e2,
        -0.93529243588444783865713862664e1,
        0.35816841486394083752465898540e2,
    ],
    [
        0.19985053242002433820987653617e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.38703730874935176555105901742e3,
        -0.18917813819516756882830838328e3,
        0.52780815920542364900561016686e3,
        -0.11573902539959630126141871134e2,
        0.68812326946963000169666922661e1,
        -0.10006050966910838403183860980e1,
        0.77771377980534432092869265740,
        -0.27782057523535084065932004339e1,
        -0.60196695231264120758267380846e2,
        0.84320405506677161018159903784e2,
        0.11992291136182789328035130030e2,
    ],
    [
        -0.25693933462703749003312586129e2,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15418974869023643374053993627e3,
        -0.23152937917604549567536039109e3,
        0.35763911791061412378285349910e3,
        0.93405324183624310003907691704e2,
        -0.37458323136451633156875139351e2,
        0.10409964950896230045147246184e3,
        0.29840293426660503123344363579e2,
        -0.43533456590011143754432175058e2,
        0.96324553959188282948394950600e2,
        -0.39177261675615439165231486172e2,
        -0.14972683625798562581422125276e3,
    ],
];

/// The coupling matrix, expanded from its nonzero entries at compile time.
pub const A: [[f64; EXTENDED]; EXTENDED] = {
    let mut a = [[0.0; EXTENDED]; EXTENDED];
    let mut e = 0;
    while e < A_ENTRIES.len() {
        let (i, j, v) = A_ENTRIES[e];
        a[i][j] = v;
        e += 1;
    }
    a
};

/// `for n in 0..dim { body }`, with a loop over the compiled size N where the state fills it
/// (unrolled and vectorised at compile time: the default robot's 25 components, the printed
/// law's 17), over the state's length otherwise (a 17-cilium robot's 34 of 81).
macro_rules! lanes {
    ($dim:expr, $n:ident, $body:block) => {
        if $dim == N {
            for $n in 0..N $body
        } else {
            for $n in 0..$dim $body
        }
    };
}

/// DOP853 on states of up to `N` components. N is a compile-time size so that the stage
/// buffers live inline; the stage arithmetic runs over the run's `dimension` ≤ N only (a
/// 17-cilium robot's 34 components in the 81-lane size do the work of 34, not of 81).
/// `simulate` picks the smallest of a few sizes that fits.
pub struct Dop853<const N: usize = 16> {
    dim: usize,
    /// k[0..12] the stages, k[12] = f(y1), k[13..16] the dense-output stages.
    k: [[f64; N]; EXTENDED],
    t: f64,
    y0: [f64; N],
    y1: [f64; N],
    h: f64,
    dense_ready: bool,
    /// The 7 interpolation terms of the last step.
    terms: [[f64; N]; 7],
    stage_y: [f64; N],
}

impl<const N: usize> Dop853<N> {
    pub fn new(dimension: usize) -> Self {
        assert!(dimension <= N, "DOP853<{N}> cannot hold {dimension} components");
        Dop853 {
            dim: dimension,
            k: [[0.0; N]; EXTENDED],
            t: 0.0,
            y0: [0.0; N],
            y1: [0.0; N],
            h: 0.0,
            dense_ready: false,
            terms: [[0.0; N]; 7],
            stage_y: [0.0; N],
        }
    }

    fn stage<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, rhs: &mut F, i: usize) {
        let dim = self.dim;
        let mut sum = [0.0; N];
        for (j, &aij) in A[i][..i].iter().enumerate() {
            if aij != 0.0 {
                let k = &self.k[j];
                lanes!(dim, n, {
                    sum[n] += aij * k[n];
                });
            }
        }
        lanes!(dim, n, {
            self.stage_y[n] = self.y0[n] + self.h * sum[n];
        });
        rhs(self.t + C[i] * self.h, &self.stage_y[..dim], &mut self.k[i][..dim]);
    }
}

impl<const N: usize> Dop853<N> {
    /// Component n of the 7th-order dense output at θ.
    #[inline(always)]
    fn interpolate(&self, theta: f64, n: usize) -> f64 {
        debug_assert!(self.dense_ready, "prepare_dense must run before dense");
        let th1 = 1.0 - theta;
        let r = &self.terms;
        self.y0[n]
            + theta
                * (r[0][n]
                    + th1
                        * (r[1][n]
                            + theta
                                * (r[2][n] + th1 * (r[3][n] + theta * (r[4][n] + th1 * (r[5][n] + theta * r[6][n]))))))
    }
}

impl<const N: usize> Stepper for Dop853<N> {
    const ORDER: u32 = 8;
    const ADAPTIVE: bool = true;
    const ERROR_ORDER: u32 = 7;
    const PI_BETA: f64 = 0.0;
    const MIN_FACTOR: f64 = 1.0 / 3.0;
    const MAX_FACTOR: f64 = 6.0;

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
        self.t = t;
        self.h = h;
        self.y0[..dim].copy_from_slice(y);
        self.k[0][..dim].copy_from_slice(f0);
        for i in 1..STAGES {
            self.stage(rhs, i);
        }
        let mut y_new = self.y0;
        for (j, bj) in A[STAGES][..STAGES].iter().enumerate() {
            if *bj != 0.0 {
                lanes!(dim, n, {
                    y_new[n] += h * bj * self.k[j][n];
                });
            }
        }
        rhs(t + h, &y_new[..dim], &mut self.k[STAGES][..dim]);
        self.y1 = y_new;
        y1.copy_from_slice(&y_new[..dim]);
        f1.copy_from_slice(&self.k[STAGES][..dim]);
        self.dense_ready = false;
    }

    /// Hairer's combination of the 5th- and 3rd-order estimates (DOP853's `err`).
    fn error(&self, rtol: f64, atol: f64, scale: &[ErrorScale]) -> f64 {
        // Component-wise sums over the stages, vectorised along the state.
        let dim = self.dim;
        let (mut err5, mut err3) = ([0.0; N], [0.0; N]);
        for j in 0..STAGES {
            let (e5, b) = (E5[j], A[STAGES][j]);
            let k = &self.k[j];
            lanes!(dim, n, {
                err5[n] += e5 * k[n];
                err3[n] += b * k[n];
            });
        }
        for &(j, v) in &BHH {
            lanes!(dim, n, {
                err3[n] -= v * self.k[j][n];
            });
        }
        let (mut e5, mut e3) = (0.0, 0.0);
        let mut count = 0usize;
        for n in 0..dim {
            if let Some(sc) = tolerance_scale(self.y0[n], self.y1[n], rtol, atol, scale[n]) {
                count += 1;
                e5 += (err5[n] / sc).powi(2);
                e3 += (err3[n] / sc).powi(2);
            }
        }
        if e5 == 0.0 && e3 == 0.0 {
            return 0.0;
        }
        self.h.abs() * e5 / ((e5 + 0.01 * e3) * count as f64).sqrt()
    }

    fn prepare_dense<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, rhs: &mut F) {
        if self.dense_ready {
            return;
        }
        for i in STAGES + 1..EXTENDED {
            self.stage(rhs, i);
        }
        let (h, dim) = (self.h, self.dim);
        lanes!(dim, n, {
            let dy = self.y1[n] - self.y0[n];
            let bspl = h * self.k[0][n] - dy;
            self.terms[0][n] = dy;
            self.terms[1][n] = bspl;
            self.terms[2][n] = dy - h * self.k[STAGES][n] - bspl;
        });
        for (row, d) in D.iter().enumerate() {
            let mut acc = [0.0; N];
            for (j, &dj) in d.iter().enumerate() {
                if dj != 0.0 {
                    let k = &self.k[j];
                    lanes!(dim, n, {
                        acc[n] += dj * k[n];
                    });
                }
            }
            lanes!(dim, n, {
                self.terms[3 + row][n] = h * acc[n];
            });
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
        let a = A;
        for i in 1..EXTENDED {
            let row: f64 = a[i].iter().sum();
            assert!((row - C[i]).abs() < 1e-14, "row {i}: Σa = {row}, c = {}", C[i]);
        }
        // b = row 12: Σ b_i c_i^(q−1) = 1/q for q ≤ 8.
        for q in 1..=8 {
            let s: f64 = (0..STAGES).map(|i| a[STAGES][i] * C[i].powi(q - 1)).sum();
            assert!((s - 1.0 / q as f64).abs() < 1e-13, "q = {q}: {s}");
        }
        assert!(E5.iter().sum::<f64>().abs() < 1e-14);
    }

    /// y_k' = −λ_k y_k with λ_k = 1 + k/80, y_k(0) = 1: each component decays at its own rate.
    fn decay(_t: f64, y: &[f64], dy: &mut [f64]) {
        for (k, (d, v)) in dy.iter_mut().zip(y).enumerate() {
            *d = -(1.0 + k as f64 / 80.0) * v;
        }
    }

    /// Ten fixed steps of 0.1 on `dimension` components in the size N: the end state, the
    /// dense output at the last step's middle and the error estimate.
    fn decay_run<const N: usize>(dimension: usize) -> (Vec<f64>, Vec<f64>, f64) {
        let mut s = Dop853::<N>::new(dimension);
        let mut rhs = decay;
        let (mut t, h) = (0.0, 0.1);
        let mut y = vec![1.0; dimension];
        let mut f = vec![0.0; dimension];
        rhs(t, &y, &mut f);
        let (mut y1, mut f1) = (vec![0.0; dimension], vec![0.0; dimension]);
        let mut mid = vec![0.0; dimension];
        let mut err = 0.0;
        for _ in 0..10 {
            s.attempt(&mut rhs, t, &y, &f, h, &mut y1, &mut f1);
            err = s.error(1e-6, 1e-9, &vec![ErrorScale::Relative; dimension]);
            s.prepare_dense(&mut rhs);
            s.dense(0.5, &mut mid);
            t += h;
            std::mem::swap(&mut y, &mut y1);
            std::mem::swap(&mut f, &mut f1);
        }
        (y, mid, err)
    }

    fn check_size<const N: usize>() {
        for dimension in [N, N - 1, 17] {
            let (y, mid, err) = decay_run::<N>(dimension);
            for (k, v) in y.iter().enumerate() {
                let exact = (-(1.0 + k as f64 / 80.0)).exp();
                assert!((v - exact).abs() < 2e-11, "N = {N}, {dimension} components, y[{k}] = {v}, exact {exact}");
                let exact_mid = (-(1.0 + k as f64 / 80.0) * 0.95).exp();
                assert!((mid[k] - exact_mid).abs() < 2e-11, "N = {N}, dense y[{k}] = {}", mid[k]);
            }
            // At h = 0.1 the estimate is far below the tolerance, and not zero.
            assert!(err > 0.0 && err < 1e-3, "N = {N}: error estimate {err}");
            // The size only holds the state: the arithmetic is that of a size that fits exactly.
            if dimension == 17 {
                assert_eq!((y, mid, err), decay_run::<17>(17), "N = {N}");
            }
        }
    }

    /// Every size `simulate` compiles: the printed law (17), eight anchored cilia (25), up to
    /// 16 (33) and up to 64 (81), each full, with one component of padding, and with 17.
    #[test]
    fn every_compiled_size_integrates_its_state_alone() {
        check_size::<17>();
        check_size::<25>();
        check_size::<33>();
        check_size::<81>();
    }
}

//! sin and cos together, for the three angles of every right-hand-side evaluation (the pitch θ,
//! the small shift φ* − φ, and the motor phase Ω + θ). `f64::sin_cos` calls libm twice; this
//! reduces the argument once (Cody–Waite with the fdlibm split of π/2) and evaluates Taylor
//! polynomials on [−π/4, π/4], accurate to about one ulp. Arguments beyond 1e6 rad, where the
//! two-part reduction loses digits, fall back to libm.

const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 = PIO2_HI + PIO2_LO, PIO2_HI with 33 significant bits so that n·PIO2_HI is exact.
const PIO2_HI: f64 = 1.570_796_326_734_125_614_17;
const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;
/// 1.5·2⁵²: v + this − this is v rounded to an integer.
const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;

/// sin and cos of r ∈ [−π/4, π/4]: Taylor to x^15 and x^16, truncation below 5e-17.
#[inline]
fn kernel(r: f64) -> (f64, f64) {
    // Estrin's scheme in z = r² (as in `atan2_small`): the motor's angle takes this path in
    // every evaluation, and the eccentric force waits on it.
    let z = r * r;
    let (z2, z4) = (z * z, (z * z) * (z * z));
    let s = r
        + (r * z)
            * (((-1.0 / 6.0 + z * (1.0 / 120.0)) + z2 * (-1.0 / 5040.0 + z * (1.0 / 362_880.0)))
                + z4 * ((-1.0 / 39_916_800.0 + z * (1.0 / 6_227_020_800.0)) + z2 * (-1.0 / 1_307_674_368_000.0)));
    let c = 1.0
        + z * (((-0.5 + z * (1.0 / 24.0)) + z2 * (-1.0 / 720.0 + z * (1.0 / 40_320.0)))
            + z4 * ((-1.0 / 3_628_800.0 + z * (1.0 / 479_001_600.0))
                + z2 * (-1.0 / 87_178_291_200.0 + z * (1.0 / 20_922_789_888_000.0))));
    (s, c)
}

/// sin and cos of |r| ≤ 1/16, the pitch and the shift φ* − φ of the model: Taylor to x^9 and
/// x^10, whose truncation (below 1e-20) is far under an ulp.
#[inline]
fn small_kernel(r: f64) -> (f64, f64) {
    // Estrin's scheme in z = r² (as in `atan2_small`): every evaluation starts with the pitch's.
    let z = r * r;
    let z2 = z * z;
    let s = r + (r * z) * ((-1.0 / 6.0 + z * (1.0 / 120.0)) + z2 * (-1.0 / 5040.0 + z * (1.0 / 362_880.0)));
    let c = 1.0
        + z * ((-0.5 + z * (1.0 / 24.0)) + z2 * ((-1.0 / 720.0 + z * (1.0 / 40_320.0)) + z2 * (-1.0 / 3_628_800.0)));
    (s, c)
}

/// (sin x, cos x).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= 0.0625 {
        return small_kernel(x);
    }
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return kernel(x);
    }
    if !(x.abs() < 1e6) {
        return x.sin_cos();
    }
    // The nearest integer by adding and removing 1.5·2⁵² (exact for |x| < 1e6, ties to even,
    // odd in x): `f64::round` is a libm call on baseline x86-64.
    let n = (x * TWO_OVER_PI + ROUNDING_SHIFT) - ROUNDING_SHIFT;
    let r = (x - n * PIO2_HI) - n * PIO2_LO;
    let (s, c) = kernel(r);
    match (n as i64).rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// 1/(2k + 1), k = 0…12: the coefficients of atan's series.
const INVERSE_ODD: [f64; 13] = [
    1.0,
    1.0 / 3.0,
    1.0 / 5.0,
    1.0 / 7.0,
    1.0 / 9.0,
    1.0 / 11.0,
    1.0 / 13.0,
    1.0 / 15.0,
    1.0 / 17.0,
    1.0 / 19.0,
    1.0 / 21.0,
    1.0 / 23.0,
    1.0 / 25.0,
];

/// atan2(y, x) for the small angles of a bent cilium: for x > 0 and |y| ≤ x/4 the Taylor series
/// of atan(y/x) to z^25 (truncation below 1e-17); anything else goes to libm. Odd in y exactly.
#[inline]
pub fn atan2_small(y: f64, x: f64) -> f64 {
    if !(x > 0.0 && y.abs() <= 0.25 * x) {
        return y.atan2(x);
    }
    let z = y / x;
    let w = z * z;
    // z (1 − w/3 + w²/5 − … + w¹²/25) by Estrin's scheme (pairs, then w², w⁴ and w⁸): a chain
    // of dependent operations 5 long, not Horner's 13, since the cilium's force waits on it.
    let (w2, w4) = (w * w, (w * w) * (w * w));
    let w8 = w4 * w4;
    // 1/(4k+1) − w/(4k+3), with the reciprocals folded to constants (a division is slow).
    let pair = |k: usize| INVERSE_ODD[2 * k] - w * INVERSE_ODD[2 * k + 1];
    let low = pair(0) + w2 * pair(1) + w4 * (pair(2) + w2 * pair(3));
    let high = pair(4) + w2 * pair(5) + w4 * INVERSE_ODD[12];
    z * (low + w8 * high)
}

/// e^x, by its Taylor series to x^7 for |x| ≤ 0.01 (truncation below 3e-18 relative), else
/// libm: the slow bend relaxation of airborne cilia over one step.
#[inline]
pub fn exp_small(x: f64) -> f64 {
    if x.abs() > 0.01 {
        return x.exp();
    }
    // Estrin's scheme, as in `atan2_small`: a chain of 3 multiply-adds, not Horner's 7.
    let x2 = x * x;
    let low = (1.0 + x) + x2 * (0.5 + x * (1.0 / 6.0));
    let high = (1.0 / 24.0 + x * (1.0 / 120.0)) + x2 * (1.0 / 720.0 + x * (1.0 / 5040.0));
    low + (x2 * x2) * high
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_small_matches_libm() {
        for k in -100..=100 {
            let x = k as f64 * 1.37e-4;
            assert!((exp_small(x) - x.exp()).abs() <= 2.0 * f64::EPSILON * x.exp(), "{x}");
        }
        assert_eq!(exp_small(0.5), 0.5f64.exp());
    }

    #[test]
    fn atan2_small_matches_libm_to_an_ulp_or_two() {
        let mut worst: f64 = 0.0;
        for k in -2000..=2000 {
            let y = k as f64 * 1.3e-4;
            let x = 1.0 + 0.37 * (k as f64 * 0.01).sin();
            let (ours, libm) = (atan2_small(y, x), y.atan2(x));
            worst = worst.max((ours - libm).abs() / libm.abs().max(1e-300));
        }
        assert!(worst < 5e-16, "{worst}");
        assert_eq!(atan2_small(1.0, -1.0), 1.0f64.atan2(-1.0));
    }

    #[test]
    fn agrees_with_libm_to_about_an_ulp() {
        let mut worst: f64 = 0.0;
        // A deterministic sweep over small angles, whole turns and the motor's range.
        let mut x = 1e-12f64;
        while x < 9.0e5 {
            for v in [x, -x, x + std::f64::consts::FRAC_PI_2, x * 0.999_7] {
                let (s, c) = sin_cos(v);
                let (s0, c0) = v.sin_cos();
                worst = worst.max((s - s0).abs()).max((c - c0).abs());
            }
            x *= 1.000_37;
        }
        // n·ulp(π/2)-sized reduction error grows with |x|: below 1e-15 absolute up to 9e5 rad.
        assert!(worst < 1e-15, "worst absolute difference {worst:e}");
        let (s, c) = sin_cos(0.3);
        assert!((s - 0.3f64.sin()).abs() <= 2.0 * f64::EPSILON * 0.3 && (c - 0.3f64.cos()).abs() <= 2.0 * f64::EPSILON);
    }

    #[test]
    fn small_angles_are_accurate_relative_to_their_size() {
        let mut x = 1e-12f64;
        while x < 0.8 {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() <= 2.0 * f64::EPSILON * x.sin(), "sin {x}");
            assert!((c - x.cos()).abs() <= 2.0 * f64::EPSILON, "cos {x}");
            x *= 1.001;
        }
    }

    #[test]
    fn is_odd_and_even_exactly_for_the_mirror() {
        for x in [1e-7, 0.2, 0.78, 2.0, 1234.5, 8.0e5] {
            let (s, c) = sin_cos(x);
            let (sm, cm) = sin_cos(-x);
            assert_eq!(s, -sm);
            assert_eq!(c, cm);
        }
    }
}

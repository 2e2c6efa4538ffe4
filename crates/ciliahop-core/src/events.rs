//! Switching events: detection on accepted steps and location on the dense output (Anderson–Björck
//! method). What an event means and which modes follow belongs to the contact law
//! (`crate::contact`).

/// An event function has ended its mode: it was ≥ 0 at the step's start and is < 0 now.
#[inline]
pub fn crossed(start: f64, now: f64) -> bool {
    start >= 0.0 && now < 0.0
}

/// Detection over one step: every event function at the step's start and end and its least
/// value over the stages (a function that dips below zero and returns within one step shows
/// there), and the one test of whether a function may have crossed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Detector {
    pub start: Vec<f64>,
    pub end: Vec<f64>,
    pub stage_minima: Vec<f64>,
}

impl Detector {
    pub fn new(functions: usize) -> Self {
        Detector {
            start: vec![0.0; functions],
            end: vec![0.0; functions],
            stage_minima: vec![f64::INFINITY; functions],
        }
    }

    /// A step's stages begin.
    pub fn begin_stages(&mut self) {
        self.stage_minima.fill(f64::INFINITY);
    }

    /// The functions at a stage.
    #[inline]
    pub fn observe_stage(&mut self, values: &[f64]) {
        for (m, e) in self.stage_minima.iter_mut().zip(values) {
            *m = m.min(*e);
        }
    }

    /// Function k may have ended its mode in the step: ≥ 0 at the start, below zero at the
    /// end or at a stage.
    #[inline]
    pub fn suspect(&self, k: usize) -> bool {
        self.start[k] >= 0.0 && (self.end[k] < 0.0 || self.stage_minima[k] < 0.0)
    }

    pub fn any_suspect(&self) -> bool {
        (0..self.start.len()).any(|k| self.suspect(k))
    }

    /// The accepted step's end becomes the next step's start.
    pub fn advance(&mut self) {
        std::mem::swap(&mut self.start, &mut self.end);
    }
}

/// What crossed (the discriminant is the code in the output). The printed law's events are
/// the first four, the anchored law's the rest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum EventKind {
    /// Printed: a tip crossed the surface (either way).
    Contact = 0,
    /// Printed: F_iz changed sign (the unilateral rule).
    Load = 1,
    /// Printed: a sliding tip's slip reached zero.
    Slip = 2,
    /// Printed: the stuck group's friction reached a bound.
    Stick = 3,
    /// Anchored: the relaxed tip reached the surface.
    TouchDown = 4,
    /// Anchored: F_z reached 0.
    LiftOff = 5,
    /// Anchored: a stuck tip's force reached the friction cone's edge.
    SlipStart = 6,
    /// Anchored: a sliding tip's stuck force re-entered the cone.
    SlipStop = 7,
    /// Anchored: a sliding tip's slip denominator reached 0.
    Jam = 8,
    /// Anchored: a jammed tip may stick, slide or lift again.
    Unjam = 9,
    /// Anchored: a sliding tip reached the end of its piece of terrain (a kink or a friction
    /// patch's edge).
    Kink = 10,
}

impl EventKind {
    pub const NAMES: [&'static str; 11] = [
        "contact",
        "load",
        "slip",
        "stick",
        "touch_down",
        "lift_off",
        "slip_start",
        "slip_stop",
        "jam",
        "unjam",
        "kink",
    ];
    pub const ALL: [EventKind; 11] = [
        EventKind::Contact,
        EventKind::Load,
        EventKind::Slip,
        EventKind::Stick,
        EventKind::TouchDown,
        EventKind::LiftOff,
        EventKind::SlipStart,
        EventKind::SlipStop,
        EventKind::Jam,
        EventKind::Unjam,
        EventKind::Kink,
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Bracket the first crossing of `g` in (lo, hi] with g(lo) = g_lo ≥ 0 > g(hi) = g_hi, until the
/// bracket is narrower than `width`. Returns the far side (where g < 0).
///
/// Regula falsi with the Anderson–Björck correction (the end kept twice has its value scaled by
/// 1 − g_new/g_old, or halved), and every estimate kept half a `width` inside the bracket, so
/// that an estimate within half a width of the crossing closes the bracket in one more
/// evaluation. A bracket that has not halved after three evaluations is bisected by the fourth.
pub fn locate(
    mut g: impl FnMut(f64) -> f64,
    mut lo: f64,
    mut g_lo: f64,
    mut hi: f64,
    mut g_hi: f64,
    width: f64,
) -> f64 {
    let mut side = 0i8; // which end was kept last: −1 lo, +1 hi
    let mut checkpoint_width = hi - lo;
    for iteration in 0..200 {
        let w = hi - lo;
        if w <= width {
            break;
        }
        if iteration % 4 == 0 {
            checkpoint_width = w;
        }
        let bisect = iteration % 4 == 3 && w > 0.5 * checkpoint_width;
        let mut m = if bisect { 0.5 * (lo + hi) } else { (lo * g_hi - hi * g_lo) / (g_hi - g_lo) };
        let guard = 0.5 * width;
        if !(m >= lo + guard && m <= hi - guard) {
            m = if m.is_nan() { 0.5 * (lo + hi) } else { m.clamp(lo + guard, hi - guard) };
        }
        let gm = g(m);
        if crossed(0.0, gm) {
            if side == 1 {
                g_lo *= anderson_bjorck(gm, g_hi);
            }
            hi = m;
            g_hi = gm;
            side = 1;
        } else {
            if side == -1 {
                g_hi *= anderson_bjorck(gm, g_lo);
            }
            lo = m;
            g_lo = gm;
            side = -1;
        }
    }
    hi
}

/// The Anderson–Björck factor for the far end's value when the near end `g_old` is replaced by
/// `g_new` on the same side: 1 − g_new/g_old, or 1/2 when that is not positive.
#[inline]
fn anderson_bjorck(g_new: f64, g_old: f64) -> f64 {
    let m = 1.0 - g_new / g_old;
    if m > 0.0 {
        m
    } else {
        0.5
    }
}

/// Count of mode changes by kind, for the solver statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventCounts {
    pub by_kind: [u64; 11],
}

impl EventCounts {
    pub fn add(&mut self, kind: EventKind) {
        self.by_kind[kind as usize] += 1;
    }

    pub fn get(&self, kind: EventKind) -> u64 {
        self.by_kind[kind as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detector_suspects_crossings_at_the_end_and_dips_at_the_stages_only() {
        let mut d = Detector::new(4);
        d.start.copy_from_slice(&[1.0, 1.0, -1.0, 0.0]);
        d.begin_stages();
        d.observe_stage(&[0.5, -0.1, -2.0, 0.0]);
        d.observe_stage(&[0.2, 0.3, -3.0, 0.1]);
        d.end.copy_from_slice(&[-0.5, 0.4, -1.0, 0.2]);
        // Crossed by the end; dipped at a stage and back; already below at the start (its
        // mode had ended); touched zero but never below.
        let suspects: Vec<bool> = (0..4).map(|k| d.suspect(k)).collect();
        assert_eq!(suspects, [true, true, false, false]);
        assert_eq!(d.stage_minima, [0.2, -0.1, -3.0, 0.0]);
        d.advance();
        assert_eq!(d.start, [-0.5, 0.4, -1.0, 0.2]);
    }

    #[test]
    fn locate_brackets_a_root_to_the_width() {
        let root = 0.3141592653589793;
        let g = |x: f64| root - x; // ≥ 0 before, < 0 after
        let hi = locate(g, 0.0, root, 1.0, root - 1.0, 1e-14);
        assert!(hi >= root && hi - root <= 1e-14, "{hi}");
    }

    #[test]
    fn locate_handles_flat_then_steep_functions() {
        let g = |x: f64| 1e-9 - x.powi(9);
        let r = 1e-1f64;
        let hi = locate(g, 0.0, 1e-9, 1.0, 1e-9 - 1.0, 1e-13);
        assert!(g(hi) < 0.0 && g(hi - 1e-13) >= -1e-30);
        assert!((hi - r).abs() < 1e-12, "{hi}");
    }

    /// Smooth crossings, bracketed from a whole step to 1e-8 of it (1e-12 s on a 1e-4 s step), in
    /// at most 10 evaluations (the Illinois method with a bisection whenever the bracket failed
    /// to halve took 27 on average over the default robot's events).
    #[test]
    fn locate_converges_in_few_evaluations_on_smooth_crossings() {
        type Crossing = (&'static str, fn(f64) -> f64);
        let crossings: [Crossing; 4] = [
            ("line", |x| 0.37 - x),
            ("convex", |x| (0.6 - x) * (1.0 + 5.0 * x * x)),
            ("concave", |x| (0.21f64).powi(2) - x * x),
            ("oscillating", |x| (3.0 * x).cos() - 0.5 - 0.1 * x),
        ];
        for (name, g) in crossings {
            let mut evaluations = 0;
            let hi = locate(
                |x| {
                    evaluations += 1;
                    g(x)
                },
                0.0,
                g(0.0),
                1.0,
                g(1.0),
                1e-8,
            );
            assert!(g(hi) < 0.0 && g(hi - 1e-8) >= 0.0, "{name}: {hi}");
            assert!(evaluations <= 10, "{name}: {evaluations} evaluations");
        }
    }
}

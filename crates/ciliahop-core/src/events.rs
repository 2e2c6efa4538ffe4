//! Switching events: detection on accepted steps, location on the dense output (Illinois
//! method), and the decision of the new contact modes (docs/numerics.md).

use crate::model::{Mode, Model, State};
use crate::params::FrictionLaw;

/// An event function has ended its mode: it was ≥ 0 at the step's start and is < 0 now.
#[inline]
pub fn crossed(start: f64, now: f64) -> bool {
    start >= 0.0 && now < 0.0
}

/// What a slot of the event vector watches (the discriminant is the code in the output).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum EventKind {
    Contact = 0,
    Load = 1,
    Slip = 2,
    Stick = 3,
}

impl EventKind {
    pub const NAMES: [&'static str; 4] = ["contact", "load", "slip", "stick"];
}

pub fn kind_of(slot: usize, cilia: usize) -> EventKind {
    if slot >= 3 * cilia {
        return EventKind::Stick;
    }
    match slot % 3 {
        0 => EventKind::Contact,
        1 => EventKind::Load,
        _ => EventKind::Slip,
    }
}

/// Bracket the first crossing of `g` in (lo, hi] with g(lo) = g_lo ≥ 0 > g(hi) = g_hi, until the
/// bracket is narrower than `width`. Returns the far side (where g < 0). Illinois regula falsi,
/// with a bisection whenever the bracket fails to halve.
pub fn locate(
    mut g: impl FnMut(f64) -> f64,
    mut lo: f64,
    mut g_lo: f64,
    mut hi: f64,
    mut g_hi: f64,
    width: f64,
) -> f64 {
    let mut side = 0i8; // which end was kept last: −1 lo, +1 hi
    let mut previous_width = hi - lo;
    for _ in 0..200 {
        let w = hi - lo;
        if w <= width {
            break;
        }
        let mut m = if w > 0.5 * previous_width && side != 0 {
            0.5 * (lo + hi)
        } else {
            (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        };
        previous_width = w;
        // Stay strictly inside so that the bracket always shrinks.
        let guard = 0.25 * width.min(w);
        if !(m > lo + guard && m < hi - guard) {
            m = 0.5 * (lo + hi);
        }
        let gm = g(m);
        if crossed(0.0, gm) {
            hi = m;
            g_hi = gm;
            if side == 1 {
                g_lo *= 0.5;
            }
            side = 1;
        } else {
            lo = m;
            g_lo = gm;
            if side == -1 {
                g_hi *= 0.5;
            }
            side = -1;
        }
    }
    hi
}

/// Count of mode changes by kind, for the solver statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventCounts {
    pub contact: u64,
    pub load: u64,
    pub slip: u64,
    pub stick: u64,
}

/// Decide every cilium's mode at (t, y) after the slots in `fired` crossed (or afresh when
/// `initial`), then settle which zero-slip cilia stick (docs/numerics.md). Leaves `model.diag`
/// evaluated in the new modes.
pub fn decide_modes(model: &mut Model, t_s: f64, y: &State, fired: &[bool], initial: bool) {
    let p = model.params;
    let n = p.cilia.len();
    let mut dy = [0.0; crate::model::N];
    // Kinematics and the raw eq. 6 forces of every cilium, as if all touched.
    let old: Vec<Mode> = model.modes.clone();
    for m in model.modes.iter_mut() {
        *m = Mode::Unloaded;
    }
    model.derivatives(t_s, y, &mut dy);
    let coulomb = p.contact.friction_law == FrictionLaw::Coulomb;
    let mut candidate = vec![false; n];
    let stick_fired = fired.len() > 3 * n && (fired[3 * n] || fired[3 * n + 1]);
    for i in 0..n {
        let c = model.diag.cilia[i];
        let (height, slip, normal) = (c.tip_height_m, c.tip_slip_m_s, c.normal_raw_n);
        let was = old[i];
        let touching = if initial {
            height <= 0.0
        } else if fired[3 * i] {
            !was.in_contact()
        } else {
            was.in_contact()
        };
        if !touching {
            model.modes[i] = Mode::Air;
            continue;
        }
        let loaded = if !p.contact.unilateral {
            true
        } else if initial || !was.in_contact() || fired[3 * i + 1] {
            normal >= 0.0
        } else {
            was.loaded()
        };
        if !loaded {
            model.modes[i] = Mode::Unloaded;
            continue;
        }
        if !coulomb {
            model.modes[i] = Mode::Smooth;
            continue;
        }
        let kept = was.loaded() && !initial && !fired[3 * i] && !fired[3 * i + 1];
        model.modes[i] = match was {
            Mode::Forward | Mode::Backward if kept && !fired[3 * i + 2] => was,
            Mode::Forward | Mode::Backward if kept => {
                candidate[i] = true;
                Mode::Stick
            }
            Mode::Stick if kept || stick_fired => {
                candidate[i] = true;
                Mode::Stick
            }
            _ => {
                // New to the load: the slip decides; exactly zero slip may stick.
                if slip > 0.0 {
                    Mode::Forward
                } else if slip < 0.0 {
                    Mode::Backward
                } else {
                    candidate[i] = true;
                    Mode::Stick
                }
            }
        };
    }
    // Active set: while a member's bound is violated, the worst violator slides.
    loop {
        model.derivatives(t_s, y, &mut dy);
        if model.diag.stick_group.members == 0 {
            break;
        }
        let rho = model.diag.stick_ratio;
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..n {
            if model.modes[i] != Mode::Stick {
                continue;
            }
            let c = &p.cilia[i];
            let violation = (-c.mu_forward - rho).max(rho - c.mu_backward);
            if violation > 0.0 && worst.is_none_or(|(_, v)| violation > v) {
                worst = Some((i, violation));
            }
        }
        match worst {
            None => break,
            Some((i, _)) => {
                model.modes[i] = if rho < -p.cilia[i].mu_forward { Mode::Forward } else { Mode::Backward };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn illinois_brackets_a_root_to_the_width() {
        let root = 0.3141592653589793;
        let g = |x: f64| root - x; // ≥ 0 before, < 0 after
        let hi = locate(g, 0.0, root, 1.0, root - 1.0, 1e-14);
        assert!(hi >= root && hi - root <= 1e-14, "{hi}");
    }

    #[test]
    fn illinois_handles_flat_then_steep_functions() {
        let g = |x: f64| 1e-9 - x.powi(9);
        let r = 1e-1f64;
        let hi = locate(g, 0.0, 1e-9, 1.0, 1e-9 - 1.0, 1e-13);
        assert!(g(hi) < 0.0 && g(hi - 1e-13) >= -1e-30);
        assert!((hi - r).abs() < 1e-12, "{hi}");
    }
}

//! Friction at the cilia tips under the printed law: the anisotropic coefficient (eq. 7, cached
//! in `Cilium`), the contact modes, kinetic friction, and the stick rule of docs/numerics.md.

use crate::params::Cilium;

/// The state of one cilium's contact. The right-hand side is smooth within a mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// p_iz > 0: eq. 5, no force.
    Air,
    /// In contact, but eq. 6 gives F_iz < 0 (unilateral contact): no force.
    Unloaded,
    /// Sliding toward +X: f = −μ+ F_iz.
    Forward,
    /// Sliding toward −X: f = +μ− F_iz.
    Backward,
    /// Zero slip; friction from the stick group (coulomb law only).
    Stick,
    /// Loaded, smooth friction law.
    Smooth,
}

impl Mode {
    /// The code of the per-cilium `mode` output column.
    pub fn code(self) -> u8 {
        use crate::contact::mode_code::*;
        match self {
            Mode::Air => AIR,
            Mode::Unloaded => UNLOADED,
            Mode::Forward => SLIP_FORWARD,
            Mode::Backward => SLIP_BACKWARD,
            Mode::Stick => STICK,
            Mode::Smooth => SMOOTH,
        }
    }

    pub fn in_contact(self) -> bool {
        self != Mode::Air
    }

    /// Transmits the eq. 6 force.
    pub fn loaded(self) -> bool {
        !matches!(self, Mode::Air | Mode::Unloaded)
    }
}

/// Kinetic friction of a sliding cilium (eqs. 1 and 7): f = −sgn(ṗ_ix) μ F_iz, with the sign
/// fixed by the mode so that it cannot flip within a step.
#[inline]
pub fn sliding(c: &Cilium, mode: Mode, normal_n: f64) -> f64 {
    match mode {
        Mode::Forward => -c.mu_forward * normal_n,
        Mode::Backward => c.mu_backward * normal_n,
        _ => 0.0,
    }
}

/// The smooth law: tanh(ṗ_ix / v_s) in place of sgn.
#[inline]
pub fn smooth(c: &Cilium, slip_m_s: f64, normal_n: f64, velocity_m_s: f64) -> f64 {
    let mu = if slip_m_s >= 0.0 { c.mu_forward } else { c.mu_backward };
    -(slip_m_s / velocity_m_s).tanh() * mu * normal_n
}

/// Load-weighted sums over the stuck group.
#[derive(Clone, Copy, Debug)]
pub struct StickGroup {
    /// W = Σ F_jz (N).
    pub load_n: f64,
    /// Σ F_jz b_j and Σ F_jz a_j (N·m).
    pub load_b_n_m: f64,
    pub load_a_n_m: f64,
    /// The tightest bounds of the members: ρ ∈ [−min μ+, min μ−].
    pub mu_forward_min: f64,
    pub mu_backward_min: f64,
    pub members: usize,
}

impl Default for StickGroup {
    fn default() -> Self {
        StickGroup {
            load_n: 0.0,
            load_b_n_m: 0.0,
            load_a_n_m: 0.0,
            mu_forward_min: f64::INFINITY,
            mu_backward_min: f64::INFINITY,
            members: 0,
        }
    }
}

impl StickGroup {
    pub fn add(&mut self, c: &Cilium, normal_n: f64, a_m: f64, b_m: f64) {
        self.load_n += normal_n;
        self.load_b_n_m += normal_n * b_m;
        self.load_a_n_m += normal_n * a_m;
        self.mu_forward_min = self.mu_forward_min.min(c.mu_forward);
        self.mu_backward_min = self.mu_backward_min.min(c.mu_backward);
        self.members += 1;
    }

    /// The friction-to-load ratio ρ that keeps the load-weighted mean slip acceleration of the
    /// group at zero, given the X force `force_x_n` and torque `torque_n_m` without the group's
    /// friction (docs/numerics.md). Without load, ρ is ±∞ by the sign of the slip acceleration
    /// the group would need to resist, and 0 when there is none.
    pub fn ratio(&self, force_x_n: f64, torque_n_m: f64, theta_dot: f64, mass_kg: f64, inertia_kg_m2: f64) -> f64 {
        if self.load_n > 0.0 {
            let b_w = self.load_b_n_m / self.load_n;
            let a_w = self.load_a_n_m / self.load_n;
            let needed = -force_x_n / mass_kg + b_w * torque_n_m / inertia_kg_m2 + theta_dot * theta_dot * a_w;
            needed / (self.load_n * (1.0 / mass_kg + b_w * b_w / inertia_kg_m2))
        } else {
            // Unloaded members: the sign of the free slip acceleration at the plain average point.
            let needed = -force_x_n / mass_kg;
            if needed > 0.0 {
                f64::INFINITY
            } else if needed < 0.0 {
                f64::NEG_INFINITY
            } else {
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    #[test]
    fn eq7_reduces_to_mu0_for_upright_cilia() {
        let c = Cilium::new(0.01, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.3);
        assert_eq!(c.mu_forward, 0.3);
        assert_eq!(c.mu_backward, 0.3);
    }

    #[test]
    fn single_member_ratio_stops_the_tip() {
        // One stuck cilium, no rotation: ρ F = −F_x exactly when b = 0 (pure translation).
        let p = Params::table1();
        let mut g = StickGroup::default();
        g.add(&p.cilia[0], 2.0, 0.01, 0.0);
        let rho = g.ratio(0.5, 0.0, 0.0, 1.4, 0.02);
        assert!((rho * 2.0 + 0.5).abs() < 1e-15);
    }
}

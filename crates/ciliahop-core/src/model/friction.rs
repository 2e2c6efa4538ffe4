//! Friction at the cilia tips under the printed law: the anisotropic coefficient (eq. 7, cached
//! in `Cilium`), kinetic friction and the stick rule of docs/numerics.md.

pub use crate::params::eq7_coefficients;
use crate::params::Cilium;

/// Eq. 7 for cilium c with another μ0 (a friction patch).
#[inline]
pub fn eq7(mu0: f64, c: &Cilium) -> (f64, f64) {
    eq7_coefficients(mu0, c.sin_angle / c.cos_angle)
}

/// The smooth law: tanh(ṗ_ix / v_s) in place of sgn.
#[inline]
pub fn smooth(mu_forward: f64, mu_backward: f64, slip_m_s: f64, normal_n: f64, velocity_m_s: f64) -> f64 {
    let mu = if slip_m_s >= 0.0 { mu_forward } else { mu_backward };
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
    /// On terrain, where each member's friction is along its own tangent t_j (docs/model.md):
    /// Σ F_jz t_j (N), Σ F_jz (a_j t_jz − b_j t_jx) and Σ F_jz (a_j t_jx + b_j t_jz) (N·m).
    pub along_x_n: f64,
    pub along_z_n: f64,
    pub lever_n_m: f64,
    pub centripetal_n_m: f64,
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
            along_x_n: 0.0,
            along_z_n: 0.0,
            lever_n_m: 0.0,
            centripetal_n_m: 0.0,
        }
    }
}

impl StickGroup {
    /// A member with its coefficients, normal load, arms and the ground's unit tangent.
    pub fn add(&mut self, mu_forward: f64, mu_backward: f64, normal_n: f64, a_m: f64, b_m: f64, tangent: [f64; 2]) {
        self.load_n += normal_n;
        self.load_b_n_m += normal_n * b_m;
        self.load_a_n_m += normal_n * a_m;
        self.mu_forward_min = self.mu_forward_min.min(mu_forward);
        self.mu_backward_min = self.mu_backward_min.min(mu_backward);
        self.members += 1;
        let [tx, tz] = tangent;
        self.along_x_n += normal_n * tx;
        self.along_z_n += normal_n * tz;
        self.lever_n_m += normal_n * (a_m * tz - b_m * tx);
        self.centripetal_n_m += normal_n * (a_m * tx + b_m * tz);
    }

    /// `ratio` on terrain: the ρ that keeps Σ F_jz (p̈_j · t_j) = 0 with the group's friction
    /// ρ F_jz t_j. Reduces to `ratio` on flat ground (t_j = (1, 0)), not bit for bit.
    pub fn ratio_on_terrain(
        &self,
        force_x_n: f64,
        force_z_n: f64,
        torque_n_m: f64,
        theta_dot: f64,
        mass_kg: f64,
        inertia_kg_m2: f64,
    ) -> f64 {
        let (a, b, c) = (self.along_x_n, self.along_z_n, self.lever_n_m);
        let free = (a * force_x_n + b * force_z_n) / mass_kg + c * torque_n_m / inertia_kg_m2
            - theta_dot * theta_dot * self.centripetal_n_m;
        let response = (a * a + b * b) / mass_kg + c * c / inertia_kg_m2;
        if self.load_n > 0.0 && response > 0.0 {
            -free / response
        } else {
            self.ratio(force_x_n, torque_n_m, theta_dot, mass_kg, inertia_kg_m2)
        }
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
        g.add(p.cilia[0].mu_forward, p.cilia[0].mu_backward, 2.0, 0.01, 0.0, [1.0, 0.0]);
        let rho = g.ratio(0.5, 0.0, 0.0, 1.4, 0.02);
        assert!((rho * 2.0 + 0.5).abs() < 1e-15);
    }
}

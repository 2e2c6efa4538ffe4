//! The coupled eccentric drive (docs/model.md, "The coupled eccentric drive"): the carrier
//! (M, J about its COM G), the rotor (J_r = J_M − m r_e² about its axis) and the eccentric
//! point mass m at r_e from the axis, as one system with the symmetric mass matrix of their
//! kinetic energy. It conserves momentum, angular momentum and energy where eq. 8 (the
//! centrifugal force alone) and eq. 11 (the rotor spun as if the body did not move) do not.

use crate::params::Motor;

/// The carrier's state and the loads on it that the drive needs.
#[derive(Clone, Copy, Debug)]
pub struct CarrierLoad {
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub sin_theta: f64,
    pub cos_theta: f64,
    pub theta_dot_rad_s: f64,
    /// ψ = θ + Ω, the rotor's absolute angle, and ψ̇ = θ̇ + ω.
    pub rotor_angle_rad: f64,
    pub rotor_speed_rad_s: f64,
    /// Every force on the carrier but the drive's: cilia, drag, body contact, M g⃗ (N).
    pub force_n: [f64; 2],
    /// Their torque about G (N·m).
    pub torque_n_m: f64,
    /// τ = K_τ I − ν_M ω: the motor's net torque on the rotor (its reaction −τ on the carrier).
    pub motor_torque_n_m: f64,
    /// g⃗ in the surface frame (m/s²).
    pub gravity_m_s2: [f64; 2],
}

/// The accelerations of the three bodies and the force the axis passes to the carrier.
#[derive(Clone, Copy, Debug, Default)]
pub struct DriveAccelerations {
    /// G̈ (m/s²), θ̈ and ψ̈ (rad/s²).
    pub com_m_s2: [f64; 2],
    pub theta_rad_s2: f64,
    pub rotor_rad_s2: f64,
    /// m g⃗ − m p̈_e: what the eccentric mass pushes on the carrier at the axis (N).
    pub axis_force_n: [f64; 2],
    /// The arm b = R(θ)(g_mx, g_mz) from G to the axis, world frame (m).
    pub arm_m: [f64; 2],
}

/// b = R(θ)(g_mx, g_mz), the arm from G to the motor axis in the world frame.
#[inline(always)]
pub fn axis_arm_m(m: &Motor, sin_theta: f64, cos_theta: f64) -> [f64; 2] {
    let (gx, gz) = (m.force_point_x_m, m.force_point_z_m);
    [gx * cos_theta - gz * sin_theta, gx * sin_theta + gz * cos_theta]
}

/// The eccentric mass's position relative to G and its velocity relative to Ġ:
/// b + r_e u(ψ) and b⊥ θ̇ + r_e n(ψ) ψ̇.
#[inline]
pub fn eccentric_offset(m: &Motor, s: &CarrierLoad) -> ([f64; 2], [f64; 2]) {
    let b = axis_arm_m(m, s.sin_theta, s.cos_theta);
    let (sp, cp) = crate::trig::sin_cos(s.rotor_angle_rad);
    let r = m.eccentric_radius_m;
    (
        [b[0] + r * cp, b[1] + r * sp],
        [
            -b[1] * s.theta_dot_rad_s - r * sp * s.rotor_speed_rad_s,
            b[0] * s.theta_dot_rad_s + r * cp * s.rotor_speed_rad_s,
        ],
    )
}

/// Solve the drive's 4×4 system for (G̈, θ̈, ψ̈): the translation rows eliminated in closed
/// form (they are (M+m) I₂), then the remaining 2×2 by Cramer's rule. With μ = mM/(M+m) the
/// reduced matrix is [[J + μ|b|², μ r_e (b·u)], [μ r_e (b·u), J_r + μ r_e²]], positive definite.
#[inline]
pub fn accelerations(m: &Motor, s: &CarrierLoad) -> DriveAccelerations {
    let (mass, r) = (m.eccentric_mass_kg, m.eccentric_radius_m);
    let total = s.mass_kg + mass;
    let b = axis_arm_m(m, s.sin_theta, s.cos_theta);
    let b_perp = [-b[1], b[0]];
    let (sp, cp) = crate::trig::sin_cos(s.rotor_angle_rad);
    let (u, n) = ([cp, sp], [-sp, cp]);
    let g = s.gravity_m_s2;
    let cross = |a: [f64; 2], c: [f64; 2]| a[0] * c[1] - a[1] * c[0];
    let (w, wr) = (s.theta_dot_rad_s, s.rotor_speed_rad_s);
    // Right-hand sides: the loads, gravity on m and the velocity terms.
    let r_translation = [
        s.force_n[0] + mass * g[0] + mass * w * w * b[0] + mass * r * wr * wr * u[0],
        s.force_n[1] + mass * g[1] + mass * w * w * b[1] + mass * r * wr * wr * u[1],
    ];
    let r_theta = s.torque_n_m - s.motor_torque_n_m + mass * r * wr * wr * cross(b, u) + mass * cross(b, g);
    let r_rotor = s.motor_torque_n_m + mass * r * w * w * cross(u, b) + mass * r * cross(u, g);
    // The couplings c = m b⊥ (θ with G) and d = m r_e n (ψ with G); eliminate G̈.
    let c = [mass * b_perp[0], mass * b_perp[1]];
    let d = [mass * r * n[0], mass * r * n[1]];
    let dot = |a: [f64; 2], e: [f64; 2]| a[0] * e[0] + a[1] * e[1];
    let mu = mass * s.mass_kg / total;
    let b_dot_u = dot(b, u);
    let s11 = s.inertia_kg_m2 + mu * dot(b, b);
    let s12 = mu * r * b_dot_u;
    let s22 = m.rotor_inertia_kg_m2 - mass * r * r + mu * r * r;
    let q1 = r_theta - dot(c, r_translation) / total;
    let q2 = r_rotor - dot(d, r_translation) / total;
    let det = s11 * s22 - s12 * s12;
    let theta_ddot = (q1 * s22 - q2 * s12) / det;
    let rotor_ddot = (s11 * q2 - s12 * q1) / det;
    let com = [
        (r_translation[0] - c[0] * theta_ddot - d[0] * rotor_ddot) / total,
        (r_translation[1] - c[1] * theta_ddot - d[1] * rotor_ddot) / total,
    ];
    // p̈_e = G̈ + b⊥θ̈ − bθ̇² + r_e n ψ̈ − r_e u ψ̇².
    let pe_ddot = [
        com[0] + b_perp[0] * theta_ddot - b[0] * w * w + r * n[0] * rotor_ddot - r * u[0] * wr * wr,
        com[1] + b_perp[1] * theta_ddot - b[1] * w * w + r * n[1] * rotor_ddot - r * u[1] * wr * wr,
    ];
    DriveAccelerations {
        com_m_s2: com,
        theta_rad_s2: theta_ddot,
        rotor_rad_s2: rotor_ddot,
        axis_force_n: [mass * (g[0] - pe_ddot[0]), mass * (g[1] - pe_ddot[1])],
        arm_m: b,
    }
}

/// The drive's kinetic energy beyond the carrier's, ½J_r ψ̇² + ½m|ṗ_e|², given Ġ (J).
#[inline]
pub fn kinetic_energy_j(m: &Motor, s: &CarrierLoad, com_velocity_m_s: [f64; 2]) -> f64 {
    let (_, v_rel) = eccentric_offset(m, s);
    let v = [com_velocity_m_s[0] + v_rel[0], com_velocity_m_s[1] + v_rel[1]];
    let rotor = m.rotor_inertia_kg_m2 - m.eccentric_mass_kg * m.eccentric_radius_m * m.eccentric_radius_m;
    0.5 * rotor * s.rotor_speed_rad_s * s.rotor_speed_rad_s + 0.5 * m.eccentric_mass_kg * (v[0] * v[0] + v[1] * v[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn carrier(torque: f64, psi: f64, psi_dot: f64) -> CarrierLoad {
        CarrierLoad {
            mass_kg: 1.4,
            inertia_kg_m2: 0.02,
            sin_theta: 0.0,
            cos_theta: 1.0,
            theta_dot_rad_s: 0.0,
            rotor_angle_rad: psi,
            rotor_speed_rad_s: psi_dot,
            force_n: [0.0, 0.0],
            torque_n_m: 0.0,
            motor_torque_n_m: torque,
            gravity_m_s2: [0.0, 0.0],
        }
    }

    #[test]
    fn a_clamped_carrier_feels_the_centrifugal_force_of_eq_8() {
        let m = Params::table1().motor;
        let mut s = carrier(0.0, 0.7, 885.0);
        s.mass_kg = 1e12;
        s.inertia_kg_m2 = 1e12;
        let a = accelerations(&m, &s);
        let centrifugal = m.eccentric_mass_kg * m.eccentric_radius_m * 885.0 * 885.0;
        assert!((a.axis_force_n[0] - centrifugal * 0.7f64.cos()).abs() < 1e-9 * centrifugal);
        assert!((a.axis_force_n[1] - centrifugal * 0.7f64.sin()).abs() < 1e-9 * centrifugal);
        assert!(a.rotor_rad_s2.abs() < 1e-9);
    }

    #[test]
    fn without_an_eccentric_mass_the_rotor_is_eq_11s() {
        let mut m = Params::table1().motor;
        m.eccentric_mass_kg = 0.0;
        let s = carrier(1e-4, 0.3, 10.0);
        let a = accelerations(&m, &s);
        let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
        assert!(close(a.rotor_rad_s2, 1e-4 / m.rotor_inertia_kg_m2), "{}", a.rotor_rad_s2);
        assert!(close(a.theta_rad_s2, -1e-4 / 0.02), "{}", a.theta_rad_s2);
        assert_eq!(a.com_m_s2, [0.0, 0.0]);
    }
}

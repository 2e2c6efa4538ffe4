//! One cilia bundle: tip kinematics (eq. 4) and the contact force (eqs. 5-6), for the printed
//! law's projected tip and for the anchored law's tracked tip (docs/model.md).

use crate::params::Cilium;

/// Body pose and rates that the cilia see.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    pub x_m: f64,
    pub z_m: f64,
    pub sin_theta: f64,
    pub cos_theta: f64,
    pub vx_m_s: f64,
    pub vz_m_s: f64,
    pub theta_dot_rad_s: f64,
}

impl Pose {
    /// The pose and rates of a state vector (`idx` layout).
    #[inline(always)]
    pub fn of_state(y: &[f64]) -> Pose {
        use super::idx;
        let (sin_theta, cos_theta) = crate::trig::sin_cos(y[idx::THETA]);
        Pose {
            x_m: y[idx::X],
            z_m: y[idx::Z],
            sin_theta,
            cos_theta,
            vx_m_s: y[idx::VX],
            vz_m_s: y[idx::VZ],
            theta_dot_rad_s: y[idx::THETA_DOT],
        }
    }
}

/// Where the undeformed tip is, relative to the COM and to the surface.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tip {
    /// a_i: x offset of the tip from the COM (m); also the arm of F_iz in eq. 3.
    pub a_m: f64,
    /// b_i: z offset of the tip from the COM (m); also the arm of the tangential force.
    pub b_m: f64,
    /// p_iz of eq. 4 (m): contact when ≤ 0.
    pub pz_m: f64,
    /// ṗ_ix (m/s): the slip velocity.
    pub vx_m_s: f64,
    /// ṗ_iz (m/s).
    pub vz_m_s: f64,
    /// sin(θ + φ_i), cos(θ + φ_i).
    pub sin_tilt: f64,
    pub cos_tilt: f64,
}

/// p_iz of eq. 4 alone: all that a cilium in the air needs.
#[inline]
pub fn tip_height(c: &Cilium, pose: &Pose) -> f64 {
    let sin_tilt = pose.sin_theta * c.cos_angle + pose.cos_theta * c.sin_angle;
    pose.z_m + c.root_x_m * pose.sin_theta + c.root_z_m * pose.cos_theta - c.length_m * sin_tilt
}

/// Eq. 4 and its time derivative.
#[inline]
pub fn tip(c: &Cilium, pose: &Pose) -> Tip {
    let (st, ct) = (pose.sin_theta, pose.cos_theta);
    let sin_tilt = st * c.cos_angle + ct * c.sin_angle;
    let cos_tilt = ct * c.cos_angle - st * c.sin_angle;
    let a_m = c.root_x_m * ct - c.root_z_m * st - c.length_m * cos_tilt;
    let b_m = c.root_x_m * st + c.root_z_m * ct - c.length_m * sin_tilt;
    Tip {
        a_m,
        b_m,
        pz_m: pose.z_m + b_m,
        vx_m_s: pose.vx_m_s - pose.theta_dot_rad_s * b_m,
        vz_m_s: pose.vz_m_s + pose.theta_dot_rad_s * a_m,
        sin_tilt,
        cos_tilt,
    }
}

/// Eq. 6 for a cilium whose tip is at or below the surface.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactForce {
    /// F_ix, F_iz of eq. 6 (N), before the unilateral rule.
    pub fx_n: f64,
    pub fz_n: f64,
    /// Power of the two dampers, c_h ḣ*² + c_φ φ̇*² (W).
    pub damper_power_w: f64,
}

/// The printed law's equivalent deformation of a cilium whose tip is at or below the surface
/// (docs/model.md, eq. 6): h* = h + p_iz sin(θ+φ) (m) and φ* − φ = p_iz cos(θ+φ)/h (rad).
#[inline(always)]
pub fn deflection(c: &Cilium, tip: &Tip) -> (f64, f64) {
    let p = tip.pz_m;
    (c.length_m + p * tip.sin_tilt, p * tip.cos_tilt / c.length_m)
}

#[inline]
pub fn contact_force(c: &Cilium, pose: &Pose, tip: &Tip) -> ContactForce {
    let p = tip.pz_m;
    let (s, co) = (tip.sin_tilt, tip.cos_tilt);
    let w = pose.theta_dot_rad_s;
    // Equivalent deformation h* and rotation φ* and their rates (docs/model.md; the damper acts on ḣ*).
    let (h_star, phi_shift) = deflection(c, tip);
    let h_star_dot = tip.vz_m_s * s + p * co * w;
    let phi_star_dot = (tip.vz_m_s * co - p * s * w) / c.length_m;
    let f_h = -c.stiffness_n_m * p * s - c.damping_n_s_m * h_star_dot;
    let f_phi = (-c.rot_stiffness_n_m_rad * phi_shift - c.rot_damping_n_m_s_rad * phi_star_dot) / h_star;
    // Direction θ + φ*: rotate (θ + φ) by the small shift.
    let (sd, cd) = crate::trig::sin_cos(phi_shift);
    let sin_dir = s * cd + co * sd;
    let cos_dir = co * cd - s * sd;
    ContactForce {
        fx_n: f_h * cos_dir - f_phi * sin_dir,
        fz_n: f_h * sin_dir + f_phi * cos_dir,
        damper_power_w: c.damping_n_s_m * h_star_dot * h_star_dot
            + c.rot_damping_n_m_s_rad * phi_star_dot * phi_star_dot,
    }
}

/// x offset a_i of the undeformed tip from the COM (m, eq. 4).
#[inline]
pub fn tip_x_offset(c: &Cilium, pose: &Pose) -> f64 {
    let cos_tilt = pose.cos_theta * c.cos_angle - pose.sin_theta * c.sin_angle;
    c.root_x_m * pose.cos_theta - c.root_z_m * pose.sin_theta - c.length_m * cos_tilt
}

/// The root (hinge) of a cilium in the surface frame and its velocity.
#[derive(Clone, Copy, Debug, Default)]
pub struct Root {
    pub x_m: f64,
    pub z_m: f64,
    pub vx_m_s: f64,
    pub vz_m_s: f64,
}

#[inline]
pub fn root(c: &Cilium, pose: &Pose) -> Root {
    let (st, ct) = (pose.sin_theta, pose.cos_theta);
    let ox = c.root_x_m * ct - c.root_z_m * st;
    let oz = c.root_x_m * st + c.root_z_m * ct;
    Root {
        x_m: pose.x_m + ox,
        z_m: pose.z_m + oz,
        vx_m_s: pose.vx_m_s - pose.theta_dot_rad_s * oz,
        vz_m_s: pose.vz_m_s + pose.theta_dot_rad_s * ox,
    }
}

/// An anchored cilium: shape and force with its tip held at a point of the surface
/// (docs/model.md, "The anchored law"). The force is affine in the tip's slip rate ξ̇:
/// F = F⁰ + ξ̇ F¹.
#[derive(Clone, Copy, Debug, Default)]
pub struct AnchoredShape {
    /// h* = |R − T| (m).
    pub length_m: f64,
    /// e_r = (cos ψ*, sin ψ*): from the tip to the root.
    pub cos_psi: f64,
    pub sin_psi: f64,
    /// φ* − φ = ψ* − (θ + φ) (rad).
    pub bend_rad: f64,
    /// ḣ* and φ̇* with the tip at rest (m/s, rad/s).
    pub length_rate0_m_s: f64,
    pub bend_rate0_rad_s: f64,
    /// F⁰ (N): the force on the body with the tip at rest.
    pub f0: [f64; 2],
    /// F¹ = ∂F/∂ξ̇ (N·s/m) = c_h (e_r·τ) e_r − (c_φ (e_r × τ)/h*²) e_t, with the tip moving at
    /// ξ̇ τ along the ground, τ = (1, dz/dx) (on flat ground c_h cos ψ* e_r − (c_φ sin ψ*/h*²) e_t).
    pub f1: [f64; 2],
    /// ∂ḣ*/∂ξ̇ = −e_r·τ and ∂φ̇*/∂ξ̇ = (e_r × τ)/h* (flat: −cos ψ*, sin ψ*/h*).
    pub length_per_slip: f64,
    pub bend_per_slip_rad_m: f64,
}

impl AnchoredShape {
    /// ḣ* and φ̇* when the tip slides at ξ̇.
    #[inline]
    pub fn rates(&self, slip_m_s: f64) -> (f64, f64) {
        (
            self.length_rate0_m_s + slip_m_s * self.length_per_slip,
            self.bend_rate0_rad_s + slip_m_s * self.bend_per_slip_rad_m,
        )
    }

    /// F = F⁰ + ξ̇ F¹.
    #[inline]
    pub fn force(&self, slip_m_s: f64) -> [f64; 2] {
        [self.f0[0] + slip_m_s * self.f1[0], self.f0[1] + slip_m_s * self.f1[1]]
    }
}

/// Eq. 6 with the shape of a cilium whose root is at `root` and whose tip is at (x, z) on ground
/// along which the tip moves at ξ̇·`along` (`along` = (1, dz/dx); (1, 0) on flat ground).
#[inline(always)]
pub fn anchored_shape(
    c: &Cilium,
    pose: &Pose,
    root: &Root,
    tip_x_m: f64,
    tip_z_m: f64,
    along: [f64; 2],
) -> AnchoredShape {
    let (dx, dz) = (root.x_m - tip_x_m, root.z_m - tip_z_m);
    let length_m = (dx * dx + dz * dz).sqrt();
    // One division: the force waits on these quotients, and a division is slow.
    let inverse_length = 1.0 / length_m;
    let (cos_psi, sin_psi) = (dx * inverse_length, dz * inverse_length);
    // θ + φ as a unit vector; the bend is the angle from it to e_r.
    let (st, ct) = (pose.sin_theta, pose.cos_theta);
    let ux = ct * c.cos_angle - st * c.sin_angle;
    let uz = st * c.cos_angle + ct * c.sin_angle;
    // From R − T itself: the angle does not depend on its length, and this way it does not
    // wait on the square root and the division.
    let bend_rad = crate::trig::atan2_small(ux * dz - uz * dx, ux * dx + uz * dz);
    let length_rate0_m_s = cos_psi * root.vx_m_s + sin_psi * root.vz_m_s;
    let psi_rate0 = (cos_psi * root.vz_m_s - sin_psi * root.vx_m_s) * inverse_length;
    let bend_rate0_rad_s = psi_rate0 - pose.theta_dot_rad_s;
    let f_h = c.stiffness_n_m * (c.length_m - length_m) - c.damping_n_s_m * length_rate0_m_s;
    let f_phi = (-c.rot_stiffness_n_m_rad * bend_rad - c.rot_damping_n_m_s_rad * bend_rate0_rad_s) * inverse_length;
    // e_r = (cos ψ*, sin ψ*), e_t = (−sin ψ*, cos ψ*).
    let f0 = [f_h * cos_psi - f_phi * sin_psi, f_h * sin_psi + f_phi * cos_psi];
    // e_r·τ and e_r × τ; on flat ground (τ = (1, 0)) exactly cos ψ* and −sin ψ*.
    let radial = cos_psi * along[0] + sin_psi * along[1];
    let cross = cos_psi * along[1] - sin_psi * along[0];
    let g_h = c.damping_n_s_m * radial;
    let g_phi = c.rot_damping_n_m_s_rad * cross * (inverse_length * inverse_length);
    let f1 = [g_h * cos_psi - g_phi * sin_psi, g_h * sin_psi + g_phi * cos_psi];
    AnchoredShape {
        length_m,
        cos_psi,
        sin_psi,
        bend_rad,
        length_rate0_m_s,
        bend_rate0_rad_s,
        f0,
        f1,
        length_per_slip: -radial,
        bend_per_slip_rad_m: -cross * inverse_length,
    }
}

/// ½k_h(h − h*)² + ½k_φ(φ − φ*)²: the elastic energy of a bent cilium (J).
#[inline]
pub fn elastic_energy_j(c: &Cilium, length_m: f64, bend_rad: f64) -> f64 {
    let dh = c.length_m - length_m;
    0.5 * c.stiffness_n_m * dh * dh + 0.5 * c.rot_stiffness_n_m_rad * bend_rad * bend_rad
}

/// h* in the air, relaxing from the lift-off length at k_h/c_h (`relaxed_shape`'s length).
#[inline]
pub fn relaxed_length(c: &Cilium, lift_length_m: f64, elapsed_s: f64) -> f64 {
    let exponent = elapsed_s * c.stiffness_n_m / c.damping_n_s_m;
    if c.damping_n_s_m > 0.0 && exponent < 50.0 {
        c.length_m + (lift_length_m - c.length_m) * (-exponent).exp()
    } else {
        c.length_m
    }
}

/// k/c of a spring-damper pair: the rate of its relaxation (1/s); infinite without damping.
#[inline]
pub fn relaxation_rate(stiffness: f64, damping: f64) -> f64 {
    if damping > 0.0 {
        stiffness / damping
    } else {
        f64::INFINITY
    }
}

/// A massless cilium in the air relaxes through its dampers: h* − h and φ* − φ decay at
/// k_h/c_h and k_φ/c_φ from their values at lift-off (instantly without damping).
#[inline]
pub fn relaxed_shape(c: &Cilium, lift_length_m: f64, lift_bend_rad: f64, elapsed_s: f64) -> (f64, f64) {
    let decay = |stiffness: f64, damping: f64| {
        let exponent = elapsed_s * stiffness / damping;
        // Beyond 50 time constants the rest (2e-22 of the lift-off deflection) is below any
        // tolerance; exp's slow underflow path is not worth it.
        if damping > 0.0 && exponent < 50.0 {
            (-exponent).exp()
        } else {
            0.0
        }
    };
    let length = c.length_m + (lift_length_m - c.length_m) * decay(c.stiffness_n_m, c.damping_n_s_m);
    let bend = lift_bend_rad * decay(c.rot_stiffness_n_m_rad, c.rot_damping_n_m_s_rad);
    (length, bend)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn level_pose(z_m: f64) -> Pose {
        Pose { x_m: 0.0, z_m, sin_theta: 0.0, cos_theta: 1.0, vx_m_s: 0.0, vz_m_s: 0.0, theta_dot_rad_s: 0.0 }
    }

    #[test]
    fn tip_height_matches_eq4_at_level_pose() {
        let p = Params::table1();
        let c = &p.cilia[0];
        let t = tip(c, &level_pose(0.035));
        // r_iz − h sin 70° = −0.02 − 0.01596·0.9397 = −0.034997...
        let want = 0.035 - 0.02 - 0.01596 * 70f64.to_radians().sin();
        assert!((t.pz_m - want).abs() < 1e-16);
        assert!((t.a_m - (0.035 - 0.01596 * 70f64.to_radians().cos())).abs() < 1e-16);
    }

    #[test]
    fn tip_height_alone_equals_eq4() {
        let p = Params::table1();
        for (k, c) in p.cilia.iter().enumerate() {
            let theta = 0.3 * k as f64 - 1.0;
            let pose = Pose {
                x_m: 0.1,
                z_m: 0.02,
                sin_theta: theta.sin(),
                cos_theta: theta.cos(),
                vx_m_s: 0.0,
                vz_m_s: 0.0,
                theta_dot_rad_s: 0.0,
            };
            assert!((tip_height(c, &pose) - tip(c, &pose).pz_m).abs() < 1e-17);
        }
    }

    #[test]
    fn static_force_is_the_spring_along_the_cilium_to_first_order() {
        // A tip pressed 1 µm in: F_h = k·1e-6·sinφ along the cilium, F_φ small.
        let p = Params::table1();
        let c = &p.cilia[0];
        let t0 = tip(c, &level_pose(0.0));
        let pose = level_pose(-t0.pz_m - 1e-6);
        let t = tip(c, &pose);
        let f = contact_force(c, &pose, &t);
        let s = 70f64.to_radians().sin();
        let fz_spring = 2e3 * 1e-6 * s * s;
        assert!((f.fz_n - fz_spring).abs() / fz_spring < 1e-3, "{} vs {}", f.fz_n, fz_spring);
        // x-component of the slanted spring: cot φ of the normal one (the model page's 0.36).
        assert!((f.fx_n / f.fz_n - 1.0 / 70f64.to_radians().tan()).abs() < 1e-3);
    }
}

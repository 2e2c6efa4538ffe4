//! The body's own contact with the ground (docs/model.md, "Terrain"): a penalty between the
//! body's outline (a convex polygon in the body frame) and the surface, so that a robot driven
//! into a rock taller than its cilia reach is stopped or tipped, never passed through.
//!
//! Two kinds of contact point, each with a depth d ≥ 0 and a unit direction n that pushes the
//! body out: an outline vertex below the surface (d its distance to the nearest surface point),
//! and a terrain peak (a convex corner or a rock top) inside the outline (d its distance to the
//! nearest edge). The normal force is Hunt and Crossley's F_n = max(0, k d (1 + β ḋ)), the
//! friction −μ F_n tanh(v_t / v_s) along the tangent. ½ k d² is elastic energy; the damping
//! and the friction dissipate.

use super::cilia::Pose;
use crate::ground::Surface;
use crate::params::BodyContact;
pub use crate::params::MAX_OUTLINE_VERTICES;

/// The body contact's forces on the body and its powers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyContactLoad {
    pub force_x_n: f64,
    pub force_z_n: f64,
    pub torque_n_m: f64,
    /// Power lost to the damping and the friction (W, ≥ 0).
    pub dissipation_w: f64,
    /// Σ ½ k d² (J).
    pub elastic_energy_j: f64,
    /// Σ F_n (N) and the largest depth (m).
    pub normal_force_n: f64,
    pub max_depth_m: f64,
}

/// A point where the body meets the ground: where (world frame), how deep, the direction that
/// pushes the body out, and how fast the depth grows.
struct ContactPoint {
    at_m: [f64; 2],
    depth_m: f64,
    push: [f64; 2],
}

impl BodyContactLoad {
    fn add(&mut self, bc: &BodyContact, pose: &Pose, c: ContactPoint) {
        let lever = [c.at_m[0] - pose.x_m, c.at_m[1] - pose.z_m];
        let w = pose.theta_dot_rad_s;
        // Velocity of the body's material point at the contact; the ground is fixed.
        let v = [pose.vx_m_s - w * lever[1], pose.vz_m_s + w * lever[0]];
        let depth_rate = -(v[0] * c.push[0] + v[1] * c.push[1]);
        let elastic = bc.stiffness_n_m * c.depth_m;
        let normal = (elastic * (1.0 + bc.damping_s_m * depth_rate)).max(0.0);
        let tangent = [c.push[1], -c.push[0]];
        let slip = v[0] * tangent[0] + v[1] * tangent[1];
        let friction = -bc.friction_mu * normal * (slip / bc.slip_speed_m_s).tanh();
        let f = [normal * c.push[0] + friction * tangent[0], normal * c.push[1] + friction * tangent[1]];
        self.force_x_n += f[0];
        self.force_z_n += f[1];
        self.torque_n_m += lever[0] * f[1] - lever[1] * f[0];
        // The normal force's power beyond the elastic part, and the friction's.
        self.dissipation_w += (normal - elastic) * depth_rate - friction * slip;
        self.elastic_energy_j += 0.5 * elastic * c.depth_m;
        self.normal_force_n += normal;
        self.max_depth_m = self.max_depth_m.max(c.depth_m);
    }
}

/// The outline's vertices in the world (surface) frame, and their count.
fn vertices(bc: &BodyContact, pose: &Pose) -> ([[f64; 2]; MAX_OUTLINE_VERTICES], usize) {
    let (s, c) = (pose.sin_theta, pose.cos_theta);
    let mut world = [[0.0; 2]; MAX_OUTLINE_VERTICES];
    for (w, v) in world.iter_mut().zip(&bc.outline_m) {
        *w = [pose.x_m + v[0] * c - v[1] * s, pose.z_m + v[0] * s + v[1] * c];
    }
    (world, bc.outline_m.len())
}

/// How far the outline reaches from the COM (m): a body whose COM is higher than this above
/// the highest ground touches nothing.
pub fn reach_m(bc: &BodyContact) -> f64 {
    bc.outline_m.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max)
}

/// The body contact at a pose; zero (and no arithmetic on the caller's sums) when nothing
/// touches. `reach_m` is `reach_m(bc)`.
#[inline(always)]
pub fn evaluate(bc: &BodyContact, surface: &Surface, pose: &Pose, reach_m: f64) -> Option<BodyContactLoad> {
    let top = surface.max_height_m();
    if bc.stiffness_n_m == 0.0 || pose.z_m - reach_m > top {
        return None;
    }
    // The usual case on flat ground: the COM within reach, every vertex above it (no array).
    let (sin, cos) = (pose.sin_theta, pose.cos_theta);
    if bc.outline_m.iter().all(|v| pose.z_m + v[0] * sin + v[1] * cos >= top) {
        return None;
    }
    touching(bc, surface, pose, top)
}

/// `evaluate` once a vertex may be below the highest ground `top`: out of line, since it is rare.
#[inline(never)]
fn touching(bc: &BodyContact, surface: &Surface, pose: &Pose, top: f64) -> Option<BodyContactLoad> {
    let (world, n) = vertices(bc, pose);
    let world = &world[..n];
    let mut load: Option<BodyContactLoad> = None;
    let (mut x_lo, mut x_hi, mut z_lo, mut z_hi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &v in world {
        (x_lo, x_hi, z_lo, z_hi) = (x_lo.min(v[0]), x_hi.max(v[0]), z_lo.min(v[1]), z_hi.max(v[1]));
        if let Some(p) = surface.penetration(v) {
            let point = ContactPoint { at_m: v, depth_m: p.depth_m, push: p.push };
            load.get_or_insert_with(BodyContactLoad::default).add(bc, pose, point);
        }
    }
    // Peaks are on the surface: none can be inside an outline entirely above it.
    let peaks = if z_lo < top { surface.peaks_between(x_lo, x_hi) } else { &[] };
    for &q in peaks {
        if q[1] <= z_lo || q[1] >= z_hi {
            continue;
        }
        if let Some((depth_m, outward)) = inside(world, q) {
            // The peak leaves through the nearest edge: the body is pushed against its normal.
            let point = ContactPoint { at_m: q, depth_m, push: [-outward[0], -outward[1]] };
            load.get_or_insert_with(BodyContactLoad::default).add(bc, pose, point);
        }
    }
    load
}

/// A point strictly inside a convex counter-clockwise polygon: its distance to the nearest edge
/// and that edge's outward normal.
fn inside(world: &[[f64; 2]], q: [f64; 2]) -> Option<(f64, [f64; 2])> {
    let mut best: Option<(f64, [f64; 2])> = None;
    for k in 0..world.len() {
        let (a, b) = (world[k], world[(k + 1) % world.len()]);
        let (ex, ez) = (b[0] - a[0], b[1] - a[1]);
        let length = ex.hypot(ez);
        let outward = [ez / length, -ex / length];
        let depth = (a[0] - q[0]) * outward[0] + (a[1] - q[1]) * outward[1];
        if !(depth > 0.0) {
            return None;
        }
        if best.is_none_or(|(d, _)| depth < d) {
            best = Some((depth, outward));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ground::terrain::{Rock, Terrain, TerrainSpec};
    use std::sync::Arc;

    fn evaluate_square(bc: &BodyContact, s: &Surface, p: &Pose) -> Option<BodyContactLoad> {
        evaluate(bc, s, p, reach_m(bc))
    }

    fn square() -> BodyContact {
        BodyContact {
            outline_m: vec![[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]],
            stiffness_n_m: 1e3,
            damping_s_m: 0.0,
            friction_mu: 0.5,
            slip_speed_m_s: 1e-4,
        }
    }

    fn pose(x: f64, z: f64, theta: f64, vx: f64, vz: f64) -> Pose {
        Pose {
            x_m: x,
            z_m: z,
            sin_theta: theta.sin(),
            cos_theta: theta.cos(),
            vx_m_s: vx,
            vz_m_s: vz,
            theta_dot_rad_s: 0.0,
        }
    }

    #[test]
    fn a_level_square_pressed_into_flat_ground_feels_k_d_at_two_corners() {
        let l = evaluate_square(&square(), &Surface::Flat, &pose(0.0, 0.009, 0.0, 0.0, 0.0)).unwrap();
        assert!((l.force_z_n - 2.0 * 1e3 * 0.001).abs() < 1e-12);
        assert!(l.force_x_n.abs() < 1e-15 && l.torque_n_m.abs() < 1e-15);
        assert!((l.elastic_energy_j - 2.0 * 0.5 * 1e3 * 1e-6).abs() < 1e-15);
        assert!(evaluate_square(&square(), &Surface::Flat, &pose(0.0, 0.0101, 0.0, 0.0, 0.0)).is_none());
    }

    #[test]
    fn sliding_corners_feel_coulomb_friction_and_dissipate_its_power() {
        let l = evaluate_square(&square(), &Surface::Flat, &pose(0.0, 0.009, 0.0, 0.01, 0.0)).unwrap();
        let normal = 2.0;
        let friction = -0.5 * normal * (0.01f64 / 1e-4).tanh();
        assert!((l.force_x_n - friction).abs() < 1e-12);
        assert!((l.dissipation_w + friction * 0.01).abs() < 1e-14);
        // The friction at the bottom corners pitches the body forward (nose down): negative torque
        // about the COM for a force toward −x below it.
        assert!((l.torque_n_m - 0.01 * friction).abs() < 1e-14);
    }

    #[test]
    fn damping_adds_to_the_normal_force_while_pressing_and_never_pulls() {
        let mut bc = square();
        bc.damping_s_m = 50.0;
        let pressing = evaluate_square(&bc, &Surface::Flat, &pose(0.0, 0.009, 0.0, 0.0, -0.01)).unwrap();
        assert!((pressing.force_z_n - 2.0 * (1.0 + 50.0 * 0.01)).abs() < 1e-12);
        assert!((pressing.dissipation_w - 2.0 * 1.0 * 50.0 * 0.01 * 0.01).abs() < 1e-12);
        let leaving = evaluate_square(&bc, &Surface::Flat, &pose(0.0, 0.009, 0.0, 0.0, 0.05)).unwrap();
        assert_eq!(leaving.force_z_n, 0.0);
        assert!((leaving.dissipation_w - 2.0 * 1.0 * 0.05).abs() < 1e-12);
    }

    #[test]
    fn a_rock_top_inside_the_outline_pushes_the_body_off_the_nearest_edge() {
        let rock = Rock { x_m: 0.002, radius_m: 0.02, height_m: 0.005 };
        let t = Terrain::new(&TerrainSpec { rocks: vec![rock], ..Default::default() }).unwrap();
        let s = Surface::Terrain(Arc::new(t));
        // Body bottom at z = 0.0045: the top (0.002, 0.005) is 0.5 mm inside.
        let mut bc = square();
        bc.friction_mu = 0.0;
        let l = evaluate_square(&bc, &s, &pose(0.0, 0.0145, 0.0, 0.0, 0.0)).unwrap();
        assert!((l.max_depth_m - 5e-4).abs() < 1e-15);
        assert!((l.force_z_n - 0.5).abs() < 1e-12 && l.force_x_n.abs() < 1e-15);
        // Applied at the top, 2 mm ahead of the COM: a nose-up torque.
        assert!((l.torque_n_m - 0.002 * 0.5).abs() < 1e-14);
    }

    #[test]
    fn the_force_is_minus_the_gradient_of_the_elastic_energy() {
        let rock = Rock { x_m: 0.004, radius_m: 0.02, height_m: 0.006 };
        let t = Terrain::new(&TerrainSpec { rocks: vec![rock], ..Default::default() }).unwrap();
        let s = Surface::Terrain(Arc::new(t));
        let mut bc = square();
        bc.friction_mu = 0.0;
        let (x, z, th) = (0.012, 0.012, 0.2);
        let energy =
            |x: f64, z: f64, th: f64| evaluate_square(&bc, &s, &pose(x, z, th, 0.0, 0.0)).unwrap().elastic_energy_j;
        let l = evaluate_square(&bc, &s, &pose(x, z, th, 0.0, 0.0)).unwrap();
        let h = 1e-8;
        let fx = -(energy(x + h, z, th) - energy(x - h, z, th)) / (2.0 * h);
        let fz = -(energy(x, z + h, th) - energy(x, z - h, th)) / (2.0 * h);
        let tq = -(energy(x, z, th + h) - energy(x, z, th - h)) / (2.0 * h);
        assert!((fx - l.force_x_n).abs() < 1e-6 * l.force_z_n.abs().max(1.0), "{fx} {}", l.force_x_n);
        assert!((fz - l.force_z_n).abs() < 1e-6, "{fz} {}", l.force_z_n);
        assert!((tq - l.torque_n_m).abs() < 1e-8, "{tq} {}", l.torque_n_m);
    }
}

//! The initial state (docs/model.md, "The initial state"): X_G0, θ0, rest, Ω0, ω = 0, and Z_G0 either
//! given or the law's equilibrium. For the anchored law the equilibrium is quasi-static and
//! path-dependent: lower the robot until the tips touch, anchor them, and ramp the load.

use super::{printed, ContactLaw};
use crate::ground::Surface;
use crate::model::body::gravity_in_surface_frame;
use crate::model::cilia::{self, Pose};
use crate::model::{idx, BASE};
use crate::params::{InvalidParameter, Params};

/// How the start was reached, reported with the result.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StartReport {
    pub x_m: f64,
    pub z_m: f64,
    pub theta_rad: f64,
    /// The COM height at which the undeformed tips first touch (m); NaN for a numeric z0
    /// under the printed law.
    pub touch_z_m: f64,
    /// Per cilium: the anchor (NaN if free) and the equilibrium's set (`MODE_NAMES` codes).
    pub anchors_m: Vec<f64>,
    pub modes: Vec<u8>,
    /// Largest force (N) or torque (N·m) imbalance left by the solve; 0 when not solved.
    pub residual: f64,
}

/// Tolerance within which a tip counts as touching the surface at a numeric start (m).
const TOUCH_M: f64 = 1e-12;
/// Load steps of the ramp (docs/model.md: λ = 1/50 … 1).
const RAMP_STEPS: usize = 50;

/// The state vector at t = 0 and the report; the law sets its components and initial modes.
pub fn initial_state(params: &Params, law: &mut ContactLaw) -> Result<(Vec<f64>, StartReport), InvalidParameter> {
    let mut y = vec![0.0; BASE + law.extra_states()];
    y[idx::X] = params.body.x0_m;
    y[idx::THETA] = params.body.theta0_rad;
    y[idx::VX] = params.body.vx0_m_s;
    y[idx::VZ] = params.body.vz0_m_s;
    y[idx::MOTOR_ANGLE] = params.motor.initial_angle_rad;
    let report = law.start(params, &mut y)?;
    Ok((y, report))
}

/// The height of the ground under the undeformed tips at x0, θ0, which must be level for an
/// equilibrium start (docs/model.md, "Terrain"); 0 on flat ground.
pub fn level_ground_under_tips(params: &Params) -> Result<f64, InvalidParameter> {
    let b = &params.body;
    let tips = undeformed_tips(params, &at_rest(b.x0_m, printed::touch_height_m(params), b.theta0_rad));
    let ground = params.surface.height_m(tips[0][0]);
    let uneven = tips.iter().any(|t| {
        let g = params.surface.ground(t[0]);
        (g.height_m - ground).abs() > TOUCH_M || g.along[1] != 0.0
    });
    if uneven {
        return Err(InvalidParameter {
            field: "body.z0_m".into(),
            message: format!(
                "= \"equilibrium\" needs level ground under the tips at body.x0_m = {} m (the terrain there is \
                 not level); move body.x0_m onto level ground or give body.z0_m in metres",
                b.x0_m
            ),
        });
    }
    Ok(ground)
}

fn at_rest(x_m: f64, z_m: f64, theta_rad: f64) -> Pose {
    let (sin_theta, cos_theta) = crate::trig::sin_cos(theta_rad);
    Pose { x_m, z_m, sin_theta, cos_theta, vx_m_s: 0.0, vz_m_s: 0.0, theta_dot_rad_s: 0.0 }
}

/// Undeformed tip positions (m) at a pose.
fn undeformed_tips(params: &Params, pose: &Pose) -> Vec<[f64; 2]> {
    params.cilia.iter().map(|c| [pose.x_m + cilia::tip_x_offset(c, pose), cilia::tip_height(c, pose)]).collect()
}

/// A numeric z0: undeformed cilia that have never touched; tips within 1e-12 m anchor.
pub fn anchored_placed(params: &Params, z_m: f64) -> Result<StartReport, InvalidParameter> {
    let b = &params.body;
    let pose = at_rest(b.x0_m, z_m, b.theta0_rad);
    let tips = undeformed_tips(params, &pose);
    let surface = &params.surface;
    let clearance: Vec<f64> = tips.iter().map(|t| t[1] - surface.height_m(t[0])).collect();
    let below: Vec<usize> = (0..tips.len()).filter(|&i| clearance[i] < -TOUCH_M).collect();
    if !below.is_empty() {
        let lowest = clearance.iter().copied().fold(f64::INFINITY, f64::min);
        return Err(InvalidParameter {
            field: "body.z0_m".into(),
            message: format!(
                "= {z_m}: the tips of cilia {below:?} start below the surface (the lowest by {:.4e} m); the \
                 anchored law has no penetration: give body.z0_m ≥ {:.6} m, \"equilibrium\", or \
                 contact.law = \"printed\"",
                -lowest,
                ((z_m - lowest) * 1e6).ceil() / 1e6
            ),
        });
    }
    let mut report = StartReport {
        x_m: b.x0_m,
        z_m,
        theta_rad: b.theta0_rad,
        touch_z_m: f64::NAN,
        anchors_m: vec![f64::NAN; tips.len()],
        modes: vec![super::mode_code::AIR; tips.len()],
        residual: 0.0,
    };
    for (i, t) in tips.iter().enumerate() {
        if t[1] - surface.height_m(t[0]) <= TOUCH_M {
            report.anchors_m[i] = t[0];
            report.modes[i] = super::mode_code::STICK;
        }
    }
    Ok(report)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Rest {
    Stuck,
    SlidingForward,
    SlidingBackward,
    Free,
}

struct Statics<'a> {
    params: &'a Params,
    surface: Surface,
    mu_forward: Vec<f64>,
    mu_backward: Vec<f64>,
}

impl Statics<'_> {
    /// Static forces (N) of every cilium and the pose, with anchors `xi` and set `rest`.
    fn forces(&self, x: f64, z: f64, theta: f64, xi: &[f64], rest: &[Rest]) -> (Pose, Vec<[f64; 2]>) {
        let pose = at_rest(x, z, theta);
        let forces = self
            .params
            .cilia
            .iter()
            .enumerate()
            .map(|(i, c)| {
                if rest[i] == Rest::Free {
                    return [0.0, 0.0];
                }
                let root = cilia::root(c, &pose);
                let ground = self.surface.ground(xi[i]);
                cilia::anchored_shape(c, &pose, &root, xi[i], ground.height_m, ground.along).f0
            })
            .collect();
        (pose, forces)
    }

    /// The equations of the quasi-static rest: the body's balance at load λ·G, and each sliding
    /// tip on its cone edge. Unknowns u = [X, Z, θ, ξ of each sliding tip].
    fn residual(&self, u: &[f64], xi_fixed: &[f64], rest: &[Rest], load: Load) -> Vec<f64> {
        let mut xi = xi_fixed.to_vec();
        let mut k = 3;
        for (i, r) in rest.iter().enumerate() {
            if matches!(r, Rest::SlidingForward | Rest::SlidingBackward) {
                xi[i] = u[k];
                k += 1;
            }
        }
        let (pose, forces) = self.forces(u[0], u[1], u[2], &xi, rest);
        let mut out = vec![load.force_n[0], load.force_n[1], 0.0];
        for (i, f) in forces.iter().enumerate() {
            out[0] += f[0];
            out[1] += f[1];
            out[2] += (xi[i] - pose.x_m) * f[1] - (self.surface.height_m(xi[i]) - pose.z_m) * f[0];
        }
        if load.eccentric_weight_n != [0.0, 0.0] {
            // The coupled drive's eccentric mass at b + r_e u(θ + Ω0), its weight's torque.
            let m = &self.params.motor;
            let (st, ct) = u[2].sin_cos();
            let b = crate::model::drive::axis_arm_m(m, st, ct);
            let (sp, cp) = (u[2] + m.initial_angle_rad).sin_cos();
            let arm = [b[0] + m.eccentric_radius_m * cp, b[1] + m.eccentric_radius_m * sp];
            out[2] += arm[0] * load.eccentric_weight_n[1] - arm[1] * load.eccentric_weight_n[0];
        }
        for (i, r) in rest.iter().enumerate() {
            match r {
                Rest::SlidingForward => out.push(forces[i][0] + self.mu_forward[i] * forces[i][1]),
                Rest::SlidingBackward => out.push(forces[i][0] - self.mu_backward[i] * forces[i][1]),
                _ => {}
            }
        }
        out
    }

    /// Newton's method with a central-difference Jacobian, iterated until the residual stops
    /// falling (round-off); returns the best iterate and its largest residual.
    fn solve(&self, u0: &[f64], xi: &[f64], rest: &[Rest], load: Load) -> Option<(Vec<f64>, f64)> {
        let mut u = u0.to_vec();
        let m = u.len();
        let (mut best_u, mut best) = (u.clone(), f64::INFINITY);
        let mut stalled = 0;
        for _ in 0..60 {
            let r = self.residual(&u, xi, rest, load);
            let size = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if !size.is_finite() {
                return None;
            }
            if size < best {
                (best_u, best) = (u.clone(), size);
                stalled = 0;
            } else {
                stalled += 1;
                if stalled >= 3 {
                    break;
                }
            }
            if size == 0.0 {
                break;
            }
            let mut jac = vec![vec![0.0; m]; m];
            for j in 0..m {
                let step = 1e-9 * (1.0 + u[j].abs());
                let (mut up, mut down) = (u.clone(), u.clone());
                up[j] += step;
                down[j] -= step;
                let (rp, rd) = (self.residual(&up, xi, rest, load), self.residual(&down, xi, rest, load));
                for row in 0..m {
                    jac[row][j] = (rp[row] - rd[row]) / (2.0 * step);
                }
            }
            let delta = solve_linear(jac, r.iter().map(|v| -v).collect())?;
            for j in 0..m {
                u[j] += delta[j];
            }
        }
        Some((best_u, best))
    }
}

/// Gaussian elimination with partial pivoting; None when singular.
fn solve_linear(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let m = b.len();
    for col in 0..m {
        let pivot = (col..m).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if !(a[pivot][col].abs() > 0.0) {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..m {
            let factor = a[row][col] / a[col][col];
            for k in col..m {
                a[row][k] -= factor * a[col][k];
            }
            b[row] -= factor * b[col];
        }
    }
    let mut x = vec![0.0; m];
    for row in (0..m).rev() {
        let mut acc = b[row];
        for k in row + 1..m {
            acc -= a[row][k] * x[k];
        }
        x[row] = acc / a[row][row];
    }
    Some(x)
}

fn refuse(message: String) -> InvalidParameter {
    InvalidParameter { field: "body.z0_m".into(), message }
}

/// The load a ramp step puts on the cilia: the weight at G, and the coupled drive's eccentric
/// mass's weight (part of the first) whose torque depends on the pitch.
#[derive(Clone, Copy, Debug)]
struct Load {
    force_n: [f64; 2],
    eccentric_weight_n: [f64; 2],
}

/// One load step of the ramp: finds the consistent set from the previous one.
struct Ramp<'a> {
    params: &'a Params,
    statics: &'a Statics<'a>,
    /// Anchors at the previous load step: a sliding tip's increment must have its slip's sign.
    previous: &'a [f64],
    load: Load,
    /// Violations below this (N) are round-off.
    threshold: f64,
}

/// A set tried on the way, its anchors and solution, and the changes tried from it.
struct Trial {
    rest: Vec<Rest>,
    xi: Vec<f64>,
    start: [f64; 3],
    tried: Vec<(usize, Rest)>,
}

impl Ramp<'_> {
    /// Solve the statics of `rest`: the pose, the anchors with sliding ones updated, and the
    /// residual; None when Newton does not reach round-off.
    fn solve(&self, rest: &[Rest], xi: &[f64], start: [f64; 3]) -> Option<([f64; 3], Vec<f64>, f64)> {
        let mut u = start.to_vec();
        for (i, r) in rest.iter().enumerate() {
            if matches!(r, Rest::SlidingForward | Rest::SlidingBackward) {
                u.push(xi[i]);
            }
        }
        let (solution, size) = self.statics.solve(&u, xi, rest, self.load)?;
        if !(size <= 10.0 * self.threshold) {
            return None;
        }
        let mut trial = xi.to_vec();
        let mut k = 3;
        for (i, r) in rest.iter().enumerate() {
            if matches!(r, Rest::SlidingForward | Rest::SlidingBackward) {
                trial[i] = solution[k];
                k += 1;
            }
        }
        Some(([solution[0], solution[1], solution[2]], trial, size))
    }

    /// The inconsistencies of a solved set, largest first: (tip, new role, size in N).
    fn violations(&self, rest: &[Rest], pose3: [f64; 3], xi: &[f64]) -> Vec<(usize, Rest, f64)> {
        let statics = self.statics;
        let (pose, forces) = statics.forces(pose3[0], pose3[1], pose3[2], xi, rest);
        let undeformed = undeformed_tips(self.params, &pose);
        let mut out = vec![];
        for i in 0..rest.len() {
            let [fx, fz] = forces[i];
            let (mu_f, mu_b) = (statics.mu_forward[i], statics.mu_backward[i]);
            let k_h = self.params.cilia[i].stiffness_n_m;
            let t = self.threshold;
            match rest[i] {
                Rest::Stuck => {
                    // A stuck tip pulled or past an edge slides along the more violated edge.
                    let (forward, backward) = (-mu_f * fz - fx, fx - mu_b * fz);
                    if forward > t && forward >= backward {
                        out.push((i, Rest::SlidingForward, forward));
                    } else if backward > t {
                        out.push((i, Rest::SlidingBackward, backward));
                    } else if fz < -t {
                        out.push((i, Rest::Free, -fz));
                    }
                }
                Rest::SlidingForward | Rest::SlidingBackward => {
                    let moved = xi[i] - self.previous[i];
                    let wrong = if rest[i] == Rest::SlidingForward { -moved } else { moved };
                    if fz < -t {
                        out.push((i, Rest::Free, -fz));
                    } else if wrong * k_h > t {
                        out.push((i, Rest::Stuck, wrong * k_h));
                    }
                }
                Rest::Free => {
                    let depth = statics.surface.height_m(undeformed[i][0]) - undeformed[i][1];
                    if depth * k_h > t {
                        out.push((i, Rest::Stuck, depth * k_h));
                    }
                }
            }
        }
        out.sort_by(|a, b| b.2.total_cmp(&a.2));
        out
    }

    /// Change one tip at a time, the largest violation first, until the set is consistent
    /// (docs/model.md). A change that leaves no tip stuck (the body would be free to slide) passes
    /// instead through re-sticking the sliding tip that moved least; a set without a static
    /// solution is backed out of, and the next violation is tried.
    fn consistent_set(&self, rest: &mut Vec<Rest>, xi: &mut Vec<f64>, start: [f64; 3]) -> Option<(f64, f64, f64, f64)> {
        let n = rest.len();
        let mut history: Vec<Trial> = vec![];
        let mut current = Trial { rest: rest.clone(), xi: xi.clone(), start, tried: vec![] };
        let mut visited: Vec<Vec<Rest>> = vec![rest.clone()];
        for _ in 0..(40 * n + 40) {
            let solved = self.solve(&current.rest, &current.xi, current.start);
            let Some((pose3, trial_xi, size)) = solved else {
                // No static solution: back out to the set before and try its next change.
                current = history.pop()?;
                continue;
            };
            let violations: Vec<_> = self
                .violations(&current.rest, pose3, &trial_xi)
                .into_iter()
                .filter(|&(i, to, _)| !current.tried.contains(&(i, to)))
                .collect();
            let Some(&(i, to, _)) = violations.first() else {
                if self.violations(&current.rest, pose3, &trial_xi).is_empty() {
                    *rest = current.rest;
                    *xi = trial_xi;
                    return Some((pose3[0], pose3[1], pose3[2], size));
                }
                current = history.pop()?;
                continue;
            };
            current.tried.push((i, to));
            let mut next_rest = current.rest.clone();
            let mut next_xi = trial_xi.clone();
            match (next_rest[i], to) {
                (Rest::Free, Rest::Stuck) => {
                    let pose = at_rest(pose3[0], pose3[1], pose3[2]);
                    next_xi[i] = undeformed_tips(self.params, &pose)[i][0];
                }
                (Rest::SlidingForward | Rest::SlidingBackward, Rest::Stuck) => next_xi[i] = self.previous[i],
                _ => {}
            }
            next_rest[i] = to;
            let none_stuck = next_rest.iter().all(|&r| r != Rest::Stuck);
            if none_stuck && next_rest.iter().any(|&r| r != Rest::Free) {
                // Pass through: keep stuck, at its last anchor, the sliding tip that moved least
                // among those sliding the other way than the changed tip (the stuck tip sits
                // between the two groups), else among all.
                let moved = |j: usize| (trial_xi[j] - self.previous[j]).abs();
                let sliding = |j: usize| j != i && matches!(next_rest[j], Rest::SlidingForward | Rest::SlidingBackward);
                let least = |other_way: bool| {
                    (0..n)
                        .filter(|&j| sliding(j) && (!other_way || next_rest[j] != to))
                        .min_by(|&a, &b| moved(a).total_cmp(&moved(b)))
                };
                if let Some(j) = least(true).or_else(|| least(false)) {
                    next_rest[j] = Rest::Stuck;
                    next_xi[j] = self.previous[j];
                }
            }
            if visited.contains(&next_rest) {
                // A set met before on this path: do not cycle; try the next change instead.
                continue;
            }
            visited.push(next_rest.clone());
            let next = Trial { rest: next_rest, xi: next_xi, start: pose3, tried: vec![] };
            history.push(std::mem::replace(&mut current, next));
        }
        None
    }
}

/// The quasi-static rest of docs/model.md under the anchored law.
pub fn anchored_equilibrium(params: &Params) -> Result<StartReport, InvalidParameter> {
    let b = &params.body;
    let n = params.cilia.len();
    let flat_touch = printed::touch_height_m(params);
    let ground = level_ground_under_tips(params)?;
    let touch = flat_touch + ground;
    let pose = at_rest(b.x0_m, touch, b.theta0_rad);
    let tips = undeformed_tips(params, &pose);
    let spread = tips.iter().map(|t| (t[1] - ground).abs()).fold(0.0f64, f64::max);
    if spread > TOUCH_M {
        return Err(InvalidParameter {
            field: "body.z0_m".into(),
            message: format!(
                "= \"equilibrium\": the undeformed tips are not level at θ0 (they differ by {spread:.3e} m; \
                 body.theta0_rad, cilia.length_m, cilia.angle_deg or cilia.root_z_m differ between cilia): \
                 the anchored rest is defined for level tips; give body.z0_m in metres"
            ),
        });
    }
    // Each tip's μ+ and μ− where it touches: a friction patch's μ0 there, or the cilium's own.
    let surface = &params.surface;
    let (mu_forward, mu_backward) = params
        .cilia
        .iter()
        .zip(&tips)
        .map(|(c, tip)| {
            let patch = surface.mu0_on(surface.piece_toward(tip[0], 1.0));
            match params.contact.tip_friction {
                crate::params::TipFriction::Isotropic if patch.is_nan() => (c.friction_mu0, c.friction_mu0),
                crate::params::TipFriction::Isotropic => (patch, patch),
                crate::params::TipFriction::Eq7 if patch.is_nan() => (c.mu_forward, c.mu_backward),
                crate::params::TipFriction::Eq7 => crate::model::friction::eq7(patch, c),
            }
        })
        .unzip();
    let statics = Statics { params, surface: surface.clone(), mu_forward, mu_backward };
    let gravity = gravity_in_surface_frame(params);
    // The coupled drive's eccentric mass is carried too, its weight at the mass (the rotor held
    // at Ω0).
    let eccentric_kg = match params.motor.eccentric {
        crate::params::Eccentric::Coupled => params.motor.eccentric_mass_kg,
        crate::params::Eccentric::Centrifugal => 0.0,
    };
    let mass_kg = b.mass_kg + eccentric_kg;
    let weight = [mass_kg * gravity[0], mass_kg * gravity[1]];
    let mut xi: Vec<f64> = tips.iter().map(|t| t[0]).collect();
    let mut rest = vec![Rest::Stuck; n];
    let (mut x, mut z, mut theta) = (b.x0_m, touch, b.theta0_rad);
    let deepest = 0.5 * params.cilia.iter().map(|c| c.length_m).fold(f64::INFINITY, f64::min);
    let mut residual = 0.0;
    for step in 1..=RAMP_STEPS {
        let lambda = step as f64 / RAMP_STEPS as f64;
        let load = Load {
            force_n: [lambda * weight[0], lambda * weight[1]],
            eccentric_weight_n: [lambda * eccentric_kg * gravity[0], lambda * eccentric_kg * gravity[1]],
        };
        let scale = (load.force_n[0].abs() + load.force_n[1].abs()).max(1e-300);
        let previous = xi.clone();
        // Round-off of a force is about k_h·1e-18 m per cilium (h − h* cancels): 1e-13 N.
        let ramp = Ramp { params, statics: &statics, previous: &previous, load, threshold: 1e-13 + 1e-9 * scale };
        let solved = ramp.consistent_set(&mut rest, &mut xi, [x, z, theta]).ok_or_else(|| {
            refuse(format!(
                "= \"equilibrium\": no consistent set of stuck, sliding and free tips at {:.0} % of the \
                 load (the cilia may not carry it: stiffen their bending, lower the gravity, or give a \
                 height in metres)",
                100.0 * lambda
            ))
        })?;
        (x, z, theta, residual) = solved;
        if touch - z > deepest || rest.iter().all(|&r| r == Rest::Free) {
            return Err(refuse(format!(
                "= \"equilibrium\": the cilia cannot carry the weight M g = {:.4e} N (the body sinks more \
                 than half a cilium length); stiffen or add cilia, lower the gravity, or give a height in metres",
                (weight[0].powi(2) + weight[1].powi(2)).sqrt()
            )));
        }
    }
    use super::mode_code::*;
    Ok(StartReport {
        x_m: x,
        z_m: z,
        theta_rad: theta,
        touch_z_m: touch,
        anchors_m: (0..n).map(|i| if rest[i] == Rest::Free { f64::NAN } else { xi[i] }).collect(),
        modes: rest
            .iter()
            .map(|r| match r {
                Rest::Stuck => STICK,
                Rest::SlidingForward => SLIP_FORWARD,
                Rest::SlidingBackward => SLIP_BACKWARD,
                Rest::Free => AIR,
            })
            .collect(),
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_solve_with_pivoting() {
        let x = solve_linear(vec![vec![0.0, 2.0], vec![3.0, 1.0]], vec![4.0, 5.0]).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15);
    }
}

//! The rigid body, eqs. 1-3: the right-hand side that sums the force terms of the cilia, the
//! friction, the eccentric motor and gravity, plus the event functions of docs/numerics.md.

use super::cilia::{self, Pose};
use super::friction::{self, Mode, StickGroup};
use super::motor;
use super::{idx, State};
use crate::params::{FrictionLaw, InvalidParameter, Params};

/// What one evaluation leaves behind for one cilium.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CiliumForces {
    /// p_iz of the undeformed tip (m, eq. 4).
    pub tip_height_m: f64,
    /// ṗ_ix (m/s); not computed in the air, where nothing depends on it.
    pub tip_slip_m_s: f64,
    /// F_iz of eq. 6 before the unilateral rule (N); 0 in the air.
    pub normal_raw_n: f64,
    /// Transmitted normal force F_iz (N).
    pub normal_n: f64,
    /// Transmitted tangential force F_ix + f_i (N).
    pub tangential_n: f64,
    /// f_i (N).
    pub friction_n: f64,
}

/// Everything a right-hand-side evaluation leaves behind, per cilium and for the body.
#[derive(Clone, Debug)]
pub struct Diagnostics {
    pub cilia: Vec<CiliumForces>,
    /// ρ of the stuck group (friction per unit load); 0 without a group.
    pub stick_ratio: f64,
    pub stick_group: StickGroup,
    /// Event functions: each is ≥ 0 while the current mode holds (docs/numerics.md).
    /// Slots 3i, 3i+1, 3i+2: contact, load, slip of cilium i; 3n, 3n+1: the stick bounds.
    pub events: Vec<f64>,
}

/// The model with its current contact modes. Parameters are borrowed and never change.
pub struct Model<'a> {
    pub params: &'a Params,
    pub modes: Vec<Mode>,
    pub diag: Diagnostics,
    pub rhs_evaluations: u64,
    /// Least value of each event function over the evaluations since `stage_minima_start`.
    pub stage_minima: Vec<f64>,
    tracking_minima: bool,
    /// Gravity in the surface frame (m/s²): (g sin α, −g cos α).
    gravity_m_s2: [f64; 2],
}

impl<'a> Model<'a> {
    pub fn new(params: &'a Params) -> Self {
        let n = params.cilia.len();
        Model {
            params,
            modes: vec![Mode::Air; n],
            diag: Diagnostics {
                cilia: vec![CiliumForces::default(); n],
                stick_ratio: 0.0,
                stick_group: StickGroup::default(),
                events: vec![f64::INFINITY; 3 * n + 2],
            },
            rhs_evaluations: 0,
            stage_minima: vec![f64::INFINITY; 3 * n + 2],
            tracking_minima: false,
            gravity_m_s2: [params.gravity_m_s2 * params.slope_rad.sin(), -params.gravity_m_s2 * params.slope_rad.cos()],
        }
    }

    pub fn stage_minima_start(&mut self) {
        self.stage_minima.fill(f64::INFINITY);
        self.tracking_minima = true;
    }

    pub fn stage_minima_stop(&mut self) {
        self.tracking_minima = false;
    }

    pub fn event_count(&self) -> usize {
        self.diag.events.len()
    }

    pub fn pose(y: &State) -> Pose {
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

    #[inline]
    pub fn voltage_v(&self, t_s: f64) -> f64 {
        self.params.motor.duty.at(t_s) * self.params.motor.supply_voltage_v
    }

    /// Eqs. 8-11 at (t, y): voltage, current, torques and the centrifugal force.
    #[inline]
    pub fn motor_output(&self, t_s: f64, y: &State) -> motor::MotorOutput {
        let p = self.params;
        motor::evaluate(
            &p.motor,
            self.voltage_v(t_s),
            y[idx::MOTOR_ANGLE],
            y[idx::MOTOR_SPEED],
            y[idx::CURRENT],
            y[idx::THETA],
            p.gravity_m_s2,
            p.slope_rad,
        )
    }

    /// dy/dt at (t, y) in the current modes; fills `diag`.
    pub fn derivatives(&mut self, t_s: f64, y: &State, dy: &mut State) {
        self.rhs_evaluations += 1;
        let p = self.params;
        let body = &p.body;
        let pose = Self::pose(y);
        let unilateral = p.contact.unilateral;
        let n = p.cilia.len();
        let mo = self.motor_output(t_s, y);
        let d = &mut self.diag;

        let (st, ct) = (pose.sin_theta, pose.cos_theta);
        let (gx, gz) = (p.motor.force_point_x_m, p.motor.force_point_z_m);
        // Eqs. 1-3 without the stick group's friction; the motor arm rotated with the body.
        let mut force_x = mo.force_x_n + body.mass_kg * self.gravity_m_s2[0];
        let mut force_z = mo.force_z_n + body.mass_kg * self.gravity_m_s2[1];
        let mut torque = (gx * ct - gz * st) * mo.force_z_n - (gx * st + gz * ct) * mo.force_x_n - mo.reaction_n_m;
        let mut dissipation = mo.loss_power_w;
        let mut group = StickGroup::default();

        for (((c, &mode), e), out) in
            p.cilia.iter().zip(self.modes.iter()).zip(d.events.chunks_exact_mut(3)).zip(d.cilia.iter_mut())
        {
            if !mode.in_contact() {
                // Only the height matters in the air (the touch-down event).
                let height = cilia::tip_height(c, &pose);
                e[0] = height;
                e[1] = f64::INFINITY;
                e[2] = f64::INFINITY;
                *out = CiliumForces { tip_height_m: height, ..CiliumForces::default() };
                continue;
            }
            let tip = cilia::tip(c, &pose);
            e[0] = -tip.pz_m;
            e[2] = f64::INFINITY;
            let cf = cilia::contact_force(c, &pose, &tip);
            *out = CiliumForces {
                tip_height_m: tip.pz_m,
                tip_slip_m_s: tip.vx_m_s,
                normal_raw_n: cf.fz_n,
                ..CiliumForces::default()
            };
            e[1] = if !unilateral {
                f64::INFINITY
            } else if mode.loaded() {
                cf.fz_n
            } else {
                -cf.fz_n
            };
            if !mode.loaded() {
                continue;
            }
            let friction = match mode {
                Mode::Forward => {
                    e[2] = tip.vx_m_s;
                    friction::sliding(c, mode, cf.fz_n)
                }
                Mode::Backward => {
                    e[2] = -tip.vx_m_s;
                    friction::sliding(c, mode, cf.fz_n)
                }
                Mode::Smooth => match p.contact.friction_law {
                    FrictionLaw::Smooth { velocity_m_s } => friction::smooth(c, tip.vx_m_s, cf.fz_n, velocity_m_s),
                    FrictionLaw::Coulomb => 0.0,
                },
                _ => 0.0,
            };
            if mode == Mode::Stick {
                group.add(c, cf.fz_n, tip.a_m, tip.b_m);
            } else {
                dissipation += (friction * tip.vx_m_s).abs();
            }
            dissipation += cf.damper_power_w;
            let tangential = cf.fx_n + friction;
            out.normal_n = cf.fz_n;
            out.tangential_n = tangential;
            out.friction_n = friction;
            force_x += tangential;
            force_z += cf.fz_n;
            torque += tip.a_m * cf.fz_n - tip.b_m * tangential;
        }

        // The stuck group's friction, shared by load (docs/numerics.md).
        let (ev_lo, ev_hi) = (3 * n, 3 * n + 1);
        if group.members > 0 {
            let rho = group.ratio(force_x, torque, pose.theta_dot_rad_s, body.mass_kg, body.inertia_kg_m2);
            d.events[ev_lo] = rho + group.mu_forward_min;
            d.events[ev_hi] = group.mu_backward_min - rho;
            d.stick_ratio = rho;
            if group.load_n > 0.0 {
                force_x += rho * group.load_n;
                torque -= rho * group.load_b_n_m;
                for (out, &mode) in d.cilia.iter_mut().zip(self.modes.iter()) {
                    if mode == Mode::Stick {
                        let f = rho * out.normal_n;
                        out.friction_n = f;
                        out.tangential_n += f;
                    }
                }
            }
        } else {
            d.events[ev_lo] = f64::INFINITY;
            d.events[ev_hi] = f64::INFINITY;
            d.stick_ratio = 0.0;
        }
        d.stick_group = group;
        if self.tracking_minima {
            for (m, e) in self.stage_minima.iter_mut().zip(&d.events) {
                *m = m.min(*e);
            }
        }

        dy[idx::X] = y[idx::VX];
        dy[idx::Z] = y[idx::VZ];
        dy[idx::THETA] = y[idx::THETA_DOT];
        dy[idx::VX] = force_x / body.mass_kg; // eq. 1
        dy[idx::VZ] = force_z / body.mass_kg; // eq. 2
        dy[idx::THETA_DOT] = torque / body.inertia_kg_m2; // eq. 3
        dy[idx::MOTOR_ANGLE] = y[idx::MOTOR_SPEED];
        dy[idx::MOTOR_SPEED] = mo.speed_dot_rad_s2; // eqs. 9, 11
        dy[idx::CURRENT] = mo.current_dot_a_s; // eq. 10
        dy[idx::ENERGY_DRAWN] = mo.electrical_power_w;
        dy[idx::ENERGY_DISSIPATED] = dissipation;
    }

    /// Σ F_iz at rest (all rates zero, ω = 0) at height z and pitch θ: eq. 6 statically.
    pub fn static_normal_force_n(params: &Params, z_m: f64, theta_rad: f64) -> f64 {
        let (sin_theta, cos_theta) = theta_rad.sin_cos();
        let pose = Pose { x_m: 0.0, z_m, sin_theta, cos_theta, vx_m_s: 0.0, vz_m_s: 0.0, theta_dot_rad_s: 0.0 };
        params
            .cilia
            .iter()
            .map(|c| {
                let tip = cilia::tip(c, &pose);
                if tip.pz_m > 0.0 {
                    return 0.0;
                }
                let fz = cilia::contact_force(c, &pose, &tip).fz_n;
                if params.contact.unilateral {
                    fz.max(0.0)
                } else {
                    fz
                }
            })
            .sum()
    }
}

/// The height at which the cilia carry the weight at rest (`body.z0_m = "equilibrium"`),
/// found by bisection to adjacent floating-point numbers. With g = 0, the lowest tip touches.
/// On a slope the cilia carry the normal part of the weight, M g cos α. Refused when the cilia
/// cannot carry it before they are pressed in by half their length (the small-deflection
/// model of eq. 6 means nothing deeper).
pub fn equilibrium_height_m(params: &Params) -> Result<f64, InvalidParameter> {
    let theta = params.body.theta0_rad;
    let (st, ct) = theta.sin_cos();
    // The height at which the lowest tip just touches.
    let touch = params
        .cilia
        .iter()
        .map(|c| {
            let tilt = (theta + c.angle_rad).sin();
            -(c.root_x_m * st + c.root_z_m * ct - c.length_m * tilt)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let weight = params.body.mass_kg * params.gravity_m_s2 * params.slope_rad.cos();
    if weight <= 0.0 {
        return Ok(touch);
    }
    let excess = |z: f64| Model::static_normal_force_n(params, z, theta) - weight;
    // Bracket: above `touch` nothing pushes; below it the springs take up the load.
    let deepest_m = 0.5 * params.cilia.iter().map(|c| c.length_m).fold(f64::INFINITY, f64::min);
    let mut hi = touch;
    let mut depth = 1e-9;
    let mut lo = touch - depth;
    let mut most_n: f64 = 0.0;
    while excess(lo) < 0.0 {
        most_n = most_n.max(excess(lo) + weight);
        if depth >= deepest_m {
            return Err(InvalidParameter {
                field: "body.z0_m".into(),
                message: format!(
                    "= \"equilibrium\": the cilia cannot carry the weight M g cos α = {weight:.4} N \
                     (pressed in by half their length they carry {most_n:.4} N); stiffen or add \
                     cilia, lower the gravity, or give a height in metres"
                ),
            });
        }
        depth = (depth * 2.0).min(deepest_m);
        lo = touch - depth;
    }
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if excess(mid) >= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(if excess(hi).abs() < excess(lo).abs() { hi } else { lo })
}

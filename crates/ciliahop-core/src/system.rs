//! The assembled system: the model's equations (`crate::model`), the contact law
//! (`crate::contact`) and the ground (`crate::ground`) put together into one right-hand side
//! (paper eqs. 1-3 with eqs. 8-11 or the coupled drive), with the energy audit's terms.

use crate::contact::{self, ContactLaw};
use crate::ground::Surface;
use crate::model::body::{gravity_in_surface_frame, BodyLoad};
use crate::model::cilia::Pose;
use crate::model::drive::{self, CarrierLoad};
use crate::model::{body_contact, idx, motor, BASE};
use crate::params::{Eccentric, Params};

/// The model with its contact law. Parameters are borrowed and never change.
pub struct Model<'a> {
    pub params: &'a Params,
    pub law: ContactLaw,
    pub surface: Surface,
    pub rhs_evaluations: u64,
    /// Gravity in the surface frame (m/s²): (g sin α, −g cos α).
    gravity_m_s2: [f64; 2],
    /// `body_contact::reach_m` of the outline.
    body_reach_m: f64,
    /// The voltage's factor on the supply between the drive's time events (the PWM level or
    /// the held duty, `ControlState::switch`); None: the duty schedule at each t.
    pub switch: Option<f64>,
    /// The averaged carrier's frequency (Hz; 0: none, or its edges are time events) and the
    /// last duty's ripple loss `motor::pwm_ripple_loss_w` (duty, W): the duty changes at the
    /// drive's events only, the loss needs three exponentials.
    averaged_pwm_hz: f64,
    ripple_loss: (f64, f64),
}

impl<'a> Model<'a> {
    pub fn new(params: &'a Params) -> Self {
        Model {
            params,
            law: ContactLaw::new(params),
            surface: params.surface.clone(),
            rhs_evaluations: 0,
            gravity_m_s2: gravity_in_surface_frame(params),
            body_reach_m: body_contact::reach_m(&params.body_contact),
            switch: None,
            averaged_pwm_hz: if crate::control::averages_edges(params) { params.motor.pwm_hz } else { 0.0 },
            ripple_loss: (f64::NAN, 0.0),
        }
    }

    /// Length of the state: the shared components and the law's.
    pub fn dimension(&self) -> usize {
        BASE + self.law.extra_states()
    }

    pub fn event_count(&self) -> usize {
        self.law.events().len()
    }

    /// The voltage's factor on the supply at t: the switch's, else the duty schedule's.
    #[inline]
    fn supply_factor(&self, t_s: f64) -> f64 {
        match self.switch {
            None => self.params.motor.duty.at(t_s),
            Some(level) => level,
        }
    }

    #[inline]
    pub fn voltage_v(&self, t_s: f64) -> f64 {
        self.supply_factor(t_s) * self.params.motor.supply_voltage_v
    }

    /// The averaged carrier's ripple loss at t (W), drawn and dissipated on top of the
    /// averaged voltage's.
    #[inline]
    fn ripple_loss_w(&mut self, t_s: f64) -> f64 {
        let duty = self.supply_factor(t_s);
        if duty.to_bits() != self.ripple_loss.0.to_bits() {
            self.ripple_loss = (duty, motor::pwm_ripple_loss_w(&self.params.motor, duty, self.averaged_pwm_hz));
        }
        self.ripple_loss.1
    }

    /// Eqs. 8-11 at (t, y): voltage, current, torques and the centrifugal force.
    #[inline(always)]
    pub fn motor_output(&self, t_s: f64, y: &[f64]) -> motor::MotorOutput {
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

    /// dy/dt at (t, y) in the law's current modes; leaves the law's diagnostics and events.
    pub fn derivatives(&mut self, t_s: f64, y: &[f64], dy: &mut [f64]) {
        self.rhs_evaluations += 1;
        let p = self.params;
        let body = &p.body;
        let pose = Pose::of_state(y);
        let mo = self.motor_output(t_s, y);

        let (st, ct) = (pose.sin_theta, pose.cos_theta);
        let (gx, gz) = (p.motor.force_point_x_m, p.motor.force_point_z_m);
        // The motor's force point, its arm rotated with the body (eq. 3 as docs/model.md reads it).
        let (arm_x, arm_z) = (gx * ct - gz * st, gx * st + gz * ct);
        let coupled = p.motor.eccentric == Eccentric::Coupled;
        // Eq. 8's force and the reaction torque go in here; the coupled drive solves for its own.
        let mut load = if coupled {
            BodyLoad {
                force_x_n: body.mass_kg * self.gravity_m_s2[0],
                force_z_n: body.mass_kg * self.gravity_m_s2[1],
                combined_dissipation_w: mo.loss_power_w,
                ..BodyLoad::default()
            }
        } else {
            BodyLoad {
                force_x_n: mo.force_x_n + body.mass_kg * self.gravity_m_s2[0],
                force_z_n: mo.force_z_n + body.mass_kg * self.gravity_m_s2[1],
                torque_n_m: arm_x * mo.force_z_n - arm_z * mo.force_x_n - mo.reaction_n_m,
                combined_dissipation_w: mo.loss_power_w,
                ..BodyLoad::default()
            }
        };
        let drag = p.drag_n_s_m;
        if drag > 0.0 {
            load.force_x_n -= drag * pose.vx_m_s;
            load.force_z_n -= drag * pose.vz_m_s;
        }
        self.law.contribute(p, &self.surface, t_s, y, &pose, &mut load, dy);
        let mut body_contact_power_w = 0.0;
        if let Some(bc) = body_contact::evaluate(&p.body_contact, &self.surface, &pose, self.body_reach_m) {
            load.force_x_n += bc.force_x_n;
            load.force_z_n += bc.force_z_n;
            load.torque_n_m += bc.torque_n_m;
            body_contact_power_w = bc.dissipation_w;
            load.combined_dissipation_w += bc.dissipation_w;
        }

        let w = pose.theta_dot_rad_s;
        dy[idx::X] = pose.vx_m_s;
        dy[idx::Z] = pose.vz_m_s;
        dy[idx::THETA] = w;
        dy[idx::MOTOR_ANGLE] = y[idx::MOTOR_SPEED];
        dy[idx::CURRENT] = mo.current_dot_a_s; // eq. 10
        dy[idx::ENERGY_DRAWN] = mo.electrical_power_w;
        dy[idx::ENERGY_DISSIPATED] = load.combined_dissipation_w;
        if self.averaged_pwm_hz > 0.0 {
            // The averaged carrier's ripple: as much more drawn as dissipated in the winding.
            let ripple_w = self.ripple_loss_w(t_s);
            dy[idx::ENERGY_DRAWN] += ripple_w;
            dy[idx::ENERGY_DISSIPATED] += ripple_w;
        }
        if coupled {
            let a = drive::accelerations(&p.motor, &self.carrier(y, &pose, &load, mo.net_torque_n_m));
            dy[idx::VX] = a.com_m_s2[0];
            dy[idx::VZ] = a.com_m_s2[1];
            dy[idx::THETA_DOT] = a.theta_rad_s2;
            dy[idx::MOTOR_SPEED] = a.rotor_rad_s2 - a.theta_rad_s2;
            // The eccentric mass's push on the carrier at the axis, and the reaction torque −τ.
            let [fx, fz] = a.axis_force_n;
            let [bx, bz] = a.arm_m;
            dy[idx::WORK_ECCENTRIC] = fx * (pose.vx_m_s - w * bz) + fz * (pose.vz_m_s + w * bx);
            dy[idx::WORK_REACTION_TORQUE] = -mo.net_torque_n_m * w;
        } else {
            dy[idx::VX] = load.force_x_n / body.mass_kg; // eq. 1
            dy[idx::VZ] = load.force_z_n / body.mass_kg; // eq. 2
            dy[idx::THETA_DOT] = load.torque_n_m / body.inertia_kg_m2; // eq. 3
            dy[idx::MOTOR_SPEED] = mo.speed_dot_rad_s2; // eqs. 9, 11
                                                        // The energy audit: the eccentric force's power at its point, the reaction torque's.
            dy[idx::WORK_ECCENTRIC] =
                mo.force_x_n * (pose.vx_m_s - w * arm_z) + mo.force_z_n * (pose.vz_m_s + w * arm_x);
            dy[idx::WORK_REACTION_TORQUE] = -mo.reaction_n_m * w;
        }
        dy[idx::DISSIPATED_DAMPERS] = load.damper_power_w;
        dy[idx::DISSIPATED_FRICTION] = load.friction_power_w;
        dy[idx::DISSIPATED_DRAG] = drag * (pose.vx_m_s * pose.vx_m_s + pose.vz_m_s * pose.vz_m_s);
        dy[idx::DISSIPATED_BODY_CONTACT] = body_contact_power_w;
    }

    /// The carrier as the coupled drive sees it, with `load` on it and the motor's net torque.
    #[inline]
    fn carrier(&self, y: &[f64], pose: &Pose, load: &BodyLoad, net_torque_n_m: f64) -> CarrierLoad {
        let b = &self.params.body;
        CarrierLoad {
            mass_kg: b.mass_kg,
            inertia_kg_m2: b.inertia_kg_m2,
            sin_theta: pose.sin_theta,
            cos_theta: pose.cos_theta,
            theta_dot_rad_s: pose.theta_dot_rad_s,
            rotor_angle_rad: y[idx::THETA] + y[idx::MOTOR_ANGLE],
            rotor_speed_rad_s: pose.theta_dot_rad_s + y[idx::MOTOR_SPEED],
            force_n: [load.force_x_n, load.force_z_n],
            torque_n_m: load.torque_n_m,
            motor_torque_n_m: net_torque_n_m,
            gravity_m_s2: self.gravity_m_s2,
        }
    }

    /// The system's centre of mass (m): the carrier's G, and under the coupled drive the
    /// eccentric mass at G + b + r_e u(ψ) with it.
    pub fn system_com_m(&self, y: &[f64]) -> [f64; 2] {
        let p = self.params;
        if p.motor.eccentric != Eccentric::Coupled || p.motor.eccentric_mass_kg == 0.0 {
            return [y[idx::X], y[idx::Z]];
        }
        let pose = Pose::of_state(y);
        let (offset, _) = drive::eccentric_offset(&p.motor, &self.carrier(y, &pose, &BodyLoad::default(), 0.0));
        let share = p.motor.eccentric_mass_kg / (p.body.mass_kg + p.motor.eccentric_mass_kg);
        [y[idx::X] + share * offset[0], y[idx::Z] + share * offset[1]]
    }

    /// Event function k at (t, y): one slot where the law can, else a whole evaluation.
    #[inline]
    pub fn event_value(&mut self, t_s: f64, y: &[f64], k: usize, scratch: &mut [f64]) -> f64 {
        match self.law.slot_value(self.params, &self.surface, t_s, y, k) {
            Some(v) => v,
            None => {
                self.derivatives(t_s, y, scratch);
                self.law.events()[k]
            }
        }
    }

    /// The body's mechanical energy (J): kinetic, gravity potential in the surface frame and the
    /// cilia's elastic energy, airborne cilia included, and the body contact's (docs/model.md,
    /// "The energy audit").
    pub fn mechanical_energy_j(&self, t_s: f64, y: &[f64]) -> f64 {
        let p = self.params;
        let b = &p.body;
        let kinetic = 0.5 * b.mass_kg * (y[idx::VX].powi(2) + y[idx::VZ].powi(2))
            + 0.5 * b.inertia_kg_m2 * y[idx::THETA_DOT].powi(2);
        let potential = -b.mass_kg * (self.gravity_m_s2[0] * y[idx::X] + self.gravity_m_s2[1] * y[idx::Z]);
        kinetic
            + potential
            + self.drive_energy_j(y)
            + self.law.elastic_energy_j(p, &self.surface, t_s, y)
            + self.body_contact(y).elastic_energy_j
    }

    /// Under the coupled drive, what the rotor, the eccentric mass and the inductance store:
    /// ½J_r ψ̇² + ½m|ṗ_e|² − m g⃗·p_e + ½L_M I² (J); 0 under eqs. 8 and 11, whose audit is the
    /// carrier's.
    pub fn drive_energy_j(&self, y: &[f64]) -> f64 {
        let m = &self.params.motor;
        if m.eccentric != Eccentric::Coupled {
            return 0.0;
        }
        let pose = Pose::of_state(y);
        let carrier = self.carrier(y, &pose, &BodyLoad::default(), 0.0);
        let (offset, _) = drive::eccentric_offset(m, &carrier);
        let position = [y[idx::X] + offset[0], y[idx::Z] + offset[1]];
        let g = self.gravity_m_s2;
        let inductive =
            if m.inductance_h > 0.0 { 0.5 * m.inductance_h * y[idx::CURRENT] * y[idx::CURRENT] } else { 0.0 };
        drive::kinetic_energy_j(m, &carrier, [pose.vx_m_s, pose.vz_m_s])
            - m.eccentric_mass_kg * (g[0] * position[0] + g[1] * position[1])
            + inductive
    }

    /// The body contact at state y (all zero when the body touches nothing).
    pub fn body_contact(&self, y: &[f64]) -> body_contact::BodyContactLoad {
        body_contact::evaluate(&self.params.body_contact, &self.surface, &Pose::of_state(y), self.body_reach_m)
            .unwrap_or_default()
    }

    /// Damper dissipation so far (J): the integral on the surface and the airborne relaxation.
    pub fn dissipated_dampers_j(&self, t_s: f64, y: &[f64]) -> f64 {
        y[idx::DISSIPATED_DAMPERS] + self.law.airborne_loss_j(self.params, t_s)
    }
}

impl contact::System for Model<'_> {
    fn parts(&mut self) -> (&Params, &Surface, &mut ContactLaw) {
        (self.params, &self.surface, &mut self.law)
    }

    fn evaluate(&mut self, t_s: f64, y: &[f64], dy: &mut [f64]) {
        self.derivatives(t_s, y, dy);
    }

    fn dimension(&self) -> usize {
        Model::dimension(self)
    }
}

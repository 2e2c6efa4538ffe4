//! Output sampled at a fixed rate from the dense output, the energy audit and the run summary.
//! A pure sink: it reads the model (its law's tips, the energy terms) but never evaluates it.

use crate::contact::{ContactLaw, TipRecord};
use crate::model::{idx, BASE};
use crate::system::Model;

/// What to keep of each sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordingOptions {
    /// Keep the sampled columns (false: only the running figures of the summary).
    pub keep_samples: bool,
    /// Per-cilium columns: forces, mode, anchor, tip position.
    pub per_cilium: bool,
    /// Ẍ_G, Z̈_G, θ̈.
    pub accelerations: bool,
}

/// Column-oriented samples, SI units, names as in the output files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    pub t_s: Vec<f64>,
    /// The shared state components, in `idx::NAMES` order (the current column holds I_M, the
    /// dampers' column includes the airborne relaxation).
    pub state: Vec<Vec<f64>>,
    pub motor_torque_n_m: Vec<f64>,
    pub voltage_v: Vec<f64>,
    /// Number of cilia on the surface (printed law: at or below it).
    pub contacts: Vec<i32>,
    /// min_i of the tip heights above the surface (m); negative while pressed in (printed).
    pub clearance_m: Vec<f64>,
    /// The system's centre of mass (m): the carrier's and the eccentric mass's under the
    /// coupled drive, the body's COM under eqs. 8 and 11.
    pub com_x_m: Vec<f64>,
    pub com_z_m: Vec<f64>,
    /// The body's mechanical energy and the audit's residual so far (J).
    pub mechanical_energy_j: Vec<f64>,
    pub energy_created_j: Vec<f64>,
    /// Per cilium, when asked for: transmitted normal and tangential force and the friction (N).
    pub normal_force_n: Vec<Vec<f64>>,
    pub tangential_force_n: Vec<Vec<f64>>,
    pub friction_force_n: Vec<Vec<f64>>,
    /// Per cilium, when asked for: mode code (`contact::MODE_NAMES`), anchor, tip position (m).
    pub mode: Vec<Vec<u8>>,
    pub anchor_m: Vec<Vec<f64>>,
    pub tip_x_m: Vec<Vec<f64>>,
    pub tip_z_m: Vec<Vec<f64>>,
    /// When asked for: Ẍ_G, Z̈_G (m/s²) and θ̈ (rad/s²).
    pub acceleration: Vec<Vec<f64>>,
    /// Running figures over every sample, kept or not.
    pub stats: SampleStats,
    keep: bool,
    /// The audit's reference for the cumulative columns: the first run's start.
    audit_reference: AuditStart,
    tips: Vec<TipRecord>,
}

/// Figures of the summary that come from the samples (so that a run that keeps none has them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleStats {
    pub count: u64,
    pub max_flight_clearance_m: f64,
    pub max_abs_pitch_rad: f64,
    pub sum_motor_speed_rad_s: f64,
}

/// The energy audit of docs/model.md at one instant (J).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyAudit {
    pub mechanical_energy_start_j: f64,
    pub mechanical_energy_end_j: f64,
    pub work_eccentric_j: f64,
    pub work_reaction_torque_j: f64,
    pub dissipated_dampers_j: f64,
    pub dissipated_friction_j: f64,
    pub dissipated_drag_j: f64,
    pub dissipated_body_contact_j: f64,
    /// Electrical work drawn, and the motor's copper and viscous losses (J).
    pub energy_drawn_j: f64,
    pub motor_losses_j: f64,
    /// Whose balance this is: the system's (the coupled drive: energy enters as electrical work)
    /// or the body's (eqs. 8 and 11: it enters as the eccentric force's work).
    pub system: bool,
    /// What the model created: under the coupled drive ΔE − (drawn − motor losses) +
    /// dissipation, E the system's stored energy; under eqs. 8 and 11 ΔE − W_ecc − W_τ +
    /// dissipation, E the body's. Integration error only under the anchored law.
    pub energy_created_j: f64,
}

/// The audit's cumulative quantities at a run's start: the energy there and the quadratures'
/// values (zero at a first start; a resumed run's audit counts from its own start).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AuditStart {
    pub energy_j: f64,
    pub work_eccentric_j: f64,
    pub work_reaction_torque_j: f64,
    pub dissipated_dampers_j: f64,
    pub dissipated_friction_j: f64,
    pub dissipated_drag_j: f64,
    pub dissipated_body_contact_j: f64,
    pub energy_drawn_j: f64,
    pub energy_dissipated_j: f64,
    /// The surface dampers' quadrature alone (`dissipated_dampers_j` adds the airborne loss).
    pub surface_dampers_j: f64,
}

impl AuditStart {
    /// A first start: the energy at t = 0 and nothing accumulated.
    pub fn fresh(energy_j: f64) -> Self {
        AuditStart { energy_j, ..AuditStart::default() }
    }

    /// What the quadratures hold at (t, y).
    pub fn at(model: &Model, t_s: f64, y: &[f64]) -> Self {
        AuditStart {
            energy_j: model.mechanical_energy_j(t_s, y),
            work_eccentric_j: y[idx::WORK_ECCENTRIC],
            work_reaction_torque_j: y[idx::WORK_REACTION_TORQUE],
            dissipated_dampers_j: model.dissipated_dampers_j(t_s, y),
            dissipated_friction_j: y[idx::DISSIPATED_FRICTION],
            dissipated_drag_j: y[idx::DISSIPATED_DRAG],
            dissipated_body_contact_j: y[idx::DISSIPATED_BODY_CONTACT],
            energy_drawn_j: y[idx::ENERGY_DRAWN],
            energy_dissipated_j: y[idx::ENERGY_DISSIPATED],
            surface_dampers_j: y[idx::DISSIPATED_DAMPERS],
        }
    }
}

impl EnergyAudit {
    /// The audit from `start` to (t, y).
    pub fn at(model: &Model, t_s: f64, y: &[f64], start: &AuditStart) -> Self {
        let end = model.mechanical_energy_j(t_s, y);
        let dampers = model.dissipated_dampers_j(t_s, y) - start.dissipated_dampers_j;
        let w_ecc = y[idx::WORK_ECCENTRIC] - start.work_eccentric_j;
        let w_tau = y[idx::WORK_REACTION_TORQUE] - start.work_reaction_torque_j;
        let friction = y[idx::DISSIPATED_FRICTION] - start.dissipated_friction_j;
        let drag = y[idx::DISSIPATED_DRAG] - start.dissipated_drag_j;
        let body = y[idx::DISSIPATED_BODY_CONTACT] - start.dissipated_body_contact_j;
        let start_energy_j = start.energy_j;
        let drawn = y[idx::ENERGY_DRAWN] - start.energy_drawn_j;
        // The combined quadrature holds the motor's losses, the surface dampers, friction and
        // the body contact.
        let motor_losses = (y[idx::ENERGY_DISSIPATED] - start.energy_dissipated_j)
            - (y[idx::DISSIPATED_DAMPERS] - start.surface_dampers_j)
            - friction
            - body;
        let system = model.params.motor.eccentric == crate::params::Eccentric::Coupled;
        let created = if system {
            (end - start_energy_j) - (drawn - motor_losses) + dampers + friction + drag + body
        } else {
            (end - start_energy_j) - w_ecc - w_tau + dampers + friction + drag + body
        };
        EnergyAudit {
            mechanical_energy_start_j: start_energy_j,
            mechanical_energy_end_j: end,
            work_eccentric_j: w_ecc,
            work_reaction_torque_j: w_tau,
            dissipated_dampers_j: dampers,
            dissipated_friction_j: friction,
            dissipated_drag_j: drag,
            dissipated_body_contact_j: body,
            energy_drawn_j: drawn,
            motor_losses_j: motor_losses,
            system,
            energy_created_j: created,
        }
    }
}

impl Recording {
    pub fn new(capacity: usize, cilia: usize, options: RecordingOptions) -> Self {
        let keep = options.keep_samples;
        let capacity = if keep { capacity } else { 0 };
        let f = if keep && options.per_cilium { cilia } else { 0 };
        let a = if keep && options.accelerations { 3 } else { 0 };
        let columns = |count: usize| (0..count).map(|_| Vec::with_capacity(capacity)).collect::<Vec<Vec<f64>>>();
        Recording {
            keep,
            acceleration: columns(a),
            t_s: Vec::with_capacity(capacity),
            state: columns(BASE),
            motor_torque_n_m: Vec::with_capacity(capacity),
            voltage_v: Vec::with_capacity(capacity),
            contacts: Vec::with_capacity(capacity),
            clearance_m: Vec::with_capacity(capacity),
            com_x_m: Vec::with_capacity(capacity),
            com_z_m: Vec::with_capacity(capacity),
            mechanical_energy_j: Vec::with_capacity(capacity),
            energy_created_j: Vec::with_capacity(capacity),
            normal_force_n: columns(f),
            tangential_force_n: columns(f),
            friction_force_n: columns(f),
            mode: (0..f).map(|_| Vec::with_capacity(capacity)).collect(),
            anchor_m: columns(f),
            tip_x_m: columns(f),
            tip_z_m: columns(f),
            ..Recording::default()
        }
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// The samples kept so far, moved out into a recording of their own (columns only); this
    /// one goes on with empty columns of `capacity`.
    pub fn take_samples(&mut self, capacity: usize) -> Recording {
        fn take<T>(column: &mut Vec<T>, capacity: usize) -> Vec<T> {
            std::mem::replace(column, Vec::with_capacity(capacity))
        }
        fn take_all<T>(columns: &mut [Vec<T>], capacity: usize) -> Vec<Vec<T>> {
            columns.iter_mut().map(|c| take(c, capacity)).collect()
        }
        Recording {
            t_s: take(&mut self.t_s, capacity),
            state: take_all(&mut self.state, capacity),
            motor_torque_n_m: take(&mut self.motor_torque_n_m, capacity),
            voltage_v: take(&mut self.voltage_v, capacity),
            contacts: take(&mut self.contacts, capacity),
            clearance_m: take(&mut self.clearance_m, capacity),
            com_x_m: take(&mut self.com_x_m, capacity),
            com_z_m: take(&mut self.com_z_m, capacity),
            mechanical_energy_j: take(&mut self.mechanical_energy_j, capacity),
            energy_created_j: take(&mut self.energy_created_j, capacity),
            normal_force_n: take_all(&mut self.normal_force_n, capacity),
            tangential_force_n: take_all(&mut self.tangential_force_n, capacity),
            friction_force_n: take_all(&mut self.friction_force_n, capacity),
            mode: take_all(&mut self.mode, capacity),
            anchor_m: take_all(&mut self.anchor_m, capacity),
            tip_x_m: take_all(&mut self.tip_x_m, capacity),
            tip_z_m: take_all(&mut self.tip_z_m, capacity),
            acceleration: take_all(&mut self.acceleration, capacity),
            keep: self.keep,
            ..Recording::default()
        }
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn column(&self, name: &str) -> Option<&[f64]> {
        match name {
            "com_x_m" => Some(&self.com_x_m),
            "com_z_m" => Some(&self.com_z_m),
            _ => idx::NAMES.iter().position(|&n| n == name).map(|k| self.state[k].as_slice()),
        }
    }

    /// Set the audit's reference energy: the state at the first run's start, in its initial
    /// modes.
    pub fn set_start_energy(&mut self, start_energy_j: f64) {
        self.audit_reference = AuditStart::fresh(start_energy_j);
    }

    /// Whether a sample needs an evaluation of the model at it (its tips or accelerations):
    /// the caller evaluates, then pushes.
    pub fn needs_evaluation(&self, law: &ContactLaw) -> bool {
        law.tips_need_evaluation() || !self.normal_force_n.is_empty() || !self.acceleration.is_empty()
    }

    /// Record the state at t_s in the model's current modes. A pure sink: where
    /// `needs_evaluation`, the model was evaluated at (t_s, y) and `derivative` holds dy/dt.
    pub fn push(&mut self, model: &Model, t_s: f64, y: &[f64], derivative: &[f64]) {
        let p = model.params;
        let per_cilium = !self.normal_force_n.is_empty();
        let evaluated = self.needs_evaluation(&model.law);
        if evaluated {
            model.law.tip_records(p, y, &mut self.tips);
        }
        let clearance = model.law.clearance_m(p, &model.surface, y, &self.tips);
        let in_contact = model.law.contacts();
        let st = &mut self.stats;
        st.count += 1;
        if in_contact == 0 {
            st.max_flight_clearance_m = st.max_flight_clearance_m.max(clearance);
        }
        st.max_abs_pitch_rad = st.max_abs_pitch_rad.max(y[idx::THETA].abs());
        st.sum_motor_speed_rad_s += y[idx::MOTOR_SPEED];
        if !self.keep {
            return;
        }
        let mo = model.motor_output(t_s, y);
        self.t_s.push(t_s);
        for (k, column) in self.state.iter_mut().enumerate() {
            column.push(match k {
                idx::CURRENT => mo.current_a,
                idx::DISSIPATED_DAMPERS => model.dissipated_dampers_j(t_s, y),
                _ => y[k],
            });
        }
        self.motor_torque_n_m.push(mo.torque_n_m);
        self.voltage_v.push(mo.voltage_v);
        self.contacts.push(in_contact as i32);
        self.clearance_m.push(clearance);
        let [com_x, com_z] = model.system_com_m(y);
        self.com_x_m.push(com_x);
        self.com_z_m.push(com_z);
        let audit = EnergyAudit::at(model, t_s, y, &self.audit_reference);
        self.mechanical_energy_j.push(audit.mechanical_energy_end_j);
        self.energy_created_j.push(audit.energy_created_j);
        if !self.acceleration.is_empty() {
            self.acceleration[0].push(derivative[idx::VX]);
            self.acceleration[1].push(derivative[idx::VZ]);
            self.acceleration[2].push(derivative[idx::THETA_DOT]);
        }
        if per_cilium {
            for (i, t) in self.tips.iter().enumerate() {
                self.normal_force_n[i].push(t.normal_n);
                self.tangential_force_n[i].push(t.tangential_n);
                self.friction_force_n[i].push(t.friction_n);
                self.mode[i].push(t.mode);
                self.anchor_m[i].push(t.anchor_m);
                self.tip_x_m[i].push(t.tip_x_m);
                self.tip_z_m[i].push(t.tip_z_m);
            }
        }
    }
}

/// Figures of merit of a run; each is defined in docs/results.md.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Simulated time reached (s): the duration unless the run failed.
    pub duration_s: f64,
    /// X_G(end) − X_G(0) (m).
    pub displacement_m: f64,
    /// displacement / duration (m/s).
    pub mean_velocity_m_s: f64,
    /// Lift-offs: instants at which the last cilium in contact leaves the surface.
    pub hop_count: u64,
    /// Largest clearance of the lowest tip above the surface over the samples (m); 0 if none.
    pub max_hop_height_m: f64,
    /// Fraction of the time with at least one cilium in contact (exact, from the events).
    pub contact_fraction: f64,
    pub energy_drawn_j: f64,
    pub energy_dissipated_j: f64,
    /// energy drawn / |displacement| (J/m); NaN without displacement.
    pub energy_per_metre_j_m: f64,
    /// Largest |θ| over the samples (rad).
    pub max_abs_pitch_rad: f64,
    /// Mean of ω over the samples (rad/s).
    pub mean_motor_speed_rad_s: f64,
    /// Largest speed |V_G| of the COM at the ends of the steps (m/s).
    pub max_speed_m_s: f64,
    /// max_speed / `environment.escape_speed_m_s` (0 without an escape speed).
    pub escape_speed_ratio: f64,
    /// When X_G first reached `run.target_x_m` (s, linear within the step); NaN if it did not.
    pub traverse_time_s: f64,
    /// Largest penetration of the body's outline into the ground and largest total normal force
    /// of the body contact, at the ends of the steps (m, N).
    pub max_body_depth_m: f64,
    pub max_body_contact_force_n: f64,
    /// The body's energy balance over the run.
    pub audit: EnergyAudit,
}

/// One figure of the summary: a real number or a count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Figure {
    Real(f64),
    Count(u64),
}

impl Summary {
    /// Every figure with its output name, in the documented order (docs/results.md): the one
    /// list the binding, the design tools and the docs read.
    pub fn figures(&self) -> Vec<(&'static str, Figure)> {
        use Figure::{Count, Real};
        let a = &self.audit;
        vec![
            ("duration_s", Real(self.duration_s)),
            ("mean_velocity_m_s", Real(self.mean_velocity_m_s)),
            ("displacement_m", Real(self.displacement_m)),
            ("hop_count", Count(self.hop_count)),
            ("max_hop_height_m", Real(self.max_hop_height_m)),
            ("contact_fraction", Real(self.contact_fraction)),
            ("energy_drawn_j", Real(self.energy_drawn_j)),
            ("energy_dissipated_j", Real(self.energy_dissipated_j)),
            ("energy_per_metre_j_m", Real(self.energy_per_metre_j_m)),
            ("max_abs_pitch_rad", Real(self.max_abs_pitch_rad)),
            ("mean_motor_speed_rad_s", Real(self.mean_motor_speed_rad_s)),
            ("max_speed_m_s", Real(self.max_speed_m_s)),
            ("escape_speed_ratio", Real(self.escape_speed_ratio)),
            ("traverse_time_s", Real(self.traverse_time_s)),
            ("max_body_depth_m", Real(self.max_body_depth_m)),
            ("max_body_contact_force_n", Real(self.max_body_contact_force_n)),
            ("work_eccentric_j", Real(a.work_eccentric_j)),
            ("work_reaction_torque_j", Real(a.work_reaction_torque_j)),
            ("dissipated_dampers_j", Real(a.dissipated_dampers_j)),
            ("dissipated_friction_j", Real(a.dissipated_friction_j)),
            ("dissipated_drag_j", Real(a.dissipated_drag_j)),
            ("dissipated_body_contact_j", Real(a.dissipated_body_contact_j)),
            ("motor_losses_j", Real(a.motor_losses_j)),
            ("mechanical_energy_change_j", Real(a.mechanical_energy_end_j - a.mechanical_energy_start_j)),
            ("energy_created_j", Real(a.energy_created_j)),
        ]
    }
}

/// What the driver counted over a run, for the summary.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunTotals {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub hop_count: u64,
    pub contact_time_s: f64,
    pub watched: Watched,
}

/// The figures that the stop conditions follow at the end of every step (`crate::stops`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Watched {
    pub max_speed_m_s: f64,
    pub max_body_depth_m: f64,
    pub max_body_contact_force_n: f64,
    /// When X_G first reached `run.target_x_m` (s); NaN if it did not.
    pub traverse_time_s: f64,
}

impl Summary {
    pub fn from_run(
        rec: &Recording,
        y0: &[f64],
        y_end: &[f64],
        totals: RunTotals,
        audit: EnergyAudit,
        escape_speed_m_s: f64,
    ) -> Self {
        // A first run starts at 0 with nothing drawn: these differences are its values exactly.
        let duration = totals.t_end_s - totals.t_start_s;
        let displacement = y_end[idx::X] - y0[idx::X];
        let energy = y_end[idx::ENERGY_DRAWN] - y0[idx::ENERGY_DRAWN];
        let st = &rec.stats;
        Summary {
            duration_s: duration,
            displacement_m: displacement,
            mean_velocity_m_s: if duration > 0.0 { displacement / duration } else { 0.0 },
            hop_count: totals.hop_count,
            max_hop_height_m: st.max_flight_clearance_m,
            contact_fraction: if duration > 0.0 { totals.contact_time_s / duration } else { 0.0 },
            energy_drawn_j: energy,
            energy_dissipated_j: y_end[idx::ENERGY_DISSIPATED] - y0[idx::ENERGY_DISSIPATED],
            energy_per_metre_j_m: if displacement != 0.0 { energy / displacement.abs() } else { f64::NAN },
            max_abs_pitch_rad: st.max_abs_pitch_rad,
            mean_motor_speed_rad_s: if st.count == 0 { 0.0 } else { st.sum_motor_speed_rad_s / st.count as f64 },
            max_speed_m_s: totals.watched.max_speed_m_s,
            escape_speed_ratio: totals.watched.max_speed_m_s / escape_speed_m_s,
            traverse_time_s: totals.watched.traverse_time_s,
            max_body_depth_m: totals.watched.max_body_depth_m,
            max_body_contact_force_n: totals.watched.max_body_contact_force_n,
            audit,
        }
    }
}

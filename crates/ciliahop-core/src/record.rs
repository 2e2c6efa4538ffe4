//! Output sampled at a fixed rate from the dense output, and the run summary.

use crate::model::{idx, Mode, Model, State};

/// Column-oriented samples, SI units, names as in the output files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    pub t_s: Vec<f64>,
    /// The state components, in `idx::NAMES` order (the current column holds I_M).
    pub state: Vec<Vec<f64>>,
    pub motor_torque_n_m: Vec<f64>,
    pub voltage_v: Vec<f64>,
    /// Number of cilia in contact (p_iz ≤ 0).
    pub contacts: Vec<i32>,
    /// min_i p_iz (m): the lowest tip's height; negative while pressed in.
    pub clearance_m: Vec<f64>,
    /// Per cilium, when asked for: transmitted F_iz and F_ix + f_i (N).
    pub normal_force_n: Vec<Vec<f64>>,
    pub tangential_force_n: Vec<Vec<f64>>,
    /// Per cilium, when asked for: the friction f_i alone (N).
    pub friction_force_n: Vec<Vec<f64>>,
    /// When asked for: Ẍ_G, Z̈_G (m/s²) and θ̈ (rad/s²).
    pub acceleration: Vec<Vec<f64>>,
    /// Running figures over every sample, kept or not.
    pub stats: SampleStats,
    keep: bool,
}

/// Figures of the summary that come from the samples (so that a run that keeps none has them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleStats {
    pub count: u64,
    pub max_flight_clearance_m: f64,
    pub max_abs_pitch_rad: f64,
    pub sum_motor_speed_rad_s: f64,
}

impl Recording {
    pub fn new(capacity: usize, cilia: usize, options: &crate::simulate::RunOptions) -> Self {
        let keep = options.keep_samples;
        let capacity = if keep { capacity } else { 0 };
        let f = if keep && options.record_forces { cilia } else { 0 };
        let a = if keep && options.record_accelerations { 3 } else { 0 };
        Recording {
            keep,
            stats: SampleStats::default(),
            acceleration: (0..a).map(|_| Vec::with_capacity(capacity)).collect(),
            t_s: Vec::with_capacity(capacity),
            state: (0..crate::model::N).map(|_| Vec::with_capacity(capacity)).collect(),
            motor_torque_n_m: Vec::with_capacity(capacity),
            voltage_v: Vec::with_capacity(capacity),
            contacts: Vec::with_capacity(capacity),
            clearance_m: Vec::with_capacity(capacity),
            normal_force_n: (0..f).map(|_| Vec::with_capacity(capacity)).collect(),
            tangential_force_n: (0..f).map(|_| Vec::with_capacity(capacity)).collect(),
            friction_force_n: (0..f).map(|_| Vec::with_capacity(capacity)).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn column(&self, name: &str) -> Option<&[f64]> {
        idx::NAMES.iter().position(|&n| n == name).map(|k| self.state[k].as_slice())
    }

    /// Record the state at t_s in the model's current modes.
    pub fn push(&mut self, model: &mut Model, t_s: f64, y: &State) {
        let p = model.params;
        let pose = Model::pose(y);
        let clearance = p.cilia.iter().map(|c| crate::model::cilia::tip_height(c, &pose)).fold(f64::INFINITY, f64::min);
        let in_contact = model.modes.iter().filter(|m| m.in_contact()).count();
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
            column.push(if k == idx::CURRENT { mo.current_a } else { y[k] });
        }
        self.motor_torque_n_m.push(mo.torque_n_m);
        self.voltage_v.push(mo.voltage_v);
        self.contacts.push(in_contact as i32);
        self.clearance_m.push(clearance);
        if !self.normal_force_n.is_empty() || !self.acceleration.is_empty() {
            let mut dy = [0.0; crate::model::N];
            model.derivatives(t_s, y, &mut dy);
            if !self.acceleration.is_empty() {
                self.acceleration[0].push(dy[idx::VX]);
                self.acceleration[1].push(dy[idx::VZ]);
                self.acceleration[2].push(dy[idx::THETA_DOT]);
            }
            for i in 0..self.normal_force_n.len() {
                let c = &model.diag.cilia[i];
                self.normal_force_n[i].push(c.normal_n);
                self.tangential_force_n[i].push(c.tangential_n);
                self.friction_force_n[i].push(c.friction_n);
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
}

impl Summary {
    pub fn from_run(
        rec: &Recording,
        y0: &State,
        y_end: &State,
        t_end: f64,
        hop_count: u64,
        contact_time_s: f64,
    ) -> Self {
        let displacement = y_end[idx::X] - y0[idx::X];
        let energy = y_end[idx::ENERGY_DRAWN];
        let st = &rec.stats;
        Summary {
            duration_s: t_end,
            displacement_m: displacement,
            mean_velocity_m_s: if t_end > 0.0 { displacement / t_end } else { 0.0 },
            hop_count,
            max_hop_height_m: st.max_flight_clearance_m,
            contact_fraction: if t_end > 0.0 { contact_time_s / t_end } else { 0.0 },
            energy_drawn_j: energy,
            energy_dissipated_j: y_end[idx::ENERGY_DISSIPATED],
            energy_per_metre_j_m: if displacement != 0.0 { energy / displacement.abs() } else { f64::NAN },
            max_abs_pitch_rad: st.max_abs_pitch_rad,
            mean_motor_speed_rad_s: if st.count == 0 { 0.0 } else { st.sum_motor_speed_rad_s / st.count as f64 },
        }
    }
}

/// Modes that count as touching the surface.
pub fn any_contact(modes: &[Mode]) -> bool {
    modes.iter().any(|m| m.in_contact())
}

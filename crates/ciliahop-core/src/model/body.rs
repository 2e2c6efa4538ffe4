//! The rigid body's loads, eqs. 1-3: the forces, torque and powers that the terms of the
//! right-hand side add up (the sum itself is `crate::system::Model::derivatives`).

use crate::params::Params;

/// Forces, torque and powers on the body that the terms of eqs. 1-3 add up.
#[derive(Clone, Copy, Debug, Default)]
pub struct BodyLoad {
    /// Σ of the X and Z forces (N) and the torque about the COM (N·m).
    pub force_x_n: f64,
    pub force_z_n: f64,
    pub torque_n_m: f64,
    /// Power of the cilia dampers on the surface (W).
    pub damper_power_w: f64,
    /// Power dissipated by tip friction (W).
    pub friction_power_w: f64,
    /// Motor losses + dampers + friction + the body contact, the `energy_dissipated_j` integrand.
    pub combined_dissipation_w: f64,
}

/// (g sin α, −g cos α): gravity in the surface frame of slope α.
pub fn gravity_in_surface_frame(params: &Params) -> [f64; 2] {
    [params.gravity_m_s2 * params.slope_rad.sin(), -params.gravity_m_s2 * params.slope_rad.cos()]
}

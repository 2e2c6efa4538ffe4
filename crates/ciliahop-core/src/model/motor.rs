//! DC motor with an eccentric mass: centrifugal force (eq. 8), motor equations (eqs. 9-11) and
//! the closed-form step response (eq. 12).

use crate::params::{Motor, ReactionTorque};

/// What the motor does at one instant.
#[derive(Clone, Copy, Debug, Default)]
pub struct MotorOutput {
    /// V_M = duty × supply (V): the PWM-averaged, "pseudo-constant" voltage.
    pub voltage_v: f64,
    /// I_M (A): algebraic in the first-order model, a state with an inductance.
    pub current_a: f64,
    /// τ = K_τ I_M (N·m), on the rotor.
    pub torque_n_m: f64,
    /// ω̇ (rad/s²), eq. 9 (eq. 11 without an inductance).
    pub speed_dot_rad_s2: f64,
    /// İ_M (A/s), eq. 10; zero in the first-order model.
    pub current_dot_a_s: f64,
    /// τ_m of eq. 3 (N·m, or N in the paper's mode): the reaction on the body.
    pub reaction_n_m: f64,
    /// K_τ I − ν_M ω: the net torque on the rotor, which the coupled drive applies.
    pub net_torque_n_m: f64,
    /// F_mx, F_mz of eq. 8 (N), world frame.
    pub force_x_n: f64,
    pub force_z_n: f64,
    /// Supply power V_M I_M and the losses R I² + ν ω² (W).
    pub electrical_power_w: f64,
    pub loss_power_w: f64,
}

/// Eqs. 8-11 at motor angle Ω, speed ω, current I (used only with an inductance) and pitch θ.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn evaluate(
    m: &Motor,
    voltage_v: f64,
    angle_rad: f64,
    speed_rad_s: f64,
    current_state_a: f64,
    theta_rad: f64,
    gravity_m_s2: f64,
    slope_rad: f64,
) -> MotorOutput {
    let current_a = if m.inductance_h > 0.0 {
        current_state_a
    } else {
        // Eq. 11: L_M/R_M short against the mechanical time constant.
        (voltage_v - m.back_emf_v_s_rad * speed_rad_s) / m.resistance_ohm
    };
    let current_dot_a_s = if m.inductance_h > 0.0 {
        (voltage_v - m.resistance_ohm * current_a - m.back_emf_v_s_rad * speed_rad_s) / m.inductance_h
    } else {
        0.0
    };
    let torque_n_m = m.torque_constant_n_m_a * current_a;
    let (sin_phase, cos_phase) = crate::trig::sin_cos(angle_rad + theta_rad);
    let load_n_m = if m.gravity_load_torque {
        // The eccentric mass under gravity: m g r_e cos(Ω + θ) on a level surface, the phase
        // measured from the tilted vertical on a slope.
        let cos_load = if slope_rad == 0.0 { cos_phase } else { (angle_rad + theta_rad - slope_rad).cos() };
        m.eccentric_mass_kg * gravity_m_s2 * m.eccentric_radius_m * cos_load
    } else {
        0.0
    };
    let viscous_n_m = m.viscous_damping_n_m_s_rad * speed_rad_s;
    let speed_dot_rad_s2 = (torque_n_m - viscous_n_m - load_n_m) / m.rotor_inertia_kg_m2;
    let reaction_n_m = match m.reaction_torque {
        ReactionTorque::Physical => torque_n_m - viscous_n_m,
        ReactionTorque::Paper => torque_n_m / m.shaft_offset_m,
        ReactionTorque::Off => 0.0,
    };
    let centrifugal_n = m.eccentric_mass_kg * m.eccentric_radius_m * speed_rad_s * speed_rad_s;
    MotorOutput {
        voltage_v,
        current_a,
        torque_n_m,
        speed_dot_rad_s2,
        current_dot_a_s,
        reaction_n_m,
        net_torque_n_m: torque_n_m - viscous_n_m,
        force_x_n: centrifugal_n * cos_phase,
        force_z_n: centrifugal_n * sin_phase,
        electrical_power_w: voltage_v * current_a,
        loss_power_w: m.resistance_ohm * current_a * current_a + viscous_n_m * speed_rad_s,
    }
}

/// Eq. 12: ω(t) and τ(t) of the first-order motor for constant V_M and ω(0) = 0.
pub fn step_response(m: &Motor, voltage_v: f64, t_s: f64) -> (f64, f64) {
    let rate = m.torque_constant_n_m_a * m.back_emf_v_s_rad / (m.rotor_inertia_kg_m2 * m.resistance_ohm);
    let decay = (-rate * t_s).exp();
    let speed = voltage_v / m.back_emf_v_s_rad * -(-rate * t_s).exp_m1();
    (speed, m.torque_constant_n_m_a * voltage_v / m.resistance_ohm * decay)
}

/// J_M R_M / (K_τ K_E): the motor's mechanical time constant (s).
pub fn time_constant_s(m: &Motor) -> f64 {
    m.rotor_inertia_kg_m2 * m.resistance_ohm / (m.torque_constant_n_m_a * m.back_emf_v_s_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    #[test]
    fn orders_of_magnitude_of_model_md() {
        let m = Params::table1().motor;
        assert!((time_constant_s(&m) - 0.0293).abs() < 1e-4);
        let (w_inf, _) = step_response(&m, 3.0, 10.0);
        assert!((w_inf - 884.96).abs() < 0.01);
        let out = evaluate(&m, 3.0, 0.0, w_inf, 0.0, 0.0, 0.0, 0.0);
        assert!((out.force_x_n - 2.82).abs() < 0.01, "{}", out.force_x_n);
        assert!(out.current_a.abs() < 1e-9);
    }
}

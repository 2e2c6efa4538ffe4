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

/// What a carrier of `pwm_hz` switching the supply for the fraction |duty| of each period adds
/// to the winding's loss over the averaged voltage duty × supply (W), at a frozen speed ω:
/// the power of the current's ripple about its mean, R ⟨i_ac²⟩, which is also the extra power
/// drawn (⟨V_ac i_ac⟩ = R ⟨i_ac²⟩ + L ⟨i_ac di_ac/dt⟩, the last zero over a period), so the
/// energy audit still closes. Eq. 10's winding L di/dt = V − R i − K_E ω in its periodic
/// steady state: the mean current is the averaged drive's and the back-EMF drops out of the
/// ripple (docs/control.md, "Averaged edges"). With a = R / (L f) periods per time constant
/// and α = e^(−d a), β = e^(−(1−d) a):
///
///   P = (V²/R) [d(1 − d) − (1 − α)(1 − β) / (a (1 − α β))],
///
/// which is d(1 − d) V²/R with L_M = 0 (the current a square wave) and R ΔI²/12,
/// ΔI = V d(1 − d)/(L f), once f ≫ R/L (the current a triangle).
pub fn pwm_ripple_loss_w(m: &Motor, duty: f64, pwm_hz: f64) -> f64 {
    let d = duty.abs().min(1.0);
    let e = 1.0 - d;
    let full_w = m.supply_voltage_v * m.supply_voltage_v / m.resistance_ohm;
    if m.inductance_h <= 0.0 {
        return full_w * d * e;
    }
    let a = m.resistance_ohm / (m.inductance_h * pwm_hz);
    let bracket = if a < 0.1 {
        // The series in a: the closed form loses digits to cancellation there (the next term
        // is below 2e-5 a⁶ ≤ 2e-11 of the first).
        let a2 = a * a;
        d * d * e * e * a2 / 12.0
            * (1.0
                + a2 * (2.0 * d * d - 2.0 * d - 1.0) / 60.0
                + a2 * a2 * (3.0 * d.powi(4) - 6.0 * d.powi(3) - d * d + 4.0 * d + 2.0) / 5040.0)
    } else {
        let (rise, fall) = (-(-d * a).exp_m1(), -(-e * a).exp_m1());
        d * e - rise * fall / (a * -(-a).exp_m1())
    };
    full_w * bracket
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

    /// The ripple's loss against its two limits and against the periodic steady state of
    /// eq. 10 stepped period after period in closed form.
    #[test]
    fn the_ripple_loss_is_the_square_waves_without_inductance_and_the_triangles_far_above_r_over_l() {
        let mut m = Params::table1().motor;
        let full_w = 9.0 / 11.0;
        assert_eq!(pwm_ripple_loss_w(&m, 0.5, 20_000.0), 0.25 * full_w);
        assert_eq!(pwm_ripple_loss_w(&m, -0.3, 1.0), 0.21 * full_w);
        m.inductance_h = 1e-3;
        for d in [0.1, 0.5, 0.8] {
            let f = 1e6;
            let ripple_a = 3.0 * d * (1.0 - d) / (1e-3 * f);
            let triangle_w = 11.0 * ripple_a * ripple_a / 12.0;
            // Short of the limit by the series' first correction a²(2d² − 2d − 1)/60, a = R/(L f).
            let a = 11.0 / (1e-3 * f);
            let correction = a * a * (2.0 * d * d - 2.0 * d - 1.0) / 60.0;
            assert!((pwm_ripple_loss_w(&m, d, f) / triangle_w - 1.0 - correction).abs() < 1e-9);
            // The series and the closed form meet at a = 0.1.
            let f_switch = 11.0 / (1e-3 * 0.1);
            let (below, above) = (pwm_ripple_loss_w(&m, d, f_switch * 1.000001), pwm_ripple_loss_w(&m, d, f_switch));
            assert!((below / above - 1.0).abs() < 1e-5, "{below} {above}");
        }
        // The steady state by brute force: 2,000 sub-steps a period of the exact RL solution
        // with the ripple's voltage V_ac (the back-EMF drops out), after 200 periods.
        let (d, f) = (0.3, 2000.0);
        let tau_s = 1e-3 / 11.0;
        let (mut i_a, mut mean_square, n) = (0.0, 0.0, 2000);
        let dt = 1.0 / (f * n as f64);
        for period in 0..201 {
            for k in 0..n {
                let v_ac = if (k as f64) < d * n as f64 { 3.0 * (1.0 - d) } else { -3.0 * d };
                let target_a = v_ac / 11.0;
                i_a = target_a + (i_a - target_a) * (-dt / tau_s).exp();
                if period == 200 {
                    mean_square += i_a * i_a / n as f64;
                }
            }
        }
        let loss_w = pwm_ripple_loss_w(&m, d, f);
        assert!((11.0 * mean_square / loss_w - 1.0).abs() < 2e-3, "{} against {loss_w}", 11.0 * mean_square);
    }
}

//! The model of the paper: body (eqs. 1-3), cilia (eqs. 4-6), friction (eq. 7), motor (eqs. 8-12).

pub mod body;
pub mod cilia;
pub mod friction;
pub mod motor;

pub use body::{equilibrium_height_m, CiliumForces, Diagnostics, Model};
pub use friction::Mode;

/// Number of state components (docs/numerics.md).
pub const N: usize = 11;

/// y = [X, Z, θ, Ẋ, Ż, θ̇, Ω, ω, I, E_drawn, E_dissipated], SI units.
pub type State = [f64; N];

/// Positions in the state vector.
pub mod idx {
    pub const X: usize = 0;
    pub const Z: usize = 1;
    pub const THETA: usize = 2;
    pub const VX: usize = 3;
    pub const VZ: usize = 4;
    pub const THETA_DOT: usize = 5;
    pub const MOTOR_ANGLE: usize = 6;
    pub const MOTOR_SPEED: usize = 7;
    /// A state only with an inductance; otherwise held at the algebraic value for output.
    pub const CURRENT: usize = 8;
    pub const ENERGY_DRAWN: usize = 9;
    pub const ENERGY_DISSIPATED: usize = 10;

    pub const NAMES: [&str; super::N] = [
        "x_m",
        "z_m",
        "theta_rad",
        "vx_m_s",
        "vz_m_s",
        "theta_dot_rad_s",
        "motor_angle_rad",
        "motor_speed_rad_s",
        "motor_current_a",
        "energy_drawn_j",
        "energy_dissipated_j",
    ];
}

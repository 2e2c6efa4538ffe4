//! The model's equations: body loads (eqs. 1-3), cilia (eqs. 4-6), friction (eq. 7), motor
//! (eqs. 8-12), the coupled eccentric drive that replaces eqs. 8 and 11 by default (`drive`)
//! and the body's contact with the ground. Only equations: the contact laws that use the
//! cilia and friction live in `crate::contact`, their assembly in `crate::system`.

pub mod body;
pub mod body_contact;
pub mod cilia;
pub mod drive;
pub mod friction;
pub mod motor;

pub use body::BodyLoad;

/// Components of the state every law shares (docs/numerics.md); a law may append its own
/// (the anchored law: one anchor per cilium).
pub const BASE: usize = 17;

/// A state vector: `BASE` shared components, then the law's.
pub type State = Vec<f64>;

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
    /// Motor losses, cilia dampers and friction together (the figure of earlier versions).
    pub const ENERGY_DISSIPATED: usize = 10;
    /// The energy audit's quadratures (docs/model.md, "The energy audit").
    pub const WORK_ECCENTRIC: usize = 11;
    pub const WORK_REACTION_TORQUE: usize = 12;
    /// Dampers of the cilia on the surface (the airborne relaxation is added in closed form).
    pub const DISSIPATED_DAMPERS: usize = 13;
    pub const DISSIPATED_FRICTION: usize = 14;
    pub const DISSIPATED_DRAG: usize = 15;
    /// The body's penalty contact with the ground (docs/model.md, "Terrain").
    pub const DISSIPATED_BODY_CONTACT: usize = 16;

    pub const NAMES: [&str; super::BASE] = [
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
        "work_eccentric_j",
        "work_reaction_torque_j",
        "dissipated_dampers_j",
        "dissipated_friction_j",
        "dissipated_drag_j",
        "dissipated_body_contact_j",
    ];
}

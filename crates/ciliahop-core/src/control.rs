//! The drive's time events (docs/control.md): the switched PWM carrier's edges and the
//! controller's updates. Their times are known in advance, so the driver ends a step on each
//! (as on a duty schedule's breakpoint) and no root is sought. Between events the voltage is
//! constant: the carrier's level, or the held duty (zero-order hold).

use crate::model::idx;
use crate::params::{ControlKind, Params, PwmEdges};

/// Events closer than this (relative to t) are one instant: k / 1000 and 10 k / 10000 may
/// differ in their last bit, and a step of 1e-19 s between them would be wasted.
const SAME_INSTANT: f64 = 1e-12;

/// An on-fraction within this of 0 or 1 (of a period) has no edge inside the period.
const EDGE_MARGIN: f64 = 1e-9;

/// What a controller sees at an update: sensor readings only.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Observation {
    /// The body's position and pitch as a motion-capture system sees them (m, rad).
    pub x_m: f64,
    pub z_m: f64,
    pub theta_rad: f64,
    /// The rotor's speed relative to the body, from an encoder or the back-EMF (rad/s).
    pub motor_speed_rad_s: f64,
}

impl Observation {
    pub const NAMES: [&'static str; 4] = ["x_m", "z_m", "theta_rad", "motor_speed_rad_s"];

    pub fn values(&self) -> [f64; 4] {
        [self.x_m, self.z_m, self.theta_rad, self.motor_speed_rad_s]
    }

    /// The ideal sensors: the state itself.
    pub fn exact(y: &[f64]) -> Self {
        Observation { x_m: y[idx::X], z_m: y[idx::Z], theta_rad: y[idx::THETA], motor_speed_rad_s: y[idx::MOTOR_SPEED] }
    }
}

/// The controller's and the carrier's memory: part of the resumable `HybridState`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlState {
    /// Updates done; the next is at updates / control.rate_hz.
    pub updates: u64,
    /// The duty held since the last update, signed (its sign is the direction).
    pub duty: f64,
    /// ∫ (v_ref − v̂) dt of the PI (m).
    pub integral_m: f64,
    /// The sensed position at the last update (m; none before the first) and the filtered
    /// speed estimate (m/s).
    pub last_x_m: f64,
    pub speed_m_s: f64,
    /// Go-to: the motor went off at the target (for good).
    pub arrived: bool,
    /// Carrier periods begun; the current one began at (periods − 1) / pwm_hz. With averaged
    /// edges, those begun by the last latch, or the index of the period that latches a pending
    /// duty (the periods between begin without an event).
    pub pwm_periods: u64,
    /// The signed on-fraction latched at the current period's start, and the switch.
    pub pwm_duty: f64,
    pub pwm_on: bool,
}

impl Default for ControlState {
    fn default() -> Self {
        ControlState {
            updates: 0,
            duty: 0.0,
            integral_m: 0.0,
            last_x_m: 0.0,
            speed_m_s: 0.0,
            arrived: false,
            pwm_periods: 0,
            pwm_duty: 0.0,
            pwm_on: false,
        }
    }
}

/// Whether a run has any time events of the drive (otherwise it is the averaged,
/// feed-forward drive, untouched but for the ripple's loss of averaged edges).
pub fn has_events(p: &Params) -> bool {
    resolves_edges(p) || p.control.kind != ControlKind::Feedforward
}

/// `motor.pwm_edges = "auto"` averages the edges where the carrier's predicted relative ripple
/// of the rotor speed, 1 / (f τ_m), is at most this (docs/control.md, "Averaged edges"): from
/// 34 kHz on Table I's motor (τ_m = 29 ms).
pub const AUTO_AVERAGED_RIPPLE: f64 = 1e-3;

/// The carrier's bound on the relative peak-to-peak ripple of the rotor speed: the torque's
/// square wave of K_τ V/R over the period 1/f gives Δω = (1 − d) d V K_τ / (R J_M f) about
/// the speed d V / K_E, so Δω/ω = (1 − d) / (f τ_m) ≤ 1 / (f τ_m); an inductance only smooths
/// the current, and lowers it.
pub fn predicted_speed_ripple(p: &Params) -> f64 {
    1.0 / (p.motor.pwm_hz * crate::model::motor::time_constant_s(&p.motor))
}

/// Whether the carrier's edges are averaged away: the motion integrated with the
/// period-averaged supply, the ripple's loss added to the energy in closed form.
pub fn averages_edges(p: &Params) -> bool {
    p.motor.pwm_hz > 0.0
        && match p.motor.pwm_edges {
            PwmEdges::Resolved => false,
            PwmEdges::Averaged => true,
            PwmEdges::Auto => predicted_speed_ripple(p) <= AUTO_AVERAGED_RIPPLE,
        }
}

/// Whether each of the carrier's edges is a time event.
pub fn resolves_edges(p: &Params) -> bool {
    p.motor.pwm_hz > 0.0 && !averages_edges(p)
}

/// The index k of the first carrier period that starts at or after t (within `SAME_INSTANT`):
/// k / f ≥ t.
fn next_period_index(t_s: f64, pwm_hz: f64) -> u64 {
    let due = t_s - SAME_INSTANT * t_s.abs().max(1.0);
    let mut k = (due * pwm_hz).ceil().max(0.0) as u64;
    while (k as f64) / pwm_hz < due {
        k += 1;
    }
    while k > 0 && ((k - 1) as f64) / pwm_hz >= due {
        k -= 1;
    }
    k
}

impl ControlState {
    /// The next controller update (s); +∞ for the feed-forward drive.
    pub fn next_update_s(&self, p: &Params) -> f64 {
        if p.control.kind == ControlKind::Feedforward {
            f64::INFINITY
        } else {
            self.updates as f64 / p.control.rate_hz
        }
    }

    /// The carrier's next edge (s): the fall within the current period, else the next period's
    /// start; +∞ without a carrier. With averaged edges, the start of the period that latches
    /// a new held duty, +∞ while the duty stays.
    pub fn next_edge_s(&self, p: &Params) -> f64 {
        let f = p.motor.pwm_hz;
        if !(f > 0.0) {
            return f64::INFINITY;
        }
        if averages_edges(p) {
            let pending = p.control.kind != ControlKind::Feedforward && self.duty != self.pwm_duty;
            return if pending { self.pwm_periods as f64 / f } else { f64::INFINITY };
        }
        let on_fraction = self.pwm_duty.abs();
        if self.pwm_periods > 0 && self.pwm_on && on_fraction < 1.0 - EDGE_MARGIN {
            ((self.pwm_periods - 1) as f64 + on_fraction) / f
        } else {
            self.pwm_periods as f64 / f
        }
    }

    pub fn next_event_s(&self, p: &Params) -> f64 {
        self.next_update_s(p).min(self.next_edge_s(p))
    }

    /// The duty the carrier switches or the averaged drive applies at t.
    fn commanded_duty(&self, p: &Params, t_s: f64) -> f64 {
        if p.control.kind == ControlKind::Feedforward {
            p.motor.duty.at(t_s)
        } else {
            self.duty
        }
    }

    /// The voltage's factor on the supply until the next event: the carrier's level (±1 or 0),
    /// the duty latched by the averaged carrier or the held duty; None for the feed-forward
    /// averaged drive (the schedule at each t, averaged edges too).
    pub fn switch(&self, p: &Params) -> Option<f64> {
        if averages_edges(p) {
            (p.control.kind != ControlKind::Feedforward).then_some(self.pwm_duty)
        } else if p.motor.pwm_hz > 0.0 {
            Some(if self.pwm_on { self.pwm_duty.signum() } else { 0.0 })
        } else if p.control.kind != ControlKind::Feedforward {
            Some(self.duty)
        } else {
            None
        }
    }

    /// Apply every event due at t (an update, then the carrier, so that a new duty starts
    /// with the period that starts with it). `external` is asked for the duty of an external
    /// law. Returns whether anything was due.
    pub fn apply(
        &mut self,
        p: &Params,
        t_s: f64,
        y: &[f64],
        external: &mut dyn FnMut(f64, &Observation) -> f64,
    ) -> bool {
        let due = t_s + SAME_INSTANT * t_s.abs().max(1.0);
        let mut any = false;
        while self.next_update_s(p) <= due {
            self.update(p, t_s, y, external);
            any = true;
        }
        if any && averages_edges(p) && self.duty != self.pwm_duty {
            // The periods since the last latch began without an event: the new duty latches at
            // the next one's start, as the resolved carrier's does.
            self.pwm_periods = self.pwm_periods.max(next_period_index(t_s, p.motor.pwm_hz));
        }
        while self.next_edge_s(p) <= due {
            let start = self.pwm_periods as f64 / p.motor.pwm_hz;
            if start <= due {
                // A period starts: latch its on-fraction.
                self.pwm_duty = self.commanded_duty(p, t_s).clamp(-1.0, 1.0);
                self.pwm_periods += 1;
                self.pwm_on = self.pwm_duty.abs() > EDGE_MARGIN;
            } else {
                self.pwm_on = false;
            }
            any = true;
        }
        any
    }

    /// One controller update at t from the sensors' readings.
    fn update(&mut self, p: &Params, t_s: f64, y: &[f64], external: &mut dyn FnMut(f64, &Observation) -> f64) {
        let c = &p.control;
        let dt = 1.0 / c.rate_hz;
        let seen = Observation::exact(y);
        // The speed estimate: the differenced position through a first-order low-pass filter.
        if self.updates > 0 {
            let raw = (seen.x_m - self.last_x_m) / dt;
            self.speed_m_s += (raw - self.speed_m_s) * (dt / (c.speed_filter_s + dt));
        }
        self.last_x_m = seen.x_m;
        self.duty = match c.kind {
            ControlKind::Feedforward => p.motor.duty.at(t_s),
            ControlKind::Speed => self.pi(p, c.target_speed_m_s, dt),
            ControlKind::Goto => {
                let remaining = p.stops.target_x_m - seen.x_m;
                // With the motor off the robot coasts on friction alone: cut it where the
                // coast ends at the target.
                let coast_m = self.speed_m_s.max(0.0).powi(2) / (2.0 * c.goto_decel_m_s2);
                if self.arrived || remaining <= c.goto_stop_short_m + coast_m {
                    self.arrived = true;
                    0.0
                } else {
                    self.pi(p, c.goto_speed_m_s, dt)
                }
            }
            ControlKind::External => {
                let d = external(t_s, &seen);
                if d.is_finite() {
                    d.clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            }
        };
        self.updates += 1;
    }

    /// PI on the speed error, its output clamped to the duty limits; the integrator holds
    /// while the output is saturated and the error would drive it further (anti-windup).
    fn pi(&mut self, p: &Params, reference_m_s: f64, dt: f64) -> f64 {
        let c = &p.control;
        let error = reference_m_s - self.speed_m_s;
        let trial = c.kp_s_m * error + c.ki_1_m * (self.integral_m + error * dt);
        let saturated = (trial > c.duty_max && error > 0.0) || (trial < c.duty_min && error < 0.0);
        if !saturated {
            self.integral_m += error * dt;
        }
        (c.kp_s_m * error + c.ki_1_m * self.integral_m).clamp(c.duty_min, c.duty_max)
    }
}

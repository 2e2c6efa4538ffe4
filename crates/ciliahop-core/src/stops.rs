//! The stop conditions of docs/results.md ("Stops"), followed at the end of every step.

use crate::model::idx;
use crate::params::{ControlKind, Params};
use crate::record::Watched;
use crate::run::StopReason;
use crate::system::Model;

/// Figures the driver follows at the end of every step, and the stops they trigger.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StopWatch {
    pub watched: Watched,
    /// The stuck check's window: when it ends and X_G at its start.
    pub window_end_s: f64,
    pub window_start_x_m: f64,
    /// The last step's end.
    pub t_s: f64,
    pub x_m: f64,
}

impl StopWatch {
    pub fn new(params: &Params, t0_s: f64, y0: &[f64]) -> Self {
        let window = params.stops.stuck_window_s;
        StopWatch {
            watched: Watched {
                max_speed_m_s: y0[idx::VX].hypot(y0[idx::VZ]),
                max_body_depth_m: 0.0,
                max_body_contact_force_n: 0.0,
                traverse_time_s: f64::NAN,
            },
            window_end_s: if window > 0.0 { t0_s + window } else { f64::INFINITY },
            window_start_x_m: y0[idx::X],
            t_s: t0_s,
            x_m: y0[idx::X],
        }
    }

    /// Follow the run to (t, y) at a step's end; the stop it calls for, if any.
    pub fn step(&mut self, model: &Model, t_s: f64, y: &[f64]) -> Option<StopReason> {
        let p = model.params;
        let w = &mut self.watched;
        let stops = &p.stops;
        let speed = y[idx::VX].hypot(y[idx::VZ]);
        w.max_speed_m_s = w.max_speed_m_s.max(speed);
        let body = model.body_contact(y);
        w.max_body_depth_m = w.max_body_depth_m.max(body.max_depth_m);
        w.max_body_contact_force_n = w.max_body_contact_force_n.max(body.normal_force_n);
        let x = y[idx::X];
        let (t_before, x_before) = (self.t_s, self.x_m);
        (self.t_s, self.x_m) = (t_s, x);
        if y[idx::THETA].abs() > std::f64::consts::FRAC_PI_2 {
            return Some(StopReason::Flipped);
        }
        // The go-to controller stops the robot at the target itself: the run goes on to show
        // the overshoot and the settling.
        let goto = p.control.kind == ControlKind::Goto;
        if x >= stops.target_x_m && !(goto && w.traverse_time_s.is_finite()) {
            let fraction =
                if x > x_before { ((stops.target_x_m - x_before) / (x - x_before)).clamp(0.0, 1.0) } else { 1.0 };
            w.traverse_time_s = t_before + fraction * (t_s - t_before);
            if !goto {
                return Some(StopReason::TargetReached);
            }
        }
        if stops.stop_at_escape
            && speed > stops.escape_speed_m_s
            && model.law.contacts() == 0
            && body.normal_force_n == 0.0
            && body.max_depth_m == 0.0
        {
            return Some(StopReason::Escaped);
        }
        if stops.target_x_m.is_finite() && !goto && t_s >= self.window_end_s {
            if x - self.window_start_x_m < stops.stuck_progress_m {
                return Some(StopReason::Stuck);
            }
            self.window_start_x_m = x;
            self.window_end_s += stops.stuck_window_s;
        }
        None
    }
}

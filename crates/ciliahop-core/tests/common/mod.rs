//! Helpers the integration tests share.

#![allow(dead_code)] // each test file uses its own subset

use ciliahop_core::params::{Cilium, Params};
use ciliahop_core::{simulate, Run, RunOptions};

/// A run that must succeed.
pub fn run(p: &Params, duration_s: f64, rate_hz: f64) -> Run {
    let r = simulate(p, &RunOptions::new(duration_s, rate_hz), &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

/// A sampled column of a run.
pub fn col<'a>(r: &'a Run, name: &str) -> &'a [f64] {
    r.recording.column(name).unwrap()
}

/// The model page's mirror: 180° − φ, root_x → −root_x, g_mx → −g_mx, x0 → −x0, θ0 → −θ0,
/// V → −V, Ω0 → π − Ω0, slope α → −α.
pub fn mirrored(p: &Params) -> Params {
    let mut m = p.clone();
    m.cilia = p
        .cilia
        .iter()
        .map(|c| Cilium { root_x_m: -c.root_x_m, ..c.clone() }.with_angle_deg(180.0 - c.angle_rad.to_degrees()))
        .collect();
    m.motor.force_point_x_m = -p.motor.force_point_x_m;
    m.body.x0_m = -p.body.x0_m;
    m.body.theta0_rad = -p.body.theta0_rad;
    m.motor.supply_voltage_v = -p.motor.supply_voltage_v;
    m.motor.initial_angle_rad = std::f64::consts::PI - p.motor.initial_angle_rad;
    m.slope_rad = -p.slope_rad;
    m
}

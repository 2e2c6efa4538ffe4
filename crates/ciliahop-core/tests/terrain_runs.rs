//! Runs on terrain: the body contact, the energy audit with it, and the stops.

use std::sync::Arc;

use ciliahop_core::ground::terrain::{Rock, Terrain, TerrainSpec};
use ciliahop_core::ground::Surface;
use ciliahop_core::model::idx;
use ciliahop_core::params::{InitialHeight, Params};
use ciliahop_core::{Run, StopReason};

mod common;
use common::{col, run};

fn terrain(points_m: Vec<[f64; 2]>, rocks: Vec<Rock>) -> Surface {
    Surface::Terrain(Arc::new(Terrain::new(&TerrainSpec { points_m, rocks, friction_patches: vec![] }).unwrap()))
}

/// The default robot thrown at 5 cm/s, 15 mm above the ground with its tips, toward a rock 40 mm
/// tall (its body's underside is 30 mm up: the rock is taller than the cilia reach).
fn thrown_at_a_rock() -> Params {
    let mut p = Params::table1();
    p.body.z0 = InitialHeight::Fixed(0.05);
    p.body.vx0_m_s = 0.05;
    p.surface = terrain(vec![], vec![Rock { x_m: 0.2, radius_m: 0.06, height_m: 0.04 }]);
    p
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// |energy created| over the energy that went through the body.
fn audit_ratio(r: &Run) -> f64 {
    let a = r.summary.audit;
    let budget = a.work_eccentric_j.abs()
        + a.dissipated_dampers_j
        + a.dissipated_friction_j
        + a.dissipated_body_contact_j
        + (a.mechanical_energy_end_j - a.mechanical_energy_start_j).abs();
    a.energy_created_j.abs() / budget
}

#[test]
fn a_rock_taller_than_the_cilia_reach_stops_a_robot_that_would_otherwise_pass() {
    let p = thrown_at_a_rock();
    let r = run(&p, 4.0, 100.0);
    let x = col(&r, "x_m");
    // The outline's front edge is 35 mm ahead of the COM: the COM never reaches the rock's top.
    assert!(max(x) < 0.2 - 0.01, "{}", max(x));
    assert!(r.summary.audit.dissipated_body_contact_j > 1e-4);
    let mut through = p.clone();
    through.body_contact.stiffness_n_m = 0.0;
    let r = run(&through, 4.0, 100.0);
    assert!(r.y_end[idx::X] > 0.22, "{}", r.y_end[idx::X]);
}

#[test]
fn the_body_sinks_no_deeper_than_its_penalty_deflection_under_the_largest_force() {
    let p = thrown_at_a_rock();
    let r = run(&p, 4.0, 100.0);
    let s = &r.summary;
    println!("depth {:.3e} m, force {:.3e} N", s.max_body_depth_m, s.max_body_contact_force_n);
    assert!(s.max_body_depth_m > 1e-4);
    assert!(s.max_body_depth_m <= 1.02 * s.max_body_contact_force_n / p.body_contact.stiffness_n_m);
}

#[test]
fn the_energy_audit_closes_on_terrain_with_body_contacts() {
    let r = run(&thrown_at_a_rock(), 4.0, 100.0);
    let ratio = audit_ratio(&r);
    println!("rock: created {:.3e} J, ratio {ratio:.2e}", r.summary.audit.energy_created_j);
    assert!(ratio < 1e-6, "{ratio:e}");
    // Walking over a corrugated ground with the motor on: kinks, touch-downs on slopes.
    let mut p = Params::table1();
    let points: Vec<[f64; 2]> = (0..=200)
        .map(|k| 0.09 + 0.001 * k as f64)
        .map(|x| [x, 3e-4 * (2.0 * std::f64::consts::PI * x / 0.008).sin()])
        .collect();
    p.surface = terrain(points, vec![]);
    p.body.z0 = InitialHeight::Fixed(0.0356);
    p.body.vx0_m_s = 0.01;
    let mut ratios = vec![];
    for (rtol, atol) in [(1e-10, 1e-13), (1e-12, 1e-15)] {
        (p.solver.rtol, p.solver.atol) = (rtol, atol);
        let r = run(&p, 5.0, 100.0);
        let kinks = r.stats.event_counts.get(ciliahop_core::events::EventKind::Kink);
        ratios.push(audit_ratio(&r));
        println!(
            "corrugated, rtol {rtol:e}: created {:.3e} J, ratio {:.2e}, kinks {kinks}",
            r.summary.audit.energy_created_j,
            ratios.last().unwrap()
        );
        assert!(kinks > 10);
    }
    // Integration error only: it falls with the tolerance. At 1e-10 it depends on the event
    // instants within their 1e-12 s (2.7e-7 to 4.7e-6 over variants of the event locator); at
    // 1e-12 it is 1.03e-8 for all of them.
    assert!(ratios[0] < 1e-5 && ratios[1] < 1e-7 && ratios[1] < ratios[0] / 10.0, "{ratios:?}");
}

#[test]
fn a_launch_above_the_escape_speed_stops_with_escaped() {
    let mut p = Params::table1();
    p.body.z0 = InitialHeight::Fixed(0.05);
    p.body.vz0_m_s = 0.1;
    p.stops.escape_speed_m_s = 0.08;
    let r = run(&p, 2.0, 100.0);
    assert_eq!(r.stats.stop_reason, StopReason::Duration);
    // The eccentric mass shakes the body on top of its launch speed.
    let ratio = r.summary.escape_speed_ratio;
    assert!(ratio > 0.1 / 0.08 && ratio < 1.1 * 0.1 / 0.08, "{ratio}");
    assert_eq!(ratio, r.summary.max_speed_m_s / 0.08);
    p.stops.stop_at_escape = true;
    let r = run(&p, 2.0, 100.0);
    assert_eq!(r.stats.stop_reason, StopReason::Escaped);
    assert!(r.summary.duration_s < 1e-3, "{}", r.summary.duration_s);
    // Below the escape speed it runs on.
    p.stops.escape_speed_m_s = 0.2;
    assert_eq!(run(&p, 0.5, 100.0).stats.stop_reason, StopReason::Duration);
}

#[test]
fn reaching_the_target_stops_the_run_and_gives_the_traverse_time() {
    let mut p = Params::table1();
    p.body.z0 = InitialHeight::Fixed(0.05);
    p.body.vx0_m_s = 0.05;
    p.stops.target_x_m = 0.1;
    p.motor.supply_voltage_v = 0.0;
    let r = run(&p, 5.0, 100.0);
    assert_eq!(r.stats.stop_reason, StopReason::TargetReached);
    // In flight with the motor off X grows linearly: 5 cm at 5 cm/s.
    assert!((r.summary.traverse_time_s - 1.0).abs() < 1e-9, "{}", r.summary.traverse_time_s);
    // It stops at the end of that step.
    assert!(r.summary.duration_s >= 1.0 && r.stats.steps < 100, "{} {}", r.summary.duration_s, r.stats.steps);
    assert!(run(&Params::table1(), 0.2, 100.0).summary.traverse_time_s.is_nan());
}

#[test]
fn a_robot_that_makes_no_progress_toward_its_target_is_stuck() {
    let mut p = Params::table1();
    p.stops.target_x_m = 1.0;
    p.stops.stuck_window_s = 2.0;
    p.stops.stuck_progress_m = 1e-3;
    let r = run(&p, 10.0, 100.0);
    assert_eq!(r.stats.stop_reason, StopReason::Stuck);
    assert!(r.summary.duration_s >= 2.0 && r.summary.duration_s < 2.01, "{}", r.summary.duration_s);
    // Without a target nothing is stuck.
    p.stops.target_x_m = f64::INFINITY;
    assert_eq!(run(&p, 3.0, 100.0).stats.stop_reason, StopReason::Duration);
}

#[test]
fn a_robot_on_its_back_has_flipped() {
    let mut p = Params::table1();
    p.body.z0 = InitialHeight::Fixed(0.2);
    p.body.theta0_rad = 1.6;
    let r = run(&p, 1.0, 100.0);
    assert_eq!(r.stats.stop_reason, StopReason::Flipped);
    p.body.theta0_rad = 1.5;
    assert_eq!(run(&p, 0.2, 100.0).stats.stop_reason, StopReason::Duration);
}

#[test]
fn the_outline_must_be_a_convex_counter_clockwise_polygon() {
    let mut p = Params::table1();
    assert_eq!(p.body_contact.outline_m, vec![[-0.035, -0.02], [0.035, -0.02], [0.035, 0.02], [-0.035, 0.02]]);
    p.body_contact.outline_m.reverse();
    let e = p.validate().unwrap_err();
    assert!(e.field == "body.outline_m" && e.message.contains("counter-clockwise"), "{e:?}");
    p.body_contact.outline_m = vec![[0.0, 0.0], [0.02, 0.0], [0.01, 0.001], [0.02, 0.02], [0.0, 0.02]];
    assert!(p.validate().unwrap_err().message.contains("vertex 2"));
}

#[test]
fn the_equilibrium_start_uses_the_friction_patch_under_each_tip() {
    use ciliahop_core::contact::start::anchored_equilibrium;
    use ciliahop_core::ground::terrain::FrictionPatch;
    let with_patch = |mu0: f64| {
        let mut p = Params::table1();
        let patch = FrictionPatch { x_from_m: -1.0, x_to_m: 1.0, mu0 };
        let spec = TerrainSpec { friction_patches: vec![patch], ..Default::default() };
        p.surface = Surface::Terrain(Arc::new(Terrain::new(&spec).unwrap()));
        anchored_equilibrium(&p).unwrap()
    };
    let flat = ciliahop_core::contact::start::anchored_equilibrium(&Params::table1()).unwrap();
    // A patch of the cilia's own μ0 is no patch at all.
    let same = with_patch(0.23);
    assert_eq!((same.x_m, same.z_m, same.theta_rad), (flat.x_m, flat.z_m, flat.theta_rad));
    // A slippery patch lets more tips slide out to the cone's edge while the weight comes on.
    let slippery = with_patch(0.05);
    let sliding = |s: &ciliahop_core::contact::start::StartReport| {
        s.modes.iter().filter(|&&m| m != ciliahop_core::contact::mode_code::STICK).count()
    };
    println!(
        "x: {:.4e} vs {:.4e}; sliding {} vs {}",
        slippery.x_m - flat.x_m,
        flat.x_m,
        sliding(&slippery),
        sliding(&flat)
    );
    assert!(sliding(&slippery) > sliding(&flat));
    assert!((slippery.x_m - flat.x_m).abs() > 1e-5);
}

//! A run resumed from a saved hybrid state goes on bit for bit as the uninterrupted run: the
//! samples, the event log, the mode sequence and the final state.

use std::sync::Arc;

use ciliahop_core::ground::terrain::{Rock, Terrain, TerrainSpec};
use ciliahop_core::ground::Surface;
use ciliahop_core::params::{ContactLawKind, InitialHeight, Params};
use ciliahop_core::{simulate, simulate_from, Run, RunOptions, SimulationError};

fn options(duration_s: f64) -> RunOptions {
    RunOptions { record_forces: true, ..RunOptions::new(duration_s, 2000.0) }
}

fn fresh(p: &Params, duration_s: f64) -> Run {
    let r = simulate(p, &options(duration_s), &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

fn resumed(p: &Params, from: &Run, duration_s: f64) -> Run {
    let r = simulate_from(p, &options(duration_s), &from.final_state, &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

/// Bit for bit, or the first difference.
fn assert_same(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    if let Some(k) = (0..got.len()).find(|&k| got[k].to_bits() != want[k].to_bits()) {
        panic!("{what}: first difference at {k}: {} against {}", got[k], want[k]);
    }
}

/// The uninterrupted run over `total` and the same run cut at each of `cuts` and resumed, with
/// every sampled column, the event log and the final state compared bit for bit.
fn assert_resumes_bit_for_bit(p: &Params, total: f64, cuts: &[f64], least_events: u64) {
    let whole = fresh(p, total);
    let mut parts = vec![fresh(p, cuts[0])];
    let mut reached = cuts[0];
    for &cut in cuts[1..].iter().chain(std::iter::once(&total)) {
        let next = resumed(p, parts.last().unwrap(), cut - reached);
        reached = cut;
        parts.push(next);
    }
    let joined = |f: &dyn Fn(&Run) -> Vec<f64>| parts.iter().flat_map(f).collect::<Vec<f64>>();
    assert_same("t_s", &joined(&|r| r.recording.t_s.clone()), &whole.recording.t_s);
    for (k, column) in whole.recording.state.iter().enumerate() {
        assert_same(&format!("column {k}"), &joined(&|r| r.recording.state[k].clone()), column);
    }
    for i in 0..p.cilia.len() {
        let modes: Vec<u8> = parts.iter().flat_map(|r| r.recording.mode[i].clone()).collect();
        assert_eq!(modes, whole.recording.mode[i], "modes of cilium {i}");
    }
    assert_same(
        "energy created",
        &joined(&|r| r.recording.energy_created_j.clone()),
        &whole.recording.energy_created_j,
    );
    assert_same("events", &joined(&|r| r.event_log.t_s.clone()), &whole.event_log.t_s);
    let last = parts.last().unwrap();
    assert_eq!(last.y_end, whole.y_end);
    assert_eq!(last.final_state, whole.final_state);
    assert!(whole.stats.events >= least_events, "a run with few switches proves little: {}", whole.stats.events);
}

#[test]
fn the_anchored_law_resumes_bit_for_bit() {
    assert_resumes_bit_for_bit(&Params::table1(), 0.6, &[0.2, 0.35], 300);
}

#[test]
fn the_printed_law_resumes_bit_for_bit() {
    let mut p = Params::table1();
    p.contact.law = ContactLawKind::Printed;
    assert_resumes_bit_for_bit(&p, 0.6, &[0.25], 20);
}

#[test]
fn a_run_on_terrain_with_a_duty_schedule_resumes_bit_for_bit() {
    let mut p = Params::table1();
    let spec = TerrainSpec {
        points_m: vec![[0.0, 0.0], [0.06, 0.0], [0.1, 0.002], [0.3, 0.002]],
        rocks: vec![Rock { x_m: 0.045, radius_m: 0.004, height_m: 0.0005 }],
        friction_patches: vec![],
    };
    p.surface = Surface::Terrain(Arc::new(Terrain::new(&spec).unwrap()));
    p.body.z0 = InitialHeight::Fixed(0.035976);
    p.gravity_m_s2 = 0.05;
    p.motor.duty.points = vec![(0.0, 1.0), (0.3, 1.0), (0.31, 0.6)];
    assert_resumes_bit_for_bit(&p, 0.5, &[0.305], 50);
}

#[test]
fn the_summary_of_a_resumed_run_covers_it_alone() {
    let p = Params::table1();
    let first = fresh(&p, 0.3);
    let second = resumed(&p, &first, 0.2);
    let t0 = first.final_state.t_s;
    assert!(t0 <= 0.3 && t0 > 0.29, "{t0}");
    // It counts from where the first ended, on the same step's dense output.
    assert_eq!(second.summary.duration_s, 0.5 - 0.3);
    let drawn = |r: &Run| r.y_end[ciliahop_core::model::idx::ENERGY_DRAWN];
    assert_eq!(second.summary.energy_drawn_j, drawn(&second) - drawn(&first));
    let whole = fresh(&p, 0.5);
    let x = |r: &Run| r.y_end[ciliahop_core::model::idx::X];
    assert_eq!(second.summary.displacement_m, x(&whole) - x(&first));
    assert_eq!(first.summary.hop_count + second.summary.hop_count, whole.summary.hop_count);
    // The audit of the second part alone closes as the whole run's does.
    let a = second.summary.audit;
    assert!(a.energy_created_j.abs() < 1e-6 * a.work_eccentric_j.abs().max(1e-12), "{a:?}");
    assert_eq!(second.recording.t_s.first().copied(), Some(0.3 + 1.0 / 2000.0));
}

#[test]
fn a_state_that_does_not_fit_the_parameters_is_refused_by_name() {
    let p = Params::table1();
    let first = fresh(&p, 0.05);
    let mut printed = p.clone();
    printed.contact.law = ContactLawKind::Printed;
    let r = simulate_from(&printed, &options(0.05), &first.final_state, &mut |_| true);
    match r.error {
        Some(SimulationError::Invalid(e)) => {
            assert_eq!(e.field, "initial_state");
            assert!(e.message.contains("components"), "{}", e.message);
        }
        other => panic!("{other:?}"),
    }
    let mut broken = first.final_state.clone();
    broken.y[2] = f64::NAN;
    let r = simulate_from(&p, &options(0.05), &broken, &mut |_| true);
    assert!(
        matches!(r.error, Some(SimulationError::Invalid(ref e)) if e.message.contains("theta_rad")),
        "{:?}",
        r.error
    );
}

#[test]
fn a_switched_drive_under_a_speed_controller_resumes_bit_for_bit() {
    let mut p = Params::table1();
    p.motor.pwm_hz = 2000.0;
    p.control.kind = ciliahop_core::params::ControlKind::Speed;
    p.control.duty_max = 0.6;
    // Cuts on and between the carrier's edges and the controller's updates.
    assert_resumes_bit_for_bit(&p, 0.5, &[0.2, 0.2003, 0.35], 200);
}

#[test]
fn the_goto_controller_resumes_bit_for_bit() {
    let mut p = Params::table1();
    p.control.kind = ciliahop_core::params::ControlKind::Goto;
    p.stops.target_x_m = p.body.x0_m + 0.01;
    assert_resumes_bit_for_bit(&p, 0.5, &[0.25], 20);
}

#[test]
fn averaged_carrier_edges_under_a_speed_controller_resume_bit_for_bit() {
    let mut p = Params::table1();
    p.motor.pwm_hz = 33_333.0;
    p.motor.pwm_edges = ciliahop_core::params::PwmEdges::Averaged;
    p.motor.inductance_h = 1e-3;
    p.control.kind = ciliahop_core::params::ControlKind::Speed;
    p.control.duty_max = 0.6;
    // Cuts on an update, between an update and the period start that latches its duty, and
    // between updates; the carrier's periods do not fall on the updates.
    assert_resumes_bit_for_bit(&p, 0.5, &[0.2, 0.200005, 0.35], 200);
}

#[test]
fn a_feedforward_drive_with_averaged_edges_resumes_bit_for_bit() {
    let mut p = Params::table1();
    p.motor.pwm_hz = 50_000.0;
    p.motor.duty.points = vec![(0.0, 1.0), (0.3, 1.0), (0.31, 0.6)];
    assert!(ciliahop_core::control::averages_edges(&p), "auto averages 50 kHz");
    assert_resumes_bit_for_bit(&p, 0.5, &[0.2, 0.305], 200);
}

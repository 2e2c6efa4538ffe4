//! The segmented integrator (`solver.method = "segmented"`: DOP853 on long steps, DOPRI5 on
//! the short segments between switches) against the accuracy gates of DOP853's path:
//! the converged run, the same events, the energy audit, rest, resumption and the batch.

use ciliahop_core::events::EventKind;
use ciliahop_core::model::{idx, BASE};
use ciliahop_core::params::{ContactLawKind, DutySchedule, Eccentric, Method, Params};
use ciliahop_core::{simulate, simulate_batch, simulate_from, Run, RunOptions};

mod common;
use common::{col, run};

fn segmented(mut p: Params) -> Params {
    p.solver.method = Method::Segmented;
    p
}

/// DOP853 (today's path, the reference method) at the same tolerances.
fn dop853(mut p: Params) -> Params {
    p.solver.method = Method::Dop853;
    p
}

/// DOP853 at rtol 1e-12, atol 1e-15: the reference.
fn converged(mut p: Params) -> Params {
    p.solver.method = Method::Dop853;
    p.solver.rtol = 1e-12;
    p.solver.atol = 1e-15;
    p
}

fn throughput_j(r: &Run) -> f64 {
    let a = &r.summary.audit;
    a.work_eccentric_j + a.dissipated_dampers_j + a.dissipated_friction_j
}

#[test]
fn the_default_robot_keeps_the_converged_path_and_its_events() {
    let (a, b) = (run(&segmented(Params::table1()), 2.0, 1000.0), run(&converged(Params::table1()), 2.0, 1000.0));
    // Observed 8.9e-10 m (X), 9.3e-11 m (Z) and 2.8e-10 rad against DOP853 at rtol 1e-12; today's
    // path at the default tolerances keeps within 3e-10 m, 4e-10 m and 6e-9 rad.
    for (name, tolerance) in [("x_m", 2e-9), ("z_m", 4e-10), ("theta_rad", 6e-9)] {
        let worst = col(&a, name).iter().zip(col(&b, name)).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        assert!(worst < tolerance, "{name}: {worst:e}");
    }
    let (ka, kb) = (&a.stats.event_counts, &b.stats.event_counts);
    for kind in EventKind::ALL {
        assert_eq!(ka.get(kind), kb.get(kind), "{kind:?}: {ka:?} {kb:?}");
    }
    assert_eq!(ka.get(EventKind::TouchDown), 2216);
    // Most steps are the short method's (18,640 of 21,261), and the run costs fewer evaluations
    // than today's: 161,238 against 219,714.
    let today = run(&dop853(Params::table1()), 2.0, 1000.0);
    assert!(a.stats.short_steps > a.stats.steps * 3 / 4, "{:?}", a.stats);
    assert!(
        (a.stats.rhs_evaluations as f64) < 0.8 * today.stats.rhs_evaluations as f64,
        "{} against {}",
        a.stats.rhs_evaluations,
        today.stats.rhs_evaluations
    );
}

#[test]
fn over_ten_seconds_the_energy_audit_closes_to_1e_7_of_the_throughput() {
    let r = run(&segmented(Params::table1()), 10.0, 100.0);
    let created = r.summary.audit.energy_created_j.abs();
    // Observed 8.5e-13 J of 1.67e-5 J (5.1e-8); today's path 1.6e-12 J (9.4e-8); the gate is 1e-6.
    assert!(created < 1e-7 * throughput_j(&r), "{created:e} of {:e}", throughput_j(&r));
    assert!(r.stats.events > 50_000, "{}", r.stats.events);
}

#[test]
fn motor_off_the_equilibrium_is_a_rest_for_ten_seconds() {
    let mut p = segmented(Params::table1());
    p.motor.duty = DutySchedule::constant(0.0);
    p.motor.eccentric = Eccentric::Centrifugal;
    let r = run(&p, 10.0, 10.0);
    let (y0, y) = (&r.start, &r.y_end);
    assert!((y[idx::X] - y0.x_m).abs() < 1e-12, "{}", y[idx::X] - y0.x_m);
    assert!((y[idx::Z] - y0.z_m).abs() < 1e-12);
    for i in 0..8 {
        assert!((y[BASE + i] - y0.anchors_m[i]).abs() < 1e-12, "anchor {i}");
    }
}

fn options(duration_s: f64) -> RunOptions {
    RunOptions { record_forces: true, ..RunOptions::new(duration_s, 2000.0) }
}

#[test]
fn a_run_resumes_bit_for_bit_under_both_laws() {
    for law in [ContactLawKind::Anchored, ContactLawKind::Printed] {
        let mut p = segmented(Params::table1());
        p.contact.law = law;
        let whole = simulate(&p, &options(0.5), &mut |_| true);
        let first = simulate(&p, &options(0.23), &mut |_| true);
        // The cut falls inside a run of short steps: their memory goes with the state.
        let second = simulate_from(&p, &options(0.27), &first.final_state, &mut |_| true);
        assert!(whole.error.is_none() && first.error.is_none() && second.error.is_none());
        let joined: Vec<f64> = first.recording.t_s.iter().chain(&second.recording.t_s).copied().collect();
        assert_eq!(joined, whole.recording.t_s, "{law:?}");
        for (k, column) in whole.recording.state.iter().enumerate() {
            let joined: Vec<u64> =
                first.recording.state[k].iter().chain(&second.recording.state[k]).map(|v| v.to_bits()).collect();
            let want: Vec<u64> = column.iter().map(|v| v.to_bits()).collect();
            assert_eq!(joined, want, "{law:?}: column {k}");
        }
        assert_eq!(second.final_state, whole.final_state, "{law:?}");
        assert!(whole.stats.short_steps > 0 && whole.stats.events >= 20, "{law:?}: {:?}", whole.stats);
    }
}

#[test]
fn a_batch_is_its_runs_bit_for_bit() {
    let params: Vec<Params> = [2.0, 3.0, 4.0]
        .iter()
        .map(|&v| {
            let mut p = segmented(Params::table1());
            p.motor.supply_voltage_v = v;
            p
        })
        .collect();
    let options = RunOptions::new(0.3, 1000.0);
    let batch = simulate_batch(&params, &options);
    for (p, b) in params.iter().zip(&batch) {
        let single = simulate(p, &options, &mut |_| true);
        assert_eq!(single.y_end, b.y_end);
        assert_eq!(single.stats.rhs_evaluations, b.stats.rhs_evaluations);
        assert_eq!(single.stats.short_steps, b.stats.short_steps);
    }
}

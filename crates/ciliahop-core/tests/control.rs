//! The switched PWM drive and the controllers in the loop (docs/control.md).

use ciliahop_core::control::{self, Observation};
use ciliahop_core::model::idx;
use ciliahop_core::model::motor;
use ciliahop_core::params::{ControlKind, Params, PwmEdges};
use ciliahop_core::{simulate, Observer, Run, RunOptions};

fn run(p: &Params, duration_s: f64, rate_hz: f64) -> Run {
    let r = simulate(p, &RunOptions::new(duration_s, rate_hz), &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

/// The switched supply as it is: every edge a time event.
fn at_duty(duty: f64, pwm_hz: f64) -> Params {
    let mut p = Params::table1();
    p.motor.duty = ciliahop_core::params::DutySchedule::constant(duty);
    p.motor.pwm_hz = pwm_hz;
    p.motor.pwm_edges = PwmEdges::Resolved;
    // The step counts below, and docs/control.md's table, are DOP853's.
    p.solver.method = ciliahop_core::params::Method::Dop853;
    p
}

fn last(r: &Run, k: usize) -> f64 {
    *r.recording.state[k].last().unwrap()
}

#[test]
fn the_switched_voltage_is_the_supply_or_zero_for_the_duty_of_each_period() {
    let r = run(&at_duty(0.3, 1000.0), 0.05, 100_000.0);
    let v = &r.recording.voltage_v;
    assert!(v.iter().all(|&u| u == 0.0 || u == 3.0), "levels other than 0 and the supply");
    let on = v.iter().filter(|&&u| u > 0.0).count() as f64 / v.len() as f64;
    assert!((on - 0.3).abs() < 0.01, "on-fraction {on}");
    // Every edge ended a step: the edges are 2 per period.
    assert!(r.stats.steps >= 100, "{} steps", r.stats.steps);
}

#[test]
fn a_fast_carrier_converges_to_the_averaged_drive() {
    let averaged = run(&at_duty(0.5, 0.0), 0.3, 1000.0);
    let switched = run(&at_duty(0.5, 20_000.0), 0.3, 1000.0);
    let (w0, w1) = (last(&averaged, idx::MOTOR_SPEED), last(&switched, idx::MOTOR_SPEED));
    assert!((w1 / w0 - 1.0).abs() < 2e-3, "ω {w1} against {w0}");
    // With L_M = 0 the current jumps between (V − K_E ω)/R and −K_E ω/R: the switched drive
    // dissipates d(1 − d) V²/R more in the winding than the averaged one, at any carrier.
    let m = &averaged_params().motor;
    let extra_w = 0.25 * 9.0 / m.resistance_ohm;
    let extra_j = last(&switched, idx::ENERGY_DRAWN) - last(&averaged, idx::ENERGY_DRAWN);
    assert!((extra_j / (extra_w * 0.3) - 1.0).abs() < 0.02, "extra energy {extra_j} J against {} J", extra_w * 0.3);
}

fn averaged_params() -> Params {
    at_duty(0.5, 0.0)
}

#[test]
fn with_an_inductance_the_current_is_continuous_and_the_ripple_loss_falls_with_the_carrier() {
    let mut slow = at_duty(0.5, 2_000.0);
    slow.motor.inductance_h = 1e-3;
    let mut fast = slow.clone();
    fast.motor.pwm_hz = 20_000.0;
    let mut averaged = slow.clone();
    averaged.motor.pwm_hz = 0.0;
    let e = |p: &Params| last(&run(p, 0.2, 1000.0), idx::ENERGY_DRAWN);
    let (e0, e_slow, e_fast) = (e(&averaged), e(&slow), e(&fast));
    assert!(e_slow > e_fast && e_fast > e0, "{e_slow} {e_fast} {e0}");
    // Far above R/L the current is a triangle of peak-to-peak V d(1 − d)/(L f) about the mean:
    // its loss R ΔI²/12 is the extra energy.
    let ripple_a = 3.0 * 0.25 / (1e-3 * 20_000.0);
    let extra_j = 11.0 * ripple_a * ripple_a / 12.0 * 0.2;
    assert!(((e_fast - e0) / extra_j - 1.0).abs() < 0.05, "extra {} J against {extra_j} J", e_fast - e0);
}

#[test]
fn the_speed_controller_holds_its_duty_within_limits_and_updates_at_its_rate() {
    let mut p = Params::table1();
    p.control.kind = ControlKind::Speed;
    p.control.duty_max = 0.6;
    let r = run(&p, 0.5, 1000.0);
    let v = &r.recording.voltage_v;
    assert!(v.iter().all(|&u| (0.0..=0.6 * 3.0 + 1e-12).contains(&u)));
    // t = 0, 1 ms, ..., 499 ms: the run's end is not an update.
    assert_eq!(r.final_state.control.updates, 500);
}

fn with_edges(p: &Params, edges: PwmEdges) -> Params {
    let mut q = p.clone();
    q.motor.pwm_edges = edges;
    q
}

fn drawn(r: &Run) -> f64 {
    last(r, idx::ENERGY_DRAWN)
}

#[test]
fn averaged_edges_move_the_robot_as_the_averaged_drive_at_its_cost() {
    let averaged_drive = run(&at_duty(0.5, 0.0), 0.3, 1000.0);
    let fast = at_duty(0.5, 50_000.0);
    let averaged = run(&with_edges(&fast, PwmEdges::Averaged), 0.3, 1000.0);
    // The motion is the averaged drive's, bit for bit: the same 1,123 steps, not 30,771.
    assert_eq!(averaged.stats.steps, averaged_drive.stats.steps);
    assert_eq!(averaged.stats.rhs_evaluations, averaged_drive.stats.rhs_evaluations);
    assert_eq!(averaged.recording.state[idx::X], averaged_drive.recording.state[idx::X]);
    assert!(averaged.stats.steps < 1200, "{} steps", averaged.stats.steps);
    // "auto" averages 50 kHz (predicted ripple 1/(f τ_m) = 6.8e-4) and resolves 20 kHz (1.7e-3).
    let auto = run(&with_edges(&fast, PwmEdges::Auto), 0.3, 1000.0);
    assert_eq!(auto.stats.steps, averaged.stats.steps);
    assert!((control::predicted_speed_ripple(&fast) - 6.82e-4).abs() < 1e-6);
    let auto_20k = run(&with_edges(&at_duty(0.5, 20_000.0), PwmEdges::Auto), 0.3, 1000.0);
    assert!(auto_20k.stats.steps >= 12_000, "{} steps: the edges of 6,000 periods", auto_20k.stats.steps);
}

#[test]
fn averaged_edges_agree_with_the_resolved_carrier_at_20_khz() {
    let p = at_duty(0.5, 20_000.0);
    let resolved = run(&p, 0.3, 1000.0);
    let averaged = run(&with_edges(&p, PwmEdges::Averaged), 0.3, 1000.0);
    let x0 = p.body.x0_m;
    let (dx_resolved, dx_averaged) = (last(&resolved, idx::X) - x0, last(&averaged, idx::X) - x0);
    // Measured −7.6e-6 of the 0.82 mm: the resolved drive's first half-period on.
    assert!((dx_averaged / dx_resolved - 1.0).abs() < 2e-5, "ΔX {dx_averaged} against {dx_resolved}");
    // The resolved ω ends on a period's start, half its ripple (1 − d)/(f τ_m) = 8.5e-4 below
    // the mean: 4.3e-4.
    let (w_resolved, w_averaged) = (last(&resolved, idx::MOTOR_SPEED), last(&averaged, idx::MOTOR_SPEED));
    assert!((w_averaged / w_resolved - 1.0).abs() < 5e-4, "ω {w_averaged} against {w_resolved}");
}

/// The excess of the energy drawn over the averaged drive's, resolved and averaged, at 5, 20
/// and 50 kHz.
fn excess_energies(inductance_h: f64) -> Vec<(f64, f64, f64)> {
    let mut averaged_drive = at_duty(0.5, 0.0);
    averaged_drive.motor.inductance_h = inductance_h;
    let base_j = drawn(&run(&averaged_drive, 0.3, 1000.0));
    [5_000.0, 20_000.0, 50_000.0]
        .into_iter()
        .map(|f| {
            let mut p = averaged_drive.clone();
            p.motor.pwm_hz = f;
            p.motor.pwm_edges = PwmEdges::Resolved;
            let resolved = drawn(&run(&p, 0.3, 1000.0)) - base_j;
            let averaged = run(&with_edges(&p, PwmEdges::Averaged), 0.3, 1000.0);
            let audit = averaged.summary.audit;
            assert!(audit.energy_created_j.abs() < 1e-9 * audit.energy_drawn_j, "{audit:?}");
            (f, resolved, drawn(&averaged) - base_j)
        })
        .collect()
}

#[test]
fn without_inductance_averaged_edges_draw_the_square_waves_excess_as_the_resolved_carrier_does() {
    for (f, resolved, averaged) in excess_energies(0.0) {
        // d(1 − d) V²/R over 0.3 s: 0.0614 J; measured 1.3e-6, 7.9e-8, 1.3e-8 apart.
        assert!((averaged / resolved - 1.0).abs() < 1e-5, "{f} Hz: {averaged} J against {resolved} J");
        assert!((averaged / (0.25 * 9.0 / 11.0 * 0.3) - 1.0).abs() < 1e-12);
    }
}

#[test]
fn with_inductance_averaged_edges_draw_the_rl_ripples_excess_as_the_resolved_carrier_does() {
    let mut m = at_duty(0.5, 0.0).motor;
    m.inductance_h = 1e-3;
    for (f, resolved, averaged) in excess_energies(1e-3) {
        // The periodic steady state's loss: 5.5e-3, 3.8e-4 and 6.2e-5 J over 0.3 s. The
        // resolved run has the ripple's build-up at the start too (about L ΔI²/4): measured
        // 1.5e-3, 9.5e-4, 9.2e-4 more.
        assert!((averaged / resolved - 1.0).abs() < 2e-3, "{f} Hz: {averaged} J against {resolved} J");
        assert!((averaged / (motor::pwm_ripple_loss_w(&m, 0.5, f) * 0.3) - 1.0).abs() < 1e-9);
    }
}

/// A controller that holds 0.8 until `switch_s`, then 0.3.
struct StepDown {
    switch_s: f64,
}

impl Observer for StepDown {
    fn progress(&mut self, _t_s: f64) -> bool {
        true
    }

    fn control(&mut self, t_s: f64, _observation: &Observation) -> Option<f64> {
        Some(if t_s < self.switch_s { 0.8 } else { 0.3 })
    }
}

#[test]
fn under_averaged_edges_a_controllers_new_duty_starts_with_the_next_carrier_period() {
    // Updates every 1/300 s, a 40 kHz carrier: the update at 10/300 s = 33.33 ms latches at
    // the period that starts at 33.35 ms (1,334 / 40,000), as the resolved carrier's does.
    let mut p = at_duty(0.0, 40_000.0);
    p.control.kind = ControlKind::External;
    p.control.rate_hz = 300.0;
    let options = RunOptions::new(0.05, 1e6);
    let go = |p: &Params| {
        let r = simulate(p, &options, &mut StepDown { switch_s: 0.0333 });
        assert!(r.error.is_none(), "{:?}", r.error);
        r
    };
    let averaged = go(&with_edges(&p, PwmEdges::Averaged));
    let voltage_at = |r: &Run, t_s: f64| r.recording.voltage_v[(t_s * 1e6).round() as usize];
    assert_eq!(voltage_at(&averaged, 0.033349), 0.8 * 3.0);
    assert_eq!(voltage_at(&averaged, 0.033351), 0.3 * 3.0);
    assert_eq!(averaged.final_state.control.updates, 15);
    assert_eq!(averaged.final_state.control.pwm_periods, 1335);
    // The resolved carrier: on at 33.344 ms for 0.8 of the period that began at 33.325 ms, on
    // at 33.356 ms for 0.3 of the one that began at 33.35 ms, off at 33.359 ms (after 33.3575).
    let resolved = go(&p);
    assert_eq!(voltage_at(&resolved, 0.033344), 3.0);
    assert_eq!(voltage_at(&resolved, 0.033356), 3.0);
    assert_eq!(voltage_at(&resolved, 0.033359), 0.0);
    // 3.6e-9 m apart of 4.7 µm travelled: the resolved carrier's first half-periods on.
    let x = |r: &Run| last(r, idx::X);
    assert!((x(&averaged) - x(&resolved)).abs() < 1e-8, "{} against {}", x(&averaged), x(&resolved));
    // The edges of 2,000 periods gone: 184 steps against 4,125.
    assert!(
        averaged.stats.steps < 300 && resolved.stats.steps > 4000,
        "{} against {}",
        averaged.stats.steps,
        resolved.stats.steps
    );
}

#[test]
fn under_a_duty_schedule_averaged_edges_add_the_ripple_loss_of_the_duty_at_each_instant() {
    // 0.2 to 0.8 over 0.1 s, then 0.8: ∫ d(1 − d) dt = 0.022 + 0.016 s, times V²/R.
    let mut p = at_duty(0.5, 50_000.0);
    p.motor.duty.points = vec![(0.0, 0.2), (0.1, 0.8)];
    let mut averaged_drive = p.clone();
    averaged_drive.motor.pwm_hz = 0.0;
    let base_j = drawn(&run(&averaged_drive, 0.2, 1000.0));
    let averaged = drawn(&run(&with_edges(&p, PwmEdges::Averaged), 0.2, 1000.0)) - base_j;
    let expected_j = 0.038 * 9.0 / 11.0;
    assert!((averaged / expected_j - 1.0).abs() < 1e-9, "{averaged} J against {expected_j} J");
    // The resolved carrier latches the ramp once a period, a staircase of 2e-5 s steps:
    // measured 2.4e-5 apart.
    let resolved = drawn(&run(&p, 0.2, 1000.0)) - base_j;
    assert!((averaged / resolved - 1.0).abs() < 1e-4, "{averaged} J against {resolved} J");
}

//! The switched PWM drive and the controllers in the loop (docs/control.md).

use ciliahop_core::model::idx;
use ciliahop_core::params::{ControlKind, Params};
use ciliahop_core::{simulate, Run, RunOptions};

fn run(p: &Params, duration_s: f64, rate_hz: f64) -> Run {
    let r = simulate(p, &RunOptions::new(duration_s, rate_hz), &mut |_| true);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

fn at_duty(duty: f64, pwm_hz: f64) -> Params {
    let mut p = Params::table1();
    p.motor.duty = ciliahop_core::params::DutySchedule::constant(duty);
    p.motor.pwm_hz = pwm_hz;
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

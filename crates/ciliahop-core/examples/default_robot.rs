//! Run the default robot and print the summary and solver statistics:
//! `cargo run --release --example default_robot -- DURATION_S [dop853|dopri5|rk4|segmented] [RTOL] [ATOL] [anchored|printed] [DUTY]`
use ciliahop_core::{simulate, Params, RunOptions};

fn main() {
    let duration_s: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let mut params = Params::table1();
    params.solver.method = match std::env::args().nth(2).as_deref() {
        Some("dopri5") => ciliahop_core::params::Method::Dopri5,
        Some("rk4") => ciliahop_core::params::Method::Rk4,
        Some("segmented") => ciliahop_core::params::Method::Segmented,
        _ => ciliahop_core::params::Method::Dop853,
    };
    if let Some(r) = std::env::args().nth(3).and_then(|s| s.parse().ok()) {
        params.solver.rtol = r;
    }
    if let Some(a) = std::env::args().nth(4).and_then(|s| s.parse().ok()) {
        params.solver.atol = a;
    }
    if std::env::args().nth(5).as_deref() == Some("printed") {
        params.contact = ciliahop_core::params::Contact::printed();
    }
    if let Some(d) = std::env::args().nth(6).and_then(|s| s.parse().ok()) {
        params.motor.duty = ciliahop_core::params::DutySchedule::constant(d);
    }
    let options = RunOptions::new(duration_s, 1000.0);
    let start = std::time::Instant::now();
    let run = simulate(&params, &options, &mut |_| true);
    let wall = start.elapsed().as_secs_f64();
    println!("{:#?}", run.summary);
    println!("start {:?}", run.start);
    println!("{:#?}", run.stats);
    if let Some(e) = &run.error {
        println!("error: {e}");
    }
    println!("z0 = {:.12} m, final state = {:?}", run.z0_m, run.y_end);
    println!("wall {:.3} s, {:.3} ms per simulated second", wall, 1e3 * wall / duration_s);
}

//! Run the default robot and print the summary and solver statistics:
//! `cargo run --release --example default_robot -- 10`
use ciliahop_core::{simulate, Params, RunOptions};

fn main() {
    let duration_s: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let params = Params::table1();
    let options = RunOptions { duration_s, rate_hz: 1000.0, record_forces: false };
    let start = std::time::Instant::now();
    let run = simulate(&params, &options, &mut |_| true);
    let wall = start.elapsed().as_secs_f64();
    println!("{:#?}", run.summary);
    println!("{:#?}", run.stats);
    if let Some(e) = &run.error {
        println!("error: {e}");
    }
    println!("z0 = {:.12} m, final state = {:?}", run.z0_m, run.final_state);
    println!("wall {:.3} s, {:.3} ms per simulated second", wall, 1e3 * wall / duration_s);
}

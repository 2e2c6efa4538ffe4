//! Run Table I with `COUNT` cilia spread evenly over the default's 70 mm row and print the
//! solver statistics and the wall time per simulated second (the stage lanes' cost):
//! `cargo run --release --example many_cilia -- COUNT DURATION_S [REPEAT]`
use ciliahop_core::params::Cilium;
use ciliahop_core::{simulate, Params, RunOptions};

fn main() {
    let count: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(17);
    let duration_s: f64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let repeat: usize = std::env::args().nth(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut params = Params::table1();
    // The default's stiffness and damping shared out, so that the robot stands as high.
    let share = 8.0 / count as f64;
    params.cilia = (0..count)
        .map(|i| {
            let root_x_m = 0.035 - 0.07 * i as f64 / (count as f64 - 1.0).max(1.0);
            Cilium::new(0.01596, 70.0, root_x_m, -0.02, 2e3 * share, 0.1 * share, 1e-5, 1e-5, 0.23)
        })
        .collect();
    let options = RunOptions { keep_samples: false, ..RunOptions::new(duration_s, 1000.0) };
    let mut best = f64::INFINITY;
    for _ in 0..repeat {
        let start = std::time::Instant::now();
        let run = simulate(&params, &options, &mut |_| true);
        best = best.min(start.elapsed().as_secs_f64());
        if let Some(e) = &run.error {
            println!("error: {e}");
        }
        println!(
            "{count} cilia: X = {:.15e} m, {} evaluations, {} events",
            run.y_end[0], run.stats.rhs_evaluations, run.stats.events
        );
    }
    println!("best of {repeat}: {:.2} ms per simulated second", 1e3 * best / duration_s);
}

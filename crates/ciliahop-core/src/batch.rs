//! Many runs in parallel on the rayon pool (RAYON_NUM_THREADS sets its size).

use rayon::prelude::*;

use crate::params::Params;
use crate::run::{Run, RunOptions};
use crate::simulate::simulate;

/// Each run is independent and deterministic, so a batch returns exactly what single runs do.
/// Every run is a task of its own: rayon's adaptive split hands out pieces of 8–16 of 64 runs
/// that no other thread can share, and the thread with the costliest piece ran on alone
/// (docs/performance.md, "Batches").
pub fn simulate_batch(params: &[Params], options: &RunOptions) -> Vec<Run> {
    params.par_iter().with_max_len(1).map(|p| simulate(p, options, &mut |_| true)).collect()
}

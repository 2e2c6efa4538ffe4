//! Many runs in parallel on the rayon pool (RAYON_NUM_THREADS sets its size).

use rayon::prelude::*;

use crate::params::Params;
use crate::simulate::{simulate, Run, RunOptions};

/// Each run is independent and deterministic, so a batch returns exactly what single runs do.
/// Every run is a task of its own: rayon's default split leaves a quarter of the batch to each
/// sequential piece on two threads, so a thread with the costlier quarter ran on alone (1.82×
/// on 2 threads for 64 runs at 2–4 V, against 1.98× for one task per run).
pub fn simulate_batch(params: &[Params], options: &RunOptions) -> Vec<Run> {
    params.par_iter().with_max_len(1).map(|p| simulate(p, options, &mut |_| true)).collect()
}

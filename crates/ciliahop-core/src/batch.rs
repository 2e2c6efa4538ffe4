//! Many runs in parallel on the rayon pool (RAYON_NUM_THREADS sets its size).

use rayon::prelude::*;

use crate::params::Params;
use crate::simulate::{simulate, Run, RunOptions};

/// Each run is independent and deterministic, so a batch returns exactly what single runs do.
pub fn simulate_batch(params: &[Params], options: &RunOptions) -> Vec<Run> {
    params.par_iter().map(|p| simulate(p, options, &mut |_| true)).collect()
}

//! ciliahop-core: the ciliary micro-hopping model of Nagaoka & Yoshida (IROS 2013) with a
//! hybrid Runge–Kutta integrator that locates every contact and slip switch as an event.
//!
//! Layout: `params` (resolved parameters), `model` (body, cilia, friction, motor), `contact`
//! (the contact laws, the surface and the initial state), `integrate` (one-step methods),
//! `events` (switch detection and location), `control` (the PWM carrier and the controllers), `driver` (step control, event location,
//! bookkeeping), `simulate` (a run's options, result and errors), `record` (sampled output,
//! energy audit and summary), `batch` (rayon).

// Tableaus keep the digits of their publications; index loops over stages and components read
// like the formulas; `!(x <= y)` is how NaN is caught.
#![allow(clippy::excessive_precision, clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod batch;
pub mod contact;
pub mod control;
pub mod driver;
pub mod events;
pub mod integrate;
pub mod model;
pub mod params;
pub mod record;
pub mod simulate;
pub mod state;
pub mod trig;

pub use batch::simulate_batch;
pub use params::Params;
pub use simulate::{simulate, simulate_from, EventLog, Observer, Run, RunOptions, SimulationError, StopReason};
pub use state::HybridState;

//! ciliahop-core: the ciliary micro-hopping model of Nagaoka & Yoshida (IROS 2013) with a
//! hybrid Runge–Kutta integrator that locates every contact and slip switch as an event.
//!
//! Layout (an acyclic module graph, drawn in docs/design.md): `ground` (the surface and the
//! terrain, a leaf), `params` (resolved parameters), `model` (the equations: body loads,
//! cilia, friction, motor, drive, body contact), `contact` (the contact laws, each one unit,
//! and the initial state), `system` (the model, a law and the ground assembled into one
//! right-hand side), `integrate` (one-step methods and the step controller), `events` (event
//! detection and location), `control` (the PWM carrier and the controllers), `state` (the
//! hybrid state), `record` (sampled output, energy audit and summary; a pure sink), `run` (a
//! run's options, result and errors), `stops` (the stop conditions), `driver` (the loop of
//! steps, events and samples), `simulate` (a run's start), `batch` (rayon).

// Tableaus keep the digits of their publications; index loops over stages and components read
// like the formulas; `!(x <= y)` is how NaN is caught.
#![allow(clippy::excessive_precision, clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod batch;
pub mod contact;
pub mod control;
pub mod driver;
pub mod events;
pub mod ground;
pub mod integrate;
pub mod model;
pub mod params;
pub mod record;
pub mod run;
pub mod simulate;
pub mod state;
pub mod stops;
pub mod system;
pub mod trig;

pub use batch::simulate_batch;
pub use params::Params;
pub use run::{EventLog, Observer, Run, RunOptions, SimulationError, StopReason};
pub use simulate::{simulate, simulate_from};
pub use state::HybridState;

//! The ground the robot stands on: the surface frame's flat ground or a terrain of pieces. A
//! leaf of the module graph: it knows nothing of the robot.

pub mod surface;
pub mod terrain;

pub use surface::{Ground, Surface};
pub use terrain::Terrain;

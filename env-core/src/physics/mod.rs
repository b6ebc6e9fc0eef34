//! The physics layer: the wheel–soil model, the terrain and the rover's dynamics. It imports from
//! nothing above it (no task, env or vector-env code): SI units, plain numbers and small structs.

pub mod fastmath;
pub mod quadrature;
pub mod rover;
pub mod soil;
pub mod terrain;
pub mod terramechanics;
pub mod traction;
pub mod wheel;

//! The simulated cell: spring geometry, the part box and light of a cell file, piles settled
//! with rigid-body physics, a ray-traced stereo renderer and ground truth. Also [`sketch`],
//! schematic drawings for quick tests.

pub mod bvh;
pub mod cell;
pub mod physics;
pub mod render;
pub mod scene;
pub mod sketch;
pub mod spring;
pub mod wire;

pub use cell::Cell;

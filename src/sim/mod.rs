//! The simulated cell: spring geometry, the part box and light of a cell file, piles settled
//! with rigid-body physics, a ray-traced stereo renderer and ground truth. Also [`sketch`],
//! schematic drawings for quick tests.

pub mod bvh;
pub mod cell;
pub mod physics;
pub mod pick_cell;
pub mod render;
pub mod scene;
pub mod sketch;
pub mod wire;

pub use cell::Cell;

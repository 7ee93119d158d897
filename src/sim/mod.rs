//! Simulation. For now only [`sketch`]: schematic drawings of springs at known poses, for tests
//! and benchmarks of the vision pipeline before the physically based renderer exists.

pub mod sketch;

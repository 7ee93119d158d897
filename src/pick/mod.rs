//! Picking: the gripper model, collision-aware grasp planning in the cell frame, and the
//! simulated bin-picking trial (render, detect, plan, pick with the simulated arm, re-settle).

pub mod geometry;
pub mod gripper;
pub mod plan;
pub mod plot;
pub mod session;
pub mod stir;
pub mod trial;

pub use gripper::GripperConfig;
pub use plan::{GraspPlan, NoGrasp, Planner, Target};

//! Picking, for any cell ([`world::PickWorld`]: the simulated one or a real one): the
//! detections in the cell frame ([`targets`]) with the dense surface's evidence ([`surface`]),
//! collision-aware grasp planning ([`planner`], [`path`]) with the gripper's geometry
//! ([`geometry`]), pushes of the pile when nothing is graspable ([`push`]), the pick order and
//! what a run remembers ([`order`]), one picking cycle ([`cycle`]) with the arm behind its
//! safety limits ([`arm`]) and its settings ([`options`]), the paper's trial ([`trial`]) and its reports ([`report`]),
//! recorded cycles ([`session`]) and Fig. 22 ([`plot`]).

pub mod arm;
pub mod cycle;
pub mod geometry;
pub mod options;
pub mod order;
pub mod path;
pub mod planner;
pub mod plot;
pub mod push;
pub mod real_cell;
pub mod report;
pub mod session;
pub mod surface;
pub mod targets;
pub mod trial;
pub mod world;

pub use planner::{GraspPlan, NoGrasp, Planner};
pub use targets::Target;

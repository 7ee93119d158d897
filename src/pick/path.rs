//! The path of a planned pick, in the cell frame and as robot poses.

use super::geometry::RobotFromCell;
use super::planner::GraspPlan;
use crate::workcell::GripperConfig;
use nalgebra::{Point3, Vector3};

/// The path of a pick: where the open gripper starts its descent, where it closes, where it
/// lifts to; in the cell frame and as robot poses.
#[derive(Debug, Clone, PartialEq)]
pub struct PickPath {
    /// Approach start, grasp, lift: cell frame, mm.
    pub points: [Point3<f64>; 3],
    /// The same as robot poses (base frame).
    pub poses: [crate::robot::Pose; 3],
}
impl PickPath {
    /// The path of `plan` for a gripper `gripper`, in the robot frame `robot`.
    #[must_use]
    pub fn of(plan: &GraspPlan, gripper: &GripperConfig, robot: &RobotFromCell) -> Self {
        let f = &plan.frame;
        let points = [
            f.approach_start(gripper.approach_distance_mm),
            f.grasp,
            f.grasp + Vector3::z() * gripper.lift_height_mm,
        ];
        Self {
            points,
            poses: [
                robot.pose(f, &points[0]),
                robot.pose(f, &points[1]),
                robot.pose(f, &points[2]),
            ],
        }
    }
}

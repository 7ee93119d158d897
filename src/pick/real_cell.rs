//! A real cell as a [`PickWorld`]: a stereo pair source (live cameras, or a folder of recorded
//! pairs for a dry run) and the arm. Unlike the simulated cell it knows nothing of the springs
//! but what the cameras show and what the arm reports: the cycle judges a grasp by the
//! gripper's state, and springs in the box are what the detector finds.
//!
//! The arm descends with a linear move to the grasp; drivers that offer a guarded move stop it
//! on the first contact (the R3 client and the emulator do not yet, so the planner's
//! collision-free approach is what keeps the fingers off the pile). A push moves the closed
//! gripper along its path; the pile settles by itself.

use super::arm::CellArm;
use super::geometry::{RobotFromCell, ToolFrame};
use super::push::{StirPath, StirPlan};
use super::world::{Contact, Judgement, KnownSpring, PickWorld, PushOutcome, WorldError};
use crate::camera::source::PairSource;
use crate::robot::Gripper;
use image::GrayImage;

/// A camera pair and the arm's frame.
pub struct RealCell {
    cameras: Box<dyn PairSource>,
    robot_from_cell: RobotFromCell,
    /// Springs lifted out so far: each pick's number.
    picked: usize,
}

impl RealCell {
    /// A cell that takes its pairs from `cameras`, its cell frame at `robot_from_cell` in the
    /// robot's base frame.
    #[must_use]
    pub fn new(cameras: Box<dyn PairSource>, robot_from_cell: RobotFromCell) -> Self {
        Self {
            cameras,
            robot_from_cell,
            picked: 0,
        }
    }

    /// Where the pairs come from.
    #[must_use]
    pub fn source(&self) -> String {
        self.cameras.describe()
    }
}

impl PickWorld for RealCell {
    fn springs_in_box(&self) -> Option<usize> {
        None
    }

    fn capture(&mut self, _shot: u64) -> Result<(GrayImage, GrayImage), WorldError> {
        self.cameras.next_pair().map_err(WorldError::Capture)
    }

    fn robot_from_cell(&self) -> &RobotFromCell {
        &self.robot_from_cell
    }

    fn descend_guarded(
        &mut self,
        arm: &CellArm,
        frame: &ToolFrame,
        _opening_mm: f64,
        _travel_mm: f64,
    ) -> Result<(Option<Contact>, f64), WorldError> {
        let pose = self.robot_from_cell.pose(frame, &frame.grasp);
        Ok((None, arm.go(&pose, true)?))
    }

    fn judge(
        &self,
        arm: &CellArm,
        _stopped_at: &ToolFrame,
        _opening_mm: f64,
        _travel_mm: f64,
        _contact: Option<Contact>,
    ) -> Judgement {
        // The gripper closed where the planner put it; whether it holds is what the arm can
        // tell. A driver that cannot say is taken at its word.
        let closed = arm
            .driver
            .state()
            .is_ok_and(|s| s.gripper == Gripper::Closed);
        Judgement {
            result: Ok(0),
            touched: Vec::new(),
            hit: None,
            closed_empty: !closed,
        }
    }

    fn take_out(&mut self, _index: usize) -> usize {
        self.picked += 1;
        self.picked - 1
    }

    fn disturb(&mut self, _touched: &[usize]) {}

    fn push(&mut self, _path: &StirPath) -> PushOutcome {
        PushOutcome::default()
    }

    fn settle(&mut self) -> f64 {
        0.0
    }

    fn entry_tip_mm(&self, _plan: &StirPlan) -> Option<f64> {
        None
    }

    fn known_springs(&self) -> Option<Vec<KnownSpring>> {
        None
    }
}

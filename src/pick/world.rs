//! The cell a picking cycle acts on, whatever it is: [`PickWorld`] is implemented by the
//! simulated cell (`sim::pick_cell`, which judges every grasp against the true wires) and by a
//! real cell made of a camera pair and a robot ([`super::real_cell::RealCell`]). The cycle
//! ([`super::cycle`]) runs the same code on both.

use super::arm::CellArm;
use super::geometry::{GripperPart, ObstacleKind, RobotFromCell, ToolFrame};
use super::push::{StirPath, StirPlan};
use super::report::PickFailure;
use crate::robot::RobotError;
use image::GrayImage;
use nalgebra::{Point3, Vector3};

/// Where a guarded move stopped: how far short of its end (mm), on which part of the gripper
/// and on what, as far as the cell can tell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// How far short of the end of the move it stopped, mm.
    pub short_mm: f64,
    /// The part of the gripper that touched.
    pub part: GripperPart,
    /// What it touched.
    pub kind: ObstacleKind,
}

/// What the cell made of a closing gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// The spring held (index into the cell's current springs), or why nothing is held.
    pub result: Result<usize, PickFailure>,
    /// Springs the gripper touched on the way down (indices into the current springs).
    pub touched: Vec<usize>,
    /// The spring a collision was with (index into the current springs), where the cell
    /// knows it.
    pub hit: Option<usize>,
    /// The gripper closed fully: nothing between the fingers (what the arm itself can tell,
    /// from the fingers' stroke).
    pub closed_empty: bool,
}

/// How a push through the pile went, where the cell can tell.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PushOutcome {
    /// Wall-clock time of the cell's own work (physics), s.
    pub physics_s: f64,
    /// How far along its path the gripper got, mm.
    pub swept_mm: f64,
    /// Whether the push stopped on a jam before its end.
    pub stalled: bool,
    /// The largest force the gripper pushed with, N.
    pub peak_force_n: f64,
    /// The most the gripper rose over its path where the pile held it back, mm.
    pub max_lift_mm: f64,
    /// Smallest gap between two springs' wires after it, mm, where the cell knows the wires.
    pub pile_clearance_mm: Option<f64>,
}

/// A spring in the box as the cell knows it (the simulation's truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownSpring {
    /// Its number in the poured pile.
    pub id: usize,
    /// Centre, cell frame, mm.
    pub center: Point3<f64>,
    /// Unit axis, cell frame.
    pub axis: Vector3<f64>,
}

/// Errors of a cell.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The arm refused or failed a request.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The cameras gave no pair.
    #[error("capture: {0}")]
    Capture(String),
}

/// The cell a picking cycle picks from.
pub trait PickWorld {
    /// Springs in the box, where the cell knows (`None` for a real cell: the cameras tell).
    fn springs_in_box(&self) -> Option<usize>;

    /// The stereo pair of the box as it is now (`shot` numbers the pairs of a run: the
    /// simulated sensor's noise seed).
    ///
    /// # Errors
    /// [`WorldError::Capture`] when no pair could be taken.
    fn capture(&mut self, shot: u64) -> Result<(GrayImage, GrayImage), WorldError>;

    /// The cell frame in the robot's base frame.
    fn robot_from_cell(&self) -> &RobotFromCell;

    /// Moves the arm down `frame`'s approach to `frame` guarded (the open gripper `opening_mm`
    /// wide, from `travel_mm` above): it stops at the first contact. Returns where it stopped
    /// and the simulated motion time, s.
    ///
    /// # Errors
    /// [`WorldError::Robot`] when the arm refuses or fails.
    fn descend_guarded(
        &mut self,
        arm: &CellArm,
        frame: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
    ) -> Result<(Option<Contact>, f64), WorldError>;

    /// Judges the gripper that descended to `stopped_at` (stopping at `contact`, if it did)
    /// and closed there, as far as the cell can tell.
    fn judge(
        &self,
        arm: &CellArm,
        stopped_at: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
        contact: Option<Contact>,
    ) -> Judgement;

    /// The held spring `index` has been lifted out of the box; its number in the pile.
    fn take_out(&mut self, index: usize) -> usize;

    /// A failed grasp touched springs `touched`: the cell moves them as the fingers did.
    fn disturb(&mut self, touched: &[usize]);

    /// The arm pushed the closed gripper along `path` through the pile.
    fn push(&mut self, path: &StirPath) -> PushOutcome;

    /// Lets the pile come to rest again; wall-clock seconds taken.
    fn settle(&mut self) -> f64;

    /// Where the guarded descent of the closed gripper at the start of `plan` stops, as the
    /// fingertips' height above the floor, mm; `None` where the cell cannot tell before moving.
    fn entry_tip_mm(&self, plan: &StirPlan) -> Option<f64>;

    /// The springs in the box as the cell knows them (`None` for a real cell).
    fn known_springs(&self) -> Option<Vec<KnownSpring>>;
}

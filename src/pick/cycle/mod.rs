//! One picking cycle, the same for every cell ([`PickWorld`]): observe (capture a pair, detect,
//! measure the dense surface), choose (the first detection in pick order that an obstacle
//! model lets the gripper reach, or else a push of the pile), execute (the arm moves, guarded,
//! and the cell judges), and remember what happened for the next cycle ([`RunMemory`]).

use super::arm::CellArm;
use super::geometry::ObstacleKind;
use super::options::TrialOptions;
use super::planner::{GraspPlan, ObstacleModel};
use super::push::StirPlan;
use super::report::{Attempt, CycleTimes, RunEnd, StirRecord};
use super::surface::{DenseSurface, SurfaceEvidence};
use super::targets::Target;
use super::world::{PickWorld, WorldError};
use crate::params::Params;
use crate::robot::{Pose, RobotError};
use crate::vision::{Pipeline, PipelineOutput, VisionError};
use crate::workcell::{CellFrame, PartBox};
use image::GrayImage;
use nalgebra::Point3;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

mod execute;
mod picker;

pub use picker::{Choice, Picker};

/// Errors of a cycle.
#[derive(Debug, thiserror::Error)]
pub enum CycleError {
    /// The vision pipeline failed.
    #[error("detection: {0}")]
    Vision(#[from] VisionError),
    /// The arm (simulated, or a controller over the network) refused or failed a request.
    #[error("robot: {0}")]
    Robot(#[from] RobotError),
    /// The cell failed.
    #[error(transparent)]
    World(WorldError),
}

impl From<WorldError> for CycleError {
    fn from(e: WorldError) -> Self {
        match e {
            WorldError::Robot(r) => Self::Robot(r),
            other => Self::World(other),
        }
    }
}

/// What a cycle saw: the pair, the detections in the cell frame and what the dense surface
/// and the unrecognised highlights say of them.
pub struct Observation {
    /// The left image.
    pub left: GrayImage,
    /// The right image.
    pub right: GrayImage,
    /// Everything the pipeline found.
    pub output: Arc<PipelineOutput>,
    /// The detections in the cell frame, in pick order.
    pub targets: Vec<Target>,
    /// The dense surface, when measured.
    pub dense: Option<DenseSurface>,
    /// The dense surface's steel that no detection it bears out explains (cell frame).
    pub surface: Vec<Point3<f64>>,
    /// What the dense surface says of each detection.
    pub evidence: Vec<SurfaceEvidence>,
    /// Highlights seen in both images that no detection used, borne out by the surface
    /// (cell frame): the tops of springs that were not recognised.
    pub points: Vec<Point3<f64>>,
    /// Capture time (wall clock), s.
    pub capture_s: f64,
    /// Detection and dense surface time (wall clock), s.
    pub detect_s: f64,
}

/// The order the detections of an observation are tried in, and why some are not.
struct Ranking {
    order: Vec<usize>,
    given_up: usize,
    not_there: usize,
    deferred: usize,
    resting: Vec<bool>,
    confidences: Vec<f64>,
}

/// What planning found: the grasp to try, or what blocked every detection.
struct Planned {
    chosen: Option<(GraspPlan, ObstacleModel)>,
    blocked: usize,
    /// What blocked each detection with the last model tried ("a detected spring", ...).
    blockers: BTreeMap<String, usize>,
    /// Each blocked detection with what blocked it, with the last model tried.
    blocked_by: Vec<(usize, ObstacleKind)>,
}

/// What a run picks with: the pipeline (whose rig is the cell's), the preset, the box and its
/// frame, the policy.
#[derive(Clone, Copy)]
pub struct Setup<'a> {
    /// The pipeline.
    pub pipeline: &'a Pipeline,
    /// The preset.
    pub params: &'a Params,
    /// The part box.
    pub part_box: &'a PartBox,
    /// The cell frame of the rig and the box.
    pub frame: CellFrame,
    /// The picking policy.
    pub options: &'a TrialOptions,
}

/// One run of cycles on one cell: its settings, the arm, what it remembers.
pub struct Run<'a, W: PickWorld> {
    /// The cell.
    pub world: W,
    /// The arm.
    pub arm: &'a CellArm,
    /// What the run picks with, and what it remembers between cycles.
    pub picker: Picker<'a>,
    /// Where a picked spring is put down (robot base frame).
    drop_pose: Pose,
    /// Whether a held spring is put down at `drop_pose` after the lift (a run's picks); a
    /// supervised pick may stop at the lift with the spring held, for the operator to look.
    pub put_down: bool,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// Every push, in order.
    pub stirs: Vec<StirRecord>,
    /// The detections of the last cycle.
    pub last_targets: Vec<Target>,
    /// Seed of the run's sensor noise (`shot` of each capture: `seed * 1000 + cycle`).
    seed: u64,
}

/// How far beyond one wall of the box (along y) a picked spring is put down, mm.
const DROP_BEYOND_WALL_MM: f64 = 150.0;
/// Height of the drop pose above the robot's base, mm.
const DROP_HEIGHT_MM: f64 = 250.0;
/// A run makes at most this many attempts per spring poured, and [`EXTRA_ATTEMPTS`] more.
const ATTEMPTS_PER_SPRING: usize = 3;
/// See [`ATTEMPTS_PER_SPRING`].
const EXTRA_ATTEMPTS: usize = 10;

/// The robot poses of a pick: the approach's start, the grasp, the lift.
struct PickPoses {
    approach: Pose,
    grasp: Pose,
    lift: Pose,
}

/// What one cycle did.
pub enum CycleStep {
    /// A pick was attempted: the index of its record in [`Run::attempts`].
    Picked(usize),
    /// The pile was pushed: the index of its record in [`Run::stirs`].
    Pushed(usize),
    /// The run is over.
    End(RunEnd),
}

impl<'a, W: PickWorld> Run<'a, W> {
    /// A run on `world` with `arm` and `setup`; `seed` numbers its captures.
    #[must_use]
    pub fn new(world: W, arm: &'a CellArm, setup: Setup<'a>, seed: u64) -> Self {
        let part_box = setup.part_box;
        let offset = world.robot_from_cell().translation_mm;
        let drop_pose = Pose::new(
            offset.x,
            offset.y + 0.5 * part_box.inner_size_mm[1] + DROP_BEYOND_WALL_MM,
            DROP_HEIGHT_MM,
            180.0,
            0.0,
            0.0,
        );
        Self {
            world,
            arm,
            picker: Picker::new(setup),
            drop_pose,
            put_down: true,
            attempts: Vec::new(),
            stirs: Vec::new(),
            last_targets: Vec::new(),
            seed,
        }
    }

    /// The preset the run picks with.
    #[must_use]
    pub fn params(&self) -> &Params {
        self.picker.setup.params
    }

    /// The most attempts the run makes.
    #[must_use]
    pub fn max_attempts(&self) -> usize {
        ATTEMPTS_PER_SPRING * self.picker.setup.options.springs + EXTRA_ATTEMPTS
    }

    /// Captures a pair and detects in it ([`Picker::see`]).
    ///
    /// # Errors
    /// [`CycleError`] when capture or detection fail.
    pub fn observe(&mut self, shot: u64) -> Result<Observation, CycleError> {
        let t = Instant::now();
        let (left, right) = self.world.capture(shot)?;
        let capture_s = t.elapsed().as_secs_f64();
        Ok(self.picker.see(left, right, capture_s)?)
    }

    /// One cycle: observe, choose, execute. Returns what it did, and its observation (`None`
    /// when the run ended before capturing).
    ///
    /// # Errors
    /// [`CycleError`] when detection, the arm or the cell fail.
    pub fn step(&mut self) -> Result<(CycleStep, Option<Observation>), CycleError> {
        if self.world.springs_in_box() == Some(0) {
            return Ok((CycleStep::End(RunEnd::BoxEmpty), None));
        }
        let max_attempts = self.max_attempts();
        if self.attempts.len() >= max_attempts {
            return Ok((
                CycleStep::End(RunEnd::AttemptLimit {
                    attempts: max_attempts,
                }),
                None,
            ));
        }
        let shot = self.seed * 1000 + (self.attempts.len() + self.stirs.len()) as u64;
        let seen = self.observe(shot)?;
        self.last_targets = seen.targets.clone();
        let t = Instant::now();
        let (ranking, planned, too_many_failures) = self.picker.rank_and_plan(&seen);
        let plan_s = t.elapsed().as_secs_f64();
        let times = CycleTimes {
            render_s: seen.capture_s,
            detect_s: seen.detect_s,
            plan_s,
            motion_s: 0.0,
            settle_s: 0.0,
        };
        if let Some((plan, model)) = planned.chosen {
            let attempt = self.pick(&seen, &ranking, planned.blocked, &plan, model, times)?;
            self.attempts.push(attempt);
            return Ok((CycleStep::Picked(self.attempts.len() - 1), Some(seen)));
        }
        let why = self
            .picker
            .why_nothing(&seen, &ranking, &planned, too_many_failures);
        let o = self.picker.setup.options;
        let detected = seen.targets.len();
        if o.collision_check
            && o.nudge
            && !too_many_failures
            && let Some((plan, how, center)) = {
                let world = &self.world;
                let entry = |p: &StirPlan| world.entry_tip_mm(p);
                self.picker.nudge(&seen, &planned, &entry)
            }
        {
            self.picker.memory.nudged.push(center);
            if let Some(record) = self.push(plan, format!("{why}: {how}"), detected)? {
                return Ok((self.pushed(record), Some(seen)));
            }
        }
        let plan = (o.collision_check && self.picker.memory.stirs_in_a_row < o.max_stirs)
            .then(|| {
                let world = &self.world;
                let entry = |p: &StirPlan| world.entry_tip_mm(p);
                self.picker.sweep(&seen, self.stirs.len(), &entry)
            })
            .flatten();
        let Some(plan) = plan else {
            return Ok((CycleStep::End(RunEnd::NothingToDo { why }), Some(seen)));
        };
        let Some(record) = self.push(plan, why.clone(), detected)? else {
            return Ok((CycleStep::End(RunEnd::NothingToDo { why }), Some(seen)));
        };
        self.picker.memory.stirred(&record.plan);
        Ok((self.pushed(record), Some(seen)))
    }

    /// Keeps the record of a push, and forgets the failed places and felt steel it reached.
    fn pushed(&mut self, record: StirRecord) -> CycleStep {
        let reach_mm = self.picker.push_reach_mm();
        self.picker.memory.pushed(&record.plan, reach_mm);
        self.stirs.push(record);
        CycleStep::Pushed(self.stirs.len() - 1)
    }
}

//! The paper's bin-picking experiment: runs of picking cycles ([`super::cycle`]) on fresh
//! piles until the box is empty, nothing feasible is left or too many picks in a row failed,
//! with the run's and the trial's reports. The simulated cell pours the piles
//! (`sim::pick_cell::run_trial`); any [`PickWorld`] can be run.

use super::arm::{ArmError, CellArm};
use super::cycle::{CycleError, CycleStep, Run, Setup};
use super::report::{Decision, LeftSpring, RunEnd, RunReport, TrialReport};
use super::world::{PickWorld, WorldError};
use crate::robot::RobotError;
use crate::vision::{Detections, VisionError};
use crate::workcell::PartBox;
use image::GrayImage;

pub use super::options::{DEFAULT_MAX_STIRS, STIR_MAX_FORCE_N, TrialOptions};

/// One finished cycle, as the progress callback sees it.
pub struct CycleView<'a> {
    /// The pick attempt or the stir.
    pub decision: Decision<'a>,
    /// The left image it was planned on.
    pub left: &'a GrayImage,
    /// The right image.
    pub right: &'a GrayImage,
    /// The detections.
    pub detections: &'a Detections,
}

/// What the progress callback wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Go on.
    Continue,
    /// End the trial after this cycle (the operator pressed stop).
    Stop,
}

/// Errors of a trial.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The vision pipeline failed.
    #[error("detection: {0}")]
    Vision(#[from] VisionError),
    /// The rig could not be rectified.
    #[error("rig: {0}")]
    Calib(#[from] crate::calib::CalibError),
    /// The arm (simulated, or a controller over the network) refused or failed a request.
    #[error("robot: {0}")]
    Robot(#[from] RobotError),
    /// The arm could not be set up.
    #[error(transparent)]
    Arm(#[from] ArmError),
    /// The cell failed.
    #[error(transparent)]
    World(WorldError),
    /// A cycle could not be recorded.
    #[error("recording: {0}")]
    Record(#[from] super::session::SessionError),
}

impl From<CycleError> for TrialError {
    fn from(e: CycleError) -> Self {
        match e {
            CycleError::Vision(v) => Self::Vision(v),
            CycleError::Robot(r) => Self::Robot(r),
            CycleError::World(w) => Self::World(w),
        }
    }
}

/// Runs one pile: cycles on `world` (a freshly poured pile, which took `pour_s` to pour) with
/// `setup` and the arm its options name, until the run ends; `progress` sees every cycle.
///
/// # Errors
/// [`TrialError`] when detection fails or the arm refuses a valid request.
pub fn run_once<W: PickWorld>(
    world: W,
    pour_s: f64,
    setup: Setup<'_>,
    seed: u64,
    mut progress: impl FnMut(&CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<RunReport, TrialError> {
    let (part_box, options) = (setup.part_box, setup.options);
    let offset = world.robot_from_cell().translation_mm;
    let arm = match &options.robot_address {
        None => CellArm::simulated(part_box, &offset, options.override_percent)?,
        Some(addr) => CellArm::melfa(part_box, &offset, addr, options.override_percent)?,
    };
    let mut run = Run::new(world, &arm, setup, seed);
    let end = loop {
        let (step, seen) = run.step()?;
        let decision = match step {
            CycleStep::End(end) => break end,
            CycleStep::Picked(i) => Decision::Pick(&run.attempts[i]),
            CycleStep::Pushed(i) => Decision::Stir(&run.stirs[i]),
        };
        let Some(seen) = seen else {
            continue;
        };
        let next = progress(&CycleView {
            decision,
            left: &seen.left,
            right: &seen.right,
            detections: &seen.output.detections,
        })?;
        if next == Step::Stop {
            break RunEnd::Stopped;
        }
    };
    Ok(report(&run, options, part_box, seed, end, pour_s))
}

/// The report of a finished run: its records and where the springs it left lie.
fn report<W: PickWorld>(
    run: &Run<'_, W>,
    options: &TrialOptions,
    part_box: &PartBox,
    seed: u64,
    end: RunEnd,
    pour_s: f64,
) -> RunReport {
    // Springs left that the last detection did not find (centre within a spring radius).
    let radius = 0.5 * run.params().vision.spring.outer_diameter_mm;
    let left_springs: Vec<LeftSpring> = run
        .world
        .known_springs()
        .unwrap_or_default()
        .iter()
        .map(|s| LeftSpring {
            id: s.id,
            center_mm: [s.center.x, s.center.y, s.center.z],
            theta_deg: s.axis.z.abs().clamp(0.0, 1.0).asin().to_degrees(),
            wall_distance_mm: part_box.nearest_wall(&s.center).0,
            detected: run
                .last_targets
                .iter()
                .any(|t| (t.center - s.center).norm() < radius),
        })
        .collect();
    let left_not_detected = left_springs.iter().filter(|l| !l.detected).count();
    let picked = run
        .attempts
        .iter()
        .filter(|a| matches!(a.outcome, super::report::Outcome::Picked { .. }))
        .count();
    RunReport {
        seed,
        springs: options.springs,
        picked,
        left: run.world.springs_in_box().unwrap_or(0),
        left_not_detected,
        left_springs,
        attempts: run.attempts.clone(),
        stirs: run.stirs.clone(),
        end,
        pour_s,
    }
}

/// Runs the whole trial: `options.runs` piles, seeds `seed`, `seed + 1`, ..., each poured by
/// `pour` (the pile of a seed and the seconds it took).
///
/// # Errors
/// As [`run_once`].
pub fn run<W: PickWorld>(
    setup: Setup<'_>,
    mut pour: impl FnMut(u64) -> (W, f64),
    mut progress: impl FnMut(usize, &CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<TrialReport, TrialError> {
    let options = setup.options;
    let mut runs = Vec::with_capacity(options.runs);
    for k in 0..options.runs {
        let seed = options.seed + k as u64;
        let (world, pour_s) = pour(seed);
        let run = run_once(world, pour_s, setup, seed, |c| progress(k, c))?;
        let stopped = run.end == RunEnd::Stopped;
        runs.push(run);
        if stopped {
            break;
        }
    }
    Ok(TrialReport::of(
        runs,
        options.springs,
        options.collision_check,
    ))
}

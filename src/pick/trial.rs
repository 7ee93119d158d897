//! The paper's bin-picking experiment: runs of picking cycles ([`super::cycle`]) on fresh
//! piles until the box is empty, nothing feasible is left or too many picks in a row failed,
//! with the run's and the trial's reports. The simulated cell pours the piles
//! (`sim::pick_cell::run_trial`); any [`PickWorld`] can be run.

use super::arm::{ArmError, CellArm};
use super::cycle::{CycleError, CycleStep, Run};
use super::planner::ObstacleModel;
use super::report::{Decision, LeftSpring, RunEnd, RunReport, TrialReport};
use super::world::{PickWorld, WorldError};
use crate::params::Params;
use crate::robot::RobotError;
use crate::vision::{Detections, Pipeline, VisionError};
use crate::workcell::{CellFrame, PartBox};
use image::GrayImage;

/// The default force limit of a stir, N: some four hundred times what it takes to slide one
/// spring over steel (12 g, friction 0.4: 0.05 N), so entangled rows of springs move. In the
/// simulated cell it leaves the wires apart (seed 1, eight sweeps: gaps of -0.01 to -0.03 mm,
/// as poured); 40 N pressed two wires 0.98 mm into each other.
pub const STIR_MAX_FORCE_N: f64 = 20.0;

/// How many stirs in a row a run makes before it ends when nothing detected can be
/// grasped. Three ended runs with 8-22 springs left in a dense, low pile where each sweep
/// changed the pile but freed nothing yet (`docs/accuracy.md`, 2026-12-15); six did not.
pub const DEFAULT_MAX_STIRS: usize = 6;

/// Settings of a trial: the piles, and the picking policy every cycle follows.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOptions {
    /// Springs poured into the box per run.
    pub springs: usize,
    /// Runs (each a fresh pile).
    pub runs: usize,
    /// Seed of the first run; run k uses `seed + k`.
    pub seed: u64,
    /// Plan collision-free approaches (false: the paper's straight-down grasp, unchecked).
    pub collision_check: bool,
    /// Also keep the fingers away from every highlight seen in both images (springs that
    /// were not recognised), not only from the recognised springs.
    pub highlight_points: bool,
    /// Also keep the fingers away from the pile's visible surface measured by dense stereo
    /// ([`crate::vision::dense`]), off the recognised springs: springs whose highlights
    /// were not seen in both images show there. Only with `collision_check` and
    /// `highlight_points`.
    pub dense_surface: bool,
    /// When nothing is feasible with the most cautious obstacle model, try the less cautious
    /// one (half-size bodies under the unrecognised highlights) before stirring or giving up.
    pub fallback: bool,
    /// Only when stirring has brought nothing within reach (`max_stirs` stirs in a row), try
    /// the less cautious models as `fallback` does, and after them the highlights alone and
    /// the recognised springs alone ([`TrialOptions::tiers`]), before the run ends.
    pub last_resort: bool,
    /// A run stops after this many failed picks in a row.
    pub max_consecutive_failures: usize,
    /// A detection within this distance of a grasp that failed earlier in the run is tried
    /// only after all others, mm.
    pub retry_radius_mm: f64,
    /// A place (a detection within `retry_radius_mm` of grasps that failed earlier in the run)
    /// is tried at most this many times in a run: grasping again what came up empty or hit a
    /// neighbour, with the same images, fails the same way.
    pub max_tries_per_place: usize,
    /// When nothing detected can be grasped (or `max_consecutive_failures` picks in a row
    /// failed), stir the pile with the closed gripper ([`super::stir`]) up to this many times
    /// in a row before the run ends; a pick that holds resets the count. 0: never stir, as
    /// the paper. Only with `collision_check`.
    pub max_stirs: usize,
    /// Detections with a confidence under this (the share of their highlights paired, times
    /// the template score), and those that could only float ([`resting`]), are tried only
    /// once stirring has brought nothing else within reach (`max_stirs` stirs in a row): most
    /// are false pairings.
    pub min_confidence: f64,
    /// Before stirring, nudge a detected spring whose grasp a wall or a neighbour blocks
    /// away from it ([`plan_nudge`]), or, lying alongside a neighbour it touches, slide it
    /// lengthwise out from beside it ([`plan_slide`]). Only with `collision_check`.
    pub nudge: bool,
    /// Speed of the gripper through the pile while stirring, mm/s.
    pub stir_speed_mm_s: f64,
    /// The largest force the arm pushes the pile with while stirring, N (`None`: as hard as
    /// it takes, a kinematic tool); a jam stops the sweep.
    pub stir_max_force_n: Option<f64>,
    /// Gripper open/close time, s.
    pub gripper_time_s: f64,
    /// Speed override of the arm, percent.
    pub override_percent: f64,
    /// Pick with the controller (or `coilpick robot-emu`) at this `host:port` over the R3
    /// protocol instead of the in-process simulated arm; the cell still judges the picks.
    pub robot_address: Option<String>,
}

impl TrialOptions {
    /// The defaults: five runs of 45 springs from seed 1, collision-free planning with every
    /// obstacle model, nudges and force-limited stirs. The CLI's and the workbench's
    /// defaults are these.
    pub const DEFAULT: Self = Self {
        springs: 45,
        runs: 5,
        seed: 1,
        collision_check: true,
        highlight_points: true,
        dense_surface: true,
        fallback: false,
        last_resort: true,
        max_consecutive_failures: 5,
        retry_radius_mm: 8.0,
        max_tries_per_place: 2,
        max_stirs: DEFAULT_MAX_STIRS,
        nudge: true,
        min_confidence: 0.5,
        stir_speed_mm_s: 100.0,
        stir_max_force_n: Some(STIR_MAX_FORCE_N),
        gripper_time_s: 0.3,
        override_percent: 50.0,
        robot_address: None,
    };
}

impl Default for TrialOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl TrialOptions {
    /// The obstacle models a cycle tries, most cautious first, after `stirs_in_a_row` stirs
    /// with no pick between ([`ObstacleModel::tiers`]). Once stirring has brought nothing
    /// within reach (`max_stirs` in a row) and with `last_resort`, the less cautious models
    /// are tried too before the run ends, down to the recognised springs alone: the guarded
    /// descent stops on what it meets (and the planner keeps away from it from then on), so
    /// a wrong guess costs an attempt, where giving up leaves the springs in the box.
    #[must_use]
    pub fn tiers(&self, stirs_in_a_row: usize) -> Vec<ObstacleModel> {
        let last_resort = self.last_resort && stirs_in_a_row >= self.max_stirs;
        let mut tiers = ObstacleModel::tiers(
            self.collision_check,
            self.highlight_points,
            self.fallback || last_resort,
        );
        if last_resort && self.collision_check && self.highlight_points {
            tiers.extend([ObstacleModel::SeenPoints, ObstacleModel::Recognised]);
        }
        tiers
    }
}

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
/// the arm of `options` until the run ends; `progress` sees every cycle.
///
/// # Errors
/// [`TrialError`] when detection fails or the arm refuses a valid request.
#[allow(clippy::too_many_arguments)]
pub fn run_once<W: PickWorld>(
    world: W,
    pour_s: f64,
    pipeline: &Pipeline,
    params: &Params,
    part_box: &PartBox,
    frame: CellFrame,
    options: &TrialOptions,
    seed: u64,
    mut progress: impl FnMut(&CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<RunReport, TrialError> {
    let offset = world.robot_from_cell().translation_mm;
    let arm = match &options.robot_address {
        None => CellArm::simulated(part_box, &offset, options.override_percent)?,
        Some(addr) => CellArm::melfa(part_box, &offset, addr, options.override_percent)?,
    };
    let mut run = Run::new(
        world, &arm, pipeline, params, part_box, frame, options, seed,
    );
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
#[allow(clippy::too_many_arguments)]
pub fn run<W: PickWorld>(
    pipeline: &Pipeline,
    params: &Params,
    part_box: &PartBox,
    frame: CellFrame,
    options: &TrialOptions,
    mut pour: impl FnMut(u64) -> (W, f64),
    mut progress: impl FnMut(usize, &CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<TrialReport, TrialError> {
    let mut runs = Vec::with_capacity(options.runs);
    for k in 0..options.runs {
        let seed = options.seed + k as u64;
        let (world, pour_s) = pour(seed);
        let run = run_once(
            world,
            pour_s,
            pipeline,
            params,
            part_box,
            frame,
            options,
            seed,
            |c| progress(k, c),
        )?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_less_cautious_model_is_tried_only_once_stirring_is_exhausted() {
        use ObstacleModel::{Recognised, SeenBodies, SeenHalfBodies, SeenPoints};
        let options = TrialOptions::default();
        let m = options.max_stirs;
        assert_eq!(options.tiers(0), vec![SeenBodies]);
        assert_eq!(options.tiers(m - 1), vec![SeenBodies]);
        assert_eq!(
            options.tiers(m),
            vec![SeenBodies, SeenHalfBodies, SeenPoints, Recognised]
        );
        let never = TrialOptions {
            last_resort: false,
            ..TrialOptions::default()
        };
        assert_eq!(never.tiers(m), vec![SeenBodies]);
        let always = TrialOptions {
            fallback: true,
            last_resort: false,
            ..TrialOptions::default()
        };
        assert_eq!(always.tiers(0), vec![SeenBodies, SeenHalfBodies]);
        let paper = TrialOptions {
            collision_check: false,
            ..TrialOptions::default()
        };
        assert_eq!(paper.tiers(m), vec![ObstacleModel::Unchecked]);
    }
}

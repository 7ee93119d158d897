//! One picking cycle, the same for every cell ([`PickWorld`]): observe (capture a pair, detect,
//! measure the dense surface), choose (the first detection in pick order that an obstacle
//! model lets the gripper reach, or else a push of the pile), execute (the arm moves, guarded,
//! and the cell judges), and remember what happened for the next cycle ([`RunMemory`]).

use super::arm::CellArm;
use super::geometry::ObstacleKind;
use super::options::TrialOptions;
use super::order::{RunMemory, pick_order, plausible_first};
use super::planner::{GraspPlan, NoGrasp, ObstacleModel, Planner};
use super::push::{
    StirPlan, nudge_direction, plan_nudge_of, plan_slide_of, plan_sweep, slide_sense,
};
use super::report::{Attempt, CycleTimes, RunEnd, StirRecord};
use super::surface::{DenseSurface, SurfaceEvidence};
use super::targets::{Target, highlight_points, resting, targets_in_cell};
use super::world::{PickWorld, WorldError};
use crate::params::Params;
use crate::robot::{Pose, RobotError};
use crate::vision::{Pipeline, PipelineOutput, VisionError};
use crate::workcell::{CellFrame, PartBox};
use image::GrayImage;
use nalgebra::{Point3, Vector3};
use std::collections::BTreeMap;
use std::time::Instant;

mod execute;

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
    pub output: PipelineOutput,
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
    pipeline: &'a Pipeline,
    params: &'a Params,
    part_box: &'a PartBox,
    frame: CellFrame,
    options: &'a TrialOptions,
    /// Where a picked spring is put down (robot base frame).
    drop_pose: Pose,
    /// What the run remembers between cycles.
    pub memory: RunMemory,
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
        let Setup {
            pipeline,
            params,
            part_box,
            frame,
            options,
        } = setup;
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
            pipeline,
            params,
            part_box,
            frame,
            options,
            drop_pose,
            memory: RunMemory::default(),
            attempts: Vec::new(),
            stirs: Vec::new(),
            last_targets: Vec::new(),
            seed,
        }
    }

    /// The preset the run picks with.
    #[must_use]
    pub fn params(&self) -> &Params {
        self.params
    }

    /// The most attempts the run makes.
    #[must_use]
    pub fn max_attempts(&self) -> usize {
        ATTEMPTS_PER_SPRING * self.options.springs + EXTRA_ATTEMPTS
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
        let ranking = self.rank(&seen);
        let too_many_failures =
            self.memory.consecutive_failures >= self.options.max_consecutive_failures;
        let planned = if too_many_failures {
            Planned {
                chosen: None,
                blocked: 0,
                blockers: BTreeMap::new(),
                blocked_by: Vec::new(),
            }
        } else {
            self.plan(&seen, &ranking)
        };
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
        let why = self.why_nothing(&seen, &ranking, &planned, too_many_failures);
        let o = self.options;
        let detected = seen.targets.len();
        if o.collision_check
            && o.nudge
            && !too_many_failures
            && let Some((plan, how, center)) = self.nudge(&seen, &planned)
        {
            self.memory.nudged.push(center);
            if let Some(record) = self.push(plan, format!("{why}: {how}"), detected)? {
                return Ok((self.pushed(record), Some(seen)));
            }
        }
        let plan = (o.collision_check && self.memory.stirs_in_a_row < o.max_stirs)
            .then(|| self.sweep(&seen))
            .flatten();
        let Some(plan) = plan else {
            return Ok((CycleStep::End(RunEnd::NothingToDo { why }), Some(seen)));
        };
        let Some(record) = self.push(plan, why.clone(), detected)? else {
            return Ok((CycleStep::End(RunEnd::NothingToDo { why }), Some(seen)));
        };
        self.memory.stirred(&record.plan);
        Ok((self.pushed(record), Some(seen)))
    }

    /// Keeps the record of a push, and forgets the failed places and felt steel it reached.
    fn pushed(&mut self, record: StirRecord) -> CycleStep {
        let spec = &self.params.vision.spring;
        let reach_mm = 0.5 * spec.free_length_mm
            + 0.5 * spec.outer_diameter_mm
            + 0.5 * self.params.gripper.finger_width_mm;
        self.memory.pushed(&record.plan, reach_mm);
        self.stirs.push(record);
        CycleStep::Pushed(self.stirs.len() - 1)
    }

    /// Captures a pair and detects: the detections in the cell frame, the dense surface's
    /// evidence and the unrecognised highlights.
    ///
    /// # Errors
    /// [`CycleError`] when capture or detection fail.
    pub fn observe(&mut self, shot: u64) -> Result<Observation, CycleError> {
        let t = Instant::now();
        let (left, right) = self.world.capture(shot)?;
        let capture_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let rect = self.pipeline.rig();
        let spec = &self.params.vision.spring;
        let output = self.pipeline.run_full(&left, &right)?;
        let targets = targets_in_cell(&output.detections, rect, &self.frame);
        let o = self.options;
        // The dense surface: what it says of each detection, and the steel of it that no
        // detection it bears out explains (the planner's obstacles).
        let dense = if o.collision_check && o.highlight_points && o.dense_surface {
            Some(DenseSurface::measure(
                &output,
                rect,
                &self.frame,
                self.part_box,
                spec,
            )?)
        } else {
            None
        };
        let (surface, evidence) = dense.as_ref().map_or_else(
            || (Vec::new(), Vec::new()),
            |d| d.judge(self.part_box, spec, &targets),
        );
        let detect_s = t.elapsed().as_secs_f64();
        let points = if o.collision_check {
            let points = highlight_points(
                &output,
                rect,
                &self.frame,
                self.part_box,
                spec,
                self.params.vision.stereo.max_highlight_row_diff_px,
            );
            // Highlights paired with the wrong partner float where the surface shows what
            // lies behind them.
            match &dense {
                Some(d) => d.borne_out_points(points, spec),
                None => points,
            }
        } else {
            Vec::new()
        };
        Ok(Observation {
            left,
            right,
            output,
            targets,
            dense,
            surface,
            evidence,
            points,
            capture_s,
            detect_s,
        })
    }

    /// The pick order: highest first, grasps that failed earlier in the run last, places that
    /// failed `max_tries_per_place` times not at all, detections the dense surface was seen
    /// through not at all, and implausible ones (floating or doubtful) after the others or,
    /// while stirring may still bring a better one within reach, not yet.
    fn rank(&self, seen: &Observation) -> Ranking {
        let o = self.options;
        let grasps: Vec<Point3<f64>> = seen.targets.iter().map(|t| t.grasp).collect();
        let failed = self.memory.failed_places();
        let (mut order, given_up) =
            pick_order(&grasps, &failed, o.retry_radius_mm, o.max_tries_per_place);
        let resting = resting(&seen.targets, &seen.points, &self.params.vision.spring);
        let before = order.len();
        order.retain(|&i| {
            !seen
                .evidence
                .get(i)
                .is_some_and(SurfaceEvidence::contradicts)
        });
        let not_there = before - order.len();
        let confidences: Vec<f64> = seen
            .targets
            .iter()
            .map(|t| {
                seen.output
                    .detections
                    .springs
                    .get(t.detection)
                    .map_or(1.0, |s| s.confidence)
            })
            .collect();
        let deferred = if o.collision_check && o.highlight_points {
            let defer = self.memory.stirs_in_a_row < o.max_stirs;
            plausible_first(
                &mut order,
                &resting,
                &confidences,
                defer.then_some(o.min_confidence),
            )
        } else {
            0
        };
        Ranking {
            order,
            given_up,
            not_there,
            deferred,
            resting,
            confidences,
        }
    }

    /// The first detection in pick order that an obstacle model, most cautious first, lets the
    /// gripper reach.
    fn plan(&self, seen: &Observation, ranking: &Ranking) -> Planned {
        let o = self.options;
        let spec = &self.params.vision.spring;
        let g = &self.params.gripper;
        let mut planned = Planned {
            chosen: None,
            blocked: 0,
            blockers: BTreeMap::new(),
            blocked_by: Vec::new(),
        };
        for model in o.tiers(self.memory.stirs_in_a_row) {
            planned.blockers.clear();
            planned.blocked_by.clear();
            let mut planner = Planner::new(self.part_box, spec, g, seen.targets.clone());
            if o.highlight_points
                && let Some(r) = model.ball_radius_mm(spec)
            {
                planner = planner.with_points(&seen.points, r);
            }
            if o.collision_check && !self.memory.felt.is_empty() {
                planner = planner.with_felt(&self.memory.felt, 0.5 * spec.outer_diameter_mm);
            }
            if model.uses_surface() && !seen.evidence.is_empty() {
                planner = planner.with_surface(&seen.surface, &seen.evidence);
            }
            planned.blocked = 0;
            for &i in &ranking.order {
                let plan = if model == ObstacleModel::Unchecked {
                    planner.paper_grasp(i)
                } else {
                    planner.plan(i)
                };
                match plan {
                    Ok(p) => {
                        planned.chosen = Some((p, model));
                        return planned;
                    }
                    Err(e) => {
                        planned.blocked += 1;
                        if let NoGrasp::Blocked { kind: Some(k), .. } = &e {
                            planned.blocked_by.push((i, *k));
                        }
                        *planned.blockers.entry(blocker_name(&e)).or_insert(0) += 1;
                    }
                }
            }
        }
        planned
    }

    /// Why nothing could be grasped, in words.
    fn why_nothing(
        &self,
        seen: &Observation,
        ranking: &Ranking,
        planned: &Planned,
        too_many_failures: bool,
    ) -> String {
        let o = self.options;
        if too_many_failures {
            return format!("{} failed picks in a row", self.memory.consecutive_failures);
        }
        if seen.targets.is_empty() {
            return "nothing detected".to_owned();
        }
        let by: Vec<String> = planned
            .blockers
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let by = by.join(", ");
        let closest = if by.is_empty() {
            String::new()
        } else {
            format!(" (closest to: {by})")
        };
        let mut why = format!(
            "no feasible grasp among {} detected{closest}",
            ranking.order.len()
        );
        if ranking.given_up > 0 {
            why.push_str(&format!(
                "; {} more given up after {} failed tries each",
                ranking.given_up,
                o.max_tries_per_place.max(1)
            ));
        }
        if ranking.not_there > 0 {
            why.push_str(&format!(
                "; {} not tried: the dense surface was seen through them",
                ranking.not_there
            ));
        }
        if ranking.deferred > 0 {
            why.push_str(&format!(
                "; {} implausible (floating or confidence under {}) kept for after stirring",
                ranking.deferred, o.min_confidence
            ));
        }
        why
    }

    /// The stir of the pile through its crowded top: what is known to be steel, the
    /// unrecognised highlights and the tops of the recognised springs, shows where it is.
    fn sweep(&self, seen: &Observation) -> Option<StirPlan> {
        let spec = &self.params.vision.spring;
        let steel: Vec<Point3<f64>> = seen
            .points
            .iter()
            .copied()
            .chain(
                seen.targets
                    .iter()
                    .map(|t| t.center + Vector3::z() * (0.5 * spec.outer_diameter_mm)),
            )
            .collect();
        let entry = |p: &StirPlan| self.world.entry_tip_mm(p);
        plan_sweep(
            self.part_box,
            spec,
            &self.params.gripper,
            &steel,
            self.stirs.len(),
            &self.memory.swept,
            &entry,
        )
    }

    /// When nothing can be grasped, a detected spring blocked by a wall or a neighbour is
    /// nudged away from it, once per place until a pick holds, before the whole pile is
    /// stirred: the first blocked detection, highest first, for which a nudge can be planned
    /// (one that cannot, such as an upright spring in a corner, does not hold up the others).
    /// The plan, what it does in words, and the detection's centre.
    fn nudge(
        &self,
        seen: &Observation,
        planned: &Planned,
    ) -> Option<(StirPlan, String, Point3<f64>)> {
        let spec = &self.params.vision.spring;
        let g = &self.params.gripper;
        let targets = &seen.targets;
        let entry = |p: &StirPlan| self.world.entry_tip_mm(p);
        planned.blocked_by.iter().find_map(|&(i, kind)| {
            let t = &targets[i];
            if self
                .memory
                .nudged_near(&t.center, self.options.retry_radius_mm)
            {
                return None;
            }
            let what = match kind {
                ObstacleKind::Wall => "the box wall".to_owned(),
                ObstacleKind::Spring(j) => format!("detection {}", targets[j].detection),
                _ => "what blocks it".to_owned(),
            };
            let d = t.detection;
            // Lying alongside a neighbour it touches: slid lengthwise out from beside it,
            // where drawing it sideways only rolls it back.
            if let ObstacleKind::Spring(j) = kind
                && let Some(sense) = slide_sense(self.part_box, spec, targets, i, j)
            {
                let plan = plan_slide_of(self.part_box, spec, g, t, sense, &entry)?;
                let how = format!("sliding detection {d} along its axis from beside {what}");
                return Some((plan, how, t.center));
            }
            let away = nudge_direction(self.part_box, targets, i, kind)?;
            let plan = plan_nudge_of(self.part_box, spec, g, t, &away, &entry)?;
            Some((
                plan,
                format!("nudging detection {d} away from {what}"),
                t.center,
            ))
        })
    }
}

/// What blocked a detection, in the words of a run's end: "a detected spring", the obstacle's
/// name, "outside the box", or why no grasp was tried.
fn blocker_name(e: &NoGrasp) -> String {
    match e {
        NoGrasp::Blocked {
            kind: Some(ObstacleKind::Spring(_)),
            ..
        } => "a detected spring".to_owned(),
        NoGrasp::Blocked { .. } => e.closest(),
        NoGrasp::OutsideBox { .. } => "outside the box".to_owned(),
        other => other.to_string(),
    }
}

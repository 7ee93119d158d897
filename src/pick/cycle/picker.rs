//! What a cycle decides, whatever cell it runs in and whoever executes it: [`Picker`] detects
//! in a pair, ranks the detections, plans the first one an obstacle model lets the gripper
//! reach, or else a push of the pile, and remembers between cycles what happened. The run of
//! cycles (`super::Run`) drives it with a cell and an arm; a supervised pick and a vision
//! server drive it with the pairs and outcomes they are given.

use super::{Observation, Planned, Ranking, Setup};
use crate::pick::geometry::{ObstacleKind, RobotFromCell, ToolFrame};
use crate::robot::Pose;

use crate::pick::order::{RunMemory, pick_order, plausible_first};
use crate::pick::planner::{GraspPlan, NoGrasp, ObstacleModel, Planner};
use crate::pick::push::{
    EntryProbe, StirPath, StirPlan, nudge_direction, plan_nudge_of, plan_slide_of, plan_sweep,
    slide_sense,
};
use crate::pick::surface::{DenseSurface, SurfaceEvidence};
use crate::pick::targets::{highlight_points, resting, targets_in_cell};
use crate::vision::{PipelineOutput, VisionError};
use image::GrayImage;
use nalgebra::{Point3, Vector3};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// The deciding half of a run: its setup and its memory.
pub struct Picker<'a> {
    /// The pipeline, the preset, the box, its frame and the policy.
    pub setup: Setup<'a>,
    /// What the run remembers between cycles.
    pub memory: RunMemory,
}

impl<'a> Picker<'a> {
    /// A picker with `setup` and nothing remembered yet.
    #[must_use]
    pub fn new(setup: Setup<'a>) -> Self {
        Self {
            setup,
            memory: RunMemory::default(),
        }
    }

    /// The planner of obstacle model `model` for what `seen` shows: the box, the recognised
    /// springs, the bodies (or points) under the unrecognised highlights, the steel the arm
    /// felt, and the dense surface's steel where the model uses it.
    fn planner_for(&self, model: ObstacleModel, seen: &Observation) -> Planner {
        let o = self.setup.options;
        let spec = &self.setup.params.vision.spring;
        let mut planner = Planner::new(
            self.setup.part_box,
            spec,
            &self.setup.params.gripper,
            seen.targets.clone(),
        );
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
        planner
    }

    /// The pick of detection `index` (position in pick order) of `seen`, chosen by an
    /// operator: planned as a cycle plans, with the obstacle models most cautious first down
    /// to half-size bodies under the unrecognised highlights (the paper's grasp, unchecked,
    /// without collision check), and refused where the dense surface was seen through it.
    ///
    /// # Errors
    /// [`NoGrasp`] of the least cautious model tried when no approach is free, or why the
    /// detection is not tried at all.
    pub fn plan_detection(
        &self,
        seen: &Observation,
        index: usize,
    ) -> Result<(GraspPlan, ObstacleModel), NoGrasp> {
        if index >= seen.targets.len() {
            return Err(NoGrasp::NoSuchDetection { index });
        }
        let o = self.setup.options;
        if !o.collision_check {
            let planner = self.planner_for(ObstacleModel::Unchecked, seen);
            return planner
                .paper_grasp(index)
                .map(|g| (g, ObstacleModel::Unchecked));
        }
        if let Some(evidence) = seen.evidence.get(index)
            && evidence.contradicts()
        {
            return Err(NoGrasp::SeenThrough {
                evidence: *evidence,
            });
        }
        let mut last = Err(NoGrasp::TooWide);
        for model in ObstacleModel::tiers(true, o.highlight_points, true) {
            match self.planner_for(model, seen).plan(index) {
                Ok(g) => return Ok((g, model)),
                Err(e @ NoGrasp::OutsideBox { .. }) => return Err(e),
                Err(e) => last = Err(e),
            }
        }
        last
    }

    /// Detects in a pair (taken in `capture_s`): the detections in the cell frame, the dense
    /// surface's evidence and the unrecognised highlights.
    ///
    /// # Errors
    /// [`VisionError`] when detection fails.
    pub fn see(
        &self,
        left: GrayImage,
        right: GrayImage,
        capture_s: f64,
    ) -> Result<Observation, VisionError> {
        let t = Instant::now();
        let output = self.setup.pipeline.run_full(&left, &right)?;
        self.observation_of(Arc::new(output), (left, right), capture_s, t)
    }

    /// What a cycle sees in the pipeline's `output` of `pair`: the detections in the cell
    /// frame, the dense surface's evidence (with the policy's dense surface) and the
    /// unrecognised highlights; `started`: when detection began, for the times.
    ///
    /// # Errors
    /// [`VisionError`] when the dense surface fails.
    pub fn observation_of(
        &self,
        output: Arc<PipelineOutput>,
        (left, right): (GrayImage, GrayImage),
        capture_s: f64,
        started: Instant,
    ) -> Result<Observation, VisionError> {
        let t = started;
        let rect = self.setup.pipeline.rig();
        let spec = &self.setup.params.vision.spring;
        let targets = targets_in_cell(&output.detections, rect, &self.setup.frame);
        let o = self.setup.options;
        // The dense surface: what it says of each detection, and the steel of it that no
        // detection it bears out explains (the planner's obstacles).
        let dense = if o.collision_check && o.highlight_points && o.dense_surface {
            Some(DenseSurface::measure(
                &output,
                rect,
                &self.setup.frame,
                self.setup.part_box,
                spec,
            )?)
        } else {
            None
        };
        let (surface, evidence) = dense.as_ref().map_or_else(
            || (Vec::new(), Vec::new()),
            |d| d.judge(self.setup.part_box, spec, &targets),
        );
        let detect_s = t.elapsed().as_secs_f64();
        let points = if o.collision_check {
            let points = highlight_points(
                &output,
                rect,
                &self.setup.frame,
                self.setup.part_box,
                spec,
                self.setup.params.vision.stereo.max_highlight_row_diff_px,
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
    pub(super) fn rank(&self, seen: &Observation) -> Ranking {
        let o = self.setup.options;
        let grasps: Vec<Point3<f64>> = seen.targets.iter().map(|t| t.grasp).collect();
        let failed = self.memory.failed_places();
        let (mut order, given_up) =
            pick_order(&grasps, &failed, o.retry_radius_mm, o.max_tries_per_place);
        let resting = resting(
            &seen.targets,
            &seen.points,
            &self.setup.params.vision.spring,
        );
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
    pub(super) fn plan(&self, seen: &Observation, ranking: &Ranking) -> Planned {
        let o = self.setup.options;
        let mut planned = Planned {
            chosen: None,
            blocked: 0,
            blockers: BTreeMap::new(),
            blocked_by: Vec::new(),
        };
        for model in o.tiers(self.memory.stirs_in_a_row) {
            planned.blockers.clear();
            planned.blocked_by.clear();
            let planner = self.planner_for(model, seen);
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
    pub(super) fn why_nothing(
        &self,
        seen: &Observation,
        ranking: &Ranking,
        planned: &Planned,
        too_many_failures: bool,
    ) -> String {
        let o = self.setup.options;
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
    pub(super) fn sweep(
        &self,
        seen: &Observation,
        stirs: usize,
        entry: EntryProbe<'_>,
    ) -> Option<StirPlan> {
        let spec = &self.setup.params.vision.spring;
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
        plan_sweep(
            self.setup.part_box,
            spec,
            &self.setup.params.gripper,
            &steel,
            stirs,
            &self.memory.swept,
            entry,
        )
    }

    /// When nothing can be grasped, a detected spring blocked by a wall or a neighbour is
    /// nudged away from it, once per place until a pick holds, before the whole pile is
    /// stirred: the first blocked detection, highest first, for which a nudge can be planned
    /// (one that cannot, such as an upright spring in a corner, does not hold up the others).
    /// The plan, what it does in words, and the detection's centre.
    pub(super) fn nudge(
        &self,
        seen: &Observation,
        planned: &Planned,
        entry: EntryProbe<'_>,
    ) -> Option<(StirPlan, String, Point3<f64>)> {
        let spec = &self.setup.params.vision.spring;
        let g = &self.setup.params.gripper;
        let targets = &seen.targets;
        planned.blocked_by.iter().find_map(|&(i, kind)| {
            let t = &targets[i];
            if self
                .memory
                .nudged_near(&t.center, self.setup.options.retry_radius_mm)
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
                && let Some(sense) = slide_sense(self.setup.part_box, spec, targets, i, j)
            {
                let plan = plan_slide_of(self.setup.part_box, spec, g, t, sense, entry)?;
                let how = format!("sliding detection {d} along its axis from beside {what}");
                return Some((plan, how, t.center));
            }
            let away = nudge_direction(self.setup.part_box, targets, i, kind)?;
            let plan = plan_nudge_of(self.setup.part_box, spec, g, t, &away, entry)?;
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

/// What a cycle decides from what it saw, before anything moves.
#[derive(Debug, Clone)]
pub enum Choice {
    /// Pick: the plan, the obstacle model that let it through, the detection's confidence.
    Pick {
        /// The grasp.
        plan: GraspPlan,
        /// The obstacle model it was planned with.
        model: ObstacleModel,
        /// The detection's confidence.
        confidence: f64,
    },
    /// Nothing can be grasped: push the pile (a nudge of one spring, or a stir).
    Push {
        /// The push.
        plan: StirPlan,
        /// Why, in words.
        why: String,
        /// For a nudge, the centre of the spring nudged (cell frame).
        nudged: Option<Point3<f64>>,
    },
    /// Nothing to grasp and nothing to push.
    Nothing {
        /// Why, in words.
        why: String,
    },
}

impl Picker<'_> {
    /// What a cycle does with `seen`, as [`super::Run::step`] decides it: the first plannable
    /// detection in pick order; when there is none, a nudge of a blocked spring, then a stir
    /// through the pile's top (`stirs`: pushes so far, `entry`: how deep a push's tip enters
    /// where the cell knows it); else nothing. For a caller that executes the choice itself
    /// (a vision server's robot) and reports back with [`Self::picked`] or [`Self::pushed`].
    #[must_use]
    pub fn choose(&self, seen: &Observation, stirs: usize, entry: EntryProbe<'_>) -> Choice {
        let o = self.setup.options;
        let (ranking, planned, too_many_failures) = self.rank_and_plan(seen);
        if let Some((plan, model)) = planned.chosen.clone() {
            let confidence = ranking.confidences.get(plan.target).copied().unwrap_or(1.0);
            return Choice::Pick {
                plan,
                model,
                confidence,
            };
        }
        let why = self.why_nothing(seen, &ranking, &planned, too_many_failures);
        if o.collision_check
            && o.nudge
            && !too_many_failures
            && let Some((plan, how, center)) = self.nudge(seen, &planned, entry)
        {
            return Choice::Push {
                plan,
                why: format!("{why}: {how}"),
                nudged: Some(center),
            };
        }
        if o.collision_check
            && self.memory.stirs_in_a_row < o.max_stirs
            && let Some(plan) = self.sweep(seen, stirs, entry)
        {
            return Choice::Push {
                plan,
                why,
                nudged: None,
            };
        }
        Choice::Nothing { why }
    }

    /// The path the closed gripper pushes the pile along for `plan` (the physics' tool path)
    /// and the arm's poses along it in the robot frame `robot`; `None` when a way point has
    /// no tool frame.
    #[must_use]
    pub fn push_poses(
        &self,
        plan: &StirPlan,
        robot: &RobotFromCell,
    ) -> Option<(StirPath, Vec<Pose>)> {
        let g = &self.setup.params.gripper;
        let o = self.setup.options;
        // The arm follows the fingertips' path the physics pushes the pile along.
        let path = plan.path(
            g,
            self.setup.part_box,
            o.stir_speed_mm_s,
            o.stir_max_force_n,
        );
        let closing = Vector3::from(plan.closing);
        let poses = path
            .path_mm
            .iter()
            .map(|tip| ToolFrame::closed_at(tip, &closing, g).map(|f| robot.pose(&f, &f.grasp)))
            .collect::<Option<Vec<Pose>>>()?;
        Some((path, poses))
    }

    /// Remembers how a pick at `grasp` (cell frame) ended: held, or failed (`closed_empty`:
    /// the fingers closed on nothing), as a run remembers its own.
    pub fn picked(&mut self, grasp: Point3<f64>, held: bool, closed_empty: bool) {
        if held {
            self.memory.pick_held();
        } else {
            self.memory
                .pick_failed(grasp, closed_empty, self.setup.options.max_tries_per_place);
        }
    }

    /// Remembers a push of the pile along `plan` (`nudged`: the nudged spring's centre, for a
    /// nudge), as a run remembers its own.
    pub fn pushed(&mut self, plan: &StirPlan, nudged: Option<Point3<f64>>) {
        match nudged {
            Some(center) => self.memory.nudged.push(center),
            None => self.memory.stirred(plan),
        }
        self.memory.pushed(plan, self.push_reach_mm());
    }

    /// How far from a push's path the places it reached lie, mm: half a spring's length and
    /// diameter and half a finger's width (what it remembered there is forgotten).
    pub(super) fn push_reach_mm(&self) -> f64 {
        let spec = &self.setup.params.vision.spring;
        0.5 * spec.free_length_mm
            + 0.5 * spec.outer_diameter_mm
            + 0.5 * self.setup.params.gripper.finger_width_mm
    }

    /// The pick order of `seen` and the first plannable detection in it, planning nothing
    /// after [`crate::pick::options::TrialOptions::max_consecutive_failures`] failed picks in
    /// a row (the third value says so).
    pub(super) fn rank_and_plan(&self, seen: &Observation) -> (Ranking, Planned, bool) {
        let ranking = self.rank(seen);
        let too_many_failures =
            self.memory.consecutive_failures >= self.setup.options.max_consecutive_failures;
        let planned = if too_many_failures {
            Planned {
                chosen: None,
                blocked: 0,
                blockers: BTreeMap::new(),
                blocked_by: Vec::new(),
            }
        } else {
            self.plan(seen, &ranking)
        };
        (ranking, planned, too_many_failures)
    }
}

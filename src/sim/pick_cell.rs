//! The simulated cell as a [`PickWorld`]: a settled pile the simulated arm picks from. When the
//! gripper closes the cell judges the pick against the true poses: the open gripper's swept
//! volume on the way down must not touch the box or a spring other than the one it holds, and
//! the fingers must close on a spring (its axis between the fingers, above the fingertips,
//! across the closing direction). A held spring leaves the box; a failed pick disturbs what the
//! fingers touched; the pile re-settles either way. [`run_trial`] pours the piles of the
//! paper's bin-picking trial and runs it.

use super::cell::Cell;
use super::physics::{self, PourSettings, cell_pose};
use super::render::{Scene, SpringPose, render_pair};
use crate::calib::StereoRig;
use crate::params::Params;
use crate::pick::arm::CellArm;
use crate::pick::geometry::{
    GripperPart, ObstacleKind, Placed, RobotFromCell, ToolFrame, box_obstacles, clearance,
    swept_gripper,
};
use crate::pick::push::{StirPath, StirPlan};
use crate::pick::report::{Cause, PickFailure, TrialReport};
use crate::pick::targets::Target;
use crate::pick::trial::{self, CycleView, Step, TrialError, TrialOptions};
use crate::pick::world::{Contact, Judgement, KnownSpring, PickWorld, PushOutcome, WorldError};
use crate::robot::Pose;
use crate::spring::SpringSpec;
use crate::vision::Pipeline;
use crate::workcell::{CellFrame, GripperConfig};
use image::GrayImage;
use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rapier3d::parry::shape::SharedShape;
use std::time::Instant;

/// Seed of the moves of touched springs (xor the run's seed).
const DISTURB_SEED: u64 = 0x5eed;

/// A failed pick.
fn fail(cause: Cause, detail: String) -> Result<usize, PickFailure> {
    Err(PickFailure { cause, detail })
}

/// Why a touch-off gave no height.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TouchOffMiss {
    /// The detection has no usable axis.
    #[error("the detection has no axis to touch along")]
    NoAxis,
    /// The probe reached the end of its travel without touching anything.
    #[error("the probe touched nothing (no spring where it was detected)")]
    NoContact,
    /// The probe could not even reach its stand-off point.
    #[error("the probe's stand-off point is inside the {0}")]
    Blocked(String),
    /// The probe stopped on something other than a spring.
    #[error("the probe stopped on the {0}, not on a spring")]
    Touched(String),
}

/// The simulated cell a simulated arm picks from.
pub struct SimPickCell {
    rig: StereoRig,
    cell: Cell,
    spec: SpringSpec,
    gripper: GripperConfig,
    frame: CellFrame,
    wire: SharedShape,
    poses: Vec<SpringPose>,
    ids: Vec<usize>,
    settle: PourSettings,
    /// Moves touched springs as a finger would.
    rng: Pcg64Mcg,
    /// Cell frame to the simulated arm's base frame.
    pub robot_from_cell: RobotFromCell,
}

impl SimPickCell {
    /// A cell holding springs at `poses` (left camera frame).
    #[must_use]
    pub fn new(
        rig: &StereoRig,
        cell: &Cell,
        spec: &SpringSpec,
        gripper: &GripperConfig,
        poses: Vec<SpringPose>,
    ) -> Self {
        let ids = (0..poses.len()).collect();
        Self {
            rig: rig.clone(),
            cell: cell.clone(),
            spec: spec.clone(),
            gripper: gripper.clone(),
            frame: CellFrame::new(rig, &cell.part_box),
            wire: physics::wire_shape(spec, cell.render.segments_per_turn),
            poses,
            ids,
            settle: PourSettings::default(),
            rng: Pcg64Mcg::seed_from_u64(DISTURB_SEED),
            robot_from_cell: RobotFromCell::simulated(),
        }
    }

    /// The same cell with the moves of touched springs drawn from `seed` (a run's seed).
    #[must_use]
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.rng = Pcg64Mcg::seed_from_u64(seed ^ DISTURB_SEED);
        self
    }

    /// Springs still in the box.
    #[must_use]
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the box is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The poses of the springs in the box (left camera frame).
    #[must_use]
    pub fn poses(&self) -> &[SpringPose] {
        &self.poses
    }

    /// The original index (in the poured pile) of the spring now at `i`.
    #[must_use]
    pub fn id(&self, i: usize) -> usize {
        self.ids[i]
    }

    /// Centres of the springs in the cell frame, mm.
    #[must_use]
    pub fn centers_in_cell(&self) -> Vec<Point3<f64>> {
        self.poses
            .iter()
            .map(|p| cell_pose(&self.frame, p).0)
            .collect()
    }

    /// Renders the stereo pair of the box as it is now.
    #[must_use]
    pub fn render(&self, seed: u64) -> (GrayImage, GrayImage) {
        let scene = Scene::new(&self.rig, &self.cell, &self.spec, &self.poses, &[]);
        render_pair(&self.rig, &self.cell, &scene, seed)
    }

    /// A robot pose (base frame) of a tool frame (cell frame) with its tool centre at `at`.
    #[must_use]
    pub fn robot_pose(&self, frame: &ToolFrame, at: &Point3<f64>) -> Pose {
        self.robot_from_cell.pose(frame, at)
    }

    /// The tool frame (cell frame) of a robot pose.
    #[must_use]
    pub fn tool_frame(&self, pose: &Pose) -> ToolFrame {
        self.robot_from_cell.tool_frame(pose)
    }

    fn true_springs(&self) -> Vec<(Point3<f64>, Vector3<f64>, UnitQuaternion<f64>)> {
        self.poses
            .iter()
            .map(|p| {
                let (c, q) = cell_pose(&self.frame, p);
                (c, q * Vector3::z(), q)
            })
            .collect()
    }

    /// An obstacle in words: `spring N` with the spring's number in the poured pile.
    fn name_of(&self, kind: ObstacleKind) -> String {
        match kind {
            ObstacleKind::Spring(j) => format!("spring {}", self.ids[j]),
            other => other.to_string(),
        }
    }

    /// The box and the true springs as obstacles (spring `j` as `ObstacleKind::Spring(j)`).
    fn obstacles(
        &self,
        springs: &[(Point3<f64>, Vector3<f64>, UnitQuaternion<f64>)],
    ) -> Vec<Placed> {
        let half = 0.5 * self.spec.free_length_mm;
        let reach = half.hypot(0.5 * self.spec.outer_diameter_mm) + self.spec.wire_diameter_mm;
        let mut obstacles = box_obstacles(&self.cell.part_box);
        for (j, (c, _, q)) in springs.iter().enumerate() {
            obstacles.push(Placed::shape(
                ObstacleKind::Spring(j),
                self.wire.clone(),
                *c,
                q,
                reach,
            ));
        }
        obstacles
    }

    /// Where a guarded descent stops: the open gripper (`opening_mm`) moves along its approach
    /// over `travel_mm` toward `frame` and stops at the first contact, as an arm with a force
    /// sensing or compliant wrist does. `None` when nothing is touched before the grasp;
    /// else how far short of the grasp it stopped (mm, to 0.05 mm, a little before the
    /// contact) and what it touched.
    #[must_use]
    pub fn first_contact(
        &self,
        frame: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
    ) -> Option<(f64, GripperPart, ObstacleKind)> {
        let g = &self.gripper;
        let obstacles = self.obstacles(&self.true_springs());
        let at = |short: f64| {
            let f = ToolFrame {
                grasp: frame.grasp - frame.approach * short,
                ..*frame
            };
            let parts = swept_gripper(&f, g, opening_mm, (travel_mm - short).max(0.0));
            clearance(&parts, &obstacles, 0.01, |_| false)
        };
        let (gap, what) = at(0.0);
        if gap > 0.0 {
            return None;
        }
        // Bisection on how far short: `lo` collides, `hi` is free (or the start).
        let (mut lo, mut hi) = (0.0, travel_mm);
        let mut contact = what;
        while hi - lo > 0.05 {
            let mid = 0.5 * (lo + hi);
            let (gap, what) = at(mid);
            if gap > 0.0 {
                hi = mid;
            } else {
                lo = mid;
                contact = what;
            }
        }
        let (part, kind) = contact.unwrap_or((GripperPart::Palm, ObstacleKind::Wall));
        Some((hi, part, kind))
    }

    /// Judges a gripper that descended open (`opening_mm`) along its approach over
    /// `travel_mm` to `frame` and closed there.
    #[must_use]
    pub fn judge(&self, frame: &ToolFrame, opening_mm: f64, travel_mm: f64) -> Judgement {
        let g = &self.gripper;
        let springs = self.true_springs();
        let half = 0.5 * self.spec.free_length_mm;
        let reach = half.hypot(0.5 * self.spec.outer_diameter_mm) + self.spec.wire_diameter_mm;
        // Which spring the fingers close on: the most axis between them.
        let max_cos = g.max_misalignment_deg.to_radians().sin();
        let samples = 69;
        let step = self.spec.free_length_mm / (samples - 1) as f64;
        let mut held: Option<(usize, f64)> = None;
        // The nearest spring's axis, for the message when nothing is held: (id, distance of
        // the grasp point from the axis segment, angle to the closing plane).
        let mut nearest: Option<(usize, f64, f64)> = None;
        for (j, (c, u, _)) in springs.iter().enumerate() {
            let along = (frame.grasp - c).dot(u).clamp(-half, half);
            let dist = (frame.grasp - (c + u * along)).norm();
            if nearest.is_none_or(|n| dist < n.1) {
                let tilt = u
                    .dot(&frame.closing)
                    .abs()
                    .clamp(0.0, 1.0)
                    .asin()
                    .to_degrees();
                nearest = Some((self.ids[j], dist, tilt));
            }
            if (c - frame.grasp).norm() > reach + g.finger_width_mm {
                continue;
            }
            if u.dot(&frame.closing).abs() > max_cos {
                continue;
            }
            let inside = (0..samples)
                .filter(|k| {
                    let s = -half + *k as f64 * step;
                    let t = frame.to_tool(&(c + u * s));
                    t.y.abs() <= 0.5 * g.finger_width_mm
                        && t.x.abs() <= 0.5 * opening_mm
                        && t.z <= g.tip_depth_mm - g.min_hold_depth_mm
                        && t.z >= g.tip_depth_mm - g.finger_length_mm
                })
                .count();
            let length = inside as f64 * step;
            if length >= g.min_hold_length_mm && held.is_none_or(|(_, l)| length > l) {
                held = Some((j, length));
            }
        }
        let obstacles = self.obstacles(&springs);
        let parts = swept_gripper(frame, g, opening_mm, travel_mm);
        let held_kind = held.map(|(j, _)| ObstacleKind::Spring(j));
        let mut touched = Vec::new();
        for o in &obstacles {
            if let ObstacleKind::Spring(j) = o.kind
                && parts.iter().any(|(_, p)| p.gap_mm(o, 0.0) == Some(0.0))
            {
                touched.push(j);
            }
        }
        let (gap, what) = clearance(&parts, &obstacles, 0.01, |o| Some(o.kind) == held_kind);
        let hit = match what {
            Some((_, ObstacleKind::Spring(j))) if gap <= 0.0 => Some(j),
            _ => None,
        };
        let result = if gap <= 0.0 {
            let (part, kind) = what.map_or((GripperPart::Palm, ObstacleKind::Wall), |w| w);
            Err(PickFailure {
                cause: Cause::of_collision(kind),
                detail: format!("{part:?} hit the {} on the way down", self.name_of(kind)),
            })
        } else {
            match held {
                None => fail(
                    Cause::MissedGrasp,
                    nearest.map_or_else(
                        || "the fingers closed on no spring".to_owned(),
                        |(id, d, a)| {
                            format!(
                                "the fingers closed on no spring (nearest: spring {id}, axis \
                                 {d:.1} mm from the grasp point, {a:.0} deg out of the closing plane)"
                            )
                        },
                    ),
                ),
                Some((j, _)) if touched.contains(&j) => fail(
                    Cause::MissedGrasp,
                    format!("a finger landed on spring {}", self.ids[j]),
                ),
                Some((j, _)) => Ok(j),
            }
        };
        let closed_empty = gap > 0.0 && held.is_none();
        Judgement {
            result,
            touched,
            hit,
            closed_empty,
        }
    }

    /// Judges a guarded descent that stopped at `contact` (from [`Self::first_contact`]: how
    /// far short of the grasp, on what), the arm now at `stopped_at`. Stopped higher than
    /// `guard_close_within_mm` above the grasp, the gripper retreats without closing and the
    /// pick fails for what it touched (which it does not push: the guard stops at the touch);
    /// lower, it closes there and holds what the fingers reach, unless a finger rests on the
    /// very spring it closes on.
    #[must_use]
    pub fn judge_guarded(
        &self,
        stopped_at: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
        contact: (f64, GripperPart, ObstacleKind),
    ) -> Judgement {
        let (short, part, kind) = contact;
        let hit = match kind {
            ObstacleKind::Spring(j) => Some(j),
            _ => None,
        };
        if short > self.gripper.guard_close_within_mm {
            return Judgement {
                result: fail(
                    Cause::of_collision(kind),
                    format!(
                        "{part:?} stopped on the {} {short:.1} mm above the grasp",
                        self.name_of(kind)
                    ),
                ),
                touched: Vec::new(),
                hit,
                closed_empty: false,
            };
        }
        let mut judgement = self.judge(stopped_at, opening_mm, (travel_mm - short).max(0.0));
        if let (Ok(held), Some(k)) = (&judgement.result, hit)
            && *held == k
        {
            judgement.result = fail(
                Cause::MissedGrasp,
                format!("a finger landed on spring {}", self.ids[k]),
            );
        }
        judgement.hit = judgement.hit.or(hit);
        judgement
    }

    /// The tool frame of the closed gripper with its fingertips at `tip`, the fingers closing
    /// along `closing` (horizontal), approach straight down.
    fn stir_frame(&self, tip: &Point3<f64>, closing: &Vector3<f64>) -> Option<ToolFrame> {
        ToolFrame::closed_at(tip, closing, &self.gripper)
    }

    /// Where the guarded descent of the closed gripper at the start of `plan` stops: the
    /// fingertips' height, at least the sweep's (`plan.tip_height_mm`), mm.
    #[must_use]
    pub fn stir_entry_mm(&self, plan: &StirPlan) -> f64 {
        let start = Point3::from(plan.start_mm);
        let Some(frame) = self.stir_frame(&start, &Vector3::from(plan.closing)) else {
            return plan.tip_height_mm;
        };
        let travel = (self.cell.part_box.wall_height_mm + 20.0 - plan.tip_height_mm).max(0.0);
        match self.first_contact(&frame, 0.0, travel) {
            Some((short, _, _)) => plan.tip_height_mm + short,
            None => plan.tip_height_mm,
        }
    }

    /// A touch-off on the detected spring `target` (cell frame): the height of its axis over
    /// its detected centre, mm above the floor.
    ///
    /// The closed gripper is tilted so that its fingertips' face lies parallel to the
    /// estimated axis (the tool points along the axis' upward normal `n`, the fingers'
    /// narrow side along the axis), comes to 30 mm off the spring along `n` and moves in
    /// along `-n`, guarded, up to 10 mm past where the detection puts the spring's bottom.
    /// The face then rests on the turns' tops, which all lie on one line of the coil's outer
    /// cylinder, a coil radius from the axis: a level face would
    /// stop on whichever turn is highest under its uphill edge, up to a pitch times
    /// sin theta short of the slope (how the first version of this touch-off read inclined
    /// springs 1-3 mm low). The face is 6 mm long along the axis, more than a pitch, so a
    /// turn is always under it. The axis lies a coil radius behind the face along `n`, and
    /// so `d / cos theta` above the detected centre when the face stops `d + R` along `n`
    /// above it (theta from the detection, at most 70 deg).
    ///
    /// # Errors
    /// [`TouchOffMiss`] when the probe stopped on something else, or on nothing.
    pub fn touch_off_axis_height_mm(&self, target: &Target) -> Result<f64, TouchOffMiss> {
        let up = Vector3::z();
        let axis = target
            .axis
            .try_normalize(1e-9)
            .ok_or(TouchOffMiss::NoAxis)?;
        let n = (up - axis * up.dot(&axis))
            .try_normalize(1e-6)
            .unwrap_or(up);
        let cos_theta = n.z.clamp(70f64.to_radians().cos(), 1.0);
        let r_mm = 0.5 * self.spec.outer_diameter_mm;
        // The travel ends with the fingertips' face a coil radius and 10 mm past the
        // detected centre (the tool centre point `tip_depth_mm` behind it along `n`), and
        // starts 30 mm off the spring.
        let overshoot_mm = r_mm + 10.0;
        let tcp = target.center + n * (self.gripper.tip_depth_mm - overshoot_mm);
        let along = axis - n * axis.dot(&n);
        let frame = ToolFrame::new(tcp, along, -n)
            .or_else(|| ToolFrame::new(tcp, Vector3::x(), -n))
            .ok_or(TouchOffMiss::NoAxis)?;
        let travel_mm = overshoot_mm + r_mm + 30.0;
        match self.first_contact(&frame, 0.0, travel_mm) {
            Some((stop_mm, _, kind)) if stop_mm >= travel_mm - 0.1 => {
                Err(TouchOffMiss::Blocked(self.name_of(kind)))
            }
            Some((stop_mm, _, ObstacleKind::Spring(_))) => {
                Ok(target.center.z + (stop_mm - overshoot_mm - r_mm) / cos_theta)
            }
            Some((_, _, kind)) => Err(TouchOffMiss::Touched(self.name_of(kind))),
            None => Err(TouchOffMiss::NoContact),
        }
    }

    /// Pushes the closed fingers along `path` through the pile and lets it settle; how it
    /// went (`None`: the box is empty, nothing was done).
    pub fn stir(&mut self, path: &StirPath) -> Option<physics::StirStats> {
        if self.poses.is_empty() {
            return None;
        }
        let (poses, stats) = physics::stir(
            &self.rig,
            &self.cell,
            &self.spec,
            &self.poses,
            path,
            &self.settle,
        );
        self.poses = poses;
        Some(stats)
    }

    /// Takes spring `i` out of the box.
    pub fn remove(&mut self, i: usize) {
        if i < self.poses.len() {
            self.poses.remove(i);
            self.ids.remove(i);
        }
    }

    /// Moves springs `which` a little, as a finger pushing them would: up to 3 mm sideways,
    /// 1 mm up, a few degrees turned.
    pub fn disturb_with(&mut self, which: &[usize], rng: &mut impl Rng) {
        let up = self.frame.cell_from_camera.transpose() * Vector3::z();
        let x = self.frame.cell_from_camera.transpose() * Vector3::x();
        let y = up.cross(&x);
        for &i in which {
            let Some(p) = self.poses.get_mut(i) else {
                continue;
            };
            let (dx, dy) = (rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
            p.center_mm += x * dx + y * dy + up * 1.0;
            let turn = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(up),
                rng.random_range(-5.0f64..5.0).to_radians(),
            );
            p.rotation = turn * p.rotation;
        }
    }

    /// Lets the pile come to rest again; wall-clock seconds taken.
    pub fn resettle(&mut self) -> f64 {
        if self.poses.is_empty() {
            return 0.0;
        }
        let (poses, stats) =
            physics::settle(&self.rig, &self.cell, &self.spec, &self.poses, &self.settle);
        self.poses = poses;
        stats.wall_s
    }
}

impl PickWorld for SimPickCell {
    fn springs_in_box(&self) -> Option<usize> {
        Some(self.len())
    }

    fn capture(&mut self, shot: u64) -> Result<(GrayImage, GrayImage), WorldError> {
        Ok(self.render(shot))
    }

    fn robot_from_cell(&self) -> &RobotFromCell {
        &self.robot_from_cell
    }

    fn descend_guarded(
        &mut self,
        arm: &CellArm,
        frame: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
    ) -> Result<(Option<Contact>, f64), WorldError> {
        // The cell knows where the first contact is; the arm goes there.
        let contact =
            self.first_contact(frame, opening_mm, travel_mm)
                .map(|(short_mm, part, kind)| Contact {
                    short_mm,
                    part,
                    kind,
                });
        let stop = contact.map_or(frame.grasp, |c| frame.grasp - frame.approach * c.short_mm);
        let pose = self.robot_pose(frame, &stop);
        Ok((contact, arm.go(&pose, true)?))
    }

    fn judge(
        &self,
        _arm: &CellArm,
        stopped_at: &ToolFrame,
        opening_mm: f64,
        travel_mm: f64,
        contact: Option<Contact>,
    ) -> Judgement {
        match contact {
            Some(c) => self.judge_guarded(
                stopped_at,
                opening_mm,
                travel_mm,
                (c.short_mm, c.part, c.kind),
            ),
            None => SimPickCell::judge(self, stopped_at, opening_mm, travel_mm),
        }
    }

    fn take_out(&mut self, index: usize) -> usize {
        let id = self.id(index);
        self.remove(index);
        id
    }

    fn disturb(&mut self, touched: &[usize]) {
        let mut rng = self.rng.clone();
        self.disturb_with(touched, &mut rng);
        self.rng = rng;
    }

    fn push(&mut self, path: &StirPath) -> PushOutcome {
        let stats = self.stir(path);
        PushOutcome {
            physics_s: stats.map_or(0.0, |s| s.settle.wall_s),
            swept_mm: stats.map_or(0.0, |s| s.swept_mm),
            stalled: stats.is_some_and(|s| s.stalled),
            peak_force_n: stats.map_or(0.0, |s| s.peak_force_n),
            max_lift_mm: stats.map_or(0.0, |s| s.max_lift_mm),
            pile_clearance_mm: Some(physics::min_clearance_mm(
                &self.spec,
                self.cell.render.segments_per_turn,
                &self.poses,
            )),
        }
    }

    fn settle(&mut self) -> f64 {
        self.resettle()
    }

    fn entry_tip_mm(&self, plan: &StirPlan) -> Option<f64> {
        Some(self.stir_entry_mm(plan))
    }

    fn known_springs(&self) -> Option<Vec<KnownSpring>> {
        Some(
            self.true_springs()
                .iter()
                .enumerate()
                .map(|(i, (center, axis, _))| KnownSpring {
                    id: self.ids[i],
                    center: *center,
                    axis: *axis,
                })
                .collect(),
        )
    }
}

/// Pours the pile of `seed` into the cell; the cell and the seconds it took.
#[must_use]
pub fn pour(
    rig: &StereoRig,
    cell: &Cell,
    params: &Params,
    springs: usize,
    seed: u64,
) -> (SimPickCell, f64) {
    let t = Instant::now();
    let spec = &params.vision.spring;
    let (poses, _) = physics::pour(rig, cell, spec, springs, seed, &PourSettings::default());
    let pour_s = t.elapsed().as_secs_f64();
    let world = SimPickCell::new(rig, cell, spec, &params.gripper, poses).with_seed(seed);
    (world, pour_s)
}

/// The paper's bin-picking trial in the simulated cell: `options.runs` piles of
/// `options.springs`, seeds `seed`, `seed + 1`, ..., each picked until its run ends.
///
/// # Errors
/// [`TrialError`] when detection fails or the arm refuses a valid request.
pub fn run_trial(
    rig: &StereoRig,
    cell: &Cell,
    params: &Params,
    options: &TrialOptions,
    progress: impl FnMut(usize, &CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<TrialReport, TrialError> {
    let pipeline = Pipeline::new(rig, params.vision.clone())?;
    let frame = CellFrame::new(rig, &cell.part_box);
    trial::run(
        &pipeline,
        params,
        &cell.part_box,
        frame,
        options,
        |seed| pour(rig, cell, params, options.springs, seed),
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pick::planner::{NoGrasp, Planner};
    use crate::pick::push::{
        STALL_LAG_MM, nudge_direction, plan_nudge, plan_nudge_of, plan_slide, plan_stir,
        slide_sense,
    };
    use crate::pick::surface::{SurfaceEvidence, dense_obstacles};
    use crate::pick::trial::STIR_MAX_FORCE_N;

    use crate::vision::grasp::GraspMode;

    /// A cell with one spring lying on the floor along x at (x, y), and a planner that knows
    /// it exactly.
    fn one_lying(x: f64, y: f64) -> (SimPickCell, Planner) {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        let frame = CellFrame::new(&rig, &cell.part_box);
        let center = Point3::new(x, y, r);
        // Local z (the axis) along cell x.
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
        let pose = physics::to_camera_pose(&frame, &center, &q);
        let g = GripperConfig::default();
        let box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
        let target = Target {
            detection: 0,
            center,
            axis: Vector3::x(),
            grasp: center,
            mode: GraspMode::Center,
            theta_deg: 0.0,
        };
        (box_, Planner::new(&cell.part_box, &spec, &g, vec![target]))
    }

    #[test]
    fn an_exact_grasp_holds_the_spring_and_offsets_fail_with_their_cause() {
        let (box_, planner) = one_lying(0.0, 0.0);
        let g = GripperConfig::default();
        let plan = planner.plan(0).unwrap();
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.result, Ok(0));
        // 5 mm sideways: a finger (2.5 mm clearance) lands on the wire.
        let mut off = plan.frame;
        off.grasp += plan.frame.closing * 5.0;
        let j = box_.judge(&off, plan.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(&j.result, Err(PickFailure { cause: Cause::MissedGrasp, detail: d }) if d.contains("landed")),
            "{:?}",
            j.result
        );
        assert_eq!(j.touched, vec![0]);
        // 8 mm too high: the fingertips close above the axis.
        let mut high = plan.frame;
        high.grasp.z += 8.0;
        let j = box_.judge(&high, plan.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(&j.result, Err(PickFailure { cause: Cause::MissedGrasp, detail: d }) if d.contains("no spring")),
            "{:?}",
            j.result
        );
        // Beyond the spring's end along its axis: nothing between the fingers.
        let mut beyond = plan.frame;
        beyond.grasp.x += 25.0;
        let j = box_.judge(&beyond, plan.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(
                j.result,
                Err(PickFailure {
                    cause: Cause::MissedGrasp,
                    ..
                })
            ),
            "{:?}",
            j.result
        );
    }

    #[test]
    fn the_papers_grasp_beside_a_wall_hits_it_and_the_planned_one_does_not() {
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let hy = 0.5 * cell.part_box.inner_size_mm[1];
        // Lying along x 8 mm from the +y wall.
        let (box_, planner) = one_lying(0.0, hy - 0.5 * spec.outer_diameter_mm - 8.0);
        let g = GripperConfig::default();
        let paper = planner.paper_grasp(0).unwrap();
        let j = box_.judge(&paper.frame, paper.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(
                j.result,
                Err(PickFailure {
                    cause: Cause::BoxWall,
                    ..
                })
            ),
            "{:?}",
            j.result
        );
        let plan = planner.plan(0).expect("a tilted approach clears the wall");
        assert!(plan.frame.tilt_deg() > 1.0);
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.result, Ok(0), "tilt {}", plan.frame.tilt_deg());
    }

    /// Two springs lying along x: the target at the origin with its axis `lift_mm` above a
    /// spring radius (as if resting on something), a neighbour on the floor at `dy`.
    fn target_over_neighbour(lift_mm: f64, dy: f64) -> SimPickCell {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        let frame = CellFrame::new(&rig, &cell.part_box);
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
        let poses = vec![
            physics::to_camera_pose(&frame, &Point3::new(0.0, 0.0, r + lift_mm), &q),
            physics::to_camera_pose(&frame, &Point3::new(0.0, dy, r), &q),
        ];
        SimPickCell::new(&rig, &cell, &spec, &GripperConfig::default(), poses)
    }

    #[test]
    fn a_guarded_descent_stops_on_a_neighbour_and_closes_only_when_low_enough() {
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let r = 0.5 * spec.outer_diameter_mm;
        let opening = g.opening_mm(spec.outer_diameter_mm).unwrap();
        // The neighbour right under the finger on the -y side.
        let finger_y = -(0.5 * opening + 0.5 * g.finger_thickness_mm);
        // Fingertips `tip_depth_mm` below the target's axis meet the neighbour's top (2 r)
        // this far short of the grasp: 2 r - (r + lift - tip_depth).
        for short_expected in [2.0, 6.0] {
            let lift = r + g.tip_depth_mm - short_expected;
            let cell = target_over_neighbour(lift, finger_y);
            let frame =
                ToolFrame::new(Point3::new(0.0, 0.0, r + lift), Vector3::y(), -Vector3::z())
                    .unwrap();
            let (short, part, kind) = cell
                .first_contact(&frame, opening, g.approach_distance_mm)
                .expect("the finger meets the neighbour");
            assert_eq!(kind, ObstacleKind::Spring(1));
            assert_eq!(part, GripperPart::FingerMinus);
            assert!(
                (short - short_expected).abs() < 0.3,
                "{short} vs {short_expected}"
            );
            let stopped = ToolFrame {
                grasp: frame.grasp - frame.approach * short,
                ..frame
            };
            let j = cell.judge_guarded(
                &stopped,
                opening,
                g.approach_distance_mm,
                (short, part, kind),
            );
            if short <= g.guard_close_within_mm {
                assert_eq!(j.result, Ok(0), "{short}: {:?}", j.result);
            } else {
                assert!(
                    matches!(&j.result, Err(PickFailure { cause: Cause::Neighbour, detail: d }) if d.contains("stopped")),
                    "{short}: {:?}",
                    j.result
                );
                assert!(j.touched.is_empty(), "a guarded stop pushes nothing");
            }
            // Unguarded, the same descent runs into the neighbour.
            let j = cell.judge(&frame, opening, g.approach_distance_mm);
            assert!(
                matches!(
                    j.result,
                    Err(PickFailure {
                        cause: Cause::Neighbour,
                        ..
                    })
                ),
                "{short}: {:?}",
                j.result
            );
        }
        // Nothing in the way: no contact.
        let cell = target_over_neighbour(0.0, 60.0);
        let frame = ToolFrame::new(Point3::new(0.0, 0.0, r), Vector3::y(), -Vector3::z()).unwrap();
        assert_eq!(
            cell.first_contact(&frame, opening, g.approach_distance_mm),
            None
        );
    }

    #[test]
    fn a_touch_off_stops_on_the_top_of_a_lying_spring_and_reaches_the_floor_beside_it() {
        let spec = SpringSpec::paper();
        // The face rests on the turns' tops; the axis is a coil radius lower.
        let (box_, planner) = one_lying(0.0, 0.0);
        let axis = box_
            .touch_off_axis_height_mm(&planner.targets()[0])
            .expect("it touches the spring");
        let r = 0.5 * spec.outer_diameter_mm;
        assert!((axis - r).abs() < 0.1, "{axis}");
        // Where nothing was: no height, and why.
        let mut empty = planner.targets()[0].clone();
        empty.center = Point3::new(50.0, 40.0, r);
        assert_eq!(
            box_.touch_off_axis_height_mm(&empty),
            Err(TouchOffMiss::Touched("box floor".to_owned()))
        );
        empty.center.z = 60.0;
        assert_eq!(
            box_.touch_off_axis_height_mm(&empty),
            Err(TouchOffMiss::NoContact)
        );
    }

    #[test]
    fn the_dense_surface_keeps_the_fingers_off_a_spring_the_detector_missed() {
        // Two springs lying side by side along x, 4 mm of air between their coils; the
        // planner knows only the first (the detector missed the second, and no highlight of
        // it is given). The vertical grasp across the first puts a finger into the second.
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let frame = CellFrame::new(&rig, &cell.part_box);
        let r = 0.5 * spec.outer_diameter_mm;
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::x()).unwrap();
        let poses: Vec<SpringPose> = [0.0, 2.0 * r + 4.0]
            .iter()
            .map(|y| physics::to_camera_pose(&frame, &Point3::new(0.0, *y, r), &q))
            .collect();
        let box_ = SimPickCell::new(&rig, &cell, &spec, &g, poses);
        let known = Target {
            detection: 0,
            center: Point3::new(0.0, 0.0, r),
            axis: Vector3::x(),
            grasp: Point3::new(0.0, 0.0, r),
            mode: GraspMode::Center,
            theta_deg: 0.0,
        };
        let blind = Planner::new(&cell.part_box, &spec, &g, vec![known.clone()]);
        let plan = blind
            .plan(0)
            .expect("without the neighbour the grasp is free");
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.hit, Some(1), "{:?}", j.result);

        // The surface, measured from the rendered pair, shows the neighbour.
        let (left, right) = box_.render(5);
        let pipeline = Pipeline::new(&rig, Params::simulated_cell().unwrap().vision).unwrap();
        let output = pipeline.run_full(&left, &right).unwrap();
        let surface = dense_obstacles(
            &output,
            pipeline.rig(),
            &frame,
            &cell.part_box,
            &spec,
            std::slice::from_ref(&known),
        )
        .unwrap();
        let on_neighbour = surface
            .iter()
            .filter(|p| (p.y - (2.0 * r + 4.0)).abs() <= r + 1.0 && p.x.abs() <= 18.0)
            .count();
        assert!(on_neighbour >= 20, "{on_neighbour} of {}", surface.len());
        let seeing = Planner::new(&cell.part_box, &spec, &g, vec![known])
            .with_surface(&surface, &[SurfaceEvidence::default()]);
        match seeing.plan(0) {
            Ok(plan) => {
                let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
                assert_eq!(j.hit, None, "{:?}", j.result);
                assert_eq!(j.result, Ok(0));
            }
            // (What happens here: every approach keeps a finger in the 4 mm gap.)
            Err(e) => assert!(matches!(e, NoGrasp::Blocked { .. }), "{e}"),
        }
    }

    #[test]
    fn a_touch_off_reads_an_inclined_axis_over_the_detected_centre_whatever_the_turns_phase() {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let frame = CellFrame::new(&rig, &cell.part_box);
        for (theta_deg, spin_deg) in [
            (20.0_f64, 0.0_f64),
            (40.0, 0.0),
            (40.0, 100.0),
            (55.0, 230.0),
        ] {
            let theta = theta_deg.to_radians();
            // The axis rises along +x; the spring floats (the touch-off has no physics).
            let axis = Vector3::new(theta.cos(), 0.0, theta.sin());
            let center = Point3::new(0.0, 0.0, 30.0);
            let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap()
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin_deg.to_radians());
            let pose = physics::to_camera_pose(&frame, &center, &q);
            let box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
            // Detected 2 mm up the axis and 1 mm beside it: the axis' height over that
            // point is 30 + 2 sin theta.
            let detected = center + axis * 2.0 + Vector3::y();
            let target = Target {
                detection: 0,
                center: detected,
                axis,
                grasp: detected,
                mode: GraspMode::Center,
                theta_deg,
            };
            let h = box_
                .touch_off_axis_height_mm(&target)
                .expect("it touches the spring");
            let truth = 30.0 + 2.0 * theta.sin();
            assert!(
                (h - truth).abs() < 0.15,
                "theta {theta_deg}, spin {spin_deg}: {h} against {truth}"
            );
        }
    }

    #[test]
    fn stirring_pushes_the_springs_in_its_way_and_leaves_the_pile_sound() {
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let cell = Cell::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        // Two springs lying along y across the sweep's line (y = 0, along +x).
        let rig = StereoRig::paper_env_a();
        let frame = CellFrame::new(&rig, &cell.part_box);
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
        let poses: Vec<SpringPose> = [-20.0, 25.0]
            .iter()
            .map(|x| physics::to_camera_pose(&frame, &Point3::new(*x, 0.0, r), &q))
            .collect();
        let mut box_ = SimPickCell::new(&rig, &cell, &spec, &g, poses);
        let before = box_.centers_in_cell();
        let steel: Vec<Point3<f64>> = before.iter().map(|c| c + Vector3::z() * r).collect();
        let mut plan = plan_stir(&cell.part_box, &spec, &g, &steel, 0, 3.0, &[]).unwrap();
        // The sweep starts next to the -x wall, where nothing lies: the descent is not stopped.
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        assert!(
            (plan.entry_tip_mm - plan.tip_height_mm).abs() < 1e-9,
            "{plan:?}"
        );
        assert!((plan.tip_height_mm - r).abs() < 1e-9);
        box_.stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)));
        let after = box_.centers_in_cell();
        let (hx, hy) = (
            0.5 * cell.part_box.inner_size_mm[0],
            0.5 * cell.part_box.inner_size_mm[1],
        );
        for (b, a) in before.iter().zip(&after) {
            assert!(a.x - b.x > 5.0, "pushed along the sweep: {b} -> {a}");
            assert!(
                a.x.abs() < hx && a.y.abs() < hy && a.z > 0.0,
                "in the box: {a}"
            );
        }
        let gap = physics::min_clearance_mm(&spec, cell.render.segments_per_turn, box_.poses());
        assert!(gap > -0.2, "the springs interpenetrate by {gap} mm");
    }

    #[test]
    fn a_force_limited_stir_rides_over_springs_jammed_against_a_wall_without_pressing_them_together()
     {
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let cell = Cell::paper();
        let rig = StereoRig::paper_env_a();
        let frame = CellFrame::new(&rig, &cell.part_box);
        let r = 0.5 * spec.outer_diameter_mm;
        let hx = 0.5 * cell.part_box.inner_size_mm[0];
        let hy = 0.5 * cell.part_box.inner_size_mm[1];
        // Two springs lying along y side by side against the +x wall.
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
        let poses: Vec<SpringPose> = [hx - r - 0.3, hx - 3.0 * r - 0.9]
            .iter()
            .map(|x| physics::to_camera_pose(&frame, &Point3::new(*x, 0.0, r), &q))
            .collect();
        let above = cell.part_box.wall_height_mm + 10.0;
        // The fingers pushed at the springs' mid-height right into the wall.
        let path = |max_force_n| StirPath {
            yaw_rad: 0.0,
            boxes_mm: vec![(
                [0.0, 0.0, 0.5 * g.finger_length_mm],
                [
                    g.finger_thickness_mm,
                    0.5 * g.finger_width_mm,
                    0.5 * g.finger_length_mm,
                ],
            )],
            path_mm: vec![
                Point3::new(hx - 80.0, 0.0, above),
                Point3::new(hx - 80.0, 0.0, r),
                Point3::new(hx - 4.0, 0.0, r),
                Point3::new(hx - 4.0, 0.0, above),
            ],
            speed_mm_s: 100.0,
            max_force_n,
            stall_lag_mm: STALL_LAG_MM,
        };
        let gap = |b: &SimPickCell| {
            physics::min_clearance_mm(&spec, cell.render.segments_per_turn, b.poses())
        };
        let in_box = |b: &SimPickCell| {
            b.centers_in_cell()
                .iter()
                .all(|c| c.x.abs() < hx && c.y.abs() < hy && c.z > 0.0 && c.z < 3.0 * r)
        };
        // Both still lying side by side on the floor.
        let on_floor = |b: &SimPickCell| b.centers_in_cell().iter().all(|c| c.z < 1.5 * r);
        // As hard as it takes: the tool forces the springs through each other or the wall,
        // or squeezes one out of the jam on top of the other.
        let mut hard = SimPickCell::new(&rig, &cell, &spec, &g, poses.clone());
        hard.stir(&path(None)).expect("springs in the box");
        assert!(
            !in_box(&hard) || gap(&hard) < -0.2 || !on_floor(&hard),
            "the jam is real: {:?}, gap {} mm",
            hard.centers_in_cell(),
            gap(&hard)
        );
        // With a force limit the arm rises over the jam instead.
        let mut soft = SimPickCell::new(&rig, &cell, &spec, &g, poses);
        let stats = soft
            .stir(&path(Some(STIR_MAX_FORCE_N)))
            .expect("springs in the box");
        assert!(stats.peak_force_n <= STIR_MAX_FORCE_N + 1e-6, "{stats:?}");
        assert!(
            r + stats.max_lift_mm > 2.0 * r,
            "it rose over their tops: {stats:?}"
        );
        assert!(gap(&soft) > -0.05, "pressed together: {}", gap(&soft));
        assert!(in_box(&soft), "in the box: {:?}", soft.centers_in_cell());
        assert!(
            on_floor(&soft),
            "on the floor: {:?}",
            soft.centers_in_cell()
        );
    }

    #[test]
    fn a_nudge_rolls_a_spring_off_the_wall_it_lies_along_and_makes_it_graspable() {
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let r = 0.5 * spec.outer_diameter_mm;
        let hy = 0.5 * cell.part_box.inner_size_mm[1];
        // Lying along x against the +y wall: no finger fits between it and the wall.
        let (mut box_, planner) = one_lying(0.0, hy - r - 0.3);
        match planner.plan(0) {
            Err(NoGrasp::Blocked { kind, .. }) => assert_eq!(kind, Some(ObstacleKind::Wall)),
            other => panic!("blocked by the wall expected: {other:?}"),
        }
        let target = planner.targets()[0].clone();
        let away = nudge_direction(&cell.part_box, planner.targets(), 0, ObstacleKind::Wall)
            .expect("off the wall");
        assert_eq!(away, [0.0, -1.0, 0.0]);
        let mut plan = plan_nudge(
            &cell.part_box,
            &spec,
            &g,
            &target.center,
            2.0 * r,
            2.0 * r,
            &away,
            3.0,
        )
        .expect("the fingers reach its top");
        // The closed fingers come down on the spring's top and press on it.
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        assert!(
            (plan.entry_tip_mm - 2.0 * r).abs() < 1.0,
            "stopped on the top: {plan:?}"
        );
        plan.press_below_entry(crate::pick::push::NUDGE_PRESS_MM);
        let stats = box_
            .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
            .expect("a spring in the box");
        assert!(!stats.stalled, "{stats:?}");
        let c = box_.centers_in_cell()[0];
        assert!(c.y < hy - r - 5.0, "drawn off the wall: {c}");
        assert!((c.z - r).abs() < 1.0, "still lying on the floor: {c}");
        // Where it lies now, the planner finds a grasp.
        let moved = Target {
            center: c,
            grasp: c,
            ..target
        };
        let again = Planner::new(&cell.part_box, &spec, &g, vec![moved]);
        assert!(again.plan(0).is_ok(), "{:?}", again.plan(0));
    }

    /// An upright spring standing in a corner, touching both walls, leaves no room for a
    /// finger on any side; the palm keeps off the walls only above their tops, so the
    /// closed fingers can still reach its top ring, press on it and draw it out along one
    /// wall, toppling it.
    #[test]
    fn a_nudge_draws_an_upright_spring_out_of_a_corner() {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let r = 0.5 * spec.outer_diameter_mm;
        let half = 0.5 * spec.free_length_mm;
        let (hx, hy) = (
            0.5 * cell.part_box.inner_size_mm[0],
            0.5 * cell.part_box.inner_size_mm[1],
        );
        let frame = CellFrame::new(&rig, &cell.part_box);
        let center = Point3::new(hx - r - 0.3, -(hy - r - 0.3), half);
        let pose = physics::to_camera_pose(&frame, &center, &UnitQuaternion::identity());
        let mut box_ = SimPickCell::new(&rig, &cell, &spec, &g, vec![pose]);
        let target = Target {
            detection: 0,
            center,
            axis: Vector3::z(),
            grasp: center + Vector3::z() * (half - 8.0),
            mode: GraspMode::EndFace,
            theta_deg: 90.0,
        };
        let planner = Planner::new(&cell.part_box, &spec, &g, vec![target.clone()]);
        match planner.plan(0) {
            Err(NoGrasp::Blocked { kind, .. }) => assert_eq!(kind, Some(ObstacleKind::Wall)),
            other => panic!("blocked by a wall expected: {other:?}"),
        }
        let away =
            nudge_direction(&cell.part_box, planner.targets(), 0, ObstacleKind::Wall).unwrap();
        // With the palm's reach below the walls' tops, no press point fits.
        assert!(
            plan_nudge(
                &cell.part_box,
                &spec,
                &g,
                &center,
                2.0 * half,
                2.0 * r,
                &away,
                3.0
            )
            .is_none()
        );
        let entry = |p: &StirPlan| box_.entry_tip_mm(p);
        let plan =
            plan_nudge_of(&cell.part_box, &spec, &g, &target, &away, &entry).expect("a nudge fits");
        assert!(
            (plan.entry_tip_mm - 2.0 * half).abs() < 1.0,
            "stopped on the top face: {plan:?}"
        );
        // It presses on the ring on the side it is drawn toward, the palm over the wall.
        assert!((plan.start_mm[0] - (center.x - spec.coil_radius_mm())).abs() < 1e-9);
        let stats = box_
            .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
            .expect("a spring in the box");
        assert!(!stats.stalled, "{stats:?}");
        let c = box_.centers_in_cell()[0];
        assert!(
            hx - c.x > 20.0,
            "drawn out of the corner along the wall: {c} ({stats:?})"
        );
        // Toppled, it lies on the floor, where nudges and grasps of lying springs take over.
        assert!((c.z - r).abs() < 1.0, "lying on the floor: {c}");
    }

    /// A lying spring at `c` (cell frame) along `axis`, as a detection that knows it exactly.
    fn lying_target(c: Point3<f64>, axis: Vector3<f64>, detection: usize) -> Target {
        Target {
            detection,
            center: c,
            axis,
            grasp: c,
            mode: GraspMode::Center,
            theta_deg: 0.0,
        }
    }

    /// A cell with two springs lying at `centers` (cell frame) along `axis`, and their exact
    /// detections.
    fn lying_pair(centers: &[Point3<f64>; 2], axis: Vector3<f64>) -> (SimPickCell, Vec<Target>) {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let frame = CellFrame::new(&rig, &cell.part_box);
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &axis).expect("a turn");
        let poses = centers
            .iter()
            .map(|c| physics::to_camera_pose(&frame, c, &q))
            .collect();
        let g = GripperConfig::default();
        let box_ = SimPickCell::new(&rig, &cell, &SpringSpec::paper(), &g, poses);
        let targets = (0..2).map(|i| lying_target(centers[i], axis, i)).collect();
        (box_, targets)
    }

    #[test]
    fn a_touching_pair_is_nudged_apart_sideways() {
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let r = 0.5 * spec.outer_diameter_mm;
        let hy = 0.5 * cell.part_box.inner_size_mm[1];
        // Side by side along y, 0.5 mm of air between the coils, their -y ends 14 mm from
        // the wall (the end of run 1 of the trial's pile 6): no finger fits between them.
        let axis = Vector3::y();
        let y = -hy + 14.0 + 0.5 * spec.free_length_mm;
        let centers = [
            Point3::new(29.0, y, r),
            Point3::new(29.0 + 2.0 * r + 0.5, y, r),
        ];
        let (mut box_, targets) = lying_pair(&centers, axis);
        let target = |c: Point3<f64>, detection| lying_target(c, axis, detection);
        let planner = Planner::new(&cell.part_box, &spec, &g, targets.clone());
        assert!(planner.plan(0).is_err() && planner.plan(1).is_err());
        let away =
            nudge_direction(&cell.part_box, &targets, 0, ObstacleKind::Spring(1)).expect("away");
        assert_eq!(away, [-1.0, 0.0, 0.0]);
        let mut plan = plan_nudge(
            &cell.part_box,
            &spec,
            &g,
            &centers[0],
            2.0 * r,
            2.0 * r,
            &away,
            3.0,
        )
        .expect("the fingers reach its top");
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        plan.press_below_entry(crate::pick::push::NUDGE_PRESS_MM);
        let stats = box_
            .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
            .expect("springs in the box");
        assert!(!stats.stalled, "{stats:?}");
        let now = box_.centers_in_cell();
        assert!(now[0].x < centers[0].x - 6.0, "drawn off: {}", now[0]);
        assert!(
            (now[1] - centers[1]).norm() < 3.0,
            "the other stays: {}",
            now[1]
        );
        let after = Planner::new(
            &cell.part_box,
            &spec,
            &g,
            vec![target(now[0], 0), target(now[1], 1)],
        );
        let plan = after.plan(0).expect("a grasp between them now");
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.result, Ok(0), "{:?}", j.hit);
    }

    #[test]
    fn a_slide_pushes_one_of_two_touching_springs_out_from_beside_the_other() {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let frame = CellFrame::new(&rig, &cell.part_box);
        let r = 0.5 * spec.outer_diameter_mm;
        // Side by side along a diagonal (30 deg from x), 0.5 mm of air between the coils:
        // no finger fits between them, and neither can be grasped.
        let yaw = 30f64.to_radians();
        let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let across = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
        let centers = [
            Point3::new(0.0, -10.0, r),
            Point3::new(0.0, -10.0, r) + across * (2.0 * r + 0.5),
        ];
        let (mut box_, targets) = lying_pair(&centers, axis);
        let target = |c: Point3<f64>, detection| lying_target(c, axis, detection);
        let planner = Planner::new(&cell.part_box, &spec, &g, targets.clone());
        for i in 0..2 {
            match planner.plan(i) {
                Err(NoGrasp::Blocked { kind, .. }) => {
                    assert_eq!(kind, Some(ObstacleKind::Spring(1 - i)));
                }
                other => panic!("blocked by the other expected: {other:?}"),
            }
        }
        // Level pair: toward the farther wall along the axis.
        let sense = slide_sense(&cell.part_box, &spec, &targets, 0, 1).expect("a pair to slide");
        let mut plan = plan_slide(
            &cell.part_box,
            &spec,
            &g,
            &centers[0],
            &axis,
            sense,
            3.0,
            3.0,
        )
        .expect("room beyond the end");
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        assert!(
            plan.entry_tip_mm <= plan.tip_height_mm + 0.1,
            "nothing where the fingers come down: {plan:?}"
        );
        let stats = box_
            .stir(&plan.path(&g, &cell.part_box, 100.0, Some(STIR_MAX_FORCE_N)))
            .expect("springs in the box");
        assert!(!stats.stalled, "{stats:?}");
        let now = box_.centers_in_cell();
        let moved = now[0] - centers[0];
        let along = moved.dot(&axis) * sense;
        assert!(along > 12.0, "slid {along:.1} mm along its axis: {moved}");
        assert!(moved.dot(&across).abs() < 3.0, "kept beside: {moved}");
        assert!(
            (now[1] - centers[1]).norm() < 3.0,
            "the other stays: {}",
            now[1]
        );
        // Staggered now, the slid one can be grasped at its free end.
        let (_, turn) = cell_pose(&frame, &box_.poses()[0]);
        let axis_now = turn * Vector3::z();
        let after = Planner::new(
            &cell.part_box,
            &spec,
            &g,
            vec![
                Target {
                    axis: axis_now,
                    ..target(now[0], 0)
                },
                target(now[1], 1),
            ],
        );
        let plan = after.plan(0).expect("a grasp beside the free end");
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.result, Ok(0), "{:?}", j.hit);
        // Steep springs are not slid, nor springs that only cross.
        let mut steep = targets.clone();
        steep[0].theta_deg = 40.0;
        assert_eq!(slide_sense(&cell.part_box, &spec, &steep, 0, 1), None);
        let mut crossing = targets;
        crossing[1].axis = across;
        assert_eq!(slide_sense(&cell.part_box, &spec, &crossing, 0, 1), None);
    }

    #[test]
    fn robot_poses_round_trip_to_the_tool_frame() {
        let (box_, planner) = one_lying(10.0, -20.0);
        let plan = planner.plan(0).unwrap();
        let pose = box_.robot_pose(&plan.frame, &plan.frame.grasp);
        let back = box_.tool_frame(&pose);
        assert!((back.grasp - plan.frame.grasp).norm() < 1e-9);
        assert!((back.approach - plan.frame.approach).norm() < 1e-9);
        assert!((back.closing - plan.frame.closing).norm() < 1e-9);
        assert!(pose.c_deg.abs() <= 90.0 + 1e-9, "{pose}");
    }
}

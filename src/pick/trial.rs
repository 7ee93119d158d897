//! The paper's bin-picking experiment in the simulated cell: pour a pile, then cycle render,
//! detect, plan, pick with the simulated arm (through the safety limits), until the box is
//! empty, nothing feasible is left or too many picks in a row failed.
//!
//! [`SimPickCell`] is the cell the simulated arm acts on. When the gripper closes it judges
//! the pick against the true poses: the open gripper's swept volume on the way down must not
//! touch the box or a spring other than the one it holds, and the fingers must close on a
//! spring (its axis between the fingers, above the fingertips, across the closing direction).
//! A held spring leaves the box; a failed pick disturbs what the fingers touched; the pile
//! re-settles either way.

use super::geometry::{
    GripperPart, ObstacleKind, Placed, RobotFromCell, ToolFrame, box_obstacles, clearance,
    swept_gripper,
};
use super::gripper::GripperConfig;
pub use super::plan::ObstacleModel;
use super::plan::Target;
use super::plan::{
    DenseSurface, GraspPlan, NoGrasp, Planner, SurfaceEvidence, highlight_points, resting,
    targets_in_cell,
};
use super::stir::{StirPlan, SweepLine, plan_nudge, plan_slide, plan_stir, room_along_mm};
use crate::calib::StereoRig;
use crate::params::{Params, SpringSpec};
use crate::robot::melfa::{MelfaClient, MelfaConfig};
use crate::robot::sim::{SimArm, SimArmConfig};
use crate::robot::{Driver, Gripper, Pose, RobotError, SafeDriver, Safety};
use crate::sim::cell::Cell;
use crate::sim::physics::{self, PourSettings, StirPath, cell_pose};
use crate::sim::render::{CellFrame, Scene, SpringPose, render_pair};
use crate::vision::{Pipeline, VisionError};
use image::GrayImage;
use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rapier3d::parry::shape::SharedShape;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// Why a pick failed (or a spring was left).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// A finger or the palm hit the box (wall or floor) on the way down.
    BoxWall,
    /// A finger or the palm hit another spring on the way down.
    Neighbour,
    /// The fingers closed on no spring, or landed on the one they were meant to hold.
    MissedGrasp,
    /// A pose of the pick was outside the safety limits; nothing moved.
    OutsideLimits,
    /// Left in the box at the end without being detected.
    NotDetected,
}

impl Cause {
    /// The cause of a gripper meeting `kind` on the way down.
    #[must_use]
    pub fn of_collision(kind: ObstacleKind) -> Self {
        match kind {
            ObstacleKind::Floor | ObstacleKind::Wall => Self::BoxWall,
            ObstacleKind::Spring(_)
            | ObstacleKind::Seen
            | ObstacleKind::Surface
            | ObstacleKind::Felt => Self::Neighbour,
        }
    }

    /// The name used in reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::BoxWall => "box wall",
            Self::Neighbour => "neighbour",
            Self::MissedGrasp => "missed grasp",
            Self::OutsideLimits => "outside limits",
            Self::NotDetected => "not detected",
        }
    }
}

/// What the cell made of a closing gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// The spring held (index into the cell's current springs), or why nothing is held.
    pub result: Result<usize, (Cause, String)>,
    /// Springs the gripper touched on the way down (indices into the current springs).
    pub touched: Vec<usize>,
    /// The spring a collision was with (index into the current springs), if one was.
    pub hit: Option<usize>,
    /// The gripper closed fully: nothing between the fingers (what the arm itself can tell,
    /// from the fingers' stroke).
    pub closed_empty: bool,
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
            frame: CellFrame::new(rig, cell),
            wire: physics::wire_shape(spec, cell.render.segments_per_turn),
            poses,
            ids,
            settle: PourSettings::default(),
            robot_from_cell: RobotFromCell::simulated(),
        }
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
        let mut obstacles = box_obstacles(&self.cell);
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
            let (part, kind) = what.map_or(
                (super::geometry::GripperPart::Palm, ObstacleKind::Wall),
                |w| w,
            );
            Err((
                Cause::of_collision(kind),
                format!("{part:?} hit the {} on the way down", self.name_of(kind)),
            ))
        } else {
            match held {
                None => Err((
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
                )),
                Some((j, _)) if touched.contains(&j) => Err((
                    Cause::MissedGrasp,
                    format!("a finger landed on spring {}", self.ids[j]),
                )),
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
                result: Err((
                    Cause::of_collision(kind),
                    format!(
                        "{part:?} stopped on the {} {short:.1} mm above the grasp",
                        self.name_of(kind)
                    ),
                )),
                touched: Vec::new(),
                hit,
                closed_empty: false,
            };
        }
        let mut judgement = self.judge(stopped_at, opening_mm, (travel_mm - short).max(0.0));
        if let (Ok(held), Some(k)) = (&judgement.result, hit)
            && *held == k
        {
            judgement.result = Err((
                Cause::MissedGrasp,
                format!("a finger landed on spring {}", self.ids[k]),
            ));
        }
        judgement.hit = judgement.hit.or(hit);
        judgement
    }

    /// The tool frame of the closed gripper with its fingertips at `tip`, the fingers closing
    /// along `closing` (horizontal), approach straight down.
    fn stir_frame(&self, tip: &Point3<f64>, closing: &Vector3<f64>) -> Option<ToolFrame> {
        let tcp = tip + Vector3::z() * self.gripper.tip_depth_mm;
        ToolFrame::new(tcp, *closing, -Vector3::z())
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
    pub fn touch_off_axis_height_mm(
        &self,
        target: &super::plan::Target,
    ) -> Result<f64, TouchOffMiss> {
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
    pub fn disturb(&mut self, which: &[usize], rng: &mut impl Rng) {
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

/// The default force limit of a stir, N: some four hundred times what it takes to slide one
/// spring over steel (12 g, friction 0.4: 0.05 N), so entangled rows of springs move. In the
/// simulated cell it leaves the wires apart (seed 1, eight sweeps: gaps of -0.01 to -0.03 mm,
/// as poured); 40 N pressed two wires 0.98 mm into each other.
pub const STIR_MAX_FORCE_N: f64 = 20.0;

/// How many stirs in a row a run makes before it ends when nothing detected can be
/// grasped. Three ended runs with 8-22 springs left in a dense, low pile where each sweep
/// changed the pile but freed nothing yet (`docs/accuracy.md`, 2026-12-15); six did not.
pub const DEFAULT_MAX_STIRS: usize = 6;

/// Settings of a trial.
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

impl Default for TrialOptions {
    fn default() -> Self {
        Self {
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
        }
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

/// How an attempt ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "result")]
pub enum Outcome {
    /// The spring left the box in the gripper.
    Picked {
        /// Its index in the poured pile.
        spring: usize,
    },
    /// It did not.
    Failed {
        /// Why.
        cause: Cause,
        /// What happened, in words.
        detail: String,
    },
}

/// One pick attempt.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Attempt {
    /// Springs in the box before it.
    pub springs_in_box: usize,
    /// Springs detected in that cycle.
    pub detected: usize,
    /// Detections skipped as blocked before this one was planned.
    pub blocked: usize,
    /// The detection picked (position in pick order).
    pub detection: usize,
    /// The obstacle model the approach was planned with.
    pub model: ObstacleModel,
    /// Grasp point, cell frame, mm.
    pub grasp_mm: [f64; 3],
    /// Tilt of the approach from vertical, degrees.
    pub tilt_deg: f64,
    /// Planned clearance, mm (None without collision check).
    pub clearance_mm: Option<f64>,
    /// The detection's confidence (share of its highlights paired, times the template
    /// score).
    pub confidence: f64,
    /// Whether the detection could rest where it was seen ([`resting`]): on the floor or on
    /// steel under it.
    pub resting: bool,
    /// What the dense surface said of the detection (`None` without it).
    pub surface: Option<SurfaceEvidence>,
    /// How it ended.
    pub outcome: Outcome,
    /// What the cycle took.
    pub times: CycleTimes,
}

/// One stir of the pile.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StirRecord {
    /// Pick attempts made in the run before it.
    pub after_attempts: usize,
    /// Springs in the box.
    pub springs_in_box: usize,
    /// Springs detected in the image that led to it.
    pub detected: usize,
    /// Why: nothing feasible, or failed picks in a row.
    pub why: String,
    /// The sweep.
    pub plan: StirPlan,
    /// Simulated motion time, s.
    pub motion_s: f64,
    /// Wall-clock time of the physics (push and re-settle), s.
    pub physics_s: f64,
    /// Smallest gap between two springs' wires after it, mm (negative: they interpenetrate;
    /// a check on the physics, as for the poured pile).
    pub pile_clearance_mm: f64,
    /// How far along its path the gripper got, mm (from above the walls, down, across, up).
    pub swept_mm: f64,
    /// Whether the sweep stopped on a jam (the force limit) before its end.
    pub stalled: bool,
    /// The largest force the gripper pushed with, N.
    pub peak_force_n: f64,
    /// The most the gripper rose over its path where the pile held it back, mm.
    pub max_lift_mm: f64,
}

/// One run: a pile emptied as far as it goes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// Seed of the pile.
    pub seed: u64,
    /// Springs poured.
    pub springs: usize,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// Every stir, in order.
    pub stirs: Vec<StirRecord>,
    /// Springs picked.
    pub picked: usize,
    /// Springs left in the box.
    pub left: usize,
    /// Of those, not detected in the last image.
    pub left_not_detected: usize,
    /// Where the springs left lie (the simulation's truth), so a run that did not empty the
    /// box can be looked into.
    pub left_springs: Vec<LeftSpring>,
    /// Why the run ended.
    pub end: String,
    /// Wall-clock time of pouring the pile, s.
    pub pour_s: f64,
}

impl RunReport {
    /// Failed attempts by cause, and `not_detected` for springs left undetected.
    #[must_use]
    pub fn failures(&self) -> BTreeMap<Cause, usize> {
        let mut out = BTreeMap::new();
        for a in &self.attempts {
            if let Outcome::Failed { cause, .. } = &a.outcome {
                *out.entry(*cause).or_insert(0) += 1;
            }
        }
        if self.left_not_detected > 0 {
            out.insert(Cause::NotDetected, self.left_not_detected);
        }
        out
    }
}

/// A spring left in the box at the end of a run, as the simulation knows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeftSpring {
    /// Its number in the poured pile.
    pub id: usize,
    /// Centre, cell frame (box floor centre, z up), mm.
    pub center_mm: [f64; 3],
    /// Inclination of its axis from the floor, deg.
    pub theta_deg: f64,
    /// Distance from its centre to the nearest wall, mm.
    pub wall_distance_mm: f64,
    /// Whether the last detection found it (a detected centre within a coil radius).
    pub detected: bool,
}

/// Times of one cycle (or their means over many), s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CycleTimes {
    /// Rendering the stereo pair (wall clock).
    pub render_s: f64,
    /// Detection (wall clock).
    pub detect_s: f64,
    /// Planning (wall clock).
    pub plan_s: f64,
    /// Arm motion and gripper (simulated).
    pub motion_s: f64,
    /// Re-settling the pile (wall clock, simulation only).
    pub settle_s: f64,
}

/// A whole trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialReport {
    /// Whether approaches were checked for collisions.
    pub collision_check: bool,
    /// Springs per run.
    pub springs: usize,
    /// The runs.
    pub runs: Vec<RunReport>,
    /// Picked / attempts over all runs.
    pub per_trial_success: f64,
    /// Picked / springs poured over all runs.
    pub per_spring_success: f64,
    /// Failures by cause over all runs.
    pub failures: BTreeMap<Cause, usize>,
    /// Mean time per attempt.
    pub cycle: CycleTimes,
    /// Stirs over all runs.
    pub stirs: usize,
    /// Mean simulated motion time of a stir, s.
    pub stir_motion_s: f64,
}

impl TrialReport {
    /// Sums the runs up.
    #[must_use]
    pub fn of(runs: Vec<RunReport>, springs: usize, collision_check: bool) -> Self {
        let attempts: Vec<&Attempt> = runs.iter().flat_map(|r| &r.attempts).collect();
        let picked: usize = runs.iter().map(|r| r.picked).sum();
        let poured: usize = runs.iter().map(|r| r.springs).sum();
        let mut failures = BTreeMap::new();
        for r in &runs {
            for (c, n) in r.failures() {
                *failures.entry(c).or_insert(0) += n;
            }
        }
        let n = attempts.len().max(1) as f64;
        let mean =
            |f: fn(&CycleTimes) -> f64| attempts.iter().map(|a| f(&a.times)).sum::<f64>() / n;
        let stirs: Vec<&StirRecord> = runs.iter().flat_map(|r| &r.stirs).collect();
        let stir_motion_s =
            stirs.iter().map(|s| s.motion_s).sum::<f64>() / stirs.len().max(1) as f64;
        Self {
            collision_check,
            springs,
            stirs: stirs.len(),
            stir_motion_s,
            per_trial_success: picked as f64 / attempts.len().max(1) as f64,
            per_spring_success: picked as f64 / poured.max(1) as f64,
            failures,
            cycle: CycleTimes {
                render_s: mean(|a| a.render_s),
                detect_s: mean(|a| a.detect_s),
                plan_s: mean(|a| a.plan_s),
                motion_s: mean(|a| a.motion_s),
                settle_s: mean(|a| a.settle_s),
            },
            runs,
        }
    }

    /// A text table for the terminal.
    #[must_use]
    pub fn table(&self) -> String {
        let mut s = format!(
            "collision check: {}\n{:>4} {:>6} {:>8} {:>6} {:>7} {:>5} {:>10}  end\n",
            if self.collision_check {
                "on"
            } else {
                "off (the paper's grasp)"
            },
            "run",
            "seed",
            "attempts",
            "stirs",
            "picked",
            "left",
            "undetected"
        );
        for (k, r) in self.runs.iter().enumerate() {
            s.push_str(&format!(
                "{:>4} {:>6} {:>8} {:>6} {:>7} {:>5} {:>10}  {}\n",
                k + 1,
                r.seed,
                r.attempts.len(),
                r.stirs.len(),
                r.picked,
                r.left,
                r.left_not_detected,
                r.end
            ));
            for l in &r.left_springs {
                s.push_str(&format!(
                    "{:>11} left: spring {} at ({:.0}, {:.0}, {:.0}) mm, theta {:.0} deg, {:.0} mm \
                     from a wall, {}\n",
                    "",
                    l.id,
                    l.center_mm[0],
                    l.center_mm[1],
                    l.center_mm[2],
                    l.theta_deg,
                    l.wall_distance_mm,
                    if l.detected {
                        "detected"
                    } else {
                        "not detected"
                    }
                ));
            }
        }
        s.push_str(&format!(
            "per-trial success {:.1} %   per-spring success {:.1} %\nfailures:",
            100.0 * self.per_trial_success,
            100.0 * self.per_spring_success
        ));
        if self.failures.is_empty() {
            s.push_str(" none");
        }
        for (c, n) in &self.failures {
            s.push_str(&format!(" {} {n};", c.name()));
        }
        let c = &self.cycle;
        s.push_str(&format!(
            "\ncycle (mean per attempt): render {:.2} s, detection {:.2} s, planning {:.3} s, \
             motion {:.2} s (simulated); re-settling {:.2} s (simulation only)\n",
            c.render_s, c.detect_s, c.plan_s, c.motion_s, c.settle_s
        ));
        if self.stirs > 0 {
            s.push_str(&format!(
                "stirs: {} (motion {:.2} s each, simulated)\n",
                self.stirs, self.stir_motion_s
            ));
        }
        s
    }
}

/// What a cycle decided, and how it went.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Decision<'a> {
    /// A pick attempt.
    Pick(&'a Attempt),
    /// A stir of the pile, when nothing could be grasped.
    Stir(&'a StirRecord),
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
    pub detections: &'a crate::vision::output::Detections,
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
    /// The safety limits of the simulated cell are invalid.
    #[error("safety limits: {0}")]
    Safety(#[from] crate::params::FieldError),
    /// A cycle could not be recorded.
    #[error("recording: {0}")]
    Record(#[from] super::session::SessionError),
}

/// The arm a trial picks with, behind the safety limits set up around the cell's box.
struct TrialRobot {
    driver: Box<dyn Driver>,
    safety: Safety,
    /// The in-process simulated arm, whose speed model gives the motion times; `None` for a
    /// controller over the network (its moves are timed on the wall clock).
    sim: Option<Arc<SimArm>>,
}

impl TrialRobot {
    fn new(cell: &Cell, offset: &Vector3<f64>, options: &TrialOptions) -> Result<Self, TrialError> {
        let b = &cell.part_box;
        let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
        let safety = Safety {
            workspace_min_mm: [offset.x - hx - 150.0, offset.y - hy - 300.0, 0.0],
            workspace_max_mm: [offset.x + hx + 150.0, offset.y + hy + 300.0, 500.0],
            max_override_percent: 100.0,
            ..Safety::default()
        };
        let (driver, sim): (Box<dyn Driver>, Option<Arc<SimArm>>) = match &options.robot_address {
            None => {
                let home = Pose::new(offset.x, offset.y, 400.0, 180.0, 0.0, 0.0);
                let arm = Arc::new(SimArm::new(SimArmConfig {
                    time_scale: 0.0,
                    home,
                    ..SimArmConfig::default()
                }));
                (
                    Box::new(SafeDriver::new(Arc::clone(&arm), safety.clone())?),
                    Some(arm),
                )
            }
            Some(addr) => (
                Box::new(SafeDriver::new(
                    MelfaClient::new(MelfaConfig {
                        addr: addr.clone(),
                        ..MelfaConfig::default()
                    }),
                    safety.clone(),
                )?),
                None,
            ),
        };
        driver.connect()?;
        driver.set_servo(true)?;
        driver.set_override(options.override_percent)?;
        Ok(Self {
            driver,
            safety,
            sim,
        })
    }

    /// Moves (joint or linear) and returns the motion time, s.
    fn go(&self, target: &Pose, linear: bool) -> Result<f64, TrialError> {
        let predicted = self.sim.as_ref().map(|a| a.move_duration_s(target));
        let t = Instant::now();
        if linear {
            self.driver.move_linear(target)?;
        } else {
            self.driver.move_joint(target)?;
        }
        Ok(predicted.unwrap_or_else(|| t.elapsed().as_secs_f64()))
    }

    /// Where the tool is, as the arm reports it.
    fn pose(&self) -> Result<Pose, TrialError> {
        Ok(self.driver.state()?.pose)
    }
}

/// Runs one pile of the trial.
///
/// # Errors
/// [`TrialError`] when detection fails or the simulated arm refuses a valid request.
pub fn run_once(
    rig: &StereoRig,
    cell: &Cell,
    params: &Params,
    options: &TrialOptions,
    seed: u64,
    mut progress: impl FnMut(&CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<RunReport, TrialError> {
    let pipeline = Pipeline::new(rig, params.clone())?;
    let t0 = Instant::now();
    let (poses, _) = physics::pour(
        rig,
        cell,
        &params.spring,
        options.springs,
        seed,
        &PourSettings::default(),
    );
    let pour_s = t0.elapsed().as_secs_f64();
    let mut box_ = SimPickCell::new(rig, cell, &params.spring, &params.gripper, poses);
    let frame = CellFrame::new(rig, cell);
    let offset = box_.robot_from_cell.translation_mm;
    let robot = TrialRobot::new(cell, &offset, options)?;
    let b = &cell.part_box;
    let drop = Pose::new(
        offset.x,
        offset.y + 0.5 * b.inner_size_mm[1] + 150.0,
        250.0,
        180.0,
        0.0,
        0.0,
    );
    let g = &params.gripper;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x5eed);
    let mut attempts = Vec::new();
    let mut failed_grasps: Vec<Point3<f64>> = Vec::new();
    // Grasps that closed on nothing: phantoms of the detector, which a stir seldom moves.
    let mut empty_grasps: Vec<Point3<f64>> = Vec::new();
    // Where guarded descents touched steel the cameras did not show, until the pile is
    // stirred: the planner keeps the fingers away from the body under each.
    let mut felt: Vec<Point3<f64>> = Vec::new();
    let mut consecutive = 0usize;
    let max_attempts = 3 * options.springs + 10;
    let mut last_targets = Vec::new();
    let mut stirs: Vec<StirRecord> = Vec::new();
    let mut stirs_in_a_row = 0usize;
    // The lines swept since the last pick that held: sweeping one again finds the pile as
    // the last sweep left it.
    let mut swept: Vec<SweepLine> = Vec::new();
    // Where springs were nudged since the last pick that held.
    let mut nudged: Vec<Point3<f64>> = Vec::new();
    let end = loop {
        if box_.is_empty() {
            break "box empty".to_owned();
        }
        if attempts.len() >= max_attempts {
            break format!("{max_attempts} attempts");
        }
        let t = Instant::now();
        let (left, right) = box_.render(seed * 1000 + (attempts.len() + stirs.len()) as u64);
        let render_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let output = pipeline.run_full(&left, &right)?;
        let targets = targets_in_cell(&output.detections, pipeline.rig(), &frame);
        // The dense surface: what it says of each detection, and the steel of it that no
        // detection it bears out explains (the planner's obstacles).
        let dense = if options.collision_check && options.highlight_points && options.dense_surface
        {
            Some(DenseSurface::measure(
                &output,
                pipeline.rig(),
                &frame,
                cell,
                &params.spring,
            )?)
        } else {
            None
        };
        let (surface, evidence) = dense.as_ref().map_or_else(
            || (Vec::new(), Vec::new()),
            |d| d.judge(cell, &params.spring, &targets),
        );
        let detect_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        last_targets = targets.clone();
        let points = if options.collision_check {
            let points = highlight_points(
                &output,
                pipeline.rig(),
                &frame,
                cell,
                &params.spring,
                params.stereo.max_highlight_row_diff_px,
            );
            // Highlights paired with the wrong partner float where the surface shows what
            // lies behind them.
            match &dense {
                Some(d) => d.borne_out_points(points, &params.spring),
                None => points,
            }
        } else {
            Vec::new()
        };
        // Obstacle models, most cautious first: a tier is used only when nothing is feasible
        // with the one before.
        let tiers = options.tiers(stirs_in_a_row);
        // Pick order: highest first, grasps that failed earlier in the run last, and places
        // that failed `max_tries_per_place` times not at all.
        let grasps: Vec<Point3<f64>> = targets.iter().map(|t| t.grasp).collect();
        let failed: Vec<Point3<f64>> = failed_grasps.iter().chain(&empty_grasps).copied().collect();
        let (mut order, given_up) = pick_order(
            &grasps,
            &failed,
            options.retry_radius_mm,
            options.max_tries_per_place,
        );
        // Whether each detection could rest where it was seen, and its confidence: the pick
        // order uses them, and each attempt records them.
        let rest = resting(&targets, &points, &params.spring);
        // Detections the dense surface shows empty space for are not tried at all.
        let before = order.len();
        order.retain(|&i| !evidence.get(i).is_some_and(SurfaceEvidence::contradicts));
        let not_there = before - order.len();
        let confidences: Vec<f64> = targets
            .iter()
            .map(|t| {
                output
                    .detections
                    .springs
                    .get(t.detection)
                    .map_or(1.0, |s| s.confidence)
            })
            .collect();
        let deferred = if options.collision_check && options.highlight_points {
            // Implausible detections (floating or doubtful) wait while stirring may still
            // bring a better one within reach.
            let defer = stirs_in_a_row < options.max_stirs;
            plausible_first(
                &mut order,
                &rest,
                &confidences,
                defer.then_some(options.min_confidence),
            )
        } else {
            0
        };
        let mut chosen: Option<(GraspPlan, ObstacleModel)> = None;
        let mut blocked = 0;
        // What blocked each detection with the last model tried: "spring", "box wall", ...
        let mut blockers: BTreeMap<String, usize> = BTreeMap::new();
        // Each blocked detection with what blocked it, with the last model tried.
        let mut blocked_by: Vec<(usize, ObstacleKind)> = Vec::new();
        let too_many_failures = consecutive >= options.max_consecutive_failures;
        if !too_many_failures {
            'tiers: for model in &tiers {
                blockers.clear();
                blocked_by.clear();
                let mut planner = Planner::new(cell, &params.spring, g, targets.clone());
                if options.highlight_points
                    && let Some(r) = model.ball_radius_mm(&params.spring)
                {
                    planner = planner.with_points(&points, r);
                }
                if options.collision_check && !felt.is_empty() {
                    planner = planner.with_felt(&felt, 0.5 * params.spring.outer_diameter_mm);
                }
                if model.uses_surface() && !evidence.is_empty() {
                    planner = planner.with_surface(&surface, &evidence);
                }
                blocked = 0;
                for &i in &order {
                    let plan = if *model == ObstacleModel::Unchecked {
                        planner.paper_grasp(i)
                    } else {
                        planner.plan(i)
                    };
                    match plan {
                        Ok(p) => {
                            chosen = Some((p, *model));
                            break 'tiers;
                        }
                        Err(e) => {
                            blocked += 1;
                            if let NoGrasp::Blocked { kind: Some(k), .. } = &e {
                                blocked_by.push((i, *k));
                            }
                            let what = match e {
                                NoGrasp::Blocked { closest, .. }
                                    if closest.starts_with("spring") =>
                                {
                                    "a detected spring".to_owned()
                                }
                                NoGrasp::Blocked { closest, .. } => closest,
                                NoGrasp::OutsideBox { .. } => "outside the box".to_owned(),
                                other => other.to_string(),
                            };
                            *blockers.entry(what).or_insert(0) += 1;
                        }
                    }
                }
            }
        }
        let plan_s = t.elapsed().as_secs_f64();
        let Some((plan, model)) = chosen else {
            let by: Vec<String> = blockers.iter().map(|(k, n)| format!("{k} {n}")).collect();
            let by = by.join(", ");
            let why = if too_many_failures {
                format!("{consecutive} failed picks in a row")
            } else if targets.is_empty() {
                "nothing detected".to_owned()
            } else {
                let closest = if by.is_empty() {
                    String::new()
                } else {
                    format!(" (closest to: {by})")
                };
                let mut why = format!("no feasible grasp among {} detected{closest}", order.len());
                if given_up > 0 {
                    why.push_str(&format!(
                        "; {given_up} more given up after {} failed tries each",
                        options.max_tries_per_place.max(1)
                    ));
                }
                if not_there > 0 {
                    why.push_str(&format!(
                        "; {not_there} not tried: the dense surface was seen through them"
                    ));
                }
                if deferred > 0 {
                    why.push_str(&format!(
                        "; {deferred} implausible (floating or confidence under {}) kept for \
                         after stirring",
                        options.min_confidence
                    ));
                }
                why
            };
            // A detected spring blocked by a wall or a neighbour is nudged away from it,
            // once per place until a pick holds, before the whole pile is stirred: the first
            // blocked detection, highest first, for which a nudge can be planned (one that
            // cannot, such as an upright spring in a corner, does not hold up the others).
            let nudge = if options.collision_check && options.nudge && !too_many_failures {
                blocked_by.iter().find_map(|&(i, kind)| {
                    let t = &targets[i];
                    if nudged.iter().any(|p: &Point3<f64>| {
                        (p.xy() - t.center.xy()).norm() < options.retry_radius_mm
                    }) {
                        return None;
                    }
                    // Lying alongside a neighbour it touches: slid lengthwise out from
                    // beside it, where drawing it sideways only rolls it back.
                    if let ObstacleKind::Spring(j) = kind
                        && let Some(sense) = slide_sense(cell, &params.spring, &targets, i, j)
                    {
                        let plan = slide_plan(&box_, cell, params, t, sense)?;
                        return Some((i, kind, plan, true));
                    }
                    let away = nudge_direction(cell, &targets, i, kind)?;
                    let plan = nudge_plan(&box_, cell, params, t, &away)?;
                    Some((i, kind, plan, false))
                })
            } else {
                None
            };
            let mut record = None;
            if let Some((i, kind, plan, slide)) = nudge {
                nudged.push(targets[i].center);
                let what = match kind {
                    ObstacleKind::Wall => "the box wall".to_owned(),
                    ObstacleKind::Spring(j) => format!("detection {}", targets[j].detection),
                    _ => "what blocks it".to_owned(),
                };
                let d = targets[i].detection;
                let how = if slide {
                    format!("sliding detection {d} along its axis from beside {what}")
                } else {
                    format!("nudging detection {d} away from {what}")
                };
                record = push_along(
                    &mut box_,
                    &robot,
                    cell,
                    params,
                    options,
                    plan,
                    format!("{why}: {how}"),
                    attempts.len(),
                    targets.len(),
                )?;
            }
            // Nothing nudged: the whole pile is stirred.
            let record = match record {
                Some(r) => r,
                None => {
                    if !(options.collision_check && stirs_in_a_row < options.max_stirs) {
                        break why;
                    }
                    // What is known to be steel, the unrecognised highlights and the tops of
                    // the recognised springs, shows where the pile is crowded.
                    let steel: Vec<Point3<f64>> = points
                        .iter()
                        .copied()
                        .chain(targets.iter().map(|t| {
                            t.center + Vector3::z() * (0.5 * params.spring.outer_diameter_mm)
                        }))
                        .collect();
                    let Some(r) = stir_once(
                        &mut box_,
                        &robot,
                        cell,
                        params,
                        options,
                        &steel,
                        stirs.len(),
                        &swept,
                        why.clone(),
                        attempts.len(),
                        targets.len(),
                    )?
                    else {
                        break why;
                    };
                    swept.extend(r.plan.line());
                    stirs_in_a_row += 1;
                    consecutive = 0;
                    nudged.clear();
                    r
                }
            };
            // The pile has changed where the fingers went: places that failed there may
            // hold graspable springs now, and felt steel may have moved. Elsewhere they are
            // kept (a sweep across the other side of the box leaves an unseen spring where
            // it was felt, and the same grasp would stop on it again).
            let reach_mm = 0.5 * params.spring.free_length_mm
                + 0.5 * params.spring.outer_diameter_mm
                + 0.5 * g.finger_width_mm;
            failed_grasps.retain(|p| !record.plan.reaches(p, reach_mm));
            felt.retain(|p| !record.plan.reaches(p, reach_mm));
            let step = progress(&CycleView {
                decision: Decision::Stir(&record),
                left: &left,
                right: &right,
                detections: &output.detections,
            })?;
            stirs.push(record);
            if step == Step::Stop {
                break "stopped".to_owned();
            }
            continue;
        };
        let detected = targets.len();
        let grasp_pose = box_.robot_pose(&plan.frame, &plan.frame.grasp);
        let approach_pose = box_.robot_pose(
            &plan.frame,
            &plan.frame.approach_start(g.approach_distance_mm),
        );
        let lift_pose = grasp_pose.raised(g.lift_height_mm);
        let mut motion_s = 0.0;
        let mut attempt = Attempt {
            springs_in_box: box_.len(),
            detected,
            blocked,
            detection: plan.target,
            model,
            grasp_mm: [plan.frame.grasp.x, plan.frame.grasp.y, plan.frame.grasp.z],
            tilt_deg: plan.frame.tilt_deg(),
            clearance_mm: plan.clearance_mm.is_finite().then_some(plan.clearance_mm),
            confidence: confidences.get(plan.target).copied().unwrap_or(1.0),
            resting: rest.get(plan.target).copied().unwrap_or(true),
            surface: evidence.get(plan.target).copied(),
            outcome: Outcome::Failed {
                cause: Cause::MissedGrasp,
                detail: String::new(),
            },
            times: CycleTimes {
                render_s,
                detect_s,
                plan_s,
                motion_s: 0.0,
                settle_s: 0.0,
            },
        };
        let limits = robot
            .safety
            .check_target(&approach_pose)
            .and_then(|()| robot.safety.check_target(&grasp_pose))
            .and_then(|()| robot.safety.check_target(&lift_pose));
        let mut closed_empty = false;
        let outcome = if let Err(e) = limits {
            Outcome::Failed {
                cause: Cause::OutsideLimits,
                detail: e.to_string(),
            }
        } else {
            robot.driver.set_gripper(Gripper::Open)?;
            motion_s += robot.go(&approach_pose, false)?;
            // A guarded descent stops at the first contact, which the cell knows.
            let contact = if g.guarded_descent {
                box_.first_contact(&plan.frame, plan.opening_mm, g.approach_distance_mm)
            } else {
                None
            };
            let stop_pose = contact.map_or(grasp_pose, |(short, _, _)| {
                box_.robot_pose(
                    &plan.frame,
                    &(plan.frame.grasp - plan.frame.approach * short),
                )
            });
            motion_s += robot.go(&stop_pose, true)?;
            // The cell judges the grasp where the arm really is.
            let stopped_at = box_.tool_frame(&robot.pose()?);
            let closes = contact.is_none_or(|(short, _, _)| short <= g.guard_close_within_mm);
            // The arm felt where it stopped: the bottom of the part that touched.
            if let Some((_, part, kind)) = contact
                && !matches!(kind, ObstacleKind::Floor | ObstacleKind::Wall)
            {
                let x = 0.5 * plan.opening_mm + 0.5 * g.finger_thickness_mm;
                let (x, z) = match part {
                    GripperPart::FingerMinus => (-x, g.tip_depth_mm),
                    GripperPart::FingerPlus => (x, g.tip_depth_mm),
                    GripperPart::Palm => (0.0, g.tip_depth_mm - g.finger_length_mm),
                };
                felt.push(stopped_at.to_cell(x, 0.0, z));
            }
            if closes {
                robot.driver.set_gripper(Gripper::Closed)?;
                motion_s += options.gripper_time_s;
            }
            let judgement = match contact {
                Some(c) => {
                    box_.judge_guarded(&stopped_at, plan.opening_mm, g.approach_distance_mm, c)
                }
                None => box_.judge(&stopped_at, plan.opening_mm, g.approach_distance_mm),
            };
            closed_empty = judgement.closed_empty;
            match judgement.result {
                Ok(j) => {
                    let spring = box_.id(j);
                    motion_s += robot.go(&lift_pose, true)?;
                    box_.remove(j);
                    motion_s += robot.go(&drop, false)?;
                    robot.driver.set_gripper(Gripper::Open)?;
                    motion_s += options.gripper_time_s;
                    Outcome::Picked { spring }
                }
                Err((cause, mut detail)) => {
                    if let Some(j) = judgement.hit {
                        let c = box_.centers_in_cell()[j];
                        let radius = 0.5 * params.spring.outer_diameter_mm;
                        let seen = targets.iter().any(|t| (t.center - c).norm() < radius);
                        detail.push_str(&format!(
                            " ({}, centre {:.0} mm below the grasp)",
                            if seen { "detected" } else { "not detected" },
                            plan.frame.grasp.z - c.z
                        ));
                    }
                    if closes {
                        robot.driver.set_gripper(Gripper::Open)?;
                        motion_s += options.gripper_time_s;
                    }
                    motion_s += robot.go(&approach_pose, true)?;
                    box_.disturb(&judgement.touched, &mut rng);
                    Outcome::Failed { cause, detail }
                }
            }
        };
        match &outcome {
            Outcome::Picked { .. } => {
                consecutive = 0;
                stirs_in_a_row = 0;
                nudged.clear();
                swept.clear();
            }
            Outcome::Failed { .. } => {
                consecutive += 1;
                // A grasp that closed on nothing is not tried again at that place: the same
                // images give the same phantom, and a stir seldom moves what makes it.
                if closed_empty {
                    empty_grasps.extend(std::iter::repeat_n(
                        plan.frame.grasp,
                        options.max_tries_per_place.max(1),
                    ));
                } else {
                    failed_grasps.push(plan.frame.grasp);
                }
            }
        }
        attempt.outcome = outcome;
        attempt.times.motion_s = motion_s;
        attempt.times.settle_s = box_.resettle();
        let step = progress(&CycleView {
            decision: Decision::Pick(&attempt),
            left: &left,
            right: &right,
            detections: &output.detections,
        })?;
        attempts.push(attempt);
        if step == Step::Stop {
            break "stopped".to_owned();
        }
    };
    // Springs left that the last detection did not find (centre within a spring radius).
    let radius = 0.5 * params.spring.outer_diameter_mm;
    let left_springs: Vec<LeftSpring> = box_
        .true_springs()
        .iter()
        .enumerate()
        .map(|(i, (c, axis, _))| LeftSpring {
            id: box_.id(i),
            center_mm: [c.x, c.y, c.z],
            theta_deg: axis.z.abs().clamp(0.0, 1.0).asin().to_degrees(),
            wall_distance_mm: nearest_wall(cell, c).0,
            detected: last_targets.iter().any(|t| (t.center - *c).norm() < radius),
        })
        .collect();
    let left_not_detected = left_springs.iter().filter(|l| !l.detected).count();
    let picked = attempts
        .iter()
        .filter(|a| matches!(a.outcome, Outcome::Picked { .. }))
        .count();
    Ok(RunReport {
        seed,
        springs: options.springs,
        picked,
        left: box_.len(),
        left_not_detected,
        left_springs,
        attempts,
        stirs,
        end,
        pour_s,
    })
}

/// Stirs the pile once ([`plan_stir`], the `k`-th stir of the run, through `steel`, off the
/// lines `swept` since the last pick that held): the
/// arm moves the closed gripper down at the start (guarded: it stops on the first spring),
/// across and up, within the safety limits, and the cell pushes the springs and re-settles.
/// `None` when no sweep fits or one of its poses is outside the limits (nothing moved).
#[allow(clippy::too_many_arguments)]
fn stir_once(
    box_: &mut SimPickCell,
    robot: &TrialRobot,
    cell: &Cell,
    params: &Params,
    options: &TrialOptions,
    steel: &[Point3<f64>],
    k: usize,
    swept: &[SweepLine],
    why: String,
    after_attempts: usize,
    detected: usize,
) -> Result<Option<StirRecord>, TrialError> {
    let g = &params.gripper;
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    // The same line swept either way (stir k and k + 2): from the end where the guarded
    // descent gets lower.
    let mut plan: Option<StirPlan> = None;
    for k in [k, k + 2] {
        if let Some(mut p) = plan_stir(cell, &params.spring, g, steel, k, margin, swept) {
            p.entry_tip_mm = box_.stir_entry_mm(&p);
            if plan
                .as_ref()
                .is_none_or(|b| p.entry_tip_mm < b.entry_tip_mm - 1e-9)
            {
                plan = Some(p);
            }
        }
    }
    let Some(plan) = plan else {
        return Ok(None);
    };
    push_along(
        box_,
        robot,
        cell,
        params,
        options,
        plan,
        why,
        after_attempts,
        detected,
    )
}

/// A nudge of the detected spring `target` (cell frame) along `away` ([`plan_nudge`]): the
/// closed gripper comes down on it, guarded, presses on it and draws it along. `None` when
/// no nudge fits or the descent touched nothing.
fn nudge_plan(
    box_: &SimPickCell,
    cell: &Cell,
    params: &Params,
    target: &Target,
    away: &[f64; 3],
) -> Option<StirPlan> {
    let g = &params.gripper;
    let spec = &params.spring;
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    let r = 0.5 * spec.outer_diameter_mm;
    // The top of the coil's cylinder along the detected axis.
    let up = target.axis.z.abs().min(1.0);
    let top = target.center.z + 0.5 * spec.free_length_mm * up + r * (1.0 - up * up).sqrt();
    // An upright spring's top face is measured: the fingers need not search far below it,
    // and press on its ring (the closed fingers fit inside the coil), on the side it is
    // drawn toward.
    let (press, depth) = if Planner::upright(target) {
        let toward = Vector3::new(away[0], away[1], 0.0) * spec.coil_radius_mm();
        (target.center + toward, UPRIGHT_NUDGE_DEPTH_MM)
    } else {
        (target.center, spec.outer_diameter_mm)
    };
    let mut plan = plan_nudge(cell, spec, g, &press, top, depth, away, margin)?;
    plan.entry_tip_mm = box_.stir_entry_mm(&plan);
    if plan.entry_tip_mm <= plan.tip_height_mm + 0.1 {
        return None;
    }
    plan.press_below_entry(NUDGE_PRESS_MM);
    Some(plan)
}

/// Springs lying this close to parallel (deg, between their axes) and side by side count as
/// a pair to slide apart ([`slide_sense`]).
const SLIDE_MAX_ANGLE_DEG: f64 = 25.0;

/// Whether detection `i` lies alongside detection `j` that blocks its grasp, so that
/// sliding it along its axis would free it, and in which sense of its axis: both lying (under
/// 20 deg), their axes within [`SLIDE_MAX_ANGLE_DEG`], their axes less than a coil diameter
/// and a finger's thickness apart across `i`'s axis, and overlapping along it. The sense
/// moves `i` further out from beside `j` (where they lie level, toward the farther wall).
fn slide_sense(
    cell: &Cell,
    spec: &SpringSpec,
    targets: &[Target],
    i: usize,
    j: usize,
) -> Option<f64> {
    let (a, b) = (targets.get(i)?, targets.get(j)?);
    if a.theta_deg >= 20.0 || b.theta_deg >= 20.0 {
        return None;
    }
    let flat = |v: &Vector3<f64>| nalgebra::Vector2::new(v.x, v.y).try_normalize(1e-9);
    let (ai, aj) = (flat(&a.axis)?, flat(&b.axis)?);
    if ai.dot(&aj).abs() < SLIDE_MAX_ANGLE_DEG.to_radians().cos() {
        return None;
    }
    let d = nalgebra::Vector2::new(b.center.x - a.center.x, b.center.y - a.center.y);
    let along = d.dot(&ai);
    let across = (d - ai * along).norm();
    if across > spec.outer_diameter_mm + 3.0 || along.abs() >= spec.free_length_mm {
        return None;
    }
    if along.abs() > 1.0 {
        return Some(-along.signum());
    }
    // Level: toward the wall farther along the axis.
    let bx = &cell.part_box;
    let (hx, hy) = (0.5 * bx.inner_size_mm[0], 0.5 * bx.inner_size_mm[1]);
    let room = |s: f64| {
        let v = ai * s;
        room_along_mm(a.center.x, v.x, hx).min(room_along_mm(a.center.y, v.y, hy))
    };
    Some(if room(1.0) >= room(-1.0) { 1.0 } else { -1.0 })
}

/// How far beyond a spring's end the closed fingers come down for a slide, mm.
const SLIDE_GAP_MM: f64 = 3.0;

/// A slide of detection `target` along its axis ([`plan_slide`]) in `sense`, or, where the
/// fingers cannot come down beyond that end (a wall, or the guarded descent stops on steel
/// there), in the other. `None` when neither end is free.
fn slide_plan(
    box_: &SimPickCell,
    cell: &Cell,
    params: &Params,
    target: &Target,
    sense: f64,
) -> Option<StirPlan> {
    let g = &params.gripper;
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    [sense, -sense].into_iter().find_map(|s| {
        let mut plan = plan_slide(
            cell,
            &params.spring,
            g,
            &target.center,
            &target.axis,
            s,
            SLIDE_GAP_MM,
            margin,
        )?;
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        // Steel where the fingers come down: pushing from up there would not move the
        // spring's end.
        (plan.entry_tip_mm <= plan.tip_height_mm + 1.0).then_some(plan)
    })
}

/// Which way to nudge detection `i` of `targets` (cell frame) when `blocker` blocks its
/// grasp: off the nearest wall, or away from the neighbouring detection; along the box axis
/// closest to that. `None` for other blockers.
fn nudge_direction(
    cell: &Cell,
    targets: &[Target],
    i: usize,
    blocker: ObstacleKind,
) -> Option<[f64; 3]> {
    let c = targets.get(i)?.center;
    let away = match blocker {
        ObstacleKind::Wall => nearest_wall(cell, &c).1,
        ObstacleKind::Spring(j) => {
            let d = c - targets.get(j)?.center;
            Vector3::new(d.x, d.y, 0.0)
        }
        _ => return None,
    };
    if away.norm() < 1e-9 {
        return None;
    }
    Some(if away.x.abs() >= away.y.abs() {
        [away.x.signum(), 0.0, 0.0]
    } else {
        [0.0, away.y.signum(), 0.0]
    })
}

/// The wall of the box nearest `c` (cell frame): how far `c` is from it, mm, and its inward
/// normal.
fn nearest_wall(cell: &Cell, c: &Point3<f64>) -> (f64, Vector3<f64>) {
    let b = &cell.part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    [
        (hx - c.x, Vector3::new(-1.0, 0.0, 0.0)),
        (c.x + hx, Vector3::new(1.0, 0.0, 0.0)),
        (hy - c.y, Vector3::new(0.0, -1.0, 0.0)),
        (c.y + hy, Vector3::new(0.0, 1.0, 0.0)),
    ]
    .into_iter()
    .min_by(|a, b| a.0.total_cmp(&b.0))
    .unwrap_or((f64::INFINITY, Vector3::zeros()))
}

/// How far below an upright spring's measured top the guarded descent of a nudge may go, mm:
/// more than the face's height error and the press.
const UPRIGHT_NUDGE_DEPTH_MM: f64 = 6.0;

/// How far a nudge presses the closed fingers into the spring under them, mm: the arm's
/// force control then holds them down on it with a few newtons.
const NUDGE_PRESS_MM: f64 = 2.0;

/// Moves the closed gripper along `plan` with the arm and pushes the pile with it in the
/// cell; the record of it. `None` when a pose is outside the limits (nothing moved).
#[allow(clippy::too_many_arguments)]
fn push_along(
    box_: &mut SimPickCell,
    robot: &TrialRobot,
    cell: &Cell,
    params: &Params,
    options: &TrialOptions,
    plan: StirPlan,
    why: String,
    after_attempts: usize,
    detected: usize,
) -> Result<Option<StirRecord>, TrialError> {
    let g = &params.gripper;
    // The arm follows the fingertips' path the physics pushes the pile along.
    let path = plan.path(g, cell, options.stir_speed_mm_s, options.stir_max_force_n);
    let closing = Vector3::from(plan.closing);
    let Some(poses) = path
        .path_mm
        .iter()
        .map(|tip| {
            box_.stir_frame(tip, &closing)
                .map(|f| box_.robot_pose(&f, &f.grasp))
        })
        .collect::<Option<Vec<Pose>>>()
    else {
        return Ok(None);
    };
    if poses.iter().any(|p| robot.safety.check_target(p).is_err()) {
        return Ok(None);
    }
    robot.driver.set_gripper(Gripper::Closed)?;
    let mut motion_s = options.gripper_time_s;
    for (i, p) in poses.iter().enumerate() {
        motion_s += robot.go(p, i > 0)?;
    }
    let stats = box_.stir(&path);
    let pile_clearance_mm =
        physics::min_clearance_mm(&params.spring, cell.render.segments_per_turn, box_.poses());
    Ok(Some(StirRecord {
        pile_clearance_mm,
        after_attempts,
        springs_in_box: box_.len(),
        detected,
        why,
        plan,
        motion_s,
        physics_s: stats.map_or(0.0, |s| s.settle.wall_s),
        swept_mm: stats.map_or(0.0, |s| s.swept_mm),
        stalled: stats.is_some_and(|s| s.stalled),
        peak_force_n: stats.map_or(0.0, |s| s.peak_force_n),
        max_lift_mm: stats.map_or(0.0, |s| s.max_lift_mm),
    }))
}

/// Runs the whole trial: `options.runs` piles, seeds `seed`, `seed + 1`, ...
///
/// # Errors
/// As [`run_once`].
pub fn run(
    rig: &StereoRig,
    cell: &Cell,
    params: &Params,
    options: &TrialOptions,
    mut progress: impl FnMut(usize, &CycleView<'_>) -> Result<Step, TrialError>,
) -> Result<TrialReport, TrialError> {
    let mut runs = Vec::with_capacity(options.runs);
    for k in 0..options.runs {
        let seed = options.seed + k as u64;
        let run = run_once(rig, cell, params, options, seed, |c| progress(k, c))?;
        let stopped = run.end == "stopped";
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

/// Reorders a pick `order` (indices into `resting` and `confidence`, one per detection) so
/// detections that could only float come last, keeping the order otherwise; with
/// `defer_under`, drops the implausible ones, those that could only float and those with a
/// confidence under it (few of their highlights paired), and returns how many it dropped.
/// Most of either are false pairings.
pub fn plausible_first(
    order: &mut Vec<usize>,
    resting: &[bool],
    confidence: &[f64],
    defer_under: Option<f64>,
) -> usize {
    let rests = |i: usize| resting.get(i).copied().unwrap_or(true);
    order.sort_by_key(|&i| !rests(i));
    let Some(min) = defer_under else {
        return 0;
    };
    let before = order.len();
    order.retain(|&i| rests(i) && confidence.get(i).copied().unwrap_or(1.0) >= min);
    before - order.len()
}

/// The order in which to try the detections whose grasp points are `grasps` (already highest
/// first): those near grasps that failed earlier in the run (within `radius_mm`) after the
/// others, fewest failures first; those near `max_tries` or more failures not at all. Returns the
/// order and how many were given up.
#[must_use]
pub fn pick_order(
    grasps: &[Point3<f64>],
    failed: &[Point3<f64>],
    radius_mm: f64,
    max_tries: usize,
) -> (Vec<usize>, usize) {
    let failures_near = |p: &Point3<f64>| {
        failed
            .iter()
            .filter(|f| (*f - p).norm() < radius_mm)
            .count()
    };
    let mut order: Vec<usize> = (0..grasps.len())
        .filter(|&i| failures_near(&grasps[i]) < max_tries.max(1))
        .collect();
    let given_up = grasps.len() - order.len();
    order.sort_by_key(|&i| failures_near(&grasps[i]));
    (order, given_up)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floating_detections_go_last_and_implausible_ones_wait_only_when_told() {
        // Heights order 0..4; 1 floats, 3 is doubtful.
        let resting = [true, false, true, true];
        let confidence = [1.0, 0.9, 0.95, 0.3];
        let mut order = vec![0, 1, 2, 3];
        assert_eq!(plausible_first(&mut order, &resting, &confidence, None), 0);
        assert_eq!(order, vec![0, 2, 3, 1]);
        let mut order = vec![0, 1, 2, 3];
        assert_eq!(
            plausible_first(&mut order, &resting, &confidence, Some(0.5)),
            2
        );
        assert_eq!(order, vec![0, 2]);
    }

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

    #[test]
    fn a_place_that_failed_twice_is_not_tried_again() {
        let p = |x: f64| Point3::new(x, 0.0, 40.0);
        let grasps = [p(0.0), p(30.0), p(60.0)];
        // Nothing failed yet: highest first, as given.
        assert_eq!(pick_order(&grasps, &[], 8.0, 2), (vec![0, 1, 2], 0));
        // One failure 3 mm from the first: it goes last.
        assert_eq!(pick_order(&grasps, &[p(3.0)], 8.0, 2), (vec![1, 2, 0], 0));
        // Two there and one at the third: the first is given up, the third goes last.
        let failed = [p(3.0), p(-2.0), p(61.0)];
        assert_eq!(pick_order(&grasps, &failed, 8.0, 2), (vec![1, 2], 1));
        // Far failures do not count.
        assert_eq!(pick_order(&grasps, &[p(15.0)], 8.0, 2), (vec![0, 1, 2], 0));
    }
    use crate::pick::plan::Target;
    use crate::vision::grasp::GraspMode;

    /// A cell with one spring lying on the floor along x at (x, y), and a planner that knows
    /// it exactly.
    fn one_lying(x: f64, y: f64) -> (SimPickCell, Planner) {
        let rig = StereoRig::paper_env_a();
        let cell = Cell::paper();
        let spec = SpringSpec::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        let frame = CellFrame::new(&rig, &cell);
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
        (box_, Planner::new(&cell, &spec, &g, vec![target]))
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
            matches!(&j.result, Err((Cause::MissedGrasp, d)) if d.contains("landed")),
            "{:?}",
            j.result
        );
        assert_eq!(j.touched, vec![0]);
        // 8 mm too high: the fingertips close above the axis.
        let mut high = plan.frame;
        high.grasp.z += 8.0;
        let j = box_.judge(&high, plan.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(&j.result, Err((Cause::MissedGrasp, d)) if d.contains("no spring")),
            "{:?}",
            j.result
        );
        // Beyond the spring's end along its axis: nothing between the fingers.
        let mut beyond = plan.frame;
        beyond.grasp.x += 25.0;
        let j = box_.judge(&beyond, plan.opening_mm, g.approach_distance_mm);
        assert!(
            matches!(j.result, Err((Cause::MissedGrasp, _))),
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
            matches!(j.result, Err((Cause::BoxWall, _))),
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
        let frame = CellFrame::new(&rig, &cell);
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
                    matches!(&j.result, Err((Cause::Neighbour, d)) if d.contains("stopped")),
                    "{short}: {:?}",
                    j.result
                );
                assert!(j.touched.is_empty(), "a guarded stop pushes nothing");
            }
            // Unguarded, the same descent runs into the neighbour.
            let j = cell.judge(&frame, opening, g.approach_distance_mm);
            assert!(
                matches!(j.result, Err((Cause::Neighbour, _))),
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
        let frame = CellFrame::new(&rig, &cell);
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
        let blind = Planner::new(&cell, &spec, &g, vec![known.clone()]);
        let plan = blind
            .plan(0)
            .expect("without the neighbour the grasp is free");
        let j = box_.judge(&plan.frame, plan.opening_mm, g.approach_distance_mm);
        assert_eq!(j.hit, Some(1), "{:?}", j.result);

        // The surface, measured from the rendered pair, shows the neighbour.
        let (left, right) = box_.render(5);
        let pipeline = Pipeline::new(&rig, Params::simulated_cell().unwrap()).unwrap();
        let output = pipeline.run_full(&left, &right).unwrap();
        let surface = crate::pick::plan::dense_obstacles(
            &output,
            pipeline.rig(),
            &frame,
            &cell,
            &spec,
            std::slice::from_ref(&known),
        )
        .unwrap();
        let on_neighbour = surface
            .iter()
            .filter(|p| (p.y - (2.0 * r + 4.0)).abs() <= r + 1.0 && p.x.abs() <= 18.0)
            .count();
        assert!(on_neighbour >= 20, "{on_neighbour} of {}", surface.len());
        let seeing = Planner::new(&cell, &spec, &g, vec![known])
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
        let frame = CellFrame::new(&rig, &cell);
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
        let frame = CellFrame::new(&rig, &cell);
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::y()).unwrap();
        let poses: Vec<SpringPose> = [-20.0, 25.0]
            .iter()
            .map(|x| physics::to_camera_pose(&frame, &Point3::new(*x, 0.0, r), &q))
            .collect();
        let mut box_ = SimPickCell::new(&rig, &cell, &spec, &g, poses);
        let before = box_.centers_in_cell();
        let steel: Vec<Point3<f64>> = before.iter().map(|c| c + Vector3::z() * r).collect();
        let mut plan = plan_stir(&cell, &spec, &g, &steel, 0, 3.0, &[]).unwrap();
        // The sweep starts next to the -x wall, where nothing lies: the descent is not stopped.
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        assert!(
            (plan.entry_tip_mm - plan.tip_height_mm).abs() < 1e-9,
            "{plan:?}"
        );
        assert!((plan.tip_height_mm - r).abs() < 1e-9);
        box_.stir(&plan.path(&g, &cell, 100.0, Some(STIR_MAX_FORCE_N)));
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
        let frame = CellFrame::new(&rig, &cell);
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
            stall_lag_mm: crate::pick::stir::STALL_LAG_MM,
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
        let away =
            nudge_direction(&cell, planner.targets(), 0, ObstacleKind::Wall).expect("off the wall");
        assert_eq!(away, [0.0, -1.0, 0.0]);
        let mut plan = plan_nudge(
            &cell,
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
        plan.press_below_entry(NUDGE_PRESS_MM);
        let stats = box_
            .stir(&plan.path(&g, &cell, 100.0, Some(STIR_MAX_FORCE_N)))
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
        let again = Planner::new(&cell, &spec, &g, vec![moved]);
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
        let frame = CellFrame::new(&rig, &cell);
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
        let planner = Planner::new(&cell, &spec, &g, vec![target.clone()]);
        match planner.plan(0) {
            Err(NoGrasp::Blocked { kind, .. }) => assert_eq!(kind, Some(ObstacleKind::Wall)),
            other => panic!("blocked by a wall expected: {other:?}"),
        }
        let params = Params {
            spring: spec.clone(),
            gripper: g.clone(),
            ..Params::paper()
        };
        let away = nudge_direction(&cell, planner.targets(), 0, ObstacleKind::Wall).unwrap();
        // With the palm's reach below the walls' tops, no press point fits.
        assert!(plan_nudge(&cell, &spec, &g, &center, 2.0 * half, 2.0 * r, &away, 3.0).is_none());
        let plan = nudge_plan(&box_, &cell, &params, &target, &away).expect("a nudge fits");
        assert!(
            (plan.entry_tip_mm - 2.0 * half).abs() < 1.0,
            "stopped on the top face: {plan:?}"
        );
        // It presses on the ring on the side it is drawn toward, the palm over the wall.
        assert!((plan.start_mm[0] - (center.x - spec.coil_radius_mm())).abs() < 1e-9);
        let stats = box_
            .stir(&plan.path(&g, &cell, 100.0, Some(STIR_MAX_FORCE_N)))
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
        let frame = CellFrame::new(&rig, &cell);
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
        let planner = Planner::new(&cell, &spec, &g, targets.clone());
        assert!(planner.plan(0).is_err() && planner.plan(1).is_err());
        let away = nudge_direction(&cell, &targets, 0, ObstacleKind::Spring(1)).expect("away");
        assert_eq!(away, [-1.0, 0.0, 0.0]);
        let mut plan = plan_nudge(&cell, &spec, &g, &centers[0], 2.0 * r, 2.0 * r, &away, 3.0)
            .expect("the fingers reach its top");
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        plan.press_below_entry(NUDGE_PRESS_MM);
        let stats = box_
            .stir(&plan.path(&g, &cell, 100.0, Some(STIR_MAX_FORCE_N)))
            .expect("springs in the box");
        assert!(!stats.stalled, "{stats:?}");
        let now = box_.centers_in_cell();
        assert!(now[0].x < centers[0].x - 6.0, "drawn off: {}", now[0]);
        assert!(
            (now[1] - centers[1]).norm() < 3.0,
            "the other stays: {}",
            now[1]
        );
        let after = Planner::new(&cell, &spec, &g, vec![target(now[0], 0), target(now[1], 1)]);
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
        let frame = CellFrame::new(&rig, &cell);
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
        let planner = Planner::new(&cell, &spec, &g, targets.clone());
        for i in 0..2 {
            match planner.plan(i) {
                Err(NoGrasp::Blocked { kind, .. }) => {
                    assert_eq!(kind, Some(ObstacleKind::Spring(1 - i)));
                }
                other => panic!("blocked by the other expected: {other:?}"),
            }
        }
        // Level pair: toward the farther wall along the axis.
        let sense = slide_sense(&cell, &spec, &targets, 0, 1).expect("a pair to slide");
        let mut plan = plan_slide(&cell, &spec, &g, &centers[0], &axis, sense, 3.0, 3.0)
            .expect("room beyond the end");
        plan.entry_tip_mm = box_.stir_entry_mm(&plan);
        assert!(
            plan.entry_tip_mm <= plan.tip_height_mm + 0.1,
            "nothing where the fingers come down: {plan:?}"
        );
        let stats = box_
            .stir(&plan.path(&g, &cell, 100.0, Some(STIR_MAX_FORCE_N)))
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
            &cell,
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
        assert_eq!(slide_sense(&cell, &spec, &steep, 0, 1), None);
        let mut crossing = targets;
        crossing[1].axis = across;
        assert_eq!(slide_sense(&cell, &spec, &crossing, 0, 1), None);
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

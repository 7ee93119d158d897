//! Collision-aware grasp planning (beyond the paper, which names collisions as its main
//! failure): around the paper's grasp point, try a set of approaches (tilts about the spring's
//! axis and about the closing direction, turns about the vertical for upright springs, shifts
//! along the axis), check the swept open gripper against the box and against the other
//! detected springs (cylinders from their estimated poses), and keep the collision-free
//! approach with the best clearance, the least tilted among equally good ones.

use super::geometry::{
    GripperPart, ObstacleKind, Placed, RobotFromCell, ToolFrame, box_obstacles, clearance,
    swept_gripper,
};
use super::gripper::GripperConfig;
use crate::calib::RectifiedRig;
use crate::params::SpringSpec;
use crate::sim::cell::Cell;
use crate::sim::render::CellFrame;
use crate::sim::wire::segment_segment;
use crate::vision::dense::{SurfaceConfig, surface_points};
use crate::vision::grasp::GraspMode;
use crate::vision::output::Detections;
use crate::vision::{PipelineOutput, VisionError};
use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;

/// A detected spring in the cell frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Index of the detection (its position in pick order).
    pub detection: usize,
    /// Axis midpoint, mm.
    pub center: Point3<f64>,
    /// Unit axis, pointing up (z >= 0).
    pub axis: Vector3<f64>,
    /// The paper's grasp point, mm.
    pub grasp: Point3<f64>,
    /// Which approach of the paper's Fig. 18.
    pub mode: GraspMode,
    /// Inclination from the floor, degrees.
    pub theta_deg: f64,
}

/// The detections (left rectified camera frame) in the cell frame.
#[must_use]
pub fn targets_in_cell(
    detections: &Detections,
    rect: &RectifiedRig,
    frame: &CellFrame,
) -> Vec<Target> {
    let left_from_rect = rect.rect_from_left.transpose();
    let to_cell = |p: &[f64; 3]| frame.to_cell(&Point3::from(left_from_rect * Vector3::from(*p)));
    detections
        .springs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut axis = frame.cell_from_camera * (left_from_rect * Vector3::from(s.axis));
            if axis.z < 0.0 {
                axis = -axis;
            }
            Target {
                detection: i,
                center: to_cell(&s.center_mm),
                axis: axis.try_normalize(1e-9).unwrap_or_else(Vector3::z),
                grasp: to_cell(&s.grasp_mm),
                mode: s.grasp_mode,
                theta_deg: s.theta_deg,
            }
        })
        .collect()
}

/// Whether each of `targets` (cell frame) can rest where it was detected: its lowest point on
/// the floor (at most a spring radius above it) or on steel whose top is near it: a point of
/// `steel_mm` (seen highlights that no detection used) or the top of another detection, at
/// most a spring diameter from the axis across and between a spring diameter under the
/// lowest point and a radius over it. (A spring leaning on a wall rests its lower end on
/// something all the same.) A detection that could only float is a false one (two springs'
/// highlights paired wrongly, far above what is there); a real spring always rests on
/// something, though what it rests on may be out of view.
#[must_use]
pub fn resting(targets: &[Target], steel_mm: &[Point3<f64>], spec: &SpringSpec) -> Vec<bool> {
    let r = 0.5 * spec.outer_diameter_mm;
    let half = 0.5 * spec.free_length_mm;
    // The tops of the detections, five points along each.
    let tops: Vec<(usize, Point3<f64>)> = targets
        .iter()
        .enumerate()
        .flat_map(|(j, t)| {
            [-1.0, -0.5, 0.0, 0.5, 1.0]
                .map(|k| (j, t.center + t.axis * (k * half) + Vector3::z() * r))
        })
        .collect();
    targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let theta = t
                .theta_deg
                .to_radians()
                .clamp(0.0, std::f64::consts::FRAC_PI_2);
            let low = t.center.z - half * theta.sin() - r * theta.cos();
            if low <= r {
                return true;
            }
            let (a, e) = (t.center - t.axis * half, t.center + t.axis * half);
            let across = |p: &Point3<f64>| {
                let d = e.xy() - a.xy();
                let l2 = d.norm_squared();
                let u = if l2 > 1e-12 {
                    ((p.xy() - a.xy()).dot(&d) / l2).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                (p.xy() - (a.xy() + d * u)).norm()
            };
            let under = |p: &Point3<f64>| {
                p.z >= low - spec.outer_diameter_mm
                    && p.z <= low + r
                    && across(p) <= spec.outer_diameter_mm
            };
            steel_mm.iter().any(under) || tops.iter().any(|(j, p)| *j != i && under(p))
        })
        .collect()
}

/// Points of steel seen in both images that belong to no recognised spring, cell frame: each
/// left highlight not used by a detection, paired with the right highlight on the same rows
/// (within `max_row_diff_px`) most like it in area, triangulated, kept when inside the box
/// (floor to a spring's diameter above the walls). An unrecognised spring still shows
/// highlights along its top; the planner keeps the fingers away from the body under them.
#[must_use]
pub fn highlight_points(
    output: &PipelineOutput,
    rect: &RectifiedRig,
    frame: &CellFrame,
    cell: &Cell,
    spec: &SpringSpec,
    max_row_diff_px: f64,
) -> Vec<Point3<f64>> {
    let used_left: std::collections::HashSet<usize> = output
        .detections
        .springs
        .iter()
        .flat_map(|s| s.left.highlights.iter().copied())
        .collect();
    let used_right: std::collections::HashSet<usize> = output
        .detections
        .springs
        .iter()
        .flat_map(|s| s.right.highlights.iter().copied())
        .collect();
    let mut right: Vec<&crate::vision::highlights::Highlight> = output
        .right
        .highlights
        .items
        .iter()
        .filter(|h| !used_right.contains(&h.id))
        .collect();
    right.sort_by(|a, b| a.centroid_px[1].total_cmp(&b.centroid_px[1]));
    let b = &cell.part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    let top = b.wall_height_mm + spec.outer_diameter_mm;
    let left_from_rect = rect.rect_from_left.transpose();
    let mut out = Vec::new();
    for h in &output.left.highlights.items {
        if used_left.contains(&h.id) {
            continue;
        }
        let [xl, yl] = h.centroid_px;
        let start = right.partition_point(|r| r.centroid_px[1] < yl - max_row_diff_px);
        let mut best: Option<(f64, Point3<f64>)> = None;
        for r in &right[start..] {
            if r.centroid_px[1] > yl + max_row_diff_px {
                break;
            }
            let Some(p) = rect.triangulate(
                nalgebra::Point2::new(xl, yl),
                nalgebra::Point2::new(r.centroid_px[0], r.centroid_px[1]),
            ) else {
                continue;
            };
            let c = frame.to_cell(&Point3::from(left_from_rect * p.coords));
            if !(c.x.abs() <= hx && c.y.abs() <= hy && c.z >= 0.0 && c.z <= top) {
                continue;
            }
            let ratio = (h.area_px.max(1.0) / r.area_px.max(1.0)).ln().abs();
            let cost = ratio + (r.centroid_px[1] - yl).abs() / max_row_diff_px.max(1e-6);
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((cost, c));
            }
        }
        if let Some((_, c)) = best {
            out.push(c);
        }
    }
    out
}

/// Whether `p` lies in the cylinder of a spring (centre, unit axis) grown by `margin_mm`.
#[must_use]
pub fn in_spring_cylinder(
    p: &Point3<f64>,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    spec: &SpringSpec,
    margin_mm: f64,
) -> bool {
    let d = p - center;
    let along = d.dot(axis);
    along.abs() <= 0.5 * spec.free_length_mm + margin_mm
        && (d - axis * along).norm() <= 0.5 * spec.outer_diameter_mm + margin_mm
}

/// Dense surface points count as steel from this height above the floor, mm (the floor
/// itself reads a few millimetres up where matching is poor).
pub const SURFACE_FLOOR_MARGIN_MM: f64 = 5.0;
/// Surface points this close to a recognised spring's cylinder are its own, mm.
pub const SURFACE_TARGET_MARGIN_MM: f64 = 4.0;
/// The dense surface is thinned to one point per cube of this size, mm ...
pub const SURFACE_VOXEL_MM: f64 = 3.0;
/// ... that at least this many sampled pixels fell in.
pub const SURFACE_MIN_SAMPLES: usize = 6;
/// Radius of the ball the planner keeps under each surface point, mm.
pub const SURFACE_BALL_MM: f64 = 1.5;

/// Dense matching for the cell: 5 px blocks, every 4th pixel, depths from 10 mm under the
/// floor to a spring's diameter above the walls.
#[must_use]
pub fn surface_config(rect: &RectifiedRig, cell: &Cell, spec: &SpringSpec) -> SurfaceConfig {
    let floor_mm = rect.reference_plane.distance_mm;
    SurfaceConfig {
        block_size_px: 5,
        step_px: 4,
        near_depth_mm: floor_mm - cell.part_box.wall_height_mm - spec.outer_diameter_mm,
        far_depth_mm: floor_mm + 10.0,
    }
}

/// The dense surface of a pipeline run as the planner's obstacles: [`DenseSurface::measure`],
/// then [`DenseSurface::obstacles`] off `targets`.
///
/// # Errors
/// [`VisionError`] when matching fails.
pub fn dense_obstacles(
    output: &PipelineOutput,
    rect: &RectifiedRig,
    frame: &CellFrame,
    cell: &Cell,
    spec: &SpringSpec,
    targets: &[Target],
) -> Result<Vec<Point3<f64>>, VisionError> {
    Ok(DenseSurface::measure(output, rect, frame, cell, spec)?.obstacles(cell, spec, targets))
}

/// A surface point this close to a detection's cylinder lies on it, mm
/// ([`SurfaceEvidence::on`]).
pub const EVIDENCE_ON_MARGIN_MM: f64 = 3.0;
/// A detection is contradicted by the surface when at least this many surface points are
/// seen through it ...
pub const EVIDENCE_MIN_THROUGH: usize = 40;
/// ... and the points on it are fewer than this share of those seen through it. On piles 6-8,
/// 45 springs and then 35, 25 and 15 of them, the 231 true detections had 6 to 25 times as
/// many points on them as through them (at most 182 through), a false one floating 60 mm up
/// a third as many.
pub const EVIDENCE_MAX_ON_SHARE: f64 = 1.0;

/// What the dense surface says of one detection: how many of its points lie on the detected
/// spring, and how many were seen through where it would be. A real spring hides what lies
/// under it (but for the gaps between its turns and its bore); a false pairing of two
/// springs' highlights, floating in the air, hides nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct SurfaceEvidence {
    /// Surface points in the detection's cylinder grown by [`EVIDENCE_ON_MARGIN_MM`].
    pub on: usize,
    /// Surface points outside that cylinder whose line of sight from the left camera crosses
    /// its core (the cylinder shrunk by a wire diameter all round): seen through it.
    pub through: usize,
}

impl SurfaceEvidence {
    /// Whether the surface shows empty space where the detection would be: at least
    /// [`EVIDENCE_MIN_THROUGH`] points seen through it and fewer than
    /// [`EVIDENCE_MAX_ON_SHARE`] of that on it. A detection the surface says nothing about
    /// (hidden under others, or on a part where matching failed) is not contradicted.
    #[must_use]
    pub fn contradicts(&self) -> bool {
        self.through >= EVIDENCE_MIN_THROUGH
            && (self.on as f64) < EVIDENCE_MAX_ON_SHARE * self.through as f64
    }
}

/// The pile's visible surface measured by dense stereo ([`surface_points`] with
/// [`surface_config`]), in the cell frame, with the left camera it was seen from.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseSurface {
    /// The surface points inside the box, floor included, cell frame, mm.
    pub points_mm: Vec<Point3<f64>>,
    /// The left camera's centre, cell frame, mm.
    pub camera_mm: Point3<f64>,
}

impl DenseSurface {
    /// Measures the surface of a pipeline run's rectified pair.
    ///
    /// # Errors
    /// [`VisionError`] when matching fails.
    pub fn measure(
        output: &PipelineOutput,
        rect: &RectifiedRig,
        frame: &CellFrame,
        cell: &Cell,
        spec: &SpringSpec,
    ) -> Result<Self, VisionError> {
        let dense = surface_points(
            rect,
            &output.left.image,
            &output.right.image,
            &surface_config(rect, cell, spec),
        )?;
        Ok(Self::from_rectified(&dense, rect, frame, cell))
    }

    /// The surface from points in the left rectified frame, keeping those inside the box.
    #[must_use]
    pub fn from_rectified(
        surface_rect_mm: &[Point3<f64>],
        rect: &RectifiedRig,
        frame: &CellFrame,
        cell: &Cell,
    ) -> Self {
        let b = &cell.part_box;
        let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
        let left_from_rect = rect.rect_from_left.transpose();
        let points_mm = surface_rect_mm
            .iter()
            .map(|p| frame.to_cell(&Point3::from(left_from_rect * p.coords)))
            .filter(|c| c.x.abs() <= hx - 1.0 && c.y.abs() <= hy - 1.0)
            .collect();
        Self {
            points_mm,
            camera_mm: frame.to_cell(&Point3::origin()),
        }
    }

    /// The planner's obstacles: [`surface_obstacles`] with the `SURFACE_*` settings.
    #[must_use]
    pub fn obstacles(
        &self,
        cell: &Cell,
        spec: &SpringSpec,
        targets: &[Target],
    ) -> Vec<Point3<f64>> {
        surface_obstacles(
            &self.points_mm,
            cell,
            spec,
            targets,
            SURFACE_FLOOR_MARGIN_MM,
            SURFACE_TARGET_MARGIN_MM,
            SURFACE_VOXEL_MM,
            SURFACE_MIN_SAMPLES,
        )
    }

    /// What the surface says of each of `targets` ([`Self::evidence`]), and the planner's
    /// obstacles off the targets it bears out ([`Self::obstacles`]): where a contradicted
    /// detection was, its steel, if any, stays an obstacle.
    #[must_use]
    pub fn judge(
        &self,
        cell: &Cell,
        spec: &SpringSpec,
        targets: &[Target],
    ) -> (Vec<Point3<f64>>, Vec<SurfaceEvidence>) {
        let evidence = self.evidence(targets, spec);
        let borne_out: Vec<Target> = targets
            .iter()
            .zip(&evidence)
            .filter(|(_, e)| !e.contradicts())
            .map(|(t, _)| t.clone())
            .collect();
        (self.obstacles(cell, spec, &borne_out), evidence)
    }

    /// What the surface says of each of `targets` ([`SurfaceEvidence`]).
    #[must_use]
    pub fn evidence(&self, targets: &[Target], spec: &SpringSpec) -> Vec<SurfaceEvidence> {
        let r = 0.5 * spec.outer_diameter_mm;
        let half = 0.5 * spec.free_length_mm;
        let core_r = (r - spec.wire_diameter_mm).max(0.5);
        // The core as a capsule inside the cylinder: its rounded ends stay within the end
        // turns.
        let core_half = (half - spec.wire_diameter_mm - core_r).max(0.0);
        targets
            .iter()
            .map(|t| {
                self.seen(
                    |p| in_spring_cylinder(p, &t.center, &t.axis, spec, EVIDENCE_ON_MARGIN_MM),
                    (t.center - t.axis * core_half, t.center + t.axis * core_half),
                    core_r,
                    half.hypot(r),
                )
            })
            .collect()
    }

    /// What the surface says of the body of a spring under each of `points` (highlights
    /// seen in both images, [`highlight_points`]), as [`Self::evidence`] does for a
    /// detection: a ball of `radius_mm` with its top at the point, its core a wire diameter
    /// smaller. A highlight paired with the wrong partner floats where the surface shows
    /// what lies behind it.
    #[must_use]
    pub fn point_evidence(
        &self,
        points: &[Point3<f64>],
        radius_mm: f64,
        spec: &SpringSpec,
    ) -> Vec<SurfaceEvidence> {
        let core_r = (radius_mm - spec.wire_diameter_mm).max(0.5);
        let on_r = radius_mm + EVIDENCE_ON_MARGIN_MM;
        points
            .iter()
            .map(|p| {
                let c = p - Vector3::z() * radius_mm;
                self.seen(|q| (q - c).norm() <= on_r, (c, c), core_r, radius_mm)
            })
            .collect()
    }

    /// The highlights seen in both images ([`highlight_points`]) that the surface does not
    /// contradict ([`Self::point_evidence`] with the spring's radius): what a planner keeps
    /// the fingers away from.
    #[must_use]
    pub fn borne_out_points(
        &self,
        points: Vec<Point3<f64>>,
        spec: &SpringSpec,
    ) -> Vec<Point3<f64>> {
        let evidence = self.point_evidence(&points, 0.5 * spec.outer_diameter_mm, spec);
        points
            .into_iter()
            .zip(evidence)
            .filter(|(_, e)| !e.contradicts())
            .map(|(p, _)| p)
            .collect()
    }

    /// The surface points `on` a body, and those off it whose line of sight from the left
    /// camera passes within `core_r` of the segment `core` (the body's core, within `reach`
    /// of the segment's midpoint all round).
    fn seen(
        &self,
        on: impl Fn(&Point3<f64>) -> bool,
        core: (Point3<f64>, Point3<f64>),
        core_r: f64,
        reach: f64,
    ) -> SurfaceEvidence {
        let cam = self.camera_mm;
        let (a, e) = core;
        let center = Point3::from((a.coords + e.coords) * 0.5);
        let mut ev = SurfaceEvidence::default();
        for p in &self.points_mm {
            if on(p) {
                ev.on += 1;
                continue;
            }
            // Quick reject: the sight line passes the whole body by.
            let d = p - cam;
            let len2 = d.norm_squared();
            if len2 < 1e-9 {
                continue;
            }
            let w = center - cam;
            let along = w.dot(&d);
            if along <= 0.0 || along >= len2 {
                continue;
            }
            if w.norm_squared() - along * along / len2 > reach * reach {
                continue;
            }
            if segment_segment(&cam, p, &a, &e) < core_r {
                ev.through += 1;
            }
        }
        ev
    }
}

/// The steel of the pile's visible surface that belongs to no recognised spring, cell frame:
/// of the dense surface's points inside the box (`surface_mm`, cell frame, as in
/// [`DenseSurface`]), those at least `floor_margin_mm` above its floor and under a spring's
/// diameter above the walls, off every target's cylinder grown by `target_margin_mm`,
/// thinned to one point per `voxel_mm` cube (the highest) that at least `min_samples`
/// points fell in (a lone mismatch does not make a surface). A spring the detector missed
/// shows here with its whole top, where its highlights may give a point or none.
#[must_use]
#[allow(clippy::too_many_arguments)]
pub fn surface_obstacles(
    surface_mm: &[Point3<f64>],
    cell: &Cell,
    spec: &SpringSpec,
    targets: &[Target],
    floor_margin_mm: f64,
    target_margin_mm: f64,
    voxel_mm: f64,
    min_samples: usize,
) -> Vec<Point3<f64>> {
    let b = &cell.part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    let top = b.wall_height_mm + spec.outer_diameter_mm;
    let on_a_target = |p: &Point3<f64>| {
        targets
            .iter()
            .any(|t| in_spring_cylinder(p, &t.center, &t.axis, spec, target_margin_mm))
    };
    let voxel = voxel_mm.max(0.1);
    // Per cube: the highest point and how many fell in it.
    let mut cells: std::collections::HashMap<(i64, i64, i64), (Point3<f64>, usize)> =
        std::collections::HashMap::new();
    for &c in surface_mm {
        let inside = c.x.abs() <= hx - 1.0 && c.y.abs() <= hy - 1.0;
        if !inside || c.z < floor_margin_mm || c.z > top || on_a_target(&c) {
            continue;
        }
        let key = (
            (c.x / voxel).floor() as i64,
            (c.y / voxel).floor() as i64,
            (c.z / voxel).floor() as i64,
        );
        let kept = cells.entry(key).or_insert((c, 0));
        kept.1 += 1;
        if c.z > kept.0.z {
            kept.0 = c;
        }
    }
    let mut out: Vec<Point3<f64>> = cells
        .into_values()
        .filter(|(_, n)| *n >= min_samples)
        .map(|(p, _)| p)
        .collect();
    out.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    out
}

/// What the planner kept the gripper away from, most cautious first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleModel {
    /// Box, recognised springs, and the body of a spring under every other highlight seen in
    /// both images.
    SeenBodies,
    /// As [`Self::SeenBodies`] with balls of half the spring's radius.
    SeenHalfBodies,
    /// Box, recognised springs, and the highlights themselves.
    SeenPoints,
    /// Box and recognised springs.
    Recognised,
    /// Nothing: the paper's grasp, unchecked.
    Unchecked,
}

impl ObstacleModel {
    /// The radius of the ball kept under each unrecognised highlight, mm (`None`: no balls).
    #[must_use]
    pub fn ball_radius_mm(self, spec: &SpringSpec) -> Option<f64> {
        match self {
            Self::SeenBodies => Some(0.5 * spec.outer_diameter_mm),
            Self::SeenHalfBodies => Some(0.25 * spec.outer_diameter_mm),
            Self::SeenPoints => Some(1.0),
            Self::Recognised | Self::Unchecked => None,
        }
    }

    /// Whether the dense surface ([`DenseSurface`]) is kept clear of with this model: by the
    /// two most cautious ones.
    #[must_use]
    pub fn uses_surface(self) -> bool {
        matches!(self, Self::SeenBodies | Self::SeenHalfBodies)
    }

    /// The models tried in turn: the paper's unchecked grasp without `collision_check`; the
    /// recognised springs only without `highlight_points`; else the bodies under the
    /// highlights, and with `fallback` the less cautious models after them.
    #[must_use]
    pub fn tiers(collision_check: bool, highlight_points: bool, fallback: bool) -> Vec<Self> {
        match (collision_check, highlight_points, fallback) {
            (false, _, _) => vec![Self::Unchecked],
            (true, false, _) => vec![Self::Recognised],
            (true, true, false) => vec![Self::SeenBodies],
            (true, true, true) => vec![Self::SeenBodies, Self::SeenHalfBodies],
        }
    }
}

/// A planned grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPlan {
    /// Index of the target (detection) it picks.
    pub target: usize,
    /// Where and how the gripper closes.
    pub frame: ToolFrame,
    /// Distance between the fingers while descending, mm.
    pub opening_mm: f64,
    /// Smallest gap to the box or another spring along the descent, mm (capped at
    /// `enough_clearance_mm`; infinite when not checked).
    pub clearance_mm: f64,
    /// What that gap is to.
    pub closest: Option<(GripperPart, ObstacleKind)>,
    /// Shift of the grasp point along the spring's axis from the paper's, mm.
    pub shift_mm: f64,
    /// Approaches tried.
    pub tried: usize,
}

/// Why no grasp was planned for a target.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoGrasp {
    /// There is no detection of that number.
    NoSuchDetection {
        /// The number asked for (position in pick order).
        index: usize,
    },
    /// The spring is wider than the gripper opens.
    TooWide,
    /// The detection lies outside the box (a false correspondence): no spring can be there.
    OutsideBox {
        /// Its centre, cell frame, mm.
        center_mm: [f64; 3],
    },
    /// The dense surface was seen through the detection ([`SurfaceEvidence::contradicts`]):
    /// a false pairing, no spring is there.
    SeenThrough {
        /// What the surface said of it.
        evidence: SurfaceEvidence,
    },
    /// Every approach tried comes closer than `min_clearance_mm` to something.
    Blocked {
        /// The best clearance found, mm.
        clearance_mm: f64,
        /// What it was to (`box floor`, `box wall`, `spring N`).
        closest: String,
        /// The same as an obstacle kind (`None`: nothing came closer than the cap).
        #[serde(skip)]
        kind: Option<ObstacleKind>,
        /// Approaches tried.
        tried: usize,
    },
}

impl std::fmt::Display for NoGrasp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoSuchDetection { index } => write!(f, "no detection #{}", index + 1),
            Self::TooWide => write!(f, "the spring is wider than the gripper opens"),
            Self::OutsideBox { center_mm: c } => write!(
                f,
                "detected at ({:.0}, {:.0}, {:.0}) mm, outside the box: not a real spring",
                c[0], c[1], c[2]
            ),
            Self::SeenThrough { evidence: e } => write!(
                f,
                "the pile's surface is seen through it ({} points through, {} on it): not a \
                 real spring",
                e.through, e.on
            ),
            Self::Blocked {
                clearance_mm,
                closest,
                tried,
                ..
            } => write!(
                f,
                "all {tried} approaches blocked; best keeps {clearance_mm:.1} mm from the {closest}"
            ),
        }
    }
}

/// The planner's view of the cell: box and detected springs.
pub struct Planner {
    gripper: GripperConfig,
    /// Inner half sizes of the box and its wall height, mm.
    inner_mm: [f64; 3],
    spec: SpringSpec,
    obstacles: Vec<Placed>,
    targets: Vec<Target>,
}

impl Planner {
    /// A planner for `targets` in the box of `cell`.
    #[must_use]
    pub fn new(
        cell: &Cell,
        spec: &SpringSpec,
        gripper: &GripperConfig,
        targets: Vec<Target>,
    ) -> Self {
        let mut obstacles = box_obstacles(cell);
        for (i, t) in targets.iter().enumerate() {
            obstacles.push(Placed::cylinder(
                ObstacleKind::Spring(i),
                t.center,
                &t.axis,
                spec.free_length_mm,
                0.5 * spec.outer_diameter_mm,
            ));
        }
        let b = &cell.part_box;
        Self {
            gripper: gripper.clone(),
            inner_mm: [
                0.5 * b.inner_size_mm[0],
                0.5 * b.inner_size_mm[1],
                b.wall_height_mm,
            ],
            spec: spec.clone(),
            obstacles,
            targets,
        }
    }

    /// Adds points of steel seen in both images ([`highlight_points`]) as obstacles: under
    /// each, the body of a spring whose top it is, a ball of the spring's radius centred one
    /// radius below the point. Balls that stand for the target itself (its own highlights
    /// that its detection did not use, `own_highlight`) are left out when planning it.
    /// `radius_mm` is the ball's radius ([`ObstacleModel::ball_radius_mm`]).
    #[must_use]
    pub fn with_points(self, points: &[Point3<f64>], radius_mm: f64) -> Self {
        self.with_balls(ObstacleKind::Seen, points, radius_mm)
    }

    /// Adds where guarded descents stopped on steel the cameras did not show, as
    /// [`Self::with_points`] does (a ball of `radius_mm` under each), kept whatever the target.
    #[must_use]
    pub fn with_felt(self, points: &[Point3<f64>], radius_mm: f64) -> Self {
        self.with_balls(ObstacleKind::Felt, points, radius_mm)
    }

    /// A ball of `radius_mm` under each of `points`, its top at the point.
    fn with_balls(mut self, kind: ObstacleKind, points: &[Point3<f64>], radius_mm: f64) -> Self {
        let r = radius_mm;
        self.obstacles.extend(
            points
                .iter()
                .map(|p| Placed::ball(kind, p - Vector3::z() * r, r)),
        );
        self
    }

    /// Adds the dense surface ([`DenseSurface::judge`]): its `steel` as balls of
    /// [`SURFACE_BALL_MM`], and, by its `evidence` (one per target), no longer keeps the
    /// fingers away from the detections it was seen through, whose cylinders would only block
    /// the way to real springs.
    #[must_use]
    pub fn with_surface(self, steel: &[Point3<f64>], evidence: &[SurfaceEvidence]) -> Self {
        let contradicted: Vec<bool> = evidence.iter().map(SurfaceEvidence::contradicts).collect();
        self.with_balls(ObstacleKind::Surface, steel, SURFACE_BALL_MM)
            .without_obstacles(&contradicted)
    }

    /// No longer keeps the fingers away from the targets marked in `false_detections` (one
    /// flag per target). They can still be planned.
    #[must_use]
    fn without_obstacles(mut self, false_detections: &[bool]) -> Self {
        self.obstacles.retain(|o| match o.kind {
            ObstacleKind::Spring(i) => !false_detections.get(i).copied().unwrap_or(false),
            _ => true,
        });
        self
    }

    /// Whether the ball `o` under a highlight seen in both images stands for target `i`
    /// itself: centred in its cylinder grown by 3 mm (a highlight on its top that its
    /// detection did not use), or with its highlight inside the bore (its inner wall seen
    /// through the gaps between the turns). A neighbour's highlight just beside the target
    /// is neither, and its body stays in the fingers' way.
    fn own_highlight(&self, i: usize, o: &Placed) -> bool {
        if self.on_target(i, &o.center, 3.0) {
            return true;
        }
        let t = &self.targets[i];
        let p = o.center + Vector3::z() * o.radius_mm;
        let d = p - t.center;
        let along = d.dot(&t.axis);
        along.abs() <= 0.5 * self.spec.free_length_mm
            && (d - t.axis * along).norm()
                <= 0.5 * self.spec.outer_diameter_mm - self.spec.wire_diameter_mm
    }

    /// Whether `p` lies on or in target `i` (its cylinder grown by `margin_mm`).
    fn on_target(&self, i: usize, p: &Point3<f64>, margin_mm: f64) -> bool {
        let t = &self.targets[i];
        in_spring_cylinder(p, &t.center, &t.axis, &self.spec, margin_mm)
    }

    /// The targets.
    #[must_use]
    pub fn targets(&self) -> &[Target] {
        &self.targets
    }

    /// Whether target `i` can be a spring in the box: its centre inside the box (a spring's
    /// radius of tolerance on every side, up to the top of the walls).
    ///
    /// # Errors
    /// [`NoGrasp::OutsideBox`] when it cannot.
    pub fn check_inside(&self, i: usize) -> Result<(), NoGrasp> {
        let c = self.targets[i].center;
        let r = 0.5 * self.spec.outer_diameter_mm;
        let [hx, hy, h] = self.inner_mm;
        if c.x.abs() > hx + r || c.y.abs() > hy + r || c.z < -r || c.z > h + r {
            return Err(NoGrasp::OutsideBox {
                center_mm: [c.x, c.y, c.z],
            });
        }
        Ok(())
    }

    /// Whether a target is upright enough to be grasped around its end (any turn about the
    /// vertical closes across it).
    pub fn upright(t: &Target) -> bool {
        t.mode == GraspMode::EndFace || t.theta_deg >= 60.0
    }

    /// The paper's approach for target `i`: straight down onto its grasp point, closing across
    /// the axis (for upright springs along x). No collision check.
    pub fn paper_grasp(&self, i: usize) -> Result<GraspPlan, NoGrasp> {
        self.check_inside(i)?;
        let t = &self.targets[i];
        let opening = self
            .gripper
            .opening_mm(self.spec.outer_diameter_mm)
            .ok_or(NoGrasp::TooWide)?;
        let closing = if Self::upright(t) {
            Vector3::x()
        } else {
            t.axis.cross(&Vector3::z())
        };
        let frame = ToolFrame::new(t.grasp, closing, -Vector3::z())
            .or_else(|| ToolFrame::new(t.grasp, Vector3::x(), -Vector3::z()))
            .ok_or(NoGrasp::TooWide)?;
        Ok(GraspPlan {
            target: i,
            frame: frame.canonical(),
            opening_mm: opening,
            clearance_mm: f64::INFINITY,
            closest: None,
            shift_mm: 0.0,
            tried: 1,
        })
    }

    /// Candidate approaches for target `i`, least tilted and least shifted first.
    fn candidates(&self, i: usize) -> Vec<(ToolFrame, f64)> {
        let t = &self.targets[i];
        let g = &self.gripper;
        let n_tilt = (g.max_tilt_deg / g.tilt_step_deg).floor() as i32;
        let mut tilts: Vec<f64> = vec![0.0];
        for k in 1..=n_tilt {
            tilts.push(f64::from(k) * g.tilt_step_deg);
            tilts.push(-f64::from(k) * g.tilt_step_deg);
        }
        let mut out: Vec<(f64, ToolFrame, f64)> = Vec::new();
        let base_shift = if Self::upright(t) {
            0.0
        } else {
            let half = 0.5 * self.spec.free_length_mm;
            let along = (t.grasp - t.center).dot(&t.axis);
            let limit = (half - 0.5 * g.finger_width_mm - g.end_margin_mm).max(0.0);
            along.clamp(-limit, limit) - along
        };
        let mut push = |frame: Option<ToolFrame>, shift: f64| {
            if let Some(f) = frame
                && f.tilt_deg() <= g.max_tilt_deg + 1e-6
            {
                out.push((
                    f.tilt_deg() + 0.1 * (shift - base_shift).abs(),
                    f.canonical(),
                    shift,
                ));
            }
        };
        if Self::upright(t) {
            let steps = (180.0 / g.yaw_step_deg).round().max(1.0) as usize;
            for k in 0..steps {
                let yaw = (k as f64 * g.yaw_step_deg).to_radians();
                let k0 = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
                for &pitch in &tilts {
                    let r = UnitQuaternion::from_axis_angle(
                        &Unit::new_normalize(k0),
                        pitch.to_radians(),
                    );
                    push(ToolFrame::new(t.grasp, k0, r * -Vector3::z()), 0.0);
                }
            }
        } else {
            let k0 = t
                .axis
                .cross(&Vector3::z())
                .try_normalize(1e-6)
                .unwrap_or_else(Vector3::x);
            let axis = Unit::new_normalize(t.axis);
            let half = 0.5 * self.spec.free_length_mm;
            // The fingers stay `end_margin_mm` inside the ends: a grasp at the paper's point
            // near the higher end is moved inward when the fingers would overhang.
            let along = (t.grasp - t.center).dot(&t.axis);
            let limit = (half - 0.5 * g.finger_width_mm - g.end_margin_mm).max(0.0);
            let base = along.clamp(-limit, limit) - along;
            let mut shifts = vec![base];
            if g.axis_shift_mm > 0.0 {
                shifts.extend([base - g.axis_shift_mm, base + g.axis_shift_mm]);
            }
            for &shift in &shifts {
                if (along + shift).abs() > limit + 1e-9 {
                    continue;
                }
                let grasp = t.grasp + t.axis * shift;
                for &roll in &tilts {
                    let r_roll = UnitQuaternion::from_axis_angle(&axis, roll.to_radians());
                    let (k, a) = (r_roll * k0, r_roll * -Vector3::z());
                    for &pitch in &tilts {
                        let r_pitch = UnitQuaternion::from_axis_angle(
                            &Unit::new_normalize(k),
                            pitch.to_radians(),
                        );
                        push(ToolFrame::new(grasp, k, r_pitch * a), shift);
                    }
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.into_iter().map(|(_, f, s)| (f, s)).collect()
    }

    /// The best collision-free approach to target `i`.
    ///
    /// # Errors
    /// [`NoGrasp`] when the spring does not fit the gripper or every approach is blocked.
    pub fn plan(&self, i: usize) -> Result<GraspPlan, NoGrasp> {
        self.check_inside(i)?;
        let g = &self.gripper;
        let opening = g
            .opening_mm(self.spec.outer_diameter_mm)
            .ok_or(NoGrasp::TooWide)?;
        let candidates = self.candidates(i);
        let cap = g.enough_clearance_mm.max(g.min_clearance_mm);
        // The target itself sits between the fingers, `approach_clearance_mm` from each.
        let target_min = (g.min_clearance_mm.min(g.approach_clearance_mm) - 0.5).max(0.0);
        let mut best: Option<GraspPlan> = None;
        let mut best_blocked = (f64::NEG_INFINITY, String::from("nothing"), None);
        let tried = candidates.len();
        for (frame, shift) in candidates {
            let parts = swept_gripper(&frame, g, opening, g.approach_distance_mm);
            let own = ObstacleKind::Spring(i);
            let (to_target, _) = clearance(&parts, &self.obstacles, cap, |o| o.kind != own);
            let (gap, closest) = clearance(&parts, &self.obstacles, cap, |o| {
                o.kind == own || (o.kind == ObstacleKind::Seen && self.own_highlight(i, o))
            });
            let (gap, closest) = if to_target < target_min {
                (to_target.min(gap), Some((GripperPart::FingerMinus, own)))
            } else {
                (gap, closest)
            };
            if gap < g.min_clearance_mm {
                if gap > best_blocked.0 {
                    best_blocked = (
                        gap,
                        closest.map_or_else(|| "nothing".to_owned(), |c| c.1.to_string()),
                        closest.map(|c| c.1),
                    );
                }
                continue;
            }
            if best.as_ref().is_none_or(|b| gap > b.clearance_mm + 1e-9) {
                best = Some(GraspPlan {
                    target: i,
                    frame,
                    opening_mm: opening,
                    clearance_mm: gap,
                    closest,
                    shift_mm: shift,
                    tried,
                });
            }
            if gap >= cap {
                break;
            }
        }
        best.ok_or(NoGrasp::Blocked {
            clearance_mm: best_blocked.0.max(0.0),
            closest: best_blocked.1,
            kind: best_blocked.2,
            tried,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed sample pile (23 springs): its pair, truth, rig and cell.
    fn sample_pile() -> (image::GrayImage, image::GrayImage, crate::sim::scene::Truth) {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sample");
        let load = |name: &str| image::open(dir.join(name)).unwrap().to_luma8();
        let truth: crate::sim::scene::Truth =
            serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap())
                .unwrap();
        (load("left.png"), load("right.png"), truth)
    }

    /// The sample pile run through the pipeline with the simulated cell's preset: truth,
    /// preset, pipeline, its output and the cell frame.
    fn sample_run() -> (
        crate::sim::scene::Truth,
        crate::params::Params,
        crate::vision::Pipeline,
        PipelineOutput,
        CellFrame,
    ) {
        let (left, right, truth) = sample_pile();
        let params = crate::params::Params::simulated_cell().unwrap();
        let pipeline = crate::vision::Pipeline::new(&truth.rig, params.clone()).unwrap();
        let output = pipeline.run_full(&left, &right).unwrap();
        let frame = CellFrame::new(&truth.rig, &truth.cell);
        (truth, params, pipeline, output, frame)
    }

    #[test]
    fn the_dense_surface_lies_on_the_springs_and_covers_the_visible_ones() {
        let (truth, params, pipeline, output, frame) = sample_run();
        let rect = pipeline.rig();
        let spec = &params.spring;
        // All steel (no targets left out): each point on one of the true springs.
        let steel = dense_obstacles(&output, rect, &frame, &truth.cell, spec, &[]).unwrap();
        let springs: Vec<(Point3<f64>, Vector3<f64>)> = truth
            .springs
            .iter()
            .map(|s| {
                let c = frame.to_cell(&Point3::from(s.center_mm));
                let a = frame.to_cell(&Point3::from(
                    nalgebra::Vector3::from(s.center_mm) + nalgebra::Vector3::from(s.axis),
                )) - c;
                (c, a.normalize())
            })
            .collect();
        let near = |p: &Point3<f64>, (c, a): &(Point3<f64>, Vector3<f64>), m: f64| {
            in_spring_cylinder(p, c, a, spec, m)
        };
        let on_steel = steel
            .iter()
            .filter(|p| springs.iter().any(|s| near(p, s, 2.0)))
            .count();
        let covered = truth
            .springs
            .iter()
            .zip(&springs)
            .filter(|(t, _)| t.visible_fraction >= 0.7)
            .map(|(_, s)| steel.iter().filter(|p| near(p, s, 1.0)).count() >= 10)
            .collect::<Vec<_>>();
        let share = on_steel as f64 / steel.len().max(1) as f64;
        let coverage = covered.iter().filter(|c| **c).count() as f64 / covered.len() as f64;
        assert!(steel.len() > 200, "{}", steel.len());
        assert!(share >= 0.9, "{share}");
        assert!(coverage >= 0.9, "{coverage}");
    }

    #[test]
    fn the_dense_surface_bears_out_the_detections_and_is_seen_through_a_false_one() {
        let (truth, params, pipeline, output, frame) = sample_run();
        let rect = pipeline.rig();
        let spec = &params.spring;
        let surface = DenseSurface::measure(&output, rect, &frame, &truth.cell, spec).unwrap();
        let mut targets = targets_in_cell(&output.detections, rect, &frame);
        assert!(targets.len() >= 10, "{}", targets.len());
        // A false pairing floating over the pile: above the highest detection's centre by
        // three spring diameters, where nothing is.
        let top = targets
            .iter()
            .max_by(|a, b| a.center.z.total_cmp(&b.center.z))
            .unwrap()
            .clone();
        let mut ghost = top.clone();
        ghost.detection = targets.len();
        ghost.center.z += 3.0 * spec.outer_diameter_mm;
        ghost.grasp.z += 3.0 * spec.outer_diameter_mm;
        targets.push(ghost);
        let evidence = surface.evidence(&targets, spec);
        let (real, false_one) = evidence.split_at(targets.len() - 1);
        for (t, e) in targets.iter().zip(real) {
            assert!(
                !e.contradicts(),
                "detection {} at {:?}: {e:?}",
                t.detection,
                t.center
            );
            assert!(e.on >= 100, "detection {}: {e:?}", t.detection);
        }
        let e = false_one[0];
        assert!(e.contradicts(), "{e:?}");
        // Its sight lines end on the detection it floats over.
        assert!(e.through >= 100, "{e:?}");
        // The planner no longer keeps the fingers off it once told, and still off the others.
        let g = GripperConfig::default();
        let ghost = targets.len() - 1;
        let planner = Planner::new(&truth.cell, spec, &g, targets.clone());
        let n = planner.obstacles.len();
        let planner = planner.with_surface(&[], &evidence);
        assert_eq!(planner.obstacles.len(), n - 1);
        assert!(
            !planner
                .obstacles
                .iter()
                .any(|o| o.kind == ObstacleKind::Spring(ghost))
        );
    }

    #[test]
    fn go_to_grasp_refuses_a_detection_the_surface_is_seen_through_and_plans_the_real_ones() {
        let (truth, params, pipeline, mut output, frame) = sample_run();
        let rect = pipeline.rig();
        let spec = &params.spring;
        let g = &params.gripper;
        let surface = DenseSurface::measure(&output, rect, &frame, &truth.cell, spec).unwrap();
        // A false pairing: the first detection brought 7 % nearer the cameras along its line of
        // sight, some 50 mm over the pile.
        let mut ghost = output.detections.springs[0].clone();
        ghost.center_mm = ghost.center_mm.map(|v| 0.93 * v);
        ghost.grasp_mm = ghost.grasp_mm.map(|v| 0.93 * v);
        output.detections.springs.push(ghost);
        let ghost = output.detections.springs.len() - 1;
        let row = params.stereo.max_highlight_row_diff_px;
        let plan = |i: usize, surface: Option<&DenseSurface>| {
            plan_detection(
                &output,
                rect,
                &frame,
                &truth.cell,
                spec,
                g,
                row,
                surface,
                i,
                true,
            )
        };
        match plan(ghost, Some(&surface)) {
            Err(NoGrasp::SeenThrough { evidence }) => assert!(evidence.through >= 40),
            other => panic!("{other:?}"),
        }
        assert!(!matches!(
            plan(ghost, None),
            Err(NoGrasp::SeenThrough { .. })
        ));
        let planned = (0..ghost)
            .filter(|&i| plan(i, Some(&surface)).is_ok())
            .count();
        assert!(planned >= 3, "{planned} of {ghost}");
        // No real detection is refused as seen through.
        for i in 0..ghost {
            assert!(
                !matches!(plan(i, Some(&surface)), Err(NoGrasp::SeenThrough { .. })),
                "detection {i}"
            );
        }
    }

    #[test]
    fn a_detection_rests_on_the_floor_or_on_steel_under_it_and_a_floating_one_does_not() {
        let spec = SpringSpec::paper();
        let cell = Cell::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        let lying_at = |detection, x: f64, y: f64, z: f64| Target {
            detection,
            center: Point3::new(x, y, z),
            axis: Vector3::x(),
            grasp: Point3::new(x, y, z + r),
            mode: GraspMode::Center,
            theta_deg: 0.0,
        };
        // On the floor; one lying on it; one 43 mm over that with nothing between.
        let targets = vec![
            lying_at(0, 0.0, 0.0, r),
            lying_at(1, 2.0, 3.0, 3.0 * r + 0.5),
            lying_at(2, 4.0, -2.0, 70.0),
        ];
        let rest = resting(&targets, &[], &spec);
        assert_eq!(rest, vec![true, true, false]);
        // A seen highlight under the third, at its underside: now it can rest there.
        let rest = resting(&targets, &[Point3::new(10.0, -4.0, 70.0 - r - 1.0)], &spec);
        assert_eq!(rest, vec![true, true, true]);
        // ... but not one beside it, more than a spring diameter off its axis.
        let rest = resting(&targets, &[Point3::new(10.0, 30.0, 70.0 - r)], &spec);
        assert!(!rest[2]);
        // Lying high beside a wall, with nothing under it: it floats all the same.
        let hx = 0.5 * cell.part_box.inner_size_mm[0];
        let wall = [lying_at(0, hx - 0.5 * spec.free_length_mm - r, 0.0, 40.0)];
        assert_eq!(resting(&wall, &[], &spec), vec![false]);
        // Inclined 60 deg, its lower end on the floor: resting.
        let (s, c) = 60f64.to_radians().sin_cos();
        let leaning = [Target {
            axis: Vector3::new(c, 0.0, s),
            theta_deg: 60.0,
            ..lying_at(0, 0.0, 0.0, 0.5 * spec.free_length_mm * s + r * c)
        }];
        assert_eq!(resting(&leaning, &[], &spec), vec![true]);
    }

    fn lying(detection: usize, x: f64, y: f64, axis: Vector3<f64>) -> Target {
        let spec = SpringSpec::paper();
        let r = 0.5 * spec.outer_diameter_mm;
        Target {
            detection,
            center: Point3::new(x, y, r),
            axis,
            grasp: Point3::new(x, y, r),
            mode: GraspMode::Center,
            theta_deg: 0.0,
        }
    }

    #[test]
    fn a_free_spring_is_grasped_straight_down_across_its_axis() {
        let spec = SpringSpec::paper();
        let p = Planner::new(
            &Cell::paper(),
            &spec,
            &GripperConfig::default(),
            vec![lying(0, 0.0, 0.0, Vector3::x())],
        );
        let plan = p.plan(0).unwrap();
        assert!(plan.frame.tilt_deg() < 1e-6);
        assert!(plan.frame.closing.dot(&Vector3::x()).abs() < 1e-9);
        assert!(plan.clearance_mm >= GripperConfig::default().enough_clearance_mm);
    }

    #[test]
    fn a_spring_near_the_wall_is_grasped_tilted_away_from_it() {
        let spec = SpringSpec::paper();
        let cell = Cell::paper();
        let hy = 0.5 * cell.part_box.inner_size_mm[1];
        let r = 0.5 * spec.outer_diameter_mm;
        // Lying 8 mm from the +y wall, axis along x: a vertical grasp puts the palm (20 mm
        // from the grasp point along the closing direction) into the wall.
        let t = lying(0, 0.0, hy - r - 8.0, Vector3::x());
        let t_again = t.clone();
        let p = Planner::new(&cell, &spec, &GripperConfig::default(), vec![t]);
        let paper = p.paper_grasp(0).unwrap();
        let walls = box_obstacles(&cell);
        let g = GripperConfig::default();
        let parts = swept_gripper(&paper.frame, &g, paper.opening_mm, g.approach_distance_mm);
        let (gap, _) = clearance(&parts, &walls, 5.0, |_| false);
        assert_eq!(gap, 0.0, "the paper's approach must hit the wall");
        // Tilted so the wall-side finger comes in from the room side.
        let plan = p.plan(0).expect("a tilted approach clears the wall");
        let parts = swept_gripper(&plan.frame, &g, plan.opening_mm, g.approach_distance_mm);
        let (gap, _) = clearance(&parts, &walls, 5.0, |_| false);
        assert!(gap >= g.min_clearance_mm, "{gap}");
        assert!(plan.frame.tilt_deg() > 1.0);
        // Without tilts the same spring is refused, for the wall.
        let upright_only = GripperConfig {
            max_tilt_deg: 0.0,
            ..GripperConfig::default()
        };
        let p = Planner::new(&cell, &spec, &upright_only, vec![t_again]);
        match p.plan(0) {
            Err(NoGrasp::Blocked { closest, .. }) => assert_eq!(closest, "box wall"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_grasp_near_the_higher_end_keeps_the_fingers_on_the_spring() {
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        // Inclined 30 deg along x; the paper's point 6 mm from the higher end.
        let axis = Vector3::new(30f64.to_radians().cos(), 0.0, 30f64.to_radians().sin());
        let center = Point3::new(0.0, 0.0, 20.0);
        let half = 0.5 * spec.free_length_mm;
        let t = Target {
            detection: 0,
            center,
            axis,
            grasp: center + axis * (half - 6.0),
            mode: GraspMode::HigherEnd,
            theta_deg: 30.0,
        };
        let p = Planner::new(&Cell::paper(), &spec, &g, vec![t]);
        let plan = p.plan(0).unwrap();
        let along = (plan.frame.grasp - center).dot(&axis);
        let limit = half - 0.5 * g.finger_width_mm - g.end_margin_mm;
        assert!(along <= limit + 1e-9, "{along} > {limit}");
        assert!(
            (along - limit).abs() < 1e-9,
            "moved only as far as needed: {along}"
        );
        assert!((plan.shift_mm - (limit - (half - 6.0))).abs() < 1e-9);
    }

    #[test]
    fn a_neighbour_lying_close_alongside_blocks_the_finger_between_them() {
        let spec = SpringSpec::paper();
        let d = spec.outer_diameter_mm;
        // Two springs side by side, 1 mm apart: no finger fits between them from above.
        let targets = vec![
            lying(0, 0.0, 0.0, Vector3::x()),
            lying(1, 0.0, d + 1.0, Vector3::x()),
        ];
        let g = GripperConfig {
            max_tilt_deg: 0.0,
            axis_shift_mm: 0.0,
            ..GripperConfig::default()
        };
        let p = Planner::new(&Cell::paper(), &spec, &g, targets);
        match p.plan(0) {
            Err(NoGrasp::Blocked { closest, .. }) => assert_eq!(closest, "spring 1"),
            other => panic!("{other:?}"),
        }
    }
}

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

/// Plans the pick of detection `index` of `output` as the trial does: the cautious obstacle
/// models first ([`ObstacleModel`]), with the dense `surface` when given (its evidence
/// refuses a detection it was seen through and drops such detections as obstacles; its
/// steel off the other detections is kept clear of by the two most cautious models); the
/// paper's unchecked grasp when `collision_check` is off.
///
/// # Errors
/// [`NoGrasp`] of the least cautious model tried when no approach is free.
#[allow(clippy::too_many_arguments)]
pub fn plan_detection(
    output: &PipelineOutput,
    rect: &RectifiedRig,
    frame: &CellFrame,
    cell: &Cell,
    spec: &SpringSpec,
    gripper: &GripperConfig,
    max_row_diff_px: f64,
    surface: Option<&DenseSurface>,
    index: usize,
    collision_check: bool,
) -> Result<(GraspPlan, ObstacleModel), NoGrasp> {
    let targets = targets_in_cell(&output.detections, rect, frame);
    if index >= targets.len() {
        return Err(NoGrasp::NoSuchDetection { index });
    }
    if !collision_check {
        let p = Planner::new(cell, spec, gripper, targets);
        return p.paper_grasp(index).map(|g| (g, ObstacleModel::Unchecked));
    }
    let judged = surface.map(|s| s.judge(cell, spec, &targets));
    if let Some((_, evidence)) = &judged
        && evidence[index].contradicts()
    {
        return Err(NoGrasp::SeenThrough {
            evidence: evidence[index],
        });
    }
    let points = highlight_points(output, rect, frame, cell, spec, max_row_diff_px);
    let points = match surface {
        Some(s) => s.borne_out_points(points, spec),
        None => points,
    };
    let mut last = Err(NoGrasp::TooWide);
    for model in ObstacleModel::tiers(true, true, true) {
        let mut p = Planner::new(cell, spec, gripper, targets.clone());
        if let Some(r) = model.ball_radius_mm(spec) {
            p = p.with_points(&points, r);
        }
        if let Some((steel, evidence)) = &judged
            && model.uses_surface()
        {
            p = p.with_surface(steel, evidence);
        }
        match p.plan(index) {
            Ok(g) => return Ok((g, model)),
            Err(e @ NoGrasp::OutsideBox { .. }) => return Err(e),
            Err(e) => last = Err(e),
        }
    }
    last
}

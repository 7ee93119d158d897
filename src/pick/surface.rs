//! The pile's visible surface by dense stereo ([`crate::vision::dense`]) as the planner uses it:
//! the steel off the recognised springs as obstacles, and for each detection the evidence for
//! it (points on it against points seen through it) that drops false pairings.

use super::targets::{Target, in_spring_cylinder};
use crate::calib::RectifiedRig;
use crate::geom::segment_segment;
use crate::spring::SpringSpec;
use crate::vision::dense::{SurfaceConfig, surface_points};
use crate::vision::{PipelineOutput, VisionError};
use crate::workcell::{CellFrame, PartBox};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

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
pub fn surface_config(rect: &RectifiedRig, part_box: &PartBox, spec: &SpringSpec) -> SurfaceConfig {
    let floor_mm = rect.reference_plane.distance_mm;
    SurfaceConfig {
        block_size_px: 5,
        step_px: 4,
        near_depth_mm: floor_mm - part_box.wall_height_mm - spec.outer_diameter_mm,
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
    part_box: &PartBox,
    spec: &SpringSpec,
    targets: &[Target],
) -> Result<Vec<Point3<f64>>, VisionError> {
    Ok(DenseSurface::measure(output, rect, frame, part_box, spec)?
        .obstacles(part_box, spec, targets))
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SurfaceEvidence {
    /// Surface points in the detection's cylinder grown by [`EVIDENCE_ON_MARGIN_MM`].
    pub on: usize,
    /// Surface points outside that cylinder whose line of sight from the left camera crosses
    /// its core (the cylinder shrunk by a wire diameter all round): seen through it.
    pub through: usize,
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
    part_box: &PartBox,
    spec: &SpringSpec,
    targets: &[Target],
    floor_margin_mm: f64,
    target_margin_mm: f64,
    voxel_mm: f64,
    min_samples: usize,
) -> Vec<Point3<f64>> {
    let b = part_box;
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

impl DenseSurface {
    /// Measures the surface of a pipeline run's rectified pair.
    ///
    /// # Errors
    /// [`VisionError`] when matching fails.
    pub fn measure(
        output: &PipelineOutput,
        rect: &RectifiedRig,
        frame: &CellFrame,
        part_box: &PartBox,
        spec: &SpringSpec,
    ) -> Result<Self, VisionError> {
        let dense = surface_points(
            rect,
            &output.left.image,
            &output.right.image,
            &surface_config(rect, part_box, spec),
        )?;
        Ok(Self::from_rectified(&dense, rect, frame, part_box))
    }

    /// The surface from points in the left rectified frame, keeping those inside the box.
    #[must_use]
    pub fn from_rectified(
        surface_rect_mm: &[Point3<f64>],
        rect: &RectifiedRig,
        frame: &CellFrame,
        part_box: &PartBox,
    ) -> Self {
        let b = part_box;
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
        part_box: &PartBox,
        spec: &SpringSpec,
        targets: &[Target],
    ) -> Vec<Point3<f64>> {
        surface_obstacles(
            &self.points_mm,
            part_box,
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
        part_box: &PartBox,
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
        (self.obstacles(part_box, spec, &borne_out), evidence)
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

//! The detections as the planner sees them: each detected spring in the cell frame, whether it
//! could rest where it was seen, and the highlights no detection used (the tops of springs that
//! were not recognised), as points the fingers keep away from.

use crate::calib::RectifiedRig;
use crate::spring::SpringSpec;
use crate::vision::PipelineOutput;
use crate::vision::grasp::GraspMode;
use crate::vision::output::Detections;
use crate::workcell::{CellFrame, PartBox};
use nalgebra::{Point3, Vector3};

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
    part_box: &PartBox,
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
    let b = part_box;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_detection_rests_on_the_floor_or_on_steel_under_it_and_a_floating_one_does_not() {
        let spec = SpringSpec::paper();
        let cell = crate::sim::cell::Cell::paper();
        let part_box = &cell.part_box;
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
        let hx = 0.5 * part_box.inner_size_mm[0];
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
}

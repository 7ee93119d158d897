//! The pose of an end face: the ellipse's centre matched in both images, the axis from the
//! stereo rim near 90 deg or from `asin(minor / major)`.

use super::{Pose, PoseConfig, phi_of, plane_direction};
use crate::calib::RectifiedRig;
use crate::geom::principal_axes;
use crate::spring::SpringSpec;
use crate::vision::ellipse::EndFace;
use nalgebra::{Point2, Point3, Vector3};

/// Where a row `v` cuts an ellipse: the left and right x, if it does.
fn ellipse_row(face: &EndFace, v: f64) -> Option<(f64, f64)> {
    let (s, c) = face.major_axis_rad.sin_cos();
    let (a2, b2) = (face.semi_major_px.powi(2), face.semi_minor_px.powi(2));
    let dy = v - face.center_px[1];
    let qa = c * c / a2 + s * s / b2;
    let qb = 2.0 * dy * c * s * (1.0 / a2 - 1.0 / b2);
    let qc = dy * dy * (s * s / a2 + c * c / b2) - 1.0;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc <= 0.0 || qa <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    Some((
        face.center_px[0] + (-qb - root) / (2.0 * qa),
        face.center_px[0] + (-qb + root) / (2.0 * qa),
    ))
}

/// Triangulates the rims of a corresponding pair of end-face ellipses row by row (in a
/// rectified pair a rim point lies on the same row in both images) and fits a plane: its
/// centroid and unit normal, toward the cameras. `None` when too few rows cut both.
fn rim_plane(
    rig: &RectifiedRig,
    left: &EndFace,
    right: &EndFace,
) -> Option<(Point3<f64>, Vector3<f64>)> {
    let (s, c) = left.major_axis_rad.sin_cos();
    // Vertical half extent of the left ellipse.
    let half_height = ((left.semi_major_px * s).powi(2) + (left.semi_minor_px * c).powi(2)).sqrt();
    let mut points = Vec::new();
    let rows = 24;
    for k in 0..rows {
        let f = -0.85 + 1.7 * f64::from(k) / f64::from(rows - 1);
        let v = left.center_px[1] + f * half_height;
        let (Some((l1, l2)), Some((r1, r2))) = (ellipse_row(left, v), ellipse_row(right, v)) else {
            continue;
        };
        for (xl, xr) in [(l1, r1), (l2, r2)] {
            if let Some(p) = rig.triangulate(Point2::new(xl, v), Point2::new(xr, v)) {
                points.push(p);
            }
        }
    }
    if points.len() < 8 {
        return None;
    }
    let (centroid, [_, _, mut normal]) = principal_axes(&points);
    if normal.z > 0.0 {
        normal = -normal;
    }
    Some((centroid, normal))
}

/// Estimates the pose of an upright or steep spring from a corresponding pair of end faces.
/// The face's normal (the axis) comes from the triangulated rim when the ellipse is nearly a
/// circle (there `asin(minor / major)` is hopelessly sensitive), from the axis ratio otherwise;
/// the face centre from the rim points. A spring standing on the floor within
/// `config.stand_max_tilt_deg` of vertical is taken as vertical ([`PoseConfig`]).
#[must_use]
pub fn end_face_pose(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    left: &EndFace,
    right: &EndFace,
) -> Option<Pose> {
    let n = rig.reference_plane.normal_vector();
    let disparity_px = left.center_px[0] - right.center_px[0];
    let depth = rig.depth_mm(disparity_px)?;
    let mut top = rig.back_project(
        Point2::new(
            left.center_px[0],
            0.5 * (left.center_px[1] + right.center_px[1]),
        ),
        depth,
    );
    let ratio = (left.semi_minor_px / left.semi_major_px).clamp(0.0, 1.0);
    let theta_ellipse = ratio.asin();
    let minor_axis = left.major_axis_rad + std::f64::consts::FRAC_PI_2;
    let (h, x_axis) = plane_direction(rig, minor_axis);
    let mut axis = (h * theta_ellipse.cos() - n * theta_ellipse.sin()).normalize();
    let mut theta_stereo = None;
    if let Some((centroid, normal)) = rim_plane(rig, left, right) {
        top = centroid;
        let t = (-normal.dot(&n)).clamp(-1.0, 1.0).asin();
        theta_stereo = Some(t.to_degrees());
        if ratio > 0.8 {
            axis = normal;
        }
    }
    let tilt_deg = 90.0 - (-axis.dot(&n)).clamp(-1.0, 1.0).asin().to_degrees();
    let face_height_mm = rig.reference_plane.height_mm(&top);
    if tilt_deg < config.stand_max_tilt_deg
        && (face_height_mm - spring.free_length_mm).abs() <= config.stand_tolerance_mm
    {
        axis = -n;
    }
    let theta = (-axis.dot(&n)).clamp(-1.0, 1.0).asin();
    let horizontal = axis + n * axis.dot(&n);
    let phi_deg = if horizontal.norm() > 1e-9 {
        phi_of(&horizontal.normalize(), &x_axis, &n)
    } else {
        0.0
    };
    let center = top - axis * (0.5 * spring.free_length_mm);
    Some(Pose {
        height_mm: rig.reference_plane.height_mm(&center),
        center,
        axis,
        theta_deg: theta.to_degrees(),
        phi_deg,
        disparity_px,
        corrected_disparity_px: disparity_px,
        surface_depth_mm: depth,
        theta_acos_deg: Some(theta_ellipse.to_degrees()),
        theta_stereo_deg: theta_stereo,
        axis_sign_known: theta_stereo.is_some(),
        ends_shift_mm: None,
        specular_parallax_px: None,
        mirror_fit_rms_px: None,
        end_turns_shift_mm: None,
    })
}

//! The plausibility checks of a rig ([`super::StereoRig::validate`]): each returns the failing
//! field and the problem, so the caller can name the file.

use super::{
    MAX_BASELINE_MM, MAX_CAMERA_TURN_DEG, MAX_FLOOR_MM, MAX_IMAGE_SIDE_PX, MAX_ROBOT_OFFSET_MM,
    MIN_BASELINE_MM, MIN_FLOOR_MM, MIN_IMAGE_SIDE_PX, Plane, RightFromLeft, RobotFromCamera,
};
use nalgebra::Matrix3;

/// A field and what is wrong with it.
type Problem = (String, String);

fn problem(field: &str, text: impl Into<String>) -> Problem {
    (field.to_owned(), text.into())
}

/// The image's width and height lie within [`MIN_IMAGE_SIDE_PX`] and [`MAX_IMAGE_SIDE_PX`].
pub(super) fn image_size([w, h]: [u32; 2]) -> Result<(), Problem> {
    let side = MIN_IMAGE_SIDE_PX..=MAX_IMAGE_SIDE_PX;
    if side.contains(&w) && side.contains(&h) {
        return Ok(());
    }
    Err(problem(
        "image_size",
        format!(
            "width and height must lie between {MIN_IMAGE_SIDE_PX} and {MAX_IMAGE_SIDE_PX} px, \
             got {w}x{h}"
        ),
    ))
}

/// `r` is a rotation matrix within what six significant digits of an OpenCV file explain.
fn rotation(field: &str, r: &Matrix3<f64>) -> Result<(), Problem> {
    if r.iter().any(|v| !v.is_finite()) {
        return Err(problem(field, "must be finite numbers"));
    }
    let deviation = (r.transpose() * r - Matrix3::identity()).abs().max();
    if deviation > 1e-4 || r.determinant() < 0.0 {
        return Err(problem(
            field,
            format!(
                "is not a rotation matrix (R^T R must be I within 1e-4, det R = 1; R^T R is off \
                 by {deviation:.2e})"
            ),
        ));
    }
    Ok(())
}

/// The right camera is a rotation away from the left one (the nearest exact rotation is used,
/// `RightFromLeft::rotation_matrix`), faces the same way, and sits a plausible baseline to its
/// right.
pub(super) fn camera_pair(pair: &RightFromLeft) -> Result<(), Problem> {
    let r = pair.stored_rotation();
    rotation("right_from_left.rotation", &r)?;
    let turn_deg = ((r.trace() - 1.0) * 0.5)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    if turn_deg > MAX_CAMERA_TURN_DEG {
        return Err(problem(
            "right_from_left.rotation",
            format!(
                "turns the right camera {turn_deg:.1} deg from the left one; a stereo pair faces \
                 the same way (at most {MAX_CAMERA_TURN_DEG} deg)"
            ),
        ));
    }
    let field = "right_from_left.translation_mm";
    let t = pair.translation();
    if t.iter().any(|v| !v.is_finite()) || t.norm() < 1e-6 {
        return Err(problem(
            field,
            "must be finite and non-zero (it is the baseline)",
        ));
    }
    if !(MIN_BASELINE_MM..=MAX_BASELINE_MM).contains(&t.norm()) {
        return Err(problem(
            field,
            format!(
                "gives a baseline of {:.3} mm; it must lie between {MIN_BASELINE_MM} and \
                 {MAX_BASELINE_MM} mm",
                t.norm()
            ),
        ));
    }
    // OpenCV's T maps left-camera points into the right camera: the right camera lies to the
    // right of the left one when T's x is negative, and the pair is side by side when x
    // carries most of it.
    if t.x > -0.5 * t.norm() {
        return Err(problem(
            field,
            format!(
                "[{:.3}, {:.3}, {:.3}] does not put the right camera to the right of the left one \
                 (x must be negative and the larger part: OpenCV's T maps left-camera points \
                 into the right camera; were the images swapped, or the sign of --mm-per-unit?)",
                t.x, t.y, t.z
            ),
        ));
    }
    Ok(())
}

/// The bin floor: a unit normal pointing away from the cameras, at a plausible distance.
pub(super) fn reference_plane(plane: &Plane) -> Result<(), Problem> {
    let n = plane.normal_vector();
    if n.iter().any(|v| !v.is_finite()) || (n.norm() - 1.0).abs() > 1e-6 {
        return Err(problem("reference_plane.normal", "must be a unit vector"));
    }
    if n.z <= 0.0 {
        return Err(problem(
            "reference_plane.normal",
            "must point away from the cameras (positive z)",
        ));
    }
    let d = plane.distance_mm;
    if !(MIN_FLOOR_MM..=MAX_FLOOR_MM).contains(&d) {
        return Err(problem(
            "reference_plane.distance_mm",
            format!(
                "must lie between {MIN_FLOOR_MM} and {MAX_FLOOR_MM} mm, got {}",
                crate::config::show(d)
            ),
        ));
    }
    Ok(())
}

/// The camera-to-robot transform: a rotation, and a base within [`MAX_ROBOT_OFFSET_MM`].
pub(super) fn robot(robot: &RobotFromCamera) -> Result<(), Problem> {
    rotation("robot_from_camera.rotation", &robot.rotation_matrix())?;
    if robot
        .translation_mm
        .iter()
        .any(|v| !(v.is_finite() && v.abs() <= MAX_ROBOT_OFFSET_MM))
    {
        return Err(problem(
            "robot_from_camera.translation_mm",
            format!("must be finite numbers within {MAX_ROBOT_OFFSET_MM} mm"),
        ));
    }
    Ok(())
}

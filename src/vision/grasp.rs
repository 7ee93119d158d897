//! Stage 8: grasp point (paper Sec. VI-A) and pick order (highest first).

use super::pose::Pose;
use crate::config::{Check, FieldError};
use crate::spring::SpringSpec;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Settings of the grasp point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Springs inclined less than this count as lying (Fig. 18(a)): grasped at the centre, deg.
    pub flat_max_deg: f64,
    /// Inclined springs (Fig. 18(b)) are grasped this far from their higher end, along the
    /// axis, mm.
    pub end_inset_mm: f64,
    /// Upright springs (Fig. 18(c)) are grasped this far below the centre of the end face,
    /// along the axis, mm.
    pub end_face_grasp_depth_mm: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            flat_max_deg: 15.0,
            end_inset_mm: 6.0,
            end_face_grasp_depth_mm: 8.0,
        }
    }
}

impl GraspConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::range("flat_max_deg", self.flat_max_deg, 0.0, 90.0)?;
        Check::non_negative("end_inset_mm", self.end_inset_mm)?;
        Check::non_negative("end_face_grasp_depth_mm", self.end_face_grasp_depth_mm)?;
        Ok(())
    }
}

/// Which approach of Fig. 18 the grasp point follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspMode {
    /// Fig. 18(a): at the centroid of a lying spring.
    Center,
    /// Fig. 18(b): near the higher end of an inclined spring.
    HigherEnd,
    /// Fig. 18(c): at the centre of the end face of an upright spring.
    EndFace,
}

/// Where the gripper centre goes for a spring, and by which approach.
#[must_use]
pub fn grasp_point(
    pose: &Pose,
    from_end_face: bool,
    spring: &SpringSpec,
    config: &GraspConfig,
) -> (Point3<f64>, GraspMode) {
    let half = 0.5 * spring.free_length_mm;
    if from_end_face {
        let top = pose.center + pose.axis * half;
        return (
            top - pose.axis * config.end_face_grasp_depth_mm,
            GraspMode::EndFace,
        );
    }
    if pose.theta_deg < config.flat_max_deg || !pose.axis_sign_known {
        return (pose.center, GraspMode::Center);
    }
    let along = (half - config.end_inset_mm).max(0.0);
    (pose.center + pose.axis * along, GraspMode::HigherEnd)
}

//! The two-finger parallel gripper: its size and stroke, how the planner searches approaches
//! and what the simulated cell accepts as a hold. Part of the preset (`gripper` section).

use crate::config::{Check, FieldError};
use serde::{Deserialize, Serialize};

/// The largest size or distance of the gripper's settings, mm: more than any arm carries.
pub const MAX_GRIPPER_MM: f64 = 1000.0;

/// The gripper and the search for a collision-free approach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// Size of a finger across the closing direction (along the spring's axis in a side
    /// grasp), mm.
    pub finger_width_mm: f64,
    /// Thickness of a finger along the closing direction, mm.
    pub finger_thickness_mm: f64,
    /// Length of the fingers below the palm, mm.
    pub finger_length_mm: f64,
    /// Largest distance between the fingers' inner faces (fully open), mm.
    pub max_opening_mm: f64,
    /// Gap left between each finger and the spring while the open gripper descends, mm.
    pub approach_clearance_mm: f64,
    /// How far the fingertips reach past the grasp point along the approach, mm.
    pub tip_depth_mm: f64,
    /// Size of the palm above the fingers: along the closing direction, across it, and along
    /// the approach, mm.
    pub palm_size_mm: [f64; 3],
    /// Distance along the approach over which the open gripper descends to the grasp, mm.
    pub approach_distance_mm: f64,
    /// Height to which the gripper rises straight up after closing, above the grasp, mm.
    pub lift_height_mm: f64,
    /// Smallest distance from fingers and palm to the box or another spring for an approach
    /// to count as collision-free, mm.
    pub min_clearance_mm: f64,
    /// Clearance above which approaches count as equally good (then the least tilted wins),
    /// mm.
    pub enough_clearance_mm: f64,
    /// Largest tilt of the approach from vertical, deg.
    pub max_tilt_deg: f64,
    /// Step between the tilts tried, deg.
    pub tilt_step_deg: f64,
    /// Step between the turns about the vertical tried for upright springs, deg.
    pub yaw_step_deg: f64,
    /// Step of the shifts of the grasp point along the spring's axis tried (0, +-step), mm.
    pub axis_shift_mm: f64,
    /// In a side grasp the fingers stay this far inside the spring's ends (a grasp point
    /// nearer an end is moved inward), mm.
    pub end_margin_mm: f64,
    /// A hold: largest angle between the spring's axis and the plane the fingers close in
    /// (normal to the closing direction), deg.
    pub max_misalignment_deg: f64,
    /// A hold: the fingertips reach at least this far past the part of the axis they hold, mm.
    pub min_hold_depth_mm: f64,
    /// A hold: the length of axis between the fingers, at least, mm.
    pub min_hold_length_mm: f64,
    /// The arm descends guarded (a force-sensing or compliant wrist): it stops at the first
    /// contact instead of pushing on to the grasp point. False: the descent runs through
    /// whatever is in the way, as the paper's did.
    pub guarded_descent: bool,
    /// A guarded descent that stops at most this far above the grasp point still closes there
    /// (the fingertips still reach past the spring's axis); one stopped higher retreats, mm.
    pub guard_close_within_mm: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            finger_width_mm: 10.0,
            finger_thickness_mm: 3.0,
            finger_length_mm: 40.0,
            max_opening_mm: 32.0,
            approach_clearance_mm: 2.5,
            tip_depth_mm: 4.0,
            palm_size_mm: [40.0, 20.0, 20.0],
            approach_distance_mm: 60.0,
            lift_height_mm: 100.0,
            min_clearance_mm: 1.0,
            enough_clearance_mm: 4.0,
            max_tilt_deg: 30.0,
            tilt_step_deg: 15.0,
            yaw_step_deg: 15.0,
            axis_shift_mm: 5.0,
            end_margin_mm: 3.0,
            max_misalignment_deg: 25.0,
            min_hold_depth_mm: 1.0,
            min_hold_length_mm: 4.0,
            guarded_descent: true,
            guard_close_within_mm: 3.0,
        }
    }
}

impl GripperConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::positive_at_most("finger_width_mm", self.finger_width_mm, MAX_GRIPPER_MM)?;
        Check::positive_at_most(
            "finger_thickness_mm",
            self.finger_thickness_mm,
            MAX_GRIPPER_MM,
        )?;
        Check::positive_at_most("finger_length_mm", self.finger_length_mm, MAX_GRIPPER_MM)?;
        Check::positive_at_most("max_opening_mm", self.max_opening_mm, MAX_GRIPPER_MM)?;
        Check::non_negative_at_most(
            "approach_clearance_mm",
            self.approach_clearance_mm,
            MAX_GRIPPER_MM,
        )?;
        Check::non_negative_at_most("tip_depth_mm", self.tip_depth_mm, MAX_GRIPPER_MM)?;
        for (i, v) in self.palm_size_mm.iter().enumerate() {
            Check::positive_at_most(&format!("palm_size_mm[{i}]"), *v, MAX_GRIPPER_MM)?;
        }
        Check::non_negative_at_most(
            "approach_distance_mm",
            self.approach_distance_mm,
            MAX_GRIPPER_MM,
        )?;
        Check::non_negative_at_most("lift_height_mm", self.lift_height_mm, MAX_GRIPPER_MM)?;
        Check::non_negative_at_most("min_clearance_mm", self.min_clearance_mm, MAX_GRIPPER_MM)?;
        Check::non_negative_at_most(
            "enough_clearance_mm",
            self.enough_clearance_mm,
            MAX_GRIPPER_MM,
        )?;
        Check::range("max_tilt_deg", self.max_tilt_deg, 0.0, 80.0)?;
        Check::range("tilt_step_deg", self.tilt_step_deg, 1.0, 90.0)?;
        Check::range("yaw_step_deg", self.yaw_step_deg, 1.0, 180.0)?;
        Check::non_negative_at_most("axis_shift_mm", self.axis_shift_mm, MAX_GRIPPER_MM)?;
        Check::non_negative_at_most("end_margin_mm", self.end_margin_mm, MAX_GRIPPER_MM)?;
        Check::range("max_misalignment_deg", self.max_misalignment_deg, 0.0, 90.0)?;
        Check::non_negative_at_most("min_hold_depth_mm", self.min_hold_depth_mm, MAX_GRIPPER_MM)?;
        Check::non_negative_at_most(
            "min_hold_length_mm",
            self.min_hold_length_mm,
            MAX_GRIPPER_MM,
        )?;
        Check::non_negative_at_most(
            "guard_close_within_mm",
            self.guard_close_within_mm,
            MAX_GRIPPER_MM,
        )?;
        if self.tip_depth_mm >= self.finger_length_mm {
            return Err(FieldError {
                field: "tip_depth_mm".to_owned(),
                problem: format!(
                    "must be shorter than the fingers ({} mm)",
                    self.finger_length_mm
                ),
            });
        }
        Ok(())
    }

    /// The opening while descending onto a spring of outer diameter `od_mm`: the diameter plus
    /// the clearance on both sides, at most the stroke; `None` when the spring does not fit.
    #[must_use]
    pub fn opening_mm(&self, od_mm: f64) -> Option<f64> {
        if od_mm >= self.max_opening_mm {
            return None;
        }
        Some((od_mm + 2.0 * self.approach_clearance_mm).min(self.max_opening_mm))
    }
}

//! Safety limits that hold whatever the driver: a workspace box, a speed override cap, jog
//! step limits and the approach and retreat heights of a pick. [`SafeDriver`] applies them in
//! front of any [`Driver`]: a refused request sends nothing to the arm.
//!
//! The box is convex, so a straight-line move between two poses inside it stays inside it.
//! A joint move's path is not a straight line and may leave the box between its ends; without
//! the arm's kinematics this module cannot check that path (only its target).

use super::{Driver, Gripper, Jog, Pose, RobotError, RobotState};
use crate::config::{Check, ConfigFileError, FieldError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Orientation angles A, B, C of a target are accepted within this magnitude, deg (what a
/// controller accepts; anything beyond is a wrong number, not a pose).
pub const MAX_ANGLE_DEG: f64 = 360.0;

/// The limits, as stored in a safety file (JSON, `docs/formats.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Lower corner of the workspace box (x, y, z), millimetres, robot base frame.
    pub workspace_min_mm: [f64; 3],
    /// Upper corner of the workspace box (x, y, z), millimetres, robot base frame.
    pub workspace_max_mm: [f64; 3],
    /// Largest speed override accepted, percent (0, 100].
    pub max_override_percent: f64,
    /// Largest jog step along x, y or z, millimetres.
    pub max_jog_step_mm: f64,
    /// Largest jog rotation about a, b or c, degrees.
    pub max_jog_step_deg: f64,
    /// Height above the grasp pose from which the gripper descends, millimetres.
    pub approach_height_mm: f64,
    /// Height above the grasp pose to which the gripper rises after closing, millimetres.
    pub retreat_height_mm: f64,
}

impl Default for Safety {
    /// Conservative limits for commissioning: a 600 x 800 x 500 mm box in front of the arm,
    /// override at most 30 %, jog steps of at most 10 mm / 5 deg.
    fn default() -> Self {
        Self {
            workspace_min_mm: [150.0, -400.0, 0.0],
            workspace_max_mm: [750.0, 400.0, 500.0],
            max_override_percent: 30.0,
            max_jog_step_mm: 10.0,
            max_jog_step_deg: 5.0,
            approach_height_mm: 80.0,
            retreat_height_mm: 120.0,
        }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl Safety {
    /// Checks that the limits make sense (ordered box, positive steps, cap in (0, 100]).
    ///
    /// # Errors
    /// A [`FieldError`] naming the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, axis) in AXES.iter().enumerate() {
            let lo = format!("workspace_min_mm[{i}] ({axis})");
            let hi = format!("workspace_max_mm[{i}] ({axis})");
            Check::finite(&lo, self.workspace_min_mm[i])?;
            Check::finite(&hi, self.workspace_max_mm[i])?;
            if self.workspace_min_mm[i] >= self.workspace_max_mm[i] {
                return Err(FieldError {
                    field: hi,
                    problem: format!(
                        "must be larger than the minimum {}, got {}",
                        self.workspace_min_mm[i], self.workspace_max_mm[i]
                    ),
                });
            }
        }
        Check::positive("max_override_percent", self.max_override_percent)?;
        Check::range(
            "max_override_percent",
            self.max_override_percent,
            0.0,
            100.0,
        )?;
        Check::positive("max_jog_step_mm", self.max_jog_step_mm)?;
        Check::positive("max_jog_step_deg", self.max_jog_step_deg)?;
        Check::non_negative("approach_height_mm", self.approach_height_mm)?;
        Check::non_negative("retreat_height_mm", self.retreat_height_mm)?;
        Ok(())
    }

    /// Reads and validates a safety file.
    ///
    /// # Errors
    /// [`ConfigFileError`] naming the file and the field.
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        crate::config::load_config(path, Self::validate)
    }

    /// Validates and writes a safety file atomically.
    ///
    /// # Errors
    /// [`ConfigFileError`] naming the file and the field.
    pub fn save(&self, path: &Path) -> Result<(), ConfigFileError> {
        crate::config::save_config(self, path, Self::validate)
    }

    /// Whether `target` lies inside the workspace box (angles must be finite, within
    /// [`MAX_ANGLE_DEG`]).
    ///
    /// # Errors
    /// [`RobotError::OutsideLimits`] naming the axis, the value and the limit.
    pub fn check_target(&self, target: &Pose) -> Result<(), RobotError> {
        let p = [target.x_mm, target.y_mm, target.z_mm];
        for (i, axis) in AXES.iter().enumerate() {
            let (v, lo, hi) = (p[i], self.workspace_min_mm[i], self.workspace_max_mm[i]);
            if !v.is_finite() {
                return Err(RobotError::OutsideLimits(format!(
                    "target {axis} = {v} is not a number"
                )));
            }
            if v < lo {
                return Err(RobotError::OutsideLimits(format!(
                    "target {axis} = {v:.2} mm is below the workspace minimum {lo:.2} mm"
                )));
            }
            if v > hi {
                return Err(RobotError::OutsideLimits(format!(
                    "target {axis} = {v:.2} mm is above the workspace maximum {hi:.2} mm"
                )));
            }
        }
        for (name, v) in [
            ("a", target.a_deg),
            ("b", target.b_deg),
            ("c", target.c_deg),
        ] {
            if !v.is_finite() {
                return Err(RobotError::OutsideLimits(format!(
                    "target {name} = {v} is not a number"
                )));
            }
            if v.abs() > MAX_ANGLE_DEG {
                return Err(RobotError::OutsideLimits(format!(
                    "target {name} = {v:.2} deg is outside -{MAX_ANGLE_DEG} to {MAX_ANGLE_DEG} deg"
                )));
            }
        }
        Ok(())
    }

    /// Whether a speed override is accepted.
    ///
    /// # Errors
    /// [`RobotError::OutsideLimits`] above the cap or not positive.
    pub fn check_override(&self, percent: f64) -> Result<(), RobotError> {
        if !(percent.is_finite() && percent > 0.0) {
            return Err(RobotError::OutsideLimits(format!(
                "override {percent} % must be a positive number"
            )));
        }
        if percent > self.max_override_percent {
            return Err(RobotError::OutsideLimits(format!(
                "override {percent:.1} % is above the cap {:.1} %",
                self.max_override_percent
            )));
        }
        Ok(())
    }

    /// Whether a jog step is accepted (its target is checked separately).
    ///
    /// # Errors
    /// [`RobotError::OutsideLimits`] naming the axis, the step and the limit.
    pub fn check_jog(&self, jog: &Jog) -> Result<(), RobotError> {
        let (limit, unit) = if jog.axis.is_rotation() {
            (self.max_jog_step_deg, "deg")
        } else {
            (self.max_jog_step_mm, "mm")
        };
        if !jog.step.is_finite() || jog.step.abs() > limit {
            return Err(RobotError::OutsideLimits(format!(
                "jog step {} = {:.2} {unit} is larger than the limit {limit:.2} {unit}",
                jog.axis.name(),
                jog.step
            )));
        }
        Ok(())
    }

    /// The pose above `grasp` from which the gripper descends (`approach_height_mm` higher).
    #[must_use]
    pub fn approach_pose(&self, grasp: &Pose) -> Pose {
        grasp.raised(self.approach_height_mm)
    }

    /// The pose above `grasp` to which the gripper rises after gripping.
    #[must_use]
    pub fn retreat_pose(&self, grasp: &Pose) -> Pose {
        grasp.raised(self.retreat_height_mm)
    }

    /// Whether a whole pick (approach, grasp, retreat) stays inside the limits.
    ///
    /// # Errors
    /// The first pose refused, as [`Safety::check_target`].
    pub fn check_pick(&self, grasp: &Pose) -> Result<(), RobotError> {
        self.check_target(&self.approach_pose(grasp))?;
        self.check_target(grasp)?;
        self.check_target(&self.retreat_pose(grasp))
    }
}

/// A driver with the safety limits applied in front of it: every target, jog and override is
/// checked before the inner driver sees the request. `stop` is passed through unchecked.
pub struct SafeDriver<D: Driver> {
    inner: D,
    safety: Safety,
}

impl<D: Driver> SafeDriver<D> {
    /// Wraps `inner`.
    ///
    /// # Errors
    /// A [`FieldError`] when the limits are invalid.
    pub fn new(inner: D, safety: Safety) -> Result<Self, FieldError> {
        safety.validate()?;
        Ok(Self { inner, safety })
    }

    /// The limits applied.
    #[must_use]
    pub fn safety(&self) -> &Safety {
        &self.safety
    }

    /// The wrapped driver.
    #[must_use]
    pub fn inner(&self) -> &D {
        &self.inner
    }
}

impl<D: Driver> Driver for SafeDriver<D> {
    fn name(&self) -> String {
        format!("{} (safety limits)", self.inner.name())
    }
    fn connect(&self) -> Result<(), RobotError> {
        self.inner.connect()
    }
    fn disconnect(&self) -> Result<(), RobotError> {
        self.inner.disconnect()
    }
    fn state(&self) -> Result<RobotState, RobotError> {
        self.inner.state()
    }
    fn set_servo(&self, on: bool) -> Result<(), RobotError> {
        self.inner.set_servo(on)
    }
    fn set_override(&self, percent: f64) -> Result<(), RobotError> {
        self.safety.check_override(percent)?;
        self.inner.set_override(percent)
    }
    fn move_joint(&self, target: &Pose) -> Result<(), RobotError> {
        self.safety.check_target(target)?;
        self.inner.move_joint(target)
    }
    fn move_linear(&self, target: &Pose) -> Result<(), RobotError> {
        self.safety.check_target(target)?;
        self.inner.move_linear(target)
    }
    fn jog(&self, jog: Jog) -> Result<(), RobotError> {
        self.safety.check_jog(&jog)?;
        let target = jog.apply(&self.inner.state()?.pose);
        self.safety.check_target(&target)?;
        self.inner.move_linear(&target)
    }
    fn set_gripper(&self, gripper: Gripper) -> Result<(), RobotError> {
        self.inner.set_gripper(gripper)
    }
    fn home(&self) -> Result<(), RobotError> {
        self.safety.check_target(&self.inner.home_pose())?;
        self.inner.home()
    }
    fn home_pose(&self) -> Pose {
        self.inner.home_pose()
    }
    fn stop(&self) -> Result<(), RobotError> {
        self.inner.stop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::JogAxis;

    #[test]
    fn target_outside_names_axis_value_and_limit() {
        let s = Safety::default();
        assert!(
            s.check_target(&Pose::new(400.0, 0.0, 100.0, 180.0, 0.0, 0.0))
                .is_ok()
        );
        let e = s
            .check_target(&Pose::new(400.0, 0.0, 612.5, 180.0, 0.0, 0.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("z = 612.50 mm") && e.contains("maximum 500.00 mm"),
            "{e}"
        );
        let e = s
            .check_target(&Pose::new(100.0, 0.0, 100.0, 0.0, 0.0, 0.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x = 100.00 mm") && e.contains("minimum 150.00"),
            "{e}"
        );
        assert!(
            s.check_target(&Pose::new(400.0, f64::NAN, 1.0, 0.0, 0.0, 0.0))
                .is_err()
        );
    }

    #[test]
    fn override_and_jog_limits() {
        let s = Safety::default();
        assert!(s.check_override(30.0).is_ok());
        assert!(
            s.check_override(31.0)
                .unwrap_err()
                .to_string()
                .contains("cap 30.0")
        );
        assert!(s.check_override(0.0).is_err());
        let ok = Jog {
            axis: JogAxis::Y,
            step: -10.0,
        };
        assert!(s.check_jog(&ok).is_ok());
        let big = Jog {
            axis: JogAxis::C,
            step: 6.0,
        };
        let e = s.check_jog(&big).unwrap_err().to_string();
        assert!(e.contains("c = 6.00 deg") && e.contains("5.00 deg"), "{e}");
    }

    #[test]
    fn pick_heights_checked() {
        let s = Safety::default();
        let grasp = Pose::new(400.0, 0.0, 50.0, 180.0, 0.0, 0.0);
        assert!(s.check_pick(&grasp).is_ok());
        assert_eq!(s.approach_pose(&grasp).z_mm, 130.0);
        assert_eq!(s.retreat_pose(&grasp).z_mm, 170.0);
        let high = grasp.raised(400.0);
        assert!(s.check_pick(&high).is_err());
    }

    #[test]
    fn validation_and_file_round_trip() {
        let mut s = Safety::default();
        assert!(s.validate().is_ok());
        s.workspace_max_mm[1] = -500.0;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("workspace_max_mm[1] (y)"), "{e}");
        let s = Safety {
            max_override_percent: 150.0,
            ..Safety::default()
        };
        assert!(s.validate().is_err());

        let dir = crate::fsutil::test_dir("safety");
        let path = dir.join("safety.json");
        let s = Safety::default();
        s.save(&path).unwrap();
        assert_eq!(Safety::load(&path).unwrap(), s);
        std::fs::write(&path, r#"{"workspace_min_mm": [0, 0, 0]}"#).unwrap();
        assert!(Safety::load(&path).is_err());
    }
}

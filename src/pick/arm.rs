//! The arm a picking cycle moves: a [`Driver`] behind the safety limits set up around the
//! cell's box, with the simulated arm's speed model for motion times where it is simulated.

use crate::config::FieldError;
use crate::robot::melfa::{MelfaClient, MelfaConfig};
use crate::robot::sim::{SimArm, SimArmConfig};
use crate::robot::{Driver, Pose, RobotError, SafeDriver, Safety};
use crate::workcell::PartBox;
use nalgebra::Vector3;
use std::sync::Arc;
use std::time::Instant;

/// How far the workspace reaches beyond the box's inner walls along x, mm.
const WORKSPACE_MARGIN_X_MM: f64 = 150.0;
/// How far the workspace reaches beyond the box's inner walls along y (the drop place lies
/// beyond one wall), mm.
const WORKSPACE_MARGIN_Y_MM: f64 = 300.0;
/// The workspace's ceiling above the robot's base, mm.
const WORKSPACE_TOP_MM: f64 = 500.0;
/// Height of the simulated arm's home pose above its base, mm.
const HOME_HEIGHT_MM: f64 = 400.0;

/// Errors of setting up the arm.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    /// The arm (simulated, or a controller over the network) refused or failed a request.
    #[error("robot: {0}")]
    Robot(#[from] RobotError),
    /// The safety limits are invalid.
    #[error("safety limits: {0}")]
    Safety(#[from] FieldError),
}

/// The arm, behind its safety limits.
pub struct CellArm {
    /// The driver, already behind [`SafeDriver`].
    pub driver: Box<dyn Driver>,
    /// The limits every pose is checked against before it is sent.
    pub safety: Safety,
    /// The in-process simulated arm, whose speed model gives the motion times; `None` for a
    /// controller over the network (its moves are timed on the wall clock).
    sim: Option<Arc<SimArm>>,
}

impl CellArm {
    /// The safety limits around a box whose floor centre is at `offset` in the robot's base
    /// frame: the box and a margin, from the base up to [`WORKSPACE_TOP_MM`].
    #[must_use]
    pub fn safety_around(part_box: &PartBox, offset: &Vector3<f64>) -> Safety {
        let (hx, hy) = (
            0.5 * part_box.inner_size_mm[0],
            0.5 * part_box.inner_size_mm[1],
        );
        Safety {
            workspace_min_mm: [
                offset.x - hx - WORKSPACE_MARGIN_X_MM,
                offset.y - hy - WORKSPACE_MARGIN_Y_MM,
                0.0,
            ],
            workspace_max_mm: [
                offset.x + hx + WORKSPACE_MARGIN_X_MM,
                offset.y + hy + WORKSPACE_MARGIN_Y_MM,
                WORKSPACE_TOP_MM,
            ],
            max_override_percent: 100.0,
            ..Safety::default()
        }
    }

    /// The in-process simulated arm (no motion delay: its speed model gives the times), home
    /// over the box, servo on at `override_percent`.
    ///
    /// # Errors
    /// [`ArmError`] when the arm refuses the set-up.
    pub fn simulated(
        part_box: &PartBox,
        offset: &Vector3<f64>,
        override_percent: f64,
    ) -> Result<Self, ArmError> {
        let safety = Self::safety_around(part_box, offset);
        let home = Pose::new(offset.x, offset.y, HOME_HEIGHT_MM, 180.0, 0.0, 0.0);
        let arm = Arc::new(SimArm::new(SimArmConfig {
            time_scale: 0.0,
            home,
            ..SimArmConfig::default()
        }));
        let driver = SafeDriver::new(Arc::clone(&arm), safety.clone())?;
        Self::started(Box::new(driver), safety, Some(arm), override_percent)
    }

    /// A MELFA controller (or `coilpick robot-emu`) at `addr` over the R3 protocol, servo on
    /// at `override_percent`.
    ///
    /// # Errors
    /// [`ArmError`] when it cannot be reached or refuses the set-up.
    pub fn melfa(
        part_box: &PartBox,
        offset: &Vector3<f64>,
        addr: &str,
        override_percent: f64,
    ) -> Result<Self, ArmError> {
        let safety = Self::safety_around(part_box, offset);
        let client = MelfaClient::new(MelfaConfig {
            addr: addr.to_owned(),
            ..MelfaConfig::default()
        });
        let driver = SafeDriver::new(client, safety.clone())?;
        Self::started(Box::new(driver), safety, None, override_percent)
    }

    /// Any driver already behind `safety`, connected and servo on at `override_percent`.
    ///
    /// # Errors
    /// [`ArmError`] when it cannot be reached or refuses the set-up.
    pub fn started(
        driver: Box<dyn Driver>,
        safety: Safety,
        sim: Option<Arc<SimArm>>,
        override_percent: f64,
    ) -> Result<Self, ArmError> {
        driver.connect()?;
        driver.set_servo(true)?;
        driver.set_override(override_percent)?;
        Ok(Self {
            driver,
            safety,
            sim,
        })
    }

    /// A driver already connected and set up by its owner (the workbench's robot window),
    /// behind `safety`; moves are timed on the wall clock.
    #[must_use]
    pub fn attached(driver: Box<dyn Driver>, safety: Safety) -> Self {
        Self {
            driver,
            safety,
            sim: None,
        }
    }

    /// Moves (joint or linear) and returns the motion time, s.
    ///
    /// # Errors
    /// [`RobotError`] when the arm refuses or fails the move.
    pub fn go(&self, target: &Pose, linear: bool) -> Result<f64, RobotError> {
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
    ///
    /// # Errors
    /// [`RobotError`] when the arm does not answer.
    pub fn pose(&self) -> Result<Pose, RobotError> {
        Ok(self.driver.state()?.pose)
    }
}

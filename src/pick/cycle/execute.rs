//! The execution of a cycle's decision with the arm: a pick (open, approach, guarded descent,
//! close, lift and put down, or retreat) or a push of the pile along a planned path.

use super::{CycleError, Observation, PickPoses, Ranking, Run};
use crate::pick::geometry::{GripperPart, ObstacleKind, ToolFrame};
use crate::pick::planner::{GraspPlan, ObstacleModel};
use crate::pick::push::StirPlan;
use crate::pick::report::{Attempt, Cause, CycleTimes, Outcome, StirRecord};
use crate::pick::targets::Target;
use crate::pick::world::{Contact, PickWorld};
use crate::robot::Gripper;

impl<W: PickWorld> Run<'_, W> {
    /// Executes a pick an operator chose and confirmed ([`super::Picker::plan_detection`] on
    /// `seen`), as a cycle executes its own: open, approach, guarded descent, close, lift and
    /// put down, or retreat; the attempt, also kept in [`Run::attempts`].
    ///
    /// # Errors
    /// [`CycleError`] when the arm or the cell fail.
    pub fn pick_planned(
        &mut self,
        seen: &Observation,
        plan: &GraspPlan,
        model: ObstacleModel,
    ) -> Result<Attempt, CycleError> {
        let ranking = self.picker.rank(seen);
        let attempt = self.pick(seen, &ranking, 0, plan, model, CycleTimes::default())?;
        self.attempts.push(attempt.clone());
        Ok(attempt)
    }

    /// Pushes the pile along a plan chosen elsewhere ([`super::Picker::choose`]), as a cycle
    /// pushes it: the record, also kept in [`Run::stirs`]; `None` when a pose is outside the
    /// limits (nothing moved). What the run remembers of it is the caller's
    /// ([`super::Picker::pushed`]).
    ///
    /// # Errors
    /// [`CycleError`] when the arm or the cell fail.
    pub fn push_planned(
        &mut self,
        plan: StirPlan,
        why: String,
        detected: usize,
    ) -> Result<Option<StirRecord>, CycleError> {
        let record = self.push(plan, why, detected)?;
        if let Some(r) = &record {
            self.stirs.push(r.clone());
        }
        Ok(record)
    }

    /// Executes the pick of `plan`: open, approach, descend (guarded), close where the
    /// fingertips still reach past the axis, and lift and put down what is held, or retreat.
    pub(super) fn pick(
        &mut self,
        seen: &Observation,
        ranking: &Ranking,
        blocked: usize,
        plan: &GraspPlan,
        model: ObstacleModel,
        times: CycleTimes,
    ) -> Result<Attempt, CycleError> {
        let mut attempt = Attempt {
            springs_in_box: self.world.springs_in_box().unwrap_or(seen.targets.len()),
            detected: seen.targets.len(),
            blocked,
            detection: plan.target,
            model,
            grasp_mm: [plan.frame.grasp.x, plan.frame.grasp.y, plan.frame.grasp.z],
            tilt_deg: plan.frame.tilt_deg(),
            clearance_mm: plan.clearance_mm.is_finite().then_some(plan.clearance_mm),
            confidence: ranking.confidences.get(plan.target).copied().unwrap_or(1.0),
            resting: ranking.resting.get(plan.target).copied().unwrap_or(true),
            surface: seen.evidence.get(plan.target).copied(),
            outcome: Outcome::Failed {
                cause: Cause::MissedGrasp,
                detail: String::new(),
            },
            times,
        };
        let (outcome, closed_empty, motion_s) = self.execute_pick(plan, &seen.targets)?;
        match &outcome {
            Outcome::Picked { .. } => self.picker.memory.pick_held(),
            Outcome::Failed { .. } => self.picker.memory.pick_failed(
                plan.frame.grasp,
                closed_empty,
                self.picker.setup.options.max_tries_per_place,
            ),
        }
        attempt.outcome = outcome;
        attempt.times.motion_s = motion_s;
        attempt.times.settle_s = self.world.settle();
        Ok(attempt)
    }

    /// The arm's part of a pick; its outcome, whether the fingers closed on nothing, and the
    /// motion time, s.
    fn execute_pick(
        &mut self,
        plan: &GraspPlan,
        targets: &[Target],
    ) -> Result<(Outcome, bool, f64), CycleError> {
        let g = &self.picker.setup.params.gripper;
        let robot_from_cell = self.world.robot_from_cell().clone();
        let poses = PickPoses {
            approach: robot_from_cell.pose(
                &plan.frame,
                &plan.frame.approach_start(g.approach_distance_mm),
            ),
            grasp: robot_from_cell.pose(&plan.frame, &plan.frame.grasp),
            lift: robot_from_cell
                .pose(&plan.frame, &plan.frame.grasp)
                .raised(g.lift_height_mm),
        };
        let safety = &self.arm.safety;
        let limits = safety
            .check_target(&poses.approach)
            .and_then(|()| safety.check_target(&poses.grasp))
            .and_then(|()| safety.check_target(&poses.lift));
        if let Err(e) = limits {
            let outcome = Outcome::Failed {
                cause: Cause::OutsideLimits,
                detail: e.to_string(),
            };
            return Ok((outcome, false, 0.0));
        }
        let (contact, mut motion_s) = self.descend(plan, &poses)?;
        // The cell judges the grasp where the arm really is.
        let stopped_at = robot_from_cell.tool_frame(&self.arm.pose()?);
        if let Some(c) = contact {
            self.remember_felt(&c, &stopped_at, plan.opening_mm);
        }
        let closes = contact.is_none_or(|c| c.short_mm <= g.guard_close_within_mm);
        if closes {
            self.arm.driver.set_gripper(Gripper::Closed)?;
            motion_s += self.picker.setup.options.gripper_time_s;
        }
        let judgement = self.world.judge(
            self.arm,
            &stopped_at,
            plan.opening_mm,
            g.approach_distance_mm,
            contact,
        );
        let closed_empty = judgement.closed_empty;
        let outcome = match judgement.result {
            Ok(j) => self.lift_and_put_down(j, &poses, &mut motion_s)?,
            Err(failure) => {
                let detail = self.failure_detail(failure.detail, judgement.hit, plan, targets);
                self.retreat(closes, &poses, &judgement.touched, &mut motion_s)?;
                Outcome::Failed {
                    cause: failure.cause,
                    detail,
                }
            }
        };
        Ok((outcome, closed_empty, motion_s))
    }

    /// Opens the gripper, goes to the approach's start and down it, guarded where the gripper
    /// is (it stops at the first contact); where it stopped, and the motion time, s.
    fn descend(
        &mut self,
        plan: &GraspPlan,
        poses: &PickPoses,
    ) -> Result<(Option<Contact>, f64), CycleError> {
        let g = &self.picker.setup.params.gripper;
        let arm = self.arm;
        arm.driver.set_gripper(Gripper::Open)?;
        let mut motion_s = arm.go(&poses.approach, false)?;
        let contact = if g.guarded_descent {
            let (contact, s) = self.world.descend_guarded(
                arm,
                &plan.frame,
                plan.opening_mm,
                g.approach_distance_mm,
            )?;
            motion_s += s;
            contact
        } else {
            motion_s += arm.go(&poses.grasp, true)?;
            None
        };
        Ok((contact, motion_s))
    }

    /// The arm felt steel where a guarded descent stopped on something that is not the box:
    /// the bottom of the part that touched, which the planner keeps away from from then on.
    fn remember_felt(&mut self, contact: &Contact, stopped_at: &ToolFrame, opening_mm: f64) {
        if matches!(contact.kind, ObstacleKind::Floor | ObstacleKind::Wall) {
            return;
        }
        let g = &self.picker.setup.params.gripper;
        let x = 0.5 * opening_mm + 0.5 * g.finger_thickness_mm;
        let (x, z) = match contact.part {
            GripperPart::FingerMinus => (-x, g.tip_depth_mm),
            GripperPart::FingerPlus => (x, g.tip_depth_mm),
            GripperPart::Palm => (0.0, g.tip_depth_mm - g.finger_length_mm),
        };
        self.picker.memory.felt.push(stopped_at.to_cell(x, 0.0, z));
    }

    /// Lifts the held spring `index` and, with [`Run::put_down`], puts it down and opens; the
    /// outcome. The motion time is
    /// added to `motion_s`.
    fn lift_and_put_down(
        &mut self,
        index: usize,
        poses: &PickPoses,
        motion_s: &mut f64,
    ) -> Result<Outcome, CycleError> {
        let arm = self.arm;
        *motion_s += arm.go(&poses.lift, true)?;
        let spring = self.world.take_out(index);
        if self.put_down {
            *motion_s += arm.go(&self.drop_pose, false)?;
            arm.driver.set_gripper(Gripper::Open)?;
            *motion_s += self.picker.setup.options.gripper_time_s;
        }
        Ok(Outcome::Picked { spring })
    }

    /// Opens the gripper if it closed, goes back up the approach, and lets the cell move what
    /// the fingers touched. The motion time is added to `motion_s`.
    fn retreat(
        &mut self,
        closed: bool,
        poses: &PickPoses,
        touched: &[usize],
        motion_s: &mut f64,
    ) -> Result<(), CycleError> {
        let arm = self.arm;
        if closed {
            arm.driver.set_gripper(Gripper::Open)?;
            *motion_s += self.picker.setup.options.gripper_time_s;
        }
        *motion_s += arm.go(&poses.approach, true)?;
        self.world.disturb(touched);
        Ok(())
    }

    /// A failure's words, with what the cell knows of the spring hit: whether it was
    /// detected, and how far below the grasp its centre lay.
    fn failure_detail(
        &self,
        mut detail: String,
        hit: Option<usize>,
        plan: &GraspPlan,
        targets: &[Target],
    ) -> String {
        let hit_center = hit.and_then(|j| {
            let known = self.world.known_springs()?;
            known.get(j).map(|s| s.center)
        });
        if let Some(c) = hit_center {
            let radius = 0.5 * self.picker.setup.params.vision.spring.outer_diameter_mm;
            let seen = targets.iter().any(|t| (t.center - c).norm() < radius);
            detail.push_str(&format!(
                " ({}, centre {:.0} mm below the grasp)",
                if seen { "detected" } else { "not detected" },
                plan.frame.grasp.z - c.z
            ));
        }
        detail
    }

    /// Moves the closed gripper along `plan` with the arm and pushes the pile with it; the
    /// record of it. `None` when a pose is outside the limits (nothing moved).
    pub(super) fn push(
        &mut self,
        plan: StirPlan,
        why: String,
        detected: usize,
    ) -> Result<Option<StirRecord>, CycleError> {
        let o = self.picker.setup.options;
        let Some((path, poses)) = self.picker.push_poses(&plan, self.world.robot_from_cell())
        else {
            return Ok(None);
        };
        if poses
            .iter()
            .any(|p| self.arm.safety.check_target(p).is_err())
        {
            return Ok(None);
        }
        self.arm.driver.set_gripper(Gripper::Closed)?;
        let mut motion_s = o.gripper_time_s;
        for (i, p) in poses.iter().enumerate() {
            motion_s += self.arm.go(p, i > 0)?;
        }
        let pushed = self.world.push(&path);
        Ok(Some(StirRecord {
            pile_clearance_mm: pushed.pile_clearance_mm,
            after_attempts: self.attempts.len(),
            springs_in_box: self.world.springs_in_box().unwrap_or(detected),
            detected,
            why,
            plan,
            motion_s,
            physics_s: pushed.physics_s,
            swept_mm: pushed.swept_mm,
            stalled: pushed.stalled,
            peak_force_n: pushed.peak_force_n,
            max_lift_mm: pushed.max_lift_mm,
        }))
    }
}

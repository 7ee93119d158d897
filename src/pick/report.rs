//! What a run of picking cycles reports: each attempt and stir with its outcome and times,
//! each run's end and the springs it left, and the trial's summary (the paper's per-trial and
//! per-spring success, failures by cause).

use super::geometry::ObstacleKind;
use super::planner::ObstacleModel;
use super::push::StirPlan;
use super::surface::SurfaceEvidence;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Why a pick failed (or a spring was left).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// A finger or the palm hit the box (wall or floor) on the way down.
    BoxWall,
    /// A finger or the palm hit another spring on the way down.
    Neighbour,
    /// The fingers closed on no spring, or landed on the one they were meant to hold.
    MissedGrasp,
    /// A pose of the pick was outside the safety limits; nothing moved.
    OutsideLimits,
    /// Left in the box at the end without being detected.
    NotDetected,
}

impl Cause {
    /// The cause of a gripper meeting `kind` on the way down.
    #[must_use]
    pub fn of_collision(kind: ObstacleKind) -> Self {
        match kind {
            ObstacleKind::Floor | ObstacleKind::Wall => Self::BoxWall,
            ObstacleKind::Spring(_)
            | ObstacleKind::Seen
            | ObstacleKind::Surface
            | ObstacleKind::Felt => Self::Neighbour,
        }
    }

    /// The name used in reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::BoxWall => "box wall",
            Self::Neighbour => "neighbour",
            Self::MissedGrasp => "missed grasp",
            Self::OutsideLimits => "outside limits",
            Self::NotDetected => "not detected",
        }
    }

    /// The key in JSON reports and recordings (`box_wall`, `missed_grasp`, ...).
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Self::BoxWall => "box_wall",
            Self::Neighbour => "neighbour",
            Self::MissedGrasp => "missed_grasp",
            Self::OutsideLimits => "outside_limits",
            Self::NotDetected => "not_detected",
        }
    }
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunEnd {
    /// Every spring left the box.
    BoxEmpty,
    /// The run made as many attempts as it may ([`crate::pick::trial::TrialOptions`]: three per
    /// spring poured and ten more).
    AttemptLimit {
        /// The limit.
        attempts: usize,
    },
    /// The operator stopped it.
    Stopped,
    /// Nothing could be picked, nudged or stirred any more; why, in words.
    NothingToDo {
        /// What the last cycle found.
        why: String,
    },
}

impl std::fmt::Display for RunEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BoxEmpty => write!(f, "box empty"),
            Self::AttemptLimit { attempts } => write!(f, "{attempts} attempts"),
            Self::Stopped => write!(f, "stopped"),
            Self::NothingToDo { why } => write!(f, "{why}"),
        }
    }
}

impl Serialize for RunEnd {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Why a pick failed, as the cell judged it.
#[derive(Debug, Clone, PartialEq)]
pub struct PickFailure {
    /// The cause.
    pub cause: Cause,
    /// What happened, in words.
    pub detail: String,
}

/// How an attempt ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "result")]
pub enum Outcome {
    /// The spring left the box in the gripper.
    Picked {
        /// Its index in the poured pile.
        spring: usize,
    },
    /// It did not.
    Failed {
        /// Why.
        cause: Cause,
        /// What happened, in words.
        detail: String,
    },
}

/// One pick attempt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Springs in the box before it.
    pub springs_in_box: usize,
    /// Springs detected in that cycle.
    pub detected: usize,
    /// Detections skipped as blocked before this one was planned.
    pub blocked: usize,
    /// The detection picked (position in pick order).
    pub detection: usize,
    /// The obstacle model the approach was planned with.
    pub model: ObstacleModel,
    /// Grasp point, cell frame, mm.
    pub grasp_mm: [f64; 3],
    /// Tilt of the approach from vertical, degrees.
    pub tilt_deg: f64,
    /// Planned clearance, mm (None without collision check).
    pub clearance_mm: Option<f64>,
    /// The detection's confidence (share of its highlights paired, times the template
    /// score).
    pub confidence: f64,
    /// Whether the detection could rest where it was seen ([`resting`]): on the floor or on
    /// steel under it.
    pub resting: bool,
    /// What the dense surface said of the detection (`None` without it).
    pub surface: Option<SurfaceEvidence>,
    /// How it ended.
    pub outcome: Outcome,
    /// What the cycle took.
    pub times: CycleTimes,
}

/// One stir of the pile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StirRecord {
    /// Pick attempts made in the run before it.
    pub after_attempts: usize,
    /// Springs in the box.
    pub springs_in_box: usize,
    /// Springs detected in the image that led to it.
    pub detected: usize,
    /// Why: nothing feasible, or failed picks in a row.
    pub why: String,
    /// The sweep.
    pub plan: StirPlan,
    /// Simulated motion time, s.
    pub motion_s: f64,
    /// Wall-clock time of the physics (push and re-settle), s.
    pub physics_s: f64,
    /// Smallest gap between two springs' wires after it, mm (negative: they interpenetrate;
    /// a check on the physics, as for the poured pile); only where the cell knows the wires.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pile_clearance_mm: Option<f64>,
    /// How far along its path the gripper got, mm (from above the walls, down, across, up).
    pub swept_mm: f64,
    /// Whether the sweep stopped on a jam (the force limit) before its end.
    pub stalled: bool,
    /// The largest force the gripper pushed with, N.
    pub peak_force_n: f64,
    /// The most the gripper rose over its path where the pile held it back, mm.
    pub max_lift_mm: f64,
}

/// One run: a pile emptied as far as it goes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    /// Seed of the pile.
    pub seed: u64,
    /// Springs poured.
    pub springs: usize,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// Every stir, in order.
    pub stirs: Vec<StirRecord>,
    /// Springs picked.
    pub picked: usize,
    /// Springs left in the box.
    pub left: usize,
    /// Of those, not detected in the last image.
    pub left_not_detected: usize,
    /// Where the springs left lie (the simulation's truth), so a run that did not empty the
    /// box can be looked into.
    pub left_springs: Vec<LeftSpring>,
    /// Why the run ended.
    pub end: RunEnd,
    /// Wall-clock time of pouring the pile, s.
    pub pour_s: f64,
}

impl RunReport {
    /// Failed attempts by cause, and `not_detected` for springs left undetected.
    #[must_use]
    pub fn failures(&self) -> BTreeMap<Cause, usize> {
        let mut out = BTreeMap::new();
        for a in &self.attempts {
            if let Outcome::Failed { cause, .. } = &a.outcome {
                *out.entry(*cause).or_insert(0) += 1;
            }
        }
        if self.left_not_detected > 0 {
            out.insert(Cause::NotDetected, self.left_not_detected);
        }
        out
    }
}

/// A spring left in the box at the end of a run, as the simulation knows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeftSpring {
    /// Its number in the poured pile.
    pub id: usize,
    /// Centre, cell frame (box floor centre, z up), mm.
    pub center_mm: [f64; 3],
    /// Inclination of its axis from the floor, deg.
    pub theta_deg: f64,
    /// Distance from its centre to the nearest wall, mm.
    pub wall_distance_mm: f64,
    /// Whether the last detection found it (a detected centre within a coil radius).
    pub detected: bool,
}

/// Times of one cycle (or their means over many), s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CycleTimes {
    /// Rendering the stereo pair (wall clock).
    pub render_s: f64,
    /// Detection (wall clock).
    pub detect_s: f64,
    /// Planning (wall clock).
    pub plan_s: f64,
    /// Arm motion and gripper (simulated).
    pub motion_s: f64,
    /// Re-settling the pile (wall clock, simulation only).
    pub settle_s: f64,
}

/// A whole trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialReport {
    /// Whether approaches were checked for collisions.
    pub collision_check: bool,
    /// Springs per run.
    pub springs: usize,
    /// The runs.
    pub runs: Vec<RunReport>,
    /// Picked / attempts over all runs.
    pub per_trial_success: f64,
    /// Picked / springs poured over all runs.
    pub per_spring_success: f64,
    /// Failures by cause over all runs.
    pub failures: BTreeMap<Cause, usize>,
    /// Mean time per attempt.
    pub cycle: CycleTimes,
    /// Stirs over all runs.
    pub stirs: usize,
    /// Mean simulated motion time of a stir, s.
    pub stir_motion_s: f64,
}

impl TrialReport {
    /// Sums the runs up.
    #[must_use]
    pub fn of(runs: Vec<RunReport>, springs: usize, collision_check: bool) -> Self {
        let attempts: Vec<&Attempt> = runs.iter().flat_map(|r| &r.attempts).collect();
        let picked: usize = runs.iter().map(|r| r.picked).sum();
        let poured: usize = runs.iter().map(|r| r.springs).sum();
        let mut failures = BTreeMap::new();
        for r in &runs {
            for (c, n) in r.failures() {
                *failures.entry(c).or_insert(0) += n;
            }
        }
        let n = attempts.len().max(1) as f64;
        let mean =
            |f: fn(&CycleTimes) -> f64| attempts.iter().map(|a| f(&a.times)).sum::<f64>() / n;
        let stirs: Vec<&StirRecord> = runs.iter().flat_map(|r| &r.stirs).collect();
        let stir_motion_s =
            stirs.iter().map(|s| s.motion_s).sum::<f64>() / stirs.len().max(1) as f64;
        Self {
            collision_check,
            springs,
            stirs: stirs.len(),
            stir_motion_s,
            per_trial_success: picked as f64 / attempts.len().max(1) as f64,
            per_spring_success: picked as f64 / poured.max(1) as f64,
            failures,
            cycle: CycleTimes {
                render_s: mean(|a| a.render_s),
                detect_s: mean(|a| a.detect_s),
                plan_s: mean(|a| a.plan_s),
                motion_s: mean(|a| a.motion_s),
                settle_s: mean(|a| a.settle_s),
            },
            runs,
        }
    }

    /// A text table for the terminal.
    #[must_use]
    pub fn table(&self) -> String {
        let mut s = format!(
            "collision check: {}\n{:>4} {:>6} {:>8} {:>6} {:>7} {:>5} {:>10}  end\n",
            if self.collision_check {
                "on"
            } else {
                "off (the paper's grasp)"
            },
            "run",
            "seed",
            "attempts",
            "stirs",
            "picked",
            "left",
            "undetected"
        );
        for (k, r) in self.runs.iter().enumerate() {
            s.push_str(&format!(
                "{:>4} {:>6} {:>8} {:>6} {:>7} {:>5} {:>10}  {}\n",
                k + 1,
                r.seed,
                r.attempts.len(),
                r.stirs.len(),
                r.picked,
                r.left,
                r.left_not_detected,
                r.end
            ));
            for l in &r.left_springs {
                s.push_str(&format!(
                    "{:>11} left: spring {} at ({:.0}, {:.0}, {:.0}) mm, theta {:.0} deg, {:.0} mm \
                     from a wall, {}\n",
                    "",
                    l.id,
                    l.center_mm[0],
                    l.center_mm[1],
                    l.center_mm[2],
                    l.theta_deg,
                    l.wall_distance_mm,
                    if l.detected {
                        "detected"
                    } else {
                        "not detected"
                    }
                ));
            }
        }
        s.push_str(&format!(
            "per-trial success {:.1} %   per-spring success {:.1} %\nfailures:",
            100.0 * self.per_trial_success,
            100.0 * self.per_spring_success
        ));
        if self.failures.is_empty() {
            s.push_str(" none");
        }
        for (c, n) in &self.failures {
            s.push_str(&format!(" {} {n};", c.name()));
        }
        let c = &self.cycle;
        s.push_str(&format!(
            "\ncycle (mean per attempt): render {:.2} s, detection {:.2} s, planning {:.3} s, \
             motion {:.2} s (simulated); re-settling {:.2} s (simulation only)\n",
            c.render_s, c.detect_s, c.plan_s, c.motion_s, c.settle_s
        ));
        if self.stirs > 0 {
            s.push_str(&format!(
                "stirs: {} (motion {:.2} s each, simulated)\n",
                self.stirs, self.stir_motion_s
            ));
        }
        s
    }
}

/// What a cycle decided, and how it went.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Decision<'a> {
    /// A pick attempt.
    Pick(&'a Attempt),
    /// A stir of the pile, when nothing could be grasped.
    Stir(&'a StirRecord),
}

/// A recorded decision read back: a pick attempt, or a push of the pile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Recorded {
    /// A push of the pile (it has a `why` and a `plan`).
    Stir(StirRecord),
    /// A pick attempt.
    Pick(Attempt),
}

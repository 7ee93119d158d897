//! Pushing the pile (beyond the paper) when no detected spring can be grasped without
//! collision: a nudge of one blocked spring away from the wall or the neighbour that blocks it,
//! a slide of a lying one lengthwise out from beside a neighbour, or a stir, one straight sweep
//! of the closed gripper across the box through the crowded top of the pile, so the springs
//! spread out and others come into view. Real bin-picking cells do the same (or shake the bin);
//! the simulated cell pushes the springs with a force-limited servoed body
//! (`sim::physics::stir`).

use crate::workcell::{GripperConfig, PartBox};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

pub mod nudge;
pub mod stir;

pub use nudge::{
    NUDGE_PRESS_MM, SLIDE_FREE_LENGTHS, nudge_direction, plan_nudge, plan_nudge_of, plan_slide,
    plan_slide_of, slide_sense,
};
pub use stir::{plan_stir, plan_sweep};

/// A tool pushed through the pile: boxes aligned with the cell's axes (centre offset from the
/// tool's origin, half sizes), the origin moved along `path_mm` (cell frame) at `speed_mm_s`,
/// as the closed gripper of an arm stirring the pile.
#[derive(Debug, Clone, PartialEq)]
pub struct StirPath {
    /// The tool's boxes: centre relative to the tool's origin and half sizes along the
    /// tool's x, y, z (the cell's, turned by `yaw_rad` about the vertical), mm.
    pub boxes_mm: Vec<([f64; 3], [f64; 3])>,
    /// How far the tool is turned about the vertical, rad (0: its axes are the cell's).
    pub yaw_rad: f64,
    /// Way points of the tool's origin, cell frame, mm.
    pub path_mm: Vec<Point3<f64>>,
    /// Speed along the path, mm/s.
    pub speed_mm_s: f64,
    /// The largest force the arm pushes the tool with, N; `None`: the tool moves as commanded
    /// whatever it meets (a kinematic body).
    pub max_force_n: Option<f64>,
    /// With a force limit: the sweep stops when the tool lags this far behind the commanded
    /// path, mm (the arm's protective stop on a jam).
    pub stall_lag_mm: f64,
}

impl StirPath {
    /// Length of the path, mm.
    #[must_use]
    pub fn length_mm(&self) -> f64 {
        self.path_mm.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Where the tool's centre is `s_mm` along the path (clamped to its ends).
    #[must_use]
    pub fn at(&self, s_mm: f64) -> Option<Point3<f64>> {
        let mut left = s_mm.max(0.0);
        for w in self.path_mm.windows(2) {
            let d = (w[1] - w[0]).norm();
            if left <= d && d > 0.0 {
                return Some(w[0] + (w[1] - w[0]) * (left / d));
            }
            left -= d;
        }
        self.path_mm.last().copied()
    }
}

/// A force-limited sweep stops when the fingers lag this far behind the commanded path, mm:
/// the arm's protective stop on a jam.
pub const STALL_LAG_MM: f64 = 5.0;

/// A planned sweep of the closed gripper across the box, or a nudge of one spring.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StirPlan {
    /// A sweep across the box ([`plan_stir`]) or a nudge of one spring ([`plan_nudge`]).
    pub kind: StirKind,
    /// Where the fingertips enter the pile, cell frame, mm.
    pub start_mm: [f64; 3],
    /// Where the sweep ends, cell frame, mm.
    pub end_mm: [f64; 3],
    /// Unit direction of the sweep, cell frame.
    pub direction: [f64; 3],
    /// The direction the closed fingers close along (horizontal, cell frame): along the
    /// sweep, so the fingers push with their narrow side; across it for a nudge, so that the
    /// palm's narrow side is toward the wall the spring is drawn from.
    pub closing: [f64; 3],
    /// Height of the fingertips above the box floor during the sweep, mm.
    pub tip_height_mm: f64,
    /// Points of steel (seen or recognised) in the band the sweep goes through.
    pub crowd: usize,
    /// Height of the fingertips where the descent at the start stopped (a guarded descent
    /// stops on the first spring it touches), at least `tip_height_mm`; from there the sweep
    /// slopes down to `tip_height_mm` at one in two, mm.
    pub entry_tip_mm: f64,
}

impl StirPlan {
    /// Whether the fingers' path passes within `radius_mm` of `p`, horizontally (cell
    /// frame): where the stir may have moved what was there.
    #[must_use]
    pub fn reaches(&self, p: &Point3<f64>, radius_mm: f64) -> bool {
        let (a, b) = (
            nalgebra::Vector2::new(self.start_mm[0], self.start_mm[1]),
            nalgebra::Vector2::new(self.end_mm[0], self.end_mm[1]),
        );
        let q = nalgebra::Vector2::new(p.x, p.y);
        let ab = b - a;
        let t = if ab.norm_squared() > 1e-12 {
            ((q - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + ab * t - q).norm() <= radius_mm
    }

    /// The line a sweep followed: whether along the box's x axis, and where across it, mm
    /// (cell frame). `None` for a nudge.
    #[must_use]
    pub fn line(&self) -> Option<SweepLine> {
        (self.kind == StirKind::Sweep).then(|| {
            let along_x = self.direction[0].abs() >= self.direction[1].abs();
            SweepLine {
                along_x,
                across_mm: if along_x {
                    self.start_mm[1]
                } else {
                    self.start_mm[0]
                },
            }
        })
    }
}

/// The line of a sweep across the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepLine {
    /// Along the box's x axis (else its y axis).
    pub along_x: bool,
    /// Where across the box the line runs, cell frame, mm.
    pub across_mm: f64,
}

/// What a [`StirPlan`] does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StirKind {
    /// A sweep across the box through the crowded top of the pile.
    Sweep,
    /// The closed fingers pressed on top of one spring and drawn away from what blocks its
    /// grasp (a wall or a neighbour), rolling it along.
    Nudge,
    /// The closed fingers set down beyond one end of a lying spring and pushed along its
    /// axis, sliding it lengthwise out from beside a neighbour it touches ([`plan_slide`]).
    Slide,
}

impl StirPlan {
    /// How far the tool's boxes ([`Self::tool_boxes_mm`]) are turned about the vertical, rad:
    /// 0 when `closing` lies along a box axis (the boxes are along the cell's axes), else
    /// the angle of `closing` from the cell's x axis.
    #[must_use]
    pub fn tool_yaw_rad(&self) -> f64 {
        if self.closing_along_box_axis() {
            0.0
        } else {
            self.closing[1].atan2(self.closing[0])
        }
    }

    fn closing_along_box_axis(&self) -> bool {
        self.closing[0].abs() < 1e-9 || self.closing[1].abs() < 1e-9
    }

    /// How far the tool reaches from the middle of its fingertips along the cell's x and y,
    /// mm (its boxes turned by [`Self::tool_yaw_rad`]).
    #[must_use]
    pub fn tool_reach_mm(&self, gripper: &GripperConfig) -> [f64; 2] {
        self.tool_reach_below_mm(gripper, f64::INFINITY)
    }

    /// [`Self::tool_reach_mm`] of the parts of the tool that come lower than `above_tips_mm`
    /// over the fingertips: what must stay inside walls whose tops are that far above them
    /// (the palm passes over the walls when the fingertips work high enough).
    #[must_use]
    pub fn tool_reach_below_mm(&self, gripper: &GripperConfig, above_tips_mm: f64) -> [f64; 2] {
        let (s, c) = self.tool_yaw_rad().sin_cos();
        let (mut rx, mut ry) = (0.0_f64, 0.0_f64);
        for (m, h) in self.tool_boxes_mm(gripper) {
            if m[2] - h[2] >= above_tips_mm {
                continue;
            }
            let (mx, my) = (c * m[0] - s * m[1], s * m[0] + c * m[1]);
            rx = rx.max(mx.abs() + c.abs() * h[0] + s.abs() * h[1]);
            ry = ry.max(my.abs() + s.abs() * h[0] + c.abs() * h[1]);
        }
        [rx, ry]
    }

    /// The closed gripper as boxes, relative to the middle of the fingertips: the fingers
    /// (both thicknesses along `closing`, their width across, their length up) and the palm
    /// above them; centre and half sizes, mm. Along the cell's axes when `closing` lies
    /// along one, else along `closing` (x), across it (y) and up: turned by
    /// [`Self::tool_yaw_rad`].
    #[must_use]
    pub fn tool_boxes_mm(&self, gripper: &GripperConfig) -> Vec<([f64; 3], [f64; 3])> {
        let along_x =
            !self.closing_along_box_axis() || self.closing[0].abs() >= self.closing[1].abs();
        let orient = |along: f64, across: f64, up: f64| {
            if along_x {
                [along, across, up]
            } else {
                [across, along, up]
            }
        };
        let l = gripper.finger_length_mm;
        let [px, py, pz] = gripper.palm_size_mm;
        vec![
            (
                [0.0, 0.0, 0.5 * l],
                orient(
                    gripper.finger_thickness_mm,
                    0.5 * gripper.finger_width_mm,
                    0.5 * l,
                ),
            ),
            (
                [0.0, 0.0, l + 0.5 * pz],
                orient(0.5 * px, 0.5 * py, 0.5 * pz),
            ),
        ]
    }

    /// The path of the fingertips, for the physics and the arm alike: down from above the
    /// walls onto the start, across, and up again, at `speed_mm_s`, pushing with at most
    /// `max_force_n` (`None`: as hard as it takes); a jam stops it ([`STALL_LAG_MM`]).
    #[must_use]
    pub fn path(
        &self,
        gripper: &GripperConfig,
        part_box: &PartBox,
        speed_mm_s: f64,
        max_force_n: Option<f64>,
    ) -> StirPath {
        let tips = self.tip_path();
        let above = part_box.wall_height_mm + 10.0;
        let (s, e) = (tips[0], tips[tips.len() - 1]);
        let mut path = vec![Point3::new(s.x, s.y, above.max(s.z))];
        path.extend(tips.iter().copied());
        path.push(Point3::new(e.x, e.y, above.max(e.z)));
        StirPath {
            boxes_mm: self.tool_boxes_mm(gripper),
            yaw_rad: self.tool_yaw_rad(),
            path_mm: path,
            speed_mm_s,
            max_force_n,
            stall_lag_mm: STALL_LAG_MM,
        }
    }

    /// The fingertips' path in the pile: the entry point, where the slope from the entry
    /// height reaches the sweep height at one in two (when the descent stopped higher), the
    /// end; cell frame, mm.
    #[must_use]
    pub fn tip_path(&self) -> Vec<Point3<f64>> {
        let start = Point3::from(self.start_mm);
        let end = Point3::from(self.end_mm);
        let entry = Point3::new(start.x, start.y, self.entry_tip_mm.max(self.tip_height_mm));
        let drop = entry.z - self.tip_height_mm;
        let length = (end - start).norm();
        if drop <= 1e-6 || length <= 0.0 {
            return vec![entry, end];
        }
        let ramp = (2.0 * drop).min(0.5 * length);
        vec![entry, start + (end - start) * (ramp / length), end]
    }
}

/// How far a point at `p` (one coordinate, mm) can move at `v` per unit of travel before it
/// leaves `-limit_mm..=limit_mm`, in units of travel; infinite when `v` is about 0.
#[must_use]
pub fn room_along_mm(p: f64, v: f64, limit_mm: f64) -> f64 {
    if v.abs() < 1e-9 {
        f64::INFINITY
    } else {
        (limit_mm * v.signum() - p) / v
    }
}

impl StirPlan {
    /// A nudge's sweep height from where its descent stopped (`entry_tip_mm`): pressed
    /// `press_mm` into the spring, so the arm's force control holds the fingers down on it.
    pub fn press_below_entry(&mut self, press_mm: f64) {
        self.tip_height_mm = (self.entry_tip_mm - press_mm).max(0.0);
        self.start_mm[2] = self.tip_height_mm;
        self.end_mm[2] = self.tip_height_mm;
    }
}

/// How deep a push may start: where the guarded descent of the closed gripper at the start of
/// a plan stops, as the fingertips' height above the floor, mm (at least the plan's
/// `tip_height_mm`); `None` where the cell cannot tell before moving.
pub type EntryProbe<'a> = &'a dyn Fn(&StirPlan) -> Option<f64>;

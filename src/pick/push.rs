//! Pushing the pile (beyond the paper) when no detected spring can be grasped without
//! collision: a nudge of one blocked spring away from the wall or the neighbour that blocks it,
//! a slide of a lying one lengthwise out from beside a neighbour, or a stir, one straight sweep
//! of the closed gripper across the box through the crowded top of the pile, so the springs
//! spread out and others come into view. Real bin-picking cells do the same (or shake the bin);
//! the simulated cell pushes the springs with a force-limited servoed body
//! (`sim::physics::stir`).

use super::geometry::ObstacleKind;
use super::planner::Planner;
use super::targets::Target;
use crate::spring::SpringSpec;
use crate::workcell::GripperConfig;
use crate::workcell::PartBox;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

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

/// Under this many points of steel in its band a sweep goes low: a spring radius above the
/// floor.
const SPARSE_BAND: usize = 5;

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

/// Plans the `k`-th stir of a run: sweeps alternate between the box's x and y directions (and
/// their sense), from next to one wall to two spring diameters short of the other. The line
/// is the one, of those the fingers and palm fit along with `margin_mm` to the walls, through
/// the most steel in a band one spring diameter wide; the fingertips go one spring diameter
/// below the top of the steel in that band (its 80th percentile height; with fewer than five
/// points, the floor), no lower than a spring radius above the floor. `steel_mm` are the
/// points known to be steel: highlights seen in both images and the tops of recognised
/// springs (cell frame). Lines within a band of one in `avoid` (swept already, to no avail)
/// are passed over while another line fits. `None` when the box is too small for the
/// gripper.
#[must_use]
pub fn plan_stir(
    part_box: &PartBox,
    spec: &SpringSpec,
    gripper: &GripperConfig,
    steel_mm: &[Point3<f64>],
    k: usize,
    margin_mm: f64,
    avoid: &[SweepLine],
) -> Option<StirPlan> {
    let b = part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    let along_x = k.is_multiple_of(2);
    let forward = (k / 2).is_multiple_of(2);
    // Half sizes of the block along the sweep and across it.
    let (h_along, h_across) = (gripper.finger_thickness_mm, 0.5 * gripper.finger_width_mm);
    let (len_half, wid_half) = if along_x { (hx, hy) } else { (hy, hx) };
    // The palm, above the fingers, is wider: it stays inside the walls too.
    let [palm_along, palm_across, _] = gripper.palm_size_mm.map(|v| 0.5 * v);
    let reach_along = len_half - h_along.max(palm_along) - margin_mm;
    let reach_across = wid_half - h_across.max(palm_across) - margin_mm;
    if reach_along <= 0.0 || reach_across < 0.0 {
        return None;
    }
    let band = 0.5 * spec.outer_diameter_mm + h_across;
    let across_of = |p: &Point3<f64>| if along_x { p.y } else { p.x };
    // Candidate lines every 2 mm across the box: the line through the most steel in its band,
    // then centred on that steel.
    let n = reach_across.floor() as i32;
    let swept = |c: f64| {
        avoid
            .iter()
            .any(|l| l.along_x == along_x && (l.across_mm - c).abs() < band)
    };
    let fresh = (0..=n).any(|i| !swept(-reach_across + 2.0 * f64::from(i)));
    let mut best: Option<(usize, f64)> = None;
    for i in 0..=n {
        let c = -reach_across + 2.0 * f64::from(i);
        if fresh && swept(c) {
            continue;
        }
        let count = steel_mm
            .iter()
            .filter(|p| (across_of(p) - c).abs() <= band)
            .count();
        // Most steel; among equals the line nearest the middle.
        if best.is_none_or(|(bc, bx)| count > bc || (count == bc && c.abs() < bx.abs())) {
            best = Some((count, c));
        }
    }
    let (crowd, c) = best?;
    // Centred on the steel it found.
    let inside: Vec<f64> = steel_mm
        .iter()
        .map(across_of)
        .filter(|a| (a - c).abs() <= band)
        .collect();
    let centred = if inside.is_empty() {
        c
    } else {
        (inside.iter().sum::<f64>() / inside.len() as f64).clamp(-reach_across, reach_across)
    };
    // Centring must not lead back onto a line swept already.
    let c = if fresh && swept(centred) { c } else { centred };
    // The top of the steel in the band: its 80th percentile height, so that a few false
    // pairings of highlights (which can triangulate far above the pile) do not lift the sweep
    // over it.
    let mut heights: Vec<f64> = steel_mm
        .iter()
        .filter(|p| (across_of(p) - c).abs() <= band)
        .map(|p| p.z)
        .collect();
    heights.sort_by(f64::total_cmp);
    // Fewer than a spring's worth of points (a few stray pairings, or nothing seen at all)
    // say nothing of a top: then the sweep goes low, where a spring the cameras miss lies.
    let top = if heights.len() < SPARSE_BAND {
        0.0
    } else {
        heights[((0.8 * heights.len() as f64) as usize).min(heights.len() - 1)]
    };
    let tip = (top - spec.outer_diameter_mm).max(0.5 * spec.outer_diameter_mm);
    let sense = if forward { 1.0 } else { -1.0 };
    // The sweep ends two spring diameters short of the far wall: pushing the springs into
    // the wall would squeeze them (a real arm stalls there).
    let end_along = (reach_along - 2.0 * spec.outer_diameter_mm).max(0.0);
    let (start, end, dir) = if along_x {
        (
            [-sense * reach_along, c, tip],
            [sense * end_along, c, tip],
            [sense, 0.0, 0.0],
        )
    } else {
        (
            [c, -sense * reach_along, tip],
            [c, sense * end_along, tip],
            [0.0, sense, 0.0],
        )
    };
    Some(StirPlan {
        kind: StirKind::Sweep,
        start_mm: start,
        end_mm: end,
        direction: dir,
        closing: dir,
        tip_height_mm: tip,
        crowd,
        entry_tip_mm: tip,
    })
}

/// Plans a nudge of a spring whose grasp is blocked: the closed fingers, closing across
/// `away` (a horizontal unit vector along a box axis), come down on top of the spring at
/// `center_mm` (cell frame: a lying spring's centre, a point of an upright one's top ring,
/// which the closed fingers would pass through at its centre) and are drawn `1.5` spring
/// diameters along `away`, rolling the spring off the wall or the neighbour behind it. The fingers, and the palm where it comes
/// lower than `margin_mm` over the walls' tops, keep `margin_mm` from the walls; the press
/// point moves off the spring's centre for that by at most a coil radius. The descent onto it
/// is guarded and goes no lower than `depth_mm` under `top_mm` (the spring's estimated top:
/// a spring diameter for a lying spring, less for an upright one whose top face was measured,
/// so that the palm stays over the walls and the fingers reach into a corner); the sweep's
/// height is set from where it stopped ([`StirPlan::press_below_entry`]). `None` when the
/// fingers cannot reach the spring's top, or `away` is not along a box axis.
#[must_use]
#[allow(clippy::too_many_arguments)]
pub fn plan_nudge(
    part_box: &PartBox,
    spec: &SpringSpec,
    gripper: &GripperConfig,
    center_mm: &Point3<f64>,
    top_mm: f64,
    depth_mm: f64,
    away: &[f64; 3],
    margin_mm: f64,
) -> Option<StirPlan> {
    let along_x = away[0].abs() > 0.99 && away[1].abs() < 1e-6;
    let along_y = away[1].abs() > 0.99 && away[0].abs() < 1e-6;
    if !(along_x || along_y) {
        return None;
    }
    let b = part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    let closing = if along_x {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let lowest = (top_mm - depth_mm).max(1.0);
    let mut plan = StirPlan {
        kind: StirKind::Nudge,
        start_mm: [center_mm.x, center_mm.y, lowest],
        end_mm: [center_mm.x, center_mm.y, lowest],
        direction: *away,
        closing,
        tip_height_mm: lowest,
        crowd: 1,
        entry_tip_mm: lowest,
    };
    // How far the tool reaches from its fingertips' centre along x and y, below the walls'
    // tops (and the margin over them) when the fingertips press up to a margin lower still.
    let over_walls_mm = b.wall_height_mm + 2.0 * margin_mm - lowest;
    let [rx, ry] = plan.tool_reach_below_mm(gripper, over_walls_mm);
    let (lx, ly) = (hx - rx - margin_mm, hy - ry - margin_mm);
    if lx <= 0.0 || ly <= 0.0 {
        return None;
    }
    let start = Point3::new(
        center_mm.x.clamp(-lx, lx),
        center_mm.y.clamp(-ly, ly),
        lowest,
    );
    if (start.xy() - center_mm.xy()).norm() > spec.coil_radius_mm() {
        return None;
    }
    let length = 1.5 * spec.outer_diameter_mm;
    let end = Point3::new(
        (start.x + away[0] * length).clamp(-lx, lx),
        (start.y + away[1] * length).clamp(-ly, ly),
        lowest,
    );
    if (end - start).norm() < 0.5 * spec.outer_diameter_mm {
        return None;
    }
    plan.start_mm = start.into();
    plan.end_mm = end.into();
    Some(plan)
}

/// How far a slide pushes a spring along its axis, in free lengths: out from beside a
/// neighbour of the same length by more than the fingers' width and the end margin.
pub const SLIDE_FREE_LENGTHS: f64 = 0.6;

/// Plans a slide of a lying spring (centre `center_mm`, unit `axis`, cell frame) along
/// `sense` times its axis: the closed fingers, closing along the push so that their broad
/// side meets the end face, come down `gap_mm` beyond the end the push starts from (the
/// descent is guarded), a quarter of the coil's diameter above the floor, and push
/// [`SLIDE_FREE_LENGTHS`] free lengths and the gap along the axis' horizontal direction,
/// keeping `margin_mm` from the walls (a push cut short by a wall ends there). `None` when
/// the spring stands too steep to slide (more than 30 deg), the fingers do not fit down
/// beyond the end, or the wall leaves less than half the push.
#[must_use]
#[allow(clippy::too_many_arguments)]
pub fn plan_slide(
    part_box: &PartBox,
    spec: &SpringSpec,
    gripper: &GripperConfig,
    center_mm: &Point3<f64>,
    axis: &nalgebra::Vector3<f64>,
    sense: f64,
    gap_mm: f64,
    margin_mm: f64,
) -> Option<StirPlan> {
    let flat = nalgebra::Vector2::new(axis.x, axis.y);
    let horizontal = flat.norm();
    if horizontal < 30f64.to_radians().cos() {
        return None;
    }
    let d = flat / horizontal * sense.signum();
    let dir = [d.x, d.y, 0.0];
    let tip = 0.25 * spec.outer_diameter_mm;
    let mut plan = StirPlan {
        kind: StirKind::Slide,
        start_mm: [0.0; 3],
        end_mm: [0.0; 3],
        direction: dir,
        closing: dir,
        tip_height_mm: tip,
        crowd: 1,
        entry_tip_mm: tip,
    };
    let b = part_box;
    let [rx, ry] = plan.tool_reach_mm(gripper);
    let (lx, ly) = (
        0.5 * b.inner_size_mm[0] - rx - margin_mm,
        0.5 * b.inner_size_mm[1] - ry - margin_mm,
    );
    if lx <= 0.0 || ly <= 0.0 {
        return None;
    }
    // Behind the end: half the spring's horizontal length, the gap, and the fingers'
    // thickness (the middle of the closed fingers is one thickness behind their face).
    let back = 0.5 * spec.free_length_mm * horizontal + gap_mm + gripper.finger_thickness_mm;
    let c = nalgebra::Vector2::new(center_mm.x, center_mm.y);
    let start = c - d * back;
    if start.x.abs() > lx || start.y.abs() > ly {
        return None;
    }
    let full = SLIDE_FREE_LENGTHS * spec.free_length_mm + gap_mm;
    // The longest push along `d` that keeps the tool inside the limits.
    let length = full
        .min(room_along_mm(start.x, d.x, lx))
        .min(room_along_mm(start.y, d.y, ly));
    if length < gap_mm + 0.5 * (full - gap_mm) {
        return None;
    }
    let end = start + d * length;
    plan.start_mm = [start.x, start.y, tip];
    plan.end_mm = [end.x, end.y, tip];
    Some(plan)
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

/// The stir of a run ([`plan_stir`], the `k`-th, through `steel`, off the lines `swept` since
/// the last pick that held): of the same line swept either way (stirs `k` and `k + 2`), the one
/// from the end where the guarded descent gets lower. `None` when no sweep fits.
#[must_use]
pub fn plan_sweep(
    part_box: &PartBox,
    spec: &SpringSpec,
    g: &GripperConfig,
    steel: &[Point3<f64>],
    k: usize,
    swept: &[SweepLine],
    entry: EntryProbe<'_>,
) -> Option<StirPlan> {
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    let mut plan: Option<StirPlan> = None;
    for k in [k, k + 2] {
        if let Some(mut p) = plan_stir(part_box, spec, g, steel, k, margin, swept) {
            p.entry_tip_mm = entry(&p).unwrap_or(p.tip_height_mm);
            if plan
                .as_ref()
                .is_none_or(|b| p.entry_tip_mm < b.entry_tip_mm - 1e-9)
            {
                plan = Some(p);
            }
        }
    }
    plan
}

/// How far below an upright spring's measured top the guarded descent of a nudge may go, mm:
/// more than the face's height error and the press.
const UPRIGHT_NUDGE_DEPTH_MM: f64 = 6.0;

/// How far a nudge presses the closed fingers into the spring under them, mm: the arm's
/// force control then holds them down on it with a few newtons.
pub const NUDGE_PRESS_MM: f64 = 2.0;

/// A nudge of the detected spring `target` (cell frame) along `away` ([`plan_nudge`]): the
/// closed gripper comes down on it, guarded, presses on it and draws it along. `None` when
/// no nudge fits or the descent would touch nothing (or the cell cannot tell before moving).
#[must_use]
pub fn plan_nudge_of(
    part_box: &PartBox,
    spec: &SpringSpec,
    g: &GripperConfig,
    target: &Target,
    away: &[f64; 3],
    entry: EntryProbe<'_>,
) -> Option<StirPlan> {
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    let r = 0.5 * spec.outer_diameter_mm;
    // The top of the coil's cylinder along the detected axis.
    let up = target.axis.z.abs().min(1.0);
    let top = target.center.z + 0.5 * spec.free_length_mm * up + r * (1.0 - up * up).sqrt();
    // An upright spring's top face is measured: the fingers need not search far below it,
    // and press on its ring (the closed fingers fit inside the coil), on the side it is
    // drawn toward.
    let (press, depth) = if Planner::upright(target) {
        let toward = Vector3::new(away[0], away[1], 0.0) * spec.coil_radius_mm();
        (target.center + toward, UPRIGHT_NUDGE_DEPTH_MM)
    } else {
        (target.center, spec.outer_diameter_mm)
    };
    let mut plan = plan_nudge(part_box, spec, g, &press, top, depth, away, margin)?;
    plan.entry_tip_mm = entry(&plan)?;
    if plan.entry_tip_mm <= plan.tip_height_mm + 0.1 {
        return None;
    }
    plan.press_below_entry(NUDGE_PRESS_MM);
    Some(plan)
}

/// Springs lying this close to parallel (deg, between their axes) and side by side count as
/// a pair to slide apart ([`slide_sense`]).
const SLIDE_MAX_ANGLE_DEG: f64 = 25.0;

/// Springs at most this inclined (deg) count as lying for a slide ([`slide_sense`]).
const SLIDE_MAX_THETA_DEG: f64 = 20.0;

/// Whether detection `i` lies alongside detection `j` that blocks its grasp, so that
/// sliding it along its axis would free it, and in which sense of its axis: both lying (under
/// [`SLIDE_MAX_THETA_DEG`]), their axes within [`SLIDE_MAX_ANGLE_DEG`], their axes less than a
/// coil diameter and a finger's thickness apart across `i`'s axis, and overlapping along it.
/// The sense moves `i` further out from beside `j` (where they lie level, toward the farther
/// wall).
#[must_use]
pub fn slide_sense(
    part_box: &PartBox,
    spec: &SpringSpec,
    targets: &[Target],
    i: usize,
    j: usize,
) -> Option<f64> {
    let (a, b) = (targets.get(i)?, targets.get(j)?);
    if a.theta_deg >= SLIDE_MAX_THETA_DEG || b.theta_deg >= SLIDE_MAX_THETA_DEG {
        return None;
    }
    let flat = |v: &Vector3<f64>| nalgebra::Vector2::new(v.x, v.y).try_normalize(1e-9);
    let (ai, aj) = (flat(&a.axis)?, flat(&b.axis)?);
    if ai.dot(&aj).abs() < SLIDE_MAX_ANGLE_DEG.to_radians().cos() {
        return None;
    }
    let d = nalgebra::Vector2::new(b.center.x - a.center.x, b.center.y - a.center.y);
    let along = d.dot(&ai);
    let across = (d - ai * along).norm();
    if across > spec.outer_diameter_mm + 3.0 || along.abs() >= spec.free_length_mm {
        return None;
    }
    if along.abs() > 1.0 {
        return Some(-along.signum());
    }
    // Level: toward the wall farther along the axis.
    let (hx, hy) = (
        0.5 * part_box.inner_size_mm[0],
        0.5 * part_box.inner_size_mm[1],
    );
    let room = |s: f64| {
        let v = ai * s;
        room_along_mm(a.center.x, v.x, hx).min(room_along_mm(a.center.y, v.y, hy))
    };
    Some(if room(1.0) >= room(-1.0) { 1.0 } else { -1.0 })
}

/// How far beyond a spring's end the closed fingers come down for a slide, mm.
const SLIDE_GAP_MM: f64 = 3.0;

/// A slide of detection `target` along its axis ([`plan_slide`]) in `sense`, or, where the
/// fingers cannot come down beyond that end (a wall, or the guarded descent stops on steel
/// there), in the other. `None` when neither end is free (or the cell cannot tell).
#[must_use]
pub fn plan_slide_of(
    part_box: &PartBox,
    spec: &SpringSpec,
    g: &GripperConfig,
    target: &Target,
    sense: f64,
    entry: EntryProbe<'_>,
) -> Option<StirPlan> {
    let margin = g.min_clearance_mm.max(1.0) + 2.0;
    [sense, -sense].into_iter().find_map(|s| {
        let mut plan = plan_slide(
            part_box,
            spec,
            g,
            &target.center,
            &target.axis,
            s,
            SLIDE_GAP_MM,
            margin,
        )?;
        plan.entry_tip_mm = entry(&plan)?;
        // Steel where the fingers come down: pushing from up there would not move the
        // spring's end.
        (plan.entry_tip_mm <= plan.tip_height_mm + 1.0).then_some(plan)
    })
}

/// Which way to nudge detection `i` of `targets` (cell frame) when `blocker` blocks its
/// grasp: off the nearest wall, or away from the neighbouring detection; along the box axis
/// closest to that. `None` for other blockers.
#[must_use]
pub fn nudge_direction(
    part_box: &PartBox,
    targets: &[Target],
    i: usize,
    blocker: ObstacleKind,
) -> Option<[f64; 3]> {
    let c = targets.get(i)?.center;
    let away = match blocker {
        ObstacleKind::Wall => part_box.nearest_wall(&c).1,
        ObstacleKind::Spring(j) => {
            let d = c - targets.get(j)?.center;
            Vector3::new(d.x, d.y, 0.0)
        }
        _ => return None,
    };
    if away.norm() < 1e-9 {
        return None;
    }
    Some(if away.x.abs() >= away.y.abs() {
        [away.x.signum(), 0.0, 0.0]
    } else {
        [0.0, away.y.signum(), 0.0]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_goes_through_the_crowd_and_keeps_off_the_walls() {
        let cell = crate::sim::cell::Cell::paper();
        let part_box = &cell.part_box;
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let (hx, hy) = (
            0.5 * part_box.inner_size_mm[0],
            0.5 * part_box.inner_size_mm[1],
        );
        // A heap near y = 30 mm, 40 mm high; one spring elsewhere.
        let mut steel: Vec<Point3<f64>> = (0..10)
            .map(|i| Point3::new(-40.0 + 8.0 * f64::from(i), 30.0, 40.0))
            .collect();
        steel.push(Point3::new(0.0, -50.0, 18.0));
        let s = plan_stir(part_box, &spec, &g, &steel, 0, 3.0, &[]).unwrap();
        assert!(
            (s.start_mm[1] - 30.0).abs() <= 0.5 * spec.outer_diameter_mm,
            "{s:?}"
        );
        assert_eq!(s.crowd, 10);
        assert!((s.tip_height_mm - (40.0 - spec.outer_diameter_mm)).abs() < 1e-9);
        for p in [s.start_mm, s.end_mm] {
            for (c, half) in s.tool_boxes_mm(&g) {
                assert!((p[0] + c[0]).abs() + half[0] <= hx - 3.0 + 1e-9, "{p:?}");
                assert!((p[1] + c[1]).abs() + half[1] <= hy - 3.0 + 1e-9, "{p:?}");
            }
        }
        // With that line swept to no avail, the next sweep along x takes another: through the
        // spring elsewhere. A sweep along y does not rule out lines along x.
        let done = SweepLine {
            along_x: true,
            across_mm: s.start_mm[1],
        };
        assert_eq!(s.line(), Some(done));
        let again = plan_stir(part_box, &spec, &g, &steel, 0, 3.0, &[done]).unwrap();
        assert!(
            (again.start_mm[1] + 50.0).abs() <= 0.5 * spec.outer_diameter_mm,
            "{again:?}"
        );
        let other = SweepLine {
            along_x: false,
            across_mm: s.start_mm[1],
        };
        let same = plan_stir(part_box, &spec, &g, &steel, 0, 3.0, &[other]).unwrap();
        assert_eq!(same.start_mm, s.start_mm);
        // The next stir goes the other way across.
        let s1 = plan_stir(part_box, &spec, &g, &steel, 1, 3.0, &[]).unwrap();
        assert!(s1.direction[1].abs() > 0.99);
        // A low pile: no lower than a spring radius above the floor.
        let flat: Vec<Point3<f64>> = (0..6)
            .map(|i| Point3::new(f64::from(i), 0.0, 18.0))
            .collect();
        let s = plan_stir(part_box, &spec, &g, &flat, 0, 3.0, &[]).unwrap();
        assert!((s.tip_height_mm - 0.5 * spec.outer_diameter_mm).abs() < 1e-9);
        // Two stray points high up say nothing of a pile: the sweep goes low.
        let stray = [Point3::new(0.0, 0.0, 64.0), Point3::new(5.0, 0.0, 63.0)];
        let s = plan_stir(part_box, &spec, &g, &stray, 0, 3.0, &[]).unwrap();
        assert!(
            (s.tip_height_mm - 0.5 * spec.outer_diameter_mm).abs() < 1e-9,
            "{s:?}"
        );
    }

    #[test]
    fn a_slide_starts_beyond_the_end_pushes_along_the_axis_and_stops_short_of_the_wall() {
        let cell = crate::sim::cell::Cell::paper();
        let part_box = &cell.part_box;
        let spec = SpringSpec::paper();
        let g = GripperConfig::default();
        let yaw = 30f64.to_radians();
        let axis = nalgebra::Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let c = Point3::new(0.0, 0.0, 9.0);
        let plan = plan_slide(part_box, &spec, &g, &c, &axis, -1.0, 3.0, 3.0).expect("room");
        assert_eq!(plan.kind, StirKind::Slide);
        let (start, end) = (Point3::from(plan.start_mm), Point3::from(plan.end_mm));
        // Behind the +axis end (the push goes along -axis): half the length, the gap and
        // the fingers' thickness.
        let back = (start - c).xy().dot(&axis.xy());
        assert!(
            (back - (17.0 + 3.0 + g.finger_thickness_mm)).abs() < 1e-9,
            "{back}"
        );
        let push = end - start;
        assert!((push.norm() - (SLIDE_FREE_LENGTHS * 34.0 + 3.0)).abs() < 1e-9);
        assert!((push.normalize() + axis).norm() < 1e-9, "{push}");
        assert!((plan.tip_height_mm - 4.5).abs() < 1e-9);
        // The tool's boxes turn with the push: their broad side meets the end face.
        assert!((plan.tool_yaw_rad() - (yaw - std::f64::consts::PI)).abs() < 1e-9);
        let [rx, ry] = plan.tool_reach_mm(&g);
        assert!(rx > 0.5 * g.palm_size_mm[0] * yaw.cos() && ry > 0.0);
        // Near the wall it heads for, the push ends short of it; closer, there is no room.
        let hx = 0.5 * part_box.inner_size_mm[0];
        let along_x = nalgebra::Vector3::x();
        let near = Point3::new(hx - 18.0, 0.0, 9.0);
        let cut = plan_slide(part_box, &spec, &g, &near, &along_x, 1.0, 3.0, 3.0).expect("room");
        assert!(
            cut.end_mm[0] + cut.tool_reach_mm(&g)[0] <= hx - 3.0 + 1e-9,
            "{cut:?}"
        );
        assert!(cut.end_mm[0] - cut.start_mm[0] < SLIDE_FREE_LENGTHS * 34.0 + 3.0);
        let closer = Point3::new(hx - 10.0, 0.0, 9.0);
        assert_eq!(
            plan_slide(part_box, &spec, &g, &closer, &along_x, 1.0, 3.0, 3.0),
            None
        );
        // A steep spring is not slid.
        let steep = nalgebra::Vector3::new(0.5, 0.0, 0.866);
        assert_eq!(
            plan_slide(part_box, &spec, &g, &c, &steep, 1.0, 3.0, 3.0),
            None
        );
    }

    #[test]
    fn a_stir_reaches_what_lies_near_its_path_and_not_beyond_its_ends() {
        let plan = StirPlan {
            kind: StirKind::Sweep,
            start_mm: [-50.0, 10.0, 9.0],
            end_mm: [30.0, 10.0, 9.0],
            direction: [1.0, 0.0, 0.0],
            closing: [1.0, 0.0, 0.0],
            tip_height_mm: 9.0,
            crowd: 0,
            entry_tip_mm: 9.0,
        };
        // Beside the path (height does not matter), past its end, far across.
        assert!(plan.reaches(&Point3::new(0.0, 35.0, 40.0), 30.0));
        assert!(!plan.reaches(&Point3::new(0.0, 45.0, 9.0), 30.0));
        assert!(plan.reaches(&Point3::new(55.0, 10.0, 9.0), 30.0));
        assert!(!plan.reaches(&Point3::new(65.0, 10.0, 9.0), 30.0));
        assert!(!plan.reaches(&Point3::new(-57.0, 43.0, 9.0), 30.0));
    }
}

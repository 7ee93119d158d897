//! Nudges and slides: one blocked spring pushed away from the wall or the neighbour that blocks
//! its grasp, or a lying one slid lengthwise out from beside a neighbour it touches.

use super::{EntryProbe, StirKind, StirPlan, room_along_mm};
use crate::pick::geometry::ObstacleKind;
use crate::pick::planner::Planner;
use crate::pick::targets::Target;
use crate::spring::SpringSpec;
use crate::workcell::{GripperConfig, PartBox};
use nalgebra::{Point3, Vector3};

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
}

//! The pick order and what a run remembers between cycles: places that failed (tried later,
//! then not at all), steel felt by guarded descents, lines swept and springs nudged since the
//! last pick that held.

use super::push::{StirPlan, SweepLine};
use nalgebra::Point3;

/// Reorders a pick `order` (indices into `resting` and `confidence`, one per detection) so
/// detections that could only float come last, keeping the order otherwise; with
/// `defer_under`, drops the implausible ones, those that could only float and those with a
/// confidence under it (few of their highlights paired), and returns how many it dropped.
/// Most of either are false pairings.
#[must_use]
pub fn plausible_first(
    order: &mut Vec<usize>,
    resting: &[bool],
    confidence: &[f64],
    defer_under: Option<f64>,
) -> usize {
    let rests = |i: usize| resting.get(i).copied().unwrap_or(true);
    order.sort_by_key(|&i| !rests(i));
    let Some(min) = defer_under else {
        return 0;
    };
    let before = order.len();
    order.retain(|&i| rests(i) && confidence.get(i).copied().unwrap_or(1.0) >= min);
    before - order.len()
}

/// The order in which to try the detections whose grasp points are `grasps` (already highest
/// first): those near grasps that failed earlier in the run (within `radius_mm`) after the
/// others, fewest failures first; those near `max_tries` or more failures not at all. Returns the
/// order and how many were given up.
#[must_use]
pub fn pick_order(
    grasps: &[Point3<f64>],
    failed: &[Point3<f64>],
    radius_mm: f64,
    max_tries: usize,
) -> (Vec<usize>, usize) {
    let failures_near = |p: &Point3<f64>| {
        failed
            .iter()
            .filter(|f| (*f - p).norm() < radius_mm)
            .count()
    };
    let mut order: Vec<usize> = (0..grasps.len())
        .filter(|&i| failures_near(&grasps[i]) < max_tries.max(1))
        .collect();
    let given_up = grasps.len() - order.len();
    order.sort_by_key(|&i| failures_near(&grasps[i]));
    (order, given_up)
}

/// What a run remembers between its cycles.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunMemory {
    /// Grasps that failed (hit something, or landed on the spring), cell frame.
    pub failed_grasps: Vec<Point3<f64>>,
    /// Grasps that closed on nothing: phantoms of the detector, which a stir seldom moves;
    /// each counts as `max_tries_per_place` failures.
    pub empty_grasps: Vec<Point3<f64>>,
    /// Where guarded descents touched steel the cameras did not show, until the pile there is
    /// pushed: the planner keeps the fingers away from the body under each.
    pub felt: Vec<Point3<f64>>,
    /// Failed picks in a row.
    pub consecutive_failures: usize,
    /// Stirs in a row with no pick between.
    pub stirs_in_a_row: usize,
    /// The lines swept since the last pick that held: sweeping one again finds the pile as
    /// the last sweep left it.
    pub swept: Vec<SweepLine>,
    /// Where springs were nudged since the last pick that held.
    pub nudged: Vec<Point3<f64>>,
}

impl RunMemory {
    /// Every place that failed, empty grasps included.
    #[must_use]
    pub fn failed_places(&self) -> Vec<Point3<f64>> {
        self.failed_grasps
            .iter()
            .chain(&self.empty_grasps)
            .copied()
            .collect()
    }

    /// Whether a spring near `center` (within `radius_mm` on the floor) was nudged since the
    /// last pick that held.
    #[must_use]
    pub fn nudged_near(&self, center: &Point3<f64>, radius_mm: f64) -> bool {
        self.nudged
            .iter()
            .any(|p| (p.xy() - center.xy()).norm() < radius_mm)
    }

    /// A pick held: the slate of failures, stirs, sweeps and nudges is clean.
    pub fn pick_held(&mut self) {
        self.consecutive_failures = 0;
        self.stirs_in_a_row = 0;
        self.nudged.clear();
        self.swept.clear();
    }

    /// A pick at `grasp` failed; `closed_empty`: the fingers closed on nothing, and the place
    /// is not tried again (it counts as `max_tries` failures).
    pub fn pick_failed(&mut self, grasp: Point3<f64>, closed_empty: bool, max_tries: usize) {
        self.consecutive_failures += 1;
        if closed_empty {
            self.empty_grasps
                .extend(std::iter::repeat_n(grasp, max_tries.max(1)));
        } else {
            self.failed_grasps.push(grasp);
        }
    }

    /// The whole pile was stirred along `plan`.
    pub fn stirred(&mut self, plan: &StirPlan) {
        self.swept.extend(plan.line());
        self.stirs_in_a_row += 1;
        self.consecutive_failures = 0;
        self.nudged.clear();
    }

    /// The pile has changed where the fingers went along `plan`: places that failed there may
    /// hold graspable springs now, and felt steel may have moved (within `reach_mm`).
    /// Elsewhere they are kept: a sweep across the other side of the box leaves an unseen
    /// spring where it was felt, and the same grasp would stop on it again.
    pub fn pushed(&mut self, plan: &StirPlan, reach_mm: f64) {
        self.failed_grasps.retain(|p| !plan.reaches(p, reach_mm));
        self.felt.retain(|p| !plan.reaches(p, reach_mm));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floating_detections_go_last_and_implausible_ones_wait_only_when_told() {
        // Heights order 0..4; 1 floats, 3 is doubtful.
        let resting = [true, false, true, true];
        let confidence = [1.0, 0.9, 0.95, 0.3];
        let mut order = vec![0, 1, 2, 3];
        assert_eq!(plausible_first(&mut order, &resting, &confidence, None), 0);
        assert_eq!(order, vec![0, 2, 3, 1]);
        let mut order = vec![0, 1, 2, 3];
        assert_eq!(
            plausible_first(&mut order, &resting, &confidence, Some(0.5)),
            2
        );
        assert_eq!(order, vec![0, 2]);
    }

    #[test]
    fn a_place_that_failed_twice_is_not_tried_again() {
        let p = |x: f64| Point3::new(x, 0.0, 40.0);
        let grasps = [p(0.0), p(30.0), p(60.0)];
        // Nothing failed yet: highest first, as given.
        assert_eq!(pick_order(&grasps, &[], 8.0, 2), (vec![0, 1, 2], 0));
        // One failure 3 mm from the first: it goes last.
        assert_eq!(pick_order(&grasps, &[p(3.0)], 8.0, 2), (vec![1, 2, 0], 0));
        // Two there and one at the third: the first is given up, the third goes last.
        let failed = [p(3.0), p(-2.0), p(61.0)];
        assert_eq!(pick_order(&grasps, &failed, 8.0, 2), (vec![1, 2], 1));
        // Far failures do not count.
        assert_eq!(pick_order(&grasps, &[p(15.0)], 8.0, 2), (vec![0, 1, 2], 0));
    }
}

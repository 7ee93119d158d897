//! The stir: one straight sweep of the closed gripper across the box through the band with the
//! most steel, a spring diameter below its top.

use super::{EntryProbe, StirKind, StirPlan, SweepLine};
use crate::spring::SpringSpec;
use crate::workcell::{GripperConfig, PartBox};
use nalgebra::Point3;

/// Under this many points of steel in its band a sweep goes low: a spring radius above the
/// floor.
const SPARSE_BAND: usize = 5;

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
    let way = SweepWay::of(part_box, spec, gripper, k, margin_mm)?;
    let (crowd, c) = way.crowded_line(steel_mm, avoid)?;
    let tip =
        (way.band_top_mm(steel_mm, c) - spec.outer_diameter_mm).max(0.5 * spec.outer_diameter_mm);
    let sense = if way.forward { 1.0 } else { -1.0 };
    // The sweep ends two spring diameters short of the far wall: pushing the springs into
    // the wall would squeeze them (a real arm stalls there).
    let end_along = (way.reach_along - 2.0 * spec.outer_diameter_mm).max(0.0);
    let (start, end, dir) = if way.along_x {
        (
            [-sense * way.reach_along, c, tip],
            [sense * end_along, c, tip],
            [sense, 0.0, 0.0],
        )
    } else {
        (
            [c, -sense * way.reach_along, tip],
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

/// Which way the `k`-th sweep crosses the box and how far its fingers reach.
struct SweepWay {
    /// Along the box's x axis (else along y).
    along_x: bool,
    /// In the axis' positive sense.
    forward: bool,
    /// How far from the centre the fingers may go along the sweep, mm.
    reach_along: f64,
    /// How far from the centre the sweep's line may lie across it, mm.
    reach_across: f64,
    /// Half width of the band of steel the fingers sweep through, mm.
    band: f64,
}

impl SweepWay {
    /// The `k`-th sweep's direction (alternating x and y, then reversed), its reach inside the
    /// walls with `margin_mm` to spare for the fingers and the wider palm above them; `None`
    /// when the gripper does not fit in the box.
    fn of(
        part_box: &PartBox,
        spec: &SpringSpec,
        gripper: &GripperConfig,
        k: usize,
        margin_mm: f64,
    ) -> Option<Self> {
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
        Some(Self {
            along_x,
            forward,
            reach_along,
            reach_across,
            band: 0.5 * spec.outer_diameter_mm + h_across,
        })
    }

    /// Where `p` lies across the sweep, mm.
    fn across_of(&self, p: &Point3<f64>) -> f64 {
        if self.along_x { p.y } else { p.x }
    }

    /// The line across the box with the most steel in its band (candidates every 2 mm; among
    /// equals the one nearest the middle), off the lines in `avoid` while another fits, then
    /// centred on that steel; how many points of steel its band holds, and where it lies.
    fn crowded_line(&self, steel_mm: &[Point3<f64>], avoid: &[SweepLine]) -> Option<(usize, f64)> {
        let (reach, band) = (self.reach_across, self.band);
        let n = reach.floor() as i32;
        let swept = |c: f64| {
            avoid
                .iter()
                .any(|l| l.along_x == self.along_x && (l.across_mm - c).abs() < band)
        };
        let fresh = (0..=n).any(|i| !swept(-reach + 2.0 * f64::from(i)));
        let mut best: Option<(usize, f64)> = None;
        for i in 0..=n {
            let c = -reach + 2.0 * f64::from(i);
            if fresh && swept(c) {
                continue;
            }
            let count = steel_mm
                .iter()
                .filter(|p| (self.across_of(p) - c).abs() <= band)
                .count();
            if best.is_none_or(|(bc, bx)| count > bc || (count == bc && c.abs() < bx.abs())) {
                best = Some((count, c));
            }
        }
        let (crowd, c) = best?;
        let inside: Vec<f64> = steel_mm
            .iter()
            .map(|p| self.across_of(p))
            .filter(|a| (a - c).abs() <= band)
            .collect();
        let centred = if inside.is_empty() {
            c
        } else {
            (inside.iter().sum::<f64>() / inside.len() as f64).clamp(-reach, reach)
        };
        // Centring must not lead back onto a line swept already.
        Some((crowd, if fresh && swept(centred) { c } else { centred }))
    }

    /// The top of the steel in the band of the line at `c`: its 80th percentile height, so
    /// that a few false pairings of highlights (which can triangulate far above the pile) do
    /// not lift the sweep over it. Fewer than [`SPARSE_BAND`] points (a few stray pairings,
    /// or nothing seen at all) say nothing of a top: 0, so the sweep goes low, where a spring
    /// the cameras miss lies.
    fn band_top_mm(&self, steel_mm: &[Point3<f64>], c: f64) -> f64 {
        let mut heights: Vec<f64> = steel_mm
            .iter()
            .filter(|p| (self.across_of(p) - c).abs() <= self.band)
            .map(|p| p.z)
            .collect();
        heights.sort_by(f64::total_cmp);
        if heights.len() < SPARSE_BAND {
            0.0
        } else {
            heights[((0.8 * heights.len() as f64) as usize).min(heights.len() - 1)]
        }
    }
}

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

//! Judging detections against the ground truth of simulated scenes: recall, precision and the
//! errors of height, horizontal position, axis and theta (per paper category). [`experiment`]
//! runs the whole experiment: scenes generated or read, detected, judged and summed up.

pub mod experiment;

use crate::sim::scene::SpringTruth;
use crate::vision::{Detections, Spring};
use serde::{Deserialize, Serialize};

/// Detections and truth are matched when their centres are this close, mm.
pub const MATCH_RADIUS_MM: f64 = 8.0;
/// Springs seen at least this much in both images count as pickable.
pub const PICKABLE_VISIBLE_FRACTION: f64 = 0.7;

/// The paper's Table III categories by true inclination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// theta ~ 0 (below 5 degrees).
    Flat,
    /// 0 < theta < 90.
    Inclined,
    /// theta ~ 90 (above 85 degrees).
    Upright,
}

impl Category {
    /// The category of a true inclination in degrees.
    #[must_use]
    pub fn of(theta_deg: f64) -> Self {
        if theta_deg < 5.0 {
            Self::Flat
        } else if theta_deg > 85.0 {
            Self::Upright
        } else {
            Self::Inclined
        }
    }
}

/// One matched pair's errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MatchError {
    /// Truth id.
    pub truth: usize,
    /// Detection id.
    pub detection: usize,
    /// Category of the truth.
    pub category: Category,
    /// Estimated minus true height, mm.
    pub height_mm: f64,
    /// Horizontal distance of the centres (in the reference plane), mm.
    pub horizontal_mm: f64,
    /// The horizontal error's component along the true axis' direction in the plane, mm,
    /// signed toward the higher end (0 for an upright spring, whose axis has no direction in
    /// the plane).
    pub along_axis_mm: f64,
    /// The horizontal error's component across the true axis in the plane, mm, signed along
    /// the plane normal crossed with the in-plane axis direction (all of the horizontal error
    /// for an upright spring).
    pub across_axis_mm: f64,
    /// Angle between the axes (sign-insensitive), degrees.
    pub axis_deg: f64,
    /// Estimated minus true theta, degrees.
    pub theta_deg: f64,
}

/// The judgement of one scene.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneScore {
    /// Springs in the truth.
    pub truth_count: usize,
    /// Pickable springs in the truth.
    pub pickable_count: usize,
    /// Detections.
    pub detection_count: usize,
    /// Matched pairs.
    pub matches: Vec<MatchError>,
    /// Pickable springs matched.
    pub pickable_found: usize,
}

/// Pairs detections with truth: nearest centres within [`MATCH_RADIUS_MM`], one-to-one,
/// closest first. Returns `(truth index, detection index)` pairs.
#[must_use]
pub fn match_to_truth(springs: &[Spring], truth: &[SpringTruth]) -> Vec<(usize, usize)> {
    let mut options: Vec<(f64, usize, usize)> = Vec::new();
    for (ti, t) in truth.iter().enumerate() {
        for (di, d) in springs.iter().enumerate() {
            let e = nalgebra::Vector3::from(d.center_mm) - nalgebra::Vector3::from(t.center_mm);
            let dist = e.norm();
            if dist <= MATCH_RADIUS_MM {
                options.push((dist, ti, di));
            }
        }
    }
    options.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let (mut t_used, mut d_used) = (vec![false; truth.len()], vec![false; springs.len()]);
    let mut pairs = Vec::new();
    for (_, ti, di) in options {
        if t_used[ti] || d_used[di] {
            continue;
        }
        t_used[ti] = true;
        d_used[di] = true;
        pairs.push((ti, di));
    }
    pairs
}

/// Matches detections to truth ([`match_to_truth`]) and measures the errors. `plane_normal` is the reference plane's unit
/// normal in the detections' frame.
#[must_use]
pub fn score(detections: &Detections, truth: &[SpringTruth], plane_normal: [f64; 3]) -> SceneScore {
    let n = nalgebra::Vector3::from(plane_normal);
    let pairs = match_to_truth(&detections.springs, truth);
    let mut matches = Vec::new();
    for (ti, di) in pairs {
        let (t, d) = (&truth[ti], &detections.springs[di]);
        let e = nalgebra::Vector3::from(d.center_mm) - nalgebra::Vector3::from(t.center_mm);
        let e_plane = e - n * e.dot(&n);
        let horizontal = e_plane.norm();
        // The true axis points toward the cameras (against the plane normal), so its in-plane
        // part points toward the higher end.
        let t_axis = nalgebra::Vector3::from(t.axis);
        let (along_axis_mm, across_axis_mm) =
            match (t_axis - n * t_axis.dot(&n)).try_normalize(1e-6) {
                Some(along) => (e_plane.dot(&along), e_plane.dot(&n.cross(&along))),
                None => (0.0, horizontal),
            };
        let (a, b) = (
            nalgebra::Vector3::from(d.axis),
            nalgebra::Vector3::from(t.axis),
        );
        let axis_deg = a.dot(&b).abs().clamp(0.0, 1.0).acos().to_degrees();
        matches.push(MatchError {
            truth: ti,
            detection: di,
            category: Category::of(t.theta_deg),
            height_mm: d.height_mm - t.height_mm,
            horizontal_mm: horizontal,
            along_axis_mm,
            across_axis_mm,
            axis_deg,
            theta_deg: d.theta_deg - t.theta_deg,
        });
    }
    let pickable = |t: &SpringTruth| t.visible_fraction >= PICKABLE_VISIBLE_FRACTION;
    SceneScore {
        truth_count: truth.len(),
        pickable_count: truth.iter().filter(|t| pickable(t)).count(),
        detection_count: detections.springs.len(),
        pickable_found: matches.iter().filter(|m| pickable(&truth[m.truth])).count(),
        matches,
    }
}

/// Per-category figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CategorySummary {
    /// Matched springs in the category.
    pub count: usize,
    /// Mean |delta height|, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_abs_height_mm: Option<f64>,
    /// Mean horizontal error, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_horizontal_mm: Option<f64>,
    /// Mean |delta theta|, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_abs_theta_deg: Option<f64>,
}

/// Figures over many scenes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenes judged.
    pub scenes: usize,
    /// Recall over pickable springs (visible fraction >= 0.7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recall_pickable: Option<f64>,
    /// Recall over all springs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recall_all: Option<f64>,
    /// Matched detections over all detections.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<f64>,
    /// Mean |delta height|, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_abs_height_mm: Option<f64>,
    /// Largest |delta height|, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_abs_height_mm: Option<f64>,
    /// Mean horizontal error, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_horizontal_mm: Option<f64>,
    /// Mean angle between estimated and true axes, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_axis_deg: Option<f64>,
    /// theta ~ 0.
    pub flat: CategorySummary,
    /// 0 < theta < 90.
    pub inclined: CategorySummary,
    /// theta ~ 90.
    pub upright: CategorySummary,
}

/// The true axis' height where it passes over the place `center_mm` stands on: the point of
/// the axis whose foot on the reference plane is nearest `center_mm`'s foot, mm above the
/// floor. It is what a touch-off at a detection's centre measures, and so the height its
/// depth should have had whatever its error along the axis (`plane_normal`: the reference
/// plane's unit normal in the detections' frame).
#[must_use]
pub fn axis_height_over_mm(
    truth: &SpringTruth,
    center_mm: [f64; 3],
    plane_normal: [f64; 3],
) -> f64 {
    let n = nalgebra::Vector3::from(plane_normal);
    let u = nalgebra::Vector3::from(truth.axis);
    let e = nalgebra::Vector3::from(center_mm) - nalgebra::Vector3::from(truth.center_mm);
    let u_plane = u - n * u.dot(&n);
    let run = u_plane.norm_squared();
    if run < 1e-6 {
        return truth.height_mm;
    }
    // Height grows against the normal.
    let s = (e - n * e.dot(&n)).dot(&u_plane) / run;
    truth.height_mm - s * u.dot(&n)
}

/// `a / b`, or `None` when there is nothing to divide by (no truth springs: no recall).
fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// The mean, or `None` of nothing.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

impl Summary {
    /// Aggregates scene scores.
    #[must_use]
    pub fn of(scores: &[SceneScore]) -> Self {
        let all: Vec<&MatchError> = scores.iter().flat_map(|s| &s.matches).collect();
        let category = |c: Category| {
            let m: Vec<&&MatchError> = all.iter().filter(|m| m.category == c).collect();
            CategorySummary {
                count: m.len(),
                mean_abs_height_mm: mean(m.iter().map(|m| m.height_mm.abs())),
                mean_horizontal_mm: mean(m.iter().map(|m| m.horizontal_mm)),
                mean_abs_theta_deg: mean(m.iter().map(|m| m.theta_deg.abs())),
            }
        };
        Self {
            scenes: scores.len(),
            recall_pickable: ratio(
                scores.iter().map(|s| s.pickable_found).sum(),
                scores.iter().map(|s| s.pickable_count).sum(),
            ),
            recall_all: ratio(all.len(), scores.iter().map(|s| s.truth_count).sum()),
            precision: ratio(all.len(), scores.iter().map(|s| s.detection_count).sum()),
            mean_abs_height_mm: mean(all.iter().map(|m| m.height_mm.abs())),
            max_abs_height_mm: all.iter().map(|m| m.height_mm.abs()).reduce(f64::max),
            mean_horizontal_mm: mean(all.iter().map(|m| m.horizontal_mm)),
            mean_axis_deg: mean(all.iter().map(|m| m.axis_deg)),
            flat: category(Category::Flat),
            inclined: category(Category::Inclined),
            upright: category(Category::Upright),
        }
    }

    /// A plain-text table; a figure without data (no truth springs, no matches) is `n/a`.
    #[must_use]
    pub fn table(&self) -> String {
        let mut s = format!(
            "scenes {}\nrecall (pickable)  {}\nrecall (all)       {}\nprecision          {}\n\
             mean |dH|          {}   (max {})\nmean horizontal    {}\nmean axis error    {}\n",
            self.scenes,
            with_unit(self.recall_pickable.map(|r| 100.0 * r), 1, "%"),
            with_unit(self.recall_all.map(|r| 100.0 * r), 1, "%"),
            with_unit(self.precision.map(|r| 100.0 * r), 1, "%"),
            with_unit(self.mean_abs_height_mm, 2, "mm"),
            self.max_abs_height_mm
                .map_or_else(|| "n/a".to_owned(), |v| format!("{v:.2} mm")),
            with_unit(self.mean_horizontal_mm, 2, "mm"),
            with_unit(self.mean_axis_deg, 2, "deg"),
        );
        s.push_str("category     n   |dH| mm  horiz mm  |dtheta| deg\n");
        for (name, c) in [
            ("theta~0", &self.flat),
            ("0<theta<90", &self.inclined),
            ("theta~90", &self.upright),
        ] {
            s.push_str(&format!(
                "{name:<10} {:>4}   {}   {}   {}\n",
                c.count,
                show(c.mean_abs_height_mm, 7, 2),
                show(c.mean_horizontal_mm, 7, 2),
                show(c.mean_abs_theta_deg, 7, 2)
            ));
        }
        s
    }
}

/// `value` with `decimals` decimals and its unit, right-aligned in a column of six figures,
/// or `n/a`.
fn with_unit(value: Option<f64>, decimals: usize, unit: &str) -> String {
    match value {
        Some(v) => format!("{v:6.decimals$} {unit}"),
        None => format!("{:>6}", "n/a"),
    }
}

/// `value` with `decimals` decimals right-aligned in `width`, or `n/a`.
fn show(value: Option<f64>, width: usize, decimals: usize) -> String {
    match value {
        Some(v) => format!("{v:>width$.decimals$}"),
        None => format!("{:>width$}", "n/a"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_axis_height_follows_an_inclined_axis_under_a_misplaced_centre() {
        // Floor normal along +z (away from the cameras); an axis rising 30 deg toward -z
        // along +x.
        let t = 30f64.to_radians();
        let truth = SpringTruth {
            id: 0,
            center_mm: [10.0, 5.0, 900.0],
            axis: [t.cos(), 0.0, -t.sin()],
            height_mm: 20.0,
            theta_deg: 30.0,
            phi_deg: 0.0,
            visible_fraction: 1.0,
        };
        let n = [0.0, 0.0, 1.0];
        // 4 mm further along x (and off in depth and across, which do not count): the axis
        // is 4 tan 30 deg higher there.
        let h = axis_height_over_mm(&truth, [14.0, 7.0, 880.0], n);
        assert!((h - (20.0 + 4.0 * t.tan())).abs() < 1e-9, "{h}");
        assert!(
            (axis_height_over_mm(&truth, [6.0, 5.0, 900.0], n) - (20.0 - 4.0 * t.tan())).abs()
                < 1e-9
        );
        // An upright axis has the same height everywhere over the plane.
        let upright = SpringTruth {
            axis: [0.0, 0.0, -1.0],
            ..truth
        };
        assert_eq!(axis_height_over_mm(&upright, [14.0, 7.0, 880.0], n), 20.0);
    }
}

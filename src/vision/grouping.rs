//! Stage 4: grouping of side highlights into highlight groups, one per visible spring side
//! (paper Sec. II-B).
//!
//! The paper compares every reference highlight with every other one, then drops members that
//! are not in line or not at even intervals, then adopts groups by size. We keep its criteria
//! and its adoption rule but grow each reference's group as a chain through a spatial grid:
//! from the reference, step to a similar highlight across the reference's long axis (the turns
//! of a spring lie side by side across their highlights), then keep stepping along the line at
//! the established spacing. Only highlights within one step are ever compared, so the work
//! grows linearly with the number of highlights instead of quadratically.

use super::ellipse::wrap_half_turn;
use super::highlights::{Highlight, Highlights};
use crate::config::{Check, FieldError};
use serde::{Deserialize, Serialize};

/// Settings of the grouping stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroupingConfig {
    /// Largest ratio of the larger to the smaller `h_area` of two highlights of one group.
    pub max_area_ratio: f64,
    /// Largest difference of `h_laxis` between a member and the reference, degrees.
    pub max_axis_diff_deg: f64,
    /// Largest difference of `h_cm` between a member and the reference.
    pub max_curvature_diff: f64,
    /// Largest difference of `h_laxis` between neighbouring members, degrees. Keeps the turns'
    /// tops apart from the inner wire seen through the gaps (half a pitch away, other angle).
    pub max_step_axis_diff_deg: f64,
    /// Largest ratio of the areas of neighbouring members.
    pub max_step_area_ratio: f64,
    /// Smallest distance between neighbouring highlights of a group, px.
    pub min_spacing_px: f64,
    /// Largest distance between neighbouring highlights of a group, px (the pitch seen at the
    /// nearest depth, with margin).
    pub max_spacing_px: f64,
    /// Largest angle between the first step from the reference and the normal of the
    /// reference's long axis, degrees.
    pub max_first_step_angle_deg: f64,
    /// Highlights less elongated than this (major / minor length) give no direction, and the
    /// first step may go any way.
    pub min_elongation_for_direction: f64,
    /// Largest distance of a member from the group's line, px ("in line").
    pub max_line_offset_px: f64,
    /// Largest relative deviation of a step from the group's spacing ("even intervals").
    pub spacing_tolerance: f64,
    /// A step may skip this many missing highlights minus one (1 = no gaps allowed).
    pub max_gap_multiple: u32,
    /// Fewest highlights in a group. A spring showing fewer turns is mostly covered, and small
    /// groups of parts of springs are the main source of false detections in piles.
    pub min_highlights: usize,
    /// Most highlights in a group (a spring has a bounded number of turns).
    pub max_highlights: usize,
    /// The most groups an image may have to enter stereo correspondence: more is no pile of
    /// springs (a periodic texture), and the image's groups are dropped with a note in the
    /// detections. This bounds the time stereo and the pose take.
    pub max_groups: usize,
}

/// The largest `max_groups` accepted.
pub const MAX_GROUPS_CAP: usize = 5_000;

impl Default for GroupingConfig {
    fn default() -> Self {
        Self {
            max_area_ratio: 2.0,
            max_axis_diff_deg: 10.0,
            max_curvature_diff: 0.6,
            max_step_axis_diff_deg: 6.0,
            max_step_area_ratio: 1.5,
            min_spacing_px: 5.0,
            max_spacing_px: 45.0,
            max_first_step_angle_deg: 35.0,
            min_elongation_for_direction: 1.6,
            max_line_offset_px: 4.0,
            spacing_tolerance: 0.3,
            max_gap_multiple: 2,
            min_highlights: 5,
            max_highlights: 16,
            max_groups: 400,
        }
    }
}

impl GroupingConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=MAX_GROUPS_CAP).contains(&self.max_groups) {
            return Err(FieldError {
                field: "max_groups".to_owned(),
                problem: format!(
                    "must lie between 1 and {MAX_GROUPS_CAP}, got {}",
                    self.max_groups
                ),
            });
        }
        Check::range("max_area_ratio", self.max_area_ratio, 1.0, 1e6)?;
        Check::range("max_axis_diff_deg", self.max_axis_diff_deg, 0.0, 90.0)?;
        Check::non_negative("max_curvature_diff", self.max_curvature_diff)?;
        Check::range(
            "max_step_axis_diff_deg",
            self.max_step_axis_diff_deg,
            0.0,
            90.0,
        )?;
        Check::range("max_step_area_ratio", self.max_step_area_ratio, 1.0, 1e6)?;
        Check::positive("min_spacing_px", self.min_spacing_px)?;
        Check::positive("max_spacing_px", self.max_spacing_px)?;
        Check::ordered(
            "min_spacing_px",
            self.min_spacing_px,
            "max_spacing_px",
            self.max_spacing_px,
        )?;
        Check::range(
            "max_first_step_angle_deg",
            self.max_first_step_angle_deg,
            0.0,
            90.0,
        )?;
        Check::range(
            "min_elongation_for_direction",
            self.min_elongation_for_direction,
            1.0,
            1e6,
        )?;
        Check::positive("max_line_offset_px", self.max_line_offset_px)?;
        Check::range("spacing_tolerance", self.spacing_tolerance, 0.0, 0.9)?;
        if self.max_gap_multiple == 0 {
            return Err(FieldError {
                field: "max_gap_multiple".to_owned(),
                problem: "must be at least 1".to_owned(),
            });
        }
        if self.min_highlights < 2 {
            return Err(FieldError {
                field: "min_highlights".to_owned(),
                problem: "a group needs at least 2 highlights".to_owned(),
            });
        }
        Check::ordered(
            "min_highlights",
            self.min_highlights as f64,
            "max_highlights",
            self.max_highlights as f64,
        )?;
        Ok(())
    }
}

/// A group of side highlights of one spring.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HighlightGroup {
    /// Index of the group in its image's list.
    pub id: usize,
    /// Highlight ids, in order along `direction_rad`.
    pub members: Vec<usize>,
    /// Mean of the members' centroids `(u, v)`, px (paper Fig. 5(a)).
    pub centroid_px: [f64; 2],
    /// Direction of the line fitted to the centroids (paper Fig. 5(b)), radians in
    /// `(-pi/2, pi/2]` from the image x axis toward y (down).
    pub direction_rad: f64,
    /// Position of each member along the direction, relative to the centroid, px.
    pub positions_px: Vec<f64>,
    /// Distance between the first and last member along the line (`D_plane`), px.
    pub length_px: f64,
    /// Typical distance between neighbouring turns, px.
    pub spacing_px: f64,
    /// Mean `h_area` of the members, px.
    pub mean_area_px: f64,
    /// RMS distance of the members from the line, px.
    pub line_rms_px: f64,
    /// The highlight the group was grown from (the paper's reference), when grown.
    #[serde(default)]
    pub reference: Option<usize>,
}

impl HighlightGroup {
    /// Number of missing turns bridged inside the group.
    #[must_use]
    pub fn gaps(&self) -> usize {
        if self.spacing_px <= 0.0 {
            return 0;
        }
        self.positions_px
            .windows(2)
            .map(|w| ((w[1] - w[0]) / self.spacing_px).round().max(1.0) as usize - 1)
            .sum()
    }

    /// Ranking of candidate groups: highlights found, less the turns missing between them.
    #[must_use]
    pub fn score(&self) -> (usize, usize) {
        (
            self.members.len().saturating_sub(self.gaps()),
            self.members.len(),
        )
    }

    /// Unit vector of the group's direction.
    #[must_use]
    pub fn direction(&self) -> [f64; 2] {
        let (s, c) = self.direction_rad.sin_cos();
        [c, s]
    }

    /// Builds a group from member ids: fits the line, orders the members along it.
    #[must_use]
    pub fn from_members(id: usize, members: &[usize], highlights: &[Highlight]) -> Self {
        let n = members.len().max(1) as f64;
        let mut c = [0.0, 0.0];
        let mut area = 0.0;
        for &m in members {
            c[0] += highlights[m].centroid_px[0];
            c[1] += highlights[m].centroid_px[1];
            area += highlights[m].area_px;
        }
        c = [c[0] / n, c[1] / n];
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &m in members {
            let dx = highlights[m].centroid_px[0] - c[0];
            let dy = highlights[m].centroid_px[1] - c[1];
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        let direction_rad = wrap_half_turn((2.0 * sxy).atan2(sxx - syy) / 2.0);
        let (s, co) = direction_rad.sin_cos();
        let mut ordered: Vec<(f64, f64, usize)> = members
            .iter()
            .map(|&m| {
                let dx = highlights[m].centroid_px[0] - c[0];
                let dy = highlights[m].centroid_px[1] - c[1];
                (co * dx + s * dy, -s * dx + co * dy, m)
            })
            .collect();
        ordered.sort_by(|a, b| a.0.total_cmp(&b.0));
        let line_rms_px = (ordered.iter().map(|o| o.1 * o.1).sum::<f64>() / n).sqrt();
        let positions_px: Vec<f64> = ordered.iter().map(|o| o.0).collect();
        let length_px = positions_px.last().copied().unwrap_or(0.0)
            - positions_px.first().copied().unwrap_or(0.0);
        let spacing_px = median_step(&positions_px);
        Self {
            id,
            members: ordered.iter().map(|o| o.2).collect(),
            centroid_px: c,
            direction_rad,
            positions_px,
            length_px,
            spacing_px,
            mean_area_px: area / n,
            line_rms_px,
            reference: None,
        }
    }
}

/// The spacing of a sorted list of positions: the median step, refined as the median of the
/// steps each divided by the number of spacings it spans (a missing turn makes a double step).
fn median_step(positions: &[f64]) -> f64 {
    let mut steps: Vec<f64> = positions.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return 0.0;
    }
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2].max(1e-9);
    let mut unit: Vec<f64> = steps
        .iter()
        .map(|&s| s / (s / median).round().max(1.0))
        .collect();
    unit.sort_by(f64::total_cmp);
    unit[unit.len() / 2]
}

/// A uniform grid of highlight ids over the image, for neighbour queries.
struct Grid {
    cell_px: f64,
    columns: usize,
    rows: usize,
    cells: Vec<Vec<usize>>,
}

impl Grid {
    fn new(points: &[(usize, [f64; 2])], cell_px: f64) -> Self {
        let max_x = points.iter().map(|p| p.1[0]).fold(0.0, f64::max);
        let max_y = points.iter().map(|p| p.1[1]).fold(0.0, f64::max);
        let columns = (max_x / cell_px) as usize + 1;
        let rows = (max_y / cell_px) as usize + 1;
        let mut cells = vec![Vec::new(); columns * rows];
        for &(id, p) in points {
            let (c, r) = Self::cell_of(p, cell_px);
            cells[r * columns + c].push(id);
        }
        Self {
            cell_px,
            columns,
            rows,
            cells,
        }
    }

    fn cell_of(p: [f64; 2], cell_px: f64) -> (usize, usize) {
        (
            (p[0].max(0.0) / cell_px) as usize,
            (p[1].max(0.0) / cell_px) as usize,
        )
    }

    /// Calls `f` with every id in the cells that a disc of `radius_px` around `p` touches.
    fn for_each_near(&self, p: [f64; 2], radius_px: f64, mut f: impl FnMut(usize)) {
        let reach = (radius_px / self.cell_px).ceil() as i64;
        let (c, r) = Self::cell_of(p, self.cell_px);
        let (c, r) = (c as i64, r as i64);
        for rr in (r - reach).max(0)..=(r + reach).min(self.rows as i64 - 1) {
            for cc in (c - reach).max(0)..=(c + reach).min(self.columns as i64 - 1) {
                for &id in &self.cells[rr as usize * self.columns + cc as usize] {
                    f(id);
                }
            }
        }
    }
}

struct Grower<'a> {
    highlights: &'a [Highlight],
    grid: Grid,
    config: &'a GroupingConfig,
    max_axis_diff_rad: f64,
    max_step_axis_diff_rad: f64,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

impl Grower<'_> {
    /// The paper's similarity of grouping parameters (area, long axis, curvature).
    fn similar(&self, reference: &Highlight, other: &Highlight) -> bool {
        let (a, b) = (reference.area_px, other.area_px);
        if a.max(b) > self.config.max_area_ratio * a.min(b) {
            return false;
        }
        let diff = wrap_half_turn(reference.long_axis_rad - other.long_axis_rad).abs();
        if diff > self.max_axis_diff_rad {
            return false;
        }
        (reference.curvature - other.curvature).abs() <= self.config.max_curvature_diff
    }

    /// Neighbouring members must be alike more closely than members and the reference.
    fn neighbours(&self, a: &Highlight, b: &Highlight) -> bool {
        let (x, y) = (a.area_px, b.area_px);
        x.max(y) <= self.config.max_step_area_ratio * x.min(y)
            && wrap_half_turn(a.long_axis_rad - b.long_axis_rad).abs()
                <= self.max_step_axis_diff_rad
    }

    /// Candidates for the first step from `reference`, as (id, unit direction, distance).
    fn first_steps(&self, reference: &Highlight) -> Vec<(usize, [f64; 2], f64)> {
        let cfg = self.config;
        let normal = {
            let (s, c) = reference.long_axis_rad.sin_cos();
            [-s, c]
        };
        let directional = reference.minor_len_px > 0.0
            && reference.major_len_px / reference.minor_len_px >= cfg.min_elongation_for_direction;
        let cos_limit = cfg.max_first_step_angle_deg.to_radians().cos();
        let mut out = Vec::new();
        self.grid
            .for_each_near(reference.centroid_px, cfg.max_spacing_px, |id| {
                if id == reference.id {
                    return;
                }
                let other = &self.highlights[id];
                let d = sub(other.centroid_px, reference.centroid_px);
                let dist = norm(d);
                if dist < cfg.min_spacing_px || dist > cfg.max_spacing_px {
                    return;
                }
                let unit = [d[0] / dist, d[1] / dist];
                if directional && (unit[0] * normal[0] + unit[1] * normal[1]).abs() < cos_limit {
                    return;
                }
                if self.similar(reference, other) && self.neighbours(reference, other) {
                    out.push((id, unit, dist));
                }
            });
        out.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
        out
    }

    /// Extends `chain` (ordered, last element is the growing end) along `direction`.
    fn extend(
        &self,
        reference: &Highlight,
        chain: &mut Vec<usize>,
        mut direction: [f64; 2],
        mut spacing: f64,
    ) {
        let cfg = self.config;
        let max_gap = f64::from(cfg.max_gap_multiple);
        while chain.len() < cfg.max_highlights {
            let Some(&end) = chain.last() else { return };
            let end_p = self.highlights[end].centroid_px;
            let mut best: Option<(f64, usize, f64)> = None; // (error, id, steps)
            self.grid
                .for_each_near(end_p, spacing * (max_gap + cfg.spacing_tolerance), |id| {
                    // The cheap geometric tests first: most highlights near the end lie
                    // behind it or off the line.
                    let other = &self.highlights[id];
                    let d = sub(other.centroid_px, end_p);
                    let along = d[0] * direction[0] + d[1] * direction[1];
                    if along <= 0.0 {
                        return;
                    }
                    let across = (d[1] * direction[0] - d[0] * direction[1]).abs();
                    if across > cfg.max_line_offset_px || chain.contains(&id) {
                        return;
                    }
                    let steps = (along / spacing).round();
                    if steps < 1.0 || steps > max_gap {
                        return;
                    }
                    let along_error = (along - steps * spacing).abs();
                    if along_error > cfg.spacing_tolerance * spacing
                        || along / steps < cfg.min_spacing_px
                    {
                        return;
                    }
                    if !self.similar(reference, other)
                        || !self.neighbours(&self.highlights[end], other)
                    {
                        return;
                    }
                    let error = steps * 100.0 + along_error + across;
                    if best.is_none_or(|b| error < b.0) {
                        best = Some((error, id, steps));
                    }
                });
            let Some((_, id, steps)) = best else { return };
            let step = norm(sub(self.highlights[id].centroid_px, end_p)) / steps;
            let n = chain.len() as f64;
            spacing = (spacing * n + step) / (n + 1.0);
            chain.push(id);
            let first = self.highlights[chain[0]].centroid_px;
            let last = self.highlights[id].centroid_px;
            let span = sub(last, first);
            let len = norm(span);
            if len > 0.0 {
                direction = [span[0] / len, span[1] / len];
            }
        }
    }

    /// The best chain through `reference`: for each of the nearest first steps, grow forward,
    /// then grow backward from the reference; keep the longest.
    fn chain_from(&self, reference: &Highlight) -> Option<HighlightGroup> {
        let min = self.config.min_highlights;
        let mut best: Option<HighlightGroup> = None;
        for &(first, unit, dist) in self.first_steps(reference).iter().take(2) {
            let mut forward = vec![reference.id, first];
            self.extend(reference, &mut forward, unit, dist);
            let spacing = if forward.len() >= 3 {
                let fitted = HighlightGroup::from_members(0, &forward, self.highlights).spacing_px;
                if fitted > 0.0 { fitted } else { dist }
            } else {
                dist
            };
            // Reverse so that the reference is the growing end.
            let mut chain: Vec<usize> = forward.iter().rev().copied().collect();
            self.extend(reference, &mut chain, [-unit[0], -unit[1]], spacing);
            if chain.len() < min {
                continue;
            }
            let mut candidate = HighlightGroup::from_members(0, &chain, self.highlights);
            candidate.reference = Some(reference.id);
            if best.as_ref().is_none_or(|b| candidate.score() > b.score()) {
                best = Some(candidate);
            }
        }
        best
    }
}

/// Groups the side highlights of one image.
#[must_use]
pub fn group(highlights: &Highlights, config: &GroupingConfig) -> Vec<HighlightGroup> {
    let items = &highlights.items;
    let side: Vec<(usize, [f64; 2])> = highlights
        .side_ids()
        .map(|id| (id, items[id].centroid_px))
        .collect();
    if side.len() < config.min_highlights {
        return Vec::new();
    }
    let grower = Grower {
        highlights: items,
        grid: Grid::new(&side, config.max_spacing_px.max(1.0)),
        config,
        max_axis_diff_rad: config.max_axis_diff_deg.to_radians(),
        max_step_axis_diff_rad: config.max_step_axis_diff_deg.to_radians(),
    };
    // A highlight inside a group found from another reference would find the same group
    // again: skip it as a reference (it can still join other groups). The two ends of a group
    // stay references, since that is where a group may have gone astray.
    let mut covered = vec![false; items.len()];
    let mut candidates: Vec<HighlightGroup> = Vec::new();
    for &(id, _) in &side {
        if covered[id] {
            continue;
        }
        if let Some(g) = grower.chain_from(&items[id]) {
            let n = g.members.len();
            for &m in &g.members[1..n - 1] {
                covered[m] = true;
            }
            candidates.push(g);
        }
    }
    // Adopt by size (then straightness), rejecting groups that reuse adopted highlights.
    candidates.sort_by(|a, b| {
        b.score()
            .cmp(&a.score())
            .then(a.line_rms_px.total_cmp(&b.line_rms_px))
            .then(a.members.iter().min().cmp(&b.members.iter().min()))
    });
    let mut used = vec![false; items.len()];
    let mut adopted = Vec::new();
    for mut g in candidates {
        if g.members.iter().any(|&m| used[m]) {
            continue;
        }
        for &m in &g.members {
            used[m] = true;
        }
        g.id = adopted.len();
        adopted.push(g);
    }
    adopted
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::highlights::{HighlightConfig, extract};
    use image::GrayImage;

    /// Draws short bars (highlights) of 3 x 11 px, long axis vertical, centred on `centres`.
    fn bars(width: u32, height: u32, centres: &[(f64, f64)]) -> GrayImage {
        GrayImage::from_fn(width, height, |x, y| {
            let lit = centres.iter().any(|&(cx, cy)| {
                (f64::from(x) - cx).abs() <= 1.0 && (f64::from(y) - cy).abs() <= 5.0
            });
            image::Luma([if lit { 255 } else { 0 }])
        })
    }

    fn groups_of(centres: &[(f64, f64)]) -> Vec<HighlightGroup> {
        let hs = extract(&bars(400, 200, centres), &HighlightConfig::default()).unwrap();
        let config = GroupingConfig {
            min_highlights: 3,
            ..GroupingConfig::default()
        };
        group(&hs, &config)
    }

    #[test]
    fn evenly_spaced_row_is_one_group() {
        let centres: Vec<(f64, f64)> = (0..7)
            .map(|i| (50.0 + 20.0 * f64::from(i), 100.0))
            .collect();
        let groups = groups_of(&centres);
        assert_eq!(groups.len(), 1);
        let g = &groups[0];
        assert_eq!(g.members.len(), 7);
        assert!((g.spacing_px - 20.0).abs() < 1e-9);
        assert!((g.length_px - 120.0).abs() < 1e-9);
        assert!(g.direction_rad.abs() < 1e-9);
        assert!((g.centroid_px[0] - 110.0).abs() < 1e-9);
    }

    #[test]
    fn uneven_spacing_splits_the_row() {
        // 4 bars at 20 px, then a jump of 31 px (not a multiple), then 4 bars at 20 px.
        let mut centres: Vec<(f64, f64)> = (0..4)
            .map(|i| (50.0 + 20.0 * f64::from(i), 100.0))
            .collect();
        centres.extend((0..4).map(|i| (141.0 + 20.0 * f64::from(i), 100.0)));
        let groups = groups_of(&centres);
        assert_eq!(groups.len(), 2, "{groups:?}");
        assert!(groups.iter().all(|g| g.members.len() == 4));
    }

    #[test]
    fn a_kink_splits_the_row() {
        // 4 bars along x, then 4 bars continuing at 40 degrees downward.
        let mut centres: Vec<(f64, f64)> =
            (0..4).map(|i| (50.0 + 20.0 * f64::from(i), 60.0)).collect();
        let (s, c) = 40f64.to_radians().sin_cos();
        centres.extend((1..5).map(|i| {
            (
                110.0 + 20.0 * c * f64::from(i),
                60.0 + 20.0 * s * f64::from(i),
            )
        }));
        let groups = groups_of(&centres);
        assert!(groups.iter().all(|g| g.members.len() <= 5), "{groups:?}");
        assert!(groups.iter().all(|g| g.line_rms_px < 2.0));
    }

    #[test]
    fn a_missing_turn_is_bridged_and_parallel_springs_stay_apart() {
        // Two parallel springs 40 px apart; the first lacks its third highlight.
        let mut centres: Vec<(f64, f64)> = (0..6)
            .filter(|&i| i != 2)
            .map(|i| (50.0 + 20.0 * f64::from(i), 60.0))
            .collect();
        centres.extend((0..6).map(|i| (60.0 + 20.0 * f64::from(i), 100.0)));
        let groups = groups_of(&centres);
        assert_eq!(groups.len(), 2, "{groups:?}");
        let mut sizes: Vec<usize> = groups.iter().map(|g| g.members.len()).collect();
        sizes.sort_unstable();
        assert_eq!(sizes, vec![5, 6]);
    }

    #[test]
    fn dissimilar_highlights_are_not_grouped() {
        // Alternate long axis: vertical bars and horizontal bars.
        let image = GrayImage::from_fn(300, 120, |x, y| {
            let i = (x / 20) as i32;
            let cx = f64::from(i * 20 + 10);
            let (dx, dy) = ((f64::from(x) - cx).abs(), (f64::from(y) - 60.0).abs());
            let lit = if i % 2 == 0 {
                dx <= 1.0 && dy <= 5.0
            } else {
                dx <= 5.0 && dy <= 1.0
            };
            image::Luma([if lit && x < 280 { 255 } else { 0 }])
        });
        let hs = extract(&image, &HighlightConfig::default()).unwrap();
        let groups = group(&hs, &GroupingConfig::default());
        // Same-kind bars are 40 px apart, too far in steps of 20 with gaps of other kinds:
        // whatever is found must hold only one kind.
        for g in &groups {
            let first = hs.items[g.members[0]].long_axis_rad;
            assert!(
                g.members
                    .iter()
                    .all(|&m| (hs.items[m].long_axis_rad - first).abs() < 0.1)
            );
        }
    }
}

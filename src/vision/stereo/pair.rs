//! The correspondence of one candidate pair of groups: whole groups (III-A), highlight by
//! highlight within the groups (III-B), or after template matching on the source images for
//! near-horizontal groups (III-C); and the highlight pairs that agree with the others.

use super::{GroupMatch, MatchMethod, StereoConfig, View};
use crate::vision::VisionError;
use crate::vision::grouping::HighlightGroup;
use crate::vision::highlights::Highlight;
use opencv::core::{Mat, Point, Rect};
use opencv::prelude::*;

/// The mean centroid of highlights `ids`, px ([0, 0] for none).
fn mean_point(highlights: &[Highlight], ids: impl Iterator<Item = usize>) -> [f64; 2] {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for id in ids {
        sx += highlights[id].centroid_px[0];
        sy += highlights[id].centroid_px[1];
        n += 1.0;
    }
    if n > 0.0 {
        [sx / n, sy / n]
    } else {
        [0.0, 0.0]
    }
}

/// Whether groups `lg` and `rg` correspond, and by which highlight pairs: as whole groups
/// (III-A) when conditions 2-1 and 2-2 hold and the highlights pair in order on one row,
/// else highlight by highlight (III-B), or after template matching for near-horizontal
/// groups (III-C).
#[allow(clippy::too_many_arguments)]
pub(super) fn match_pair(
    left: View<'_>,
    right: View<'_>,
    lg: &HighlightGroup,
    rg: &HighlightGroup,
    g_dis: f64,
    expected_disparity_px: f64,
    config: &StereoConfig,
) -> Result<Option<GroupMatch>, VisionError> {
    let pair = GroupPair::new(left, right, lg, rg, g_dis, config);
    if let Some(decided) = pair.whole_group_match() {
        return Ok(decided);
    }
    let horizontal = lg.direction_rad.abs() < config.horizontal_max_deg.to_radians();
    let (method, shift, score) = if horizontal {
        let Some((shift, score)) =
            template_shift(left, right, lg, rg, expected_disparity_px, config)?
        else {
            return Ok(None);
        };
        (MatchMethod::Template, shift, Some(score))
    } else {
        (MatchMethod::Highlights, expected_disparity_px, None)
    };
    let max_dist = if horizontal {
        // The matched shift resolves which turn is which; along an inclined spring the
        // disparity still changes by pixels, so allow up to half a spacing.
        config
            .max_template_x_diff_px
            .min(0.45 * lg.spacing_px.min(rg.spacing_px))
    } else {
        config.max_highlight_distance_px
    };
    let mut pairs = pair.consistent(pair.nearest_pairs(shift, max_dist, horizontal));
    let smaller = lg.members.len().min(rg.members.len()) as f64;
    if pairs.len() < config.min_pairs || (pairs.len() as f64) < config.min_pair_share * smaller {
        return Ok(None);
    }
    let order = |id: usize| {
        lg.members
            .iter()
            .position(|&m| m == id)
            .unwrap_or(usize::MAX)
    };
    pairs.sort_by_key(|p| order(p.0));
    Ok(Some(pair.matched(method, pairs, score)))
}

/// A candidate pair of groups under test, the right members ordered along the left group.
struct GroupPair<'a> {
    left: View<'a>,
    right: View<'a>,
    lg: &'a HighlightGroup,
    rg: &'a HighlightGroup,
    /// The right group's members, in the left group's direction.
    right_members: Vec<usize>,
    /// The left group's direction, unit vector.
    direction: [f64; 2],
    /// Condition 1-2's distance of the pair, px.
    g_dis: f64,
    config: &'a StereoConfig,
}

impl<'a> GroupPair<'a> {
    /// The pair `lg`, `rg` at group distance `g_dis`.
    fn new(
        left: View<'a>,
        right: View<'a>,
        lg: &'a HighlightGroup,
        rg: &'a HighlightGroup,
        g_dis: f64,
        config: &'a StereoConfig,
    ) -> Self {
        // Order the right members along the left group's direction.
        let mut right_members = rg.members.clone();
        let (ld, rd) = (lg.direction(), rg.direction());
        if ld[0] * rd[0] + ld[1] * rd[1] < 0.0 {
            right_members.reverse();
        }
        Self {
            left,
            right,
            lg,
            rg,
            right_members,
            direction: ld,
            g_dis,
            config,
        }
    }

    /// The match by `method` through highlight `pairs`, placed at the pairs' mean points.
    fn matched(
        &self,
        method: MatchMethod,
        pairs: Vec<(usize, usize)>,
        template_score: Option<f64>,
    ) -> GroupMatch {
        GroupMatch {
            left_group: self.lg.id,
            right_group: self.rg.id,
            method,
            left_point_px: mean_point(self.left.highlights, pairs.iter().map(|p| p.0)),
            right_point_px: mean_point(self.right.highlights, pairs.iter().map(|p| p.1)),
            pairs,
            group_distance_px: self.g_dis,
            template_score,
        }
    }

    /// The highlight pairs that agree with the others (see [`consistent_pairs`]).
    fn consistent(&self, pairs: Vec<(usize, usize)>) -> Vec<(usize, usize)> {
        consistent_pairs(
            pairs,
            self.left.highlights,
            self.right.highlights,
            self.direction,
            self.config,
        )
    }

    /// III-A: when conditions 2-1 and 2-2 hold, the groups are as long and their highlights
    /// pair one-to-one in order on one row (condition 3-2), the decision (`Some(None)` when
    /// too few pairs are consistent). `None` when it does not apply: the groups hold
    /// different turns at their ends, and III-B/III-C decide.
    fn whole_group_match(&self) -> Option<Option<GroupMatch>> {
        let (lg, rg, config) = (self.lg, self.rg, self.config);
        let count_ok = lg.members.len().abs_diff(rg.members.len()) <= config.max_count_diff;
        let row_ok = (lg.centroid_px[1] - rg.centroid_px[1]).abs() <= config.max_row_diff_px;
        if !(count_ok && row_ok && lg.members.len() == self.right_members.len()) {
            return None;
        }
        let pairs: Vec<(usize, usize)> = lg
            .members
            .iter()
            .copied()
            .zip(self.right_members.iter().copied())
            .collect();
        let rows_agree = pairs.iter().all(|&(l, r)| {
            (self.left.highlights[l].centroid_px[1] - self.right.highlights[r].centroid_px[1]).abs()
                <= config.max_highlight_row_diff_px
        });
        if !rows_agree {
            return None;
        }
        let all = pairs.len();
        let pairs = self.consistent(pairs);
        if pairs.len() < config.min_pairs {
            return Some(None);
        }
        let whole = pairs.len() == all;
        let mut m = self.matched(MatchMethod::Group, pairs, None);
        if whole {
            m.left_point_px = lg.centroid_px;
            m.right_point_px = rg.centroid_px;
        }
        Some(Some(m))
    }

    /// All admissible highlight pairs (on one row, within `max_dist` of each other after
    /// `shift`: along x only when `horizontal`), taken closest first, one-to-one.
    fn nearest_pairs(&self, shift: f64, max_dist: f64, horizontal: bool) -> Vec<(usize, usize)> {
        let config = self.config;
        let mut options: Vec<(f64, usize, usize)> = Vec::new();
        for &l in &self.lg.members {
            let pl = self.left.highlights[l].centroid_px;
            for &r in &self.right_members {
                let pr = self.right.highlights[r].centroid_px;
                let dy = (pl[1] - pr[1]).abs();
                if dy > config.max_highlight_row_diff_px {
                    continue;
                }
                let dx = pl[0] - shift - pr[0];
                let dist = if horizontal { dx.abs() } else { dx.hypot(dy) };
                if dist <= max_dist {
                    options.push((dist, l, r));
                }
            }
        }
        options.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for (_, l, r) in options {
            if pairs.iter().any(|p| p.0 == l || p.1 == r) {
                continue;
            }
            pairs.push((l, r));
        }
        pairs
    }
}

/// Keeps the pairs whose highlights agree in area and whose disparities lie on one line along
/// the group. A highlight that the edge of a nearer spring cuts is cut differently in the two
/// views (the edge has another disparity than the highlight), which moves its centroid.
pub(super) fn consistent_pairs(
    pairs: Vec<(usize, usize)>,
    left: &[Highlight],
    right: &[Highlight],
    direction: [f64; 2],
    config: &StereoConfig,
) -> Vec<(usize, usize)> {
    let mut kept: Vec<(usize, usize)> = pairs
        .into_iter()
        .filter(|&(l, r)| {
            let (a, b) = (left[l].area_px, right[r].area_px);
            a.max(b) <= config.max_pair_area_ratio * a.min(b)
        })
        .collect();
    while kept.len() >= 3 {
        let samples: Vec<(f64, f64)> = kept
            .iter()
            .map(|&(l, r)| {
                let (pl, pr) = (left[l].centroid_px, right[r].centroid_px);
                (pl[0] * direction[0] + pl[1] * direction[1], pl[0] - pr[0])
            })
            .collect();
        let n = samples.len() as f64;
        let mean_t = samples.iter().map(|s| s.0).sum::<f64>() / n;
        let mean_d = samples.iter().map(|s| s.1).sum::<f64>() / n;
        let stt: f64 = samples.iter().map(|s| (s.0 - mean_t).powi(2)).sum();
        let std: f64 = samples
            .iter()
            .map(|s| (s.0 - mean_t) * (s.1 - mean_d))
            .sum();
        let slope = if stt > 1e-9 { std / stt } else { 0.0 };
        let (worst, residual) = samples
            .iter()
            .map(|s| (s.1 - (mean_d + slope * (s.0 - mean_t))).abs())
            .enumerate()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if residual <= config.max_pair_disparity_residual_px {
            break;
        }
        kept.remove(worst);
    }
    kept
}

/// The bounding box `[x0, y0, x1, y1]` of highlights `members`, px.
fn bounding_box(highlights: &[Highlight], members: &[usize]) -> [i32; 4] {
    let mut b = [i32::MAX, i32::MAX, i32::MIN, i32::MIN];
    for &m in members {
        let [x, y, w, h] = highlights[m].bbox_px;
        b = [b[0].min(x), b[1].min(y), b[2].max(x + w), b[3].max(y + h)];
    }
    b
}

/// III-C: matches a window around the left group against a wider window around the expected
/// place in the right image; returns the disparity of the best match (sub-pixel) and its score.
fn template_shift(
    left: View<'_>,
    right: View<'_>,
    lg: &HighlightGroup,
    rg: &HighlightGroup,
    expected_disparity_px: f64,
    config: &StereoConfig,
) -> Result<Option<(f64, f64)>, VisionError> {
    let (w, h) = (left.image.width() as i32, left.image.height() as i32);
    let margin = config.template_margin_px as i32;
    let b = bounding_box(left.highlights, &lg.members);
    let tx0 = (b[0] - margin).max(0);
    let ty0 = (b[1] - margin).max(0);
    let tx1 = (b[2] + margin).min(w);
    let ty1 = (b[3] + margin).min(h);
    let rb = bounding_box(right.highlights, &rg.members);
    let expected_x = f64::from(tx0) - expected_disparity_px;
    let search = config.search_margin_px as i32;
    // Rectified: corresponding rows are equal; allow one row either way.
    let row_slack = 1;
    let sx0 = ((expected_x as i32 - search).min(rb[0] - margin)).max(0);
    let sx1 = (((expected_x as i32) + (tx1 - tx0) + search).max(rb[2] + margin)).min(w);
    let sy0 = (ty0 - row_slack).max(0);
    let sy1 = (ty1 + row_slack).min(h);
    if tx1 - tx0 < 3 || ty1 - ty0 < 3 || sx1 - sx0 < tx1 - tx0 || sy1 - sy0 < ty1 - ty0 {
        return Ok(None);
    }
    let err = VisionError::opencv("template matching");
    let left_mat =
        crate::cv::gray_as_mat(left.image).map_err(VisionError::opencv("template matching"))?;
    let right_mat =
        crate::cv::gray_as_mat(right.image).map_err(VisionError::opencv("template matching"))?;
    let template = Mat::roi(&left_mat, Rect::new(tx0, ty0, tx1 - tx0, ty1 - ty0))
        .map_err(VisionError::opencv("template matching"))?;
    let area = Mat::roi(&right_mat, Rect::new(sx0, sy0, sx1 - sx0, sy1 - sy0))
        .map_err(VisionError::opencv("template matching"))?;
    let mut scores = Mat::default();
    opencv::imgproc::match_template_def(
        &area,
        &template,
        &mut scores,
        opencv::imgproc::TM_CCOEFF_NORMED,
    )
    .map_err(VisionError::opencv("template matching"))?;
    let mut best = f64::MIN;
    let mut at = Point::default();
    opencv::core::min_max_loc(
        &scores,
        None,
        Some(&mut best),
        None,
        Some(&mut at),
        &opencv::core::no_array(),
    )
    .map_err(err)?;
    if !best.is_finite() || best < config.min_template_score {
        return Ok(None);
    }
    // Parabola through the scores left and right of the peak.
    let mut offset = 0.0;
    if at.x > 0 && at.x + 1 < scores.cols() {
        let s = |dx: i32| scores.at_2d::<f32>(at.y, at.x + dx).map(|v| f64::from(*v));
        if let (Ok(a), Ok(b), Ok(c)) = (s(-1), s(0), s(1)) {
            let denom = a - 2.0 * b + c;
            if denom < 0.0 {
                offset = (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
            }
        }
    }
    let matched_x = f64::from(sx0 + at.x) + offset;
    Ok(Some((f64::from(tx0) - matched_x, best)))
}

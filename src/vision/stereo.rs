//! Stage 6: stereo correspondence between the recognitions of the left and right images
//! (paper Sec. III): groups (III-A), highlights within groups (III-B), template matching on
//! the source images for near-horizontal groups (III-C), and end faces.

use super::VisionError;
use super::ellipse::{EndFace, wrap_half_turn};
use super::grouping::HighlightGroup;
use super::highlights::Highlight;
use crate::config::{Check, FieldError};
use image::GrayImage;
use serde::{Deserialize, Serialize};

mod pair;

use pair::match_pair;

/// Settings of the stereo correspondence stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoConfig {
    /// `L_m` of equation (5): the median of the possible depths of springs, mm.
    pub median_depth_mm: f64,
    /// Condition 1-1: largest ratio of the mean highlight areas of two groups.
    pub max_mean_area_ratio: f64,
    /// Condition 1-2: largest `g_dis` of equation (4), px.
    pub max_group_distance_px: f64,
    /// Condition 1-3: largest difference of group directions, degrees.
    pub max_direction_diff_deg: f64,
    /// Condition 2-1: largest difference of the numbers of highlights for a whole-group match.
    pub max_count_diff: usize,
    /// Condition 2-2: largest difference of the group centroids' rows, px.
    pub max_row_diff_px: f64,
    /// Condition 3-1: largest distance between corresponding highlights (after the expected
    /// disparity is taken off), px.
    pub max_highlight_distance_px: f64,
    /// Condition 3-2: largest difference of the rows of corresponding highlights, px.
    pub max_highlight_row_diff_px: f64,
    /// Groups whose direction is within this angle of horizontal are matched by image
    /// matching on the source images (III-C), degrees; 0 turns III-C off.
    pub horizontal_max_deg: f64,
    /// Margin around the left group's bounding box taken as the template, px.
    pub template_margin_px: u32,
    /// Horizontal search range beyond the expected position in the right image, px.
    pub search_margin_px: u32,
    /// Largest difference of x after the matched shift for highlights to correspond, px (never
    /// more than 0.45 of the groups' spacing).
    pub max_template_x_diff_px: f64,
    /// Smallest normalised correlation for a template match to count.
    pub min_template_score: f64,
    /// Fewest corresponding highlights for a correspondence by highlights or template.
    pub min_pairs: usize,
    /// Fewest corresponding highlights as a share of the smaller group.
    pub min_pair_share: f64,
    /// Largest ratio of the areas of two corresponding highlights; a highlight that a nearer
    /// spring cuts differently in the two views is dropped.
    pub max_pair_area_ratio: f64,
    /// Largest distance of a pair's disparity from the line that the group's disparities
    /// follow along the group, px; outliers are dropped.
    pub max_pair_disparity_residual_px: f64,
    /// End faces: largest ratio of the areas.
    pub max_end_face_area_ratio: f64,
    /// End faces: largest difference of the ellipse centres' rows, px.
    pub max_end_face_row_diff_px: f64,
    /// End faces: largest distance of the ellipse centres after the expected disparity, px.
    pub max_end_face_distance_px: f64,
    /// The most group correspondences a pair may give: more is no pile of springs, and only
    /// the best (smallest `g_dis` rank) are kept, with a note in the detections. This bounds
    /// the time the pose stage takes.
    pub max_correspondences: usize,
}

/// The largest `max_correspondences` accepted.
pub const MAX_CORRESPONDENCES_CAP: usize = 2_000;

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            median_depth_mm: 745.0,
            max_mean_area_ratio: 2.0,
            max_group_distance_px: 40.0,
            max_direction_diff_deg: 12.0,
            max_count_diff: 0,
            max_row_diff_px: 4.0,
            max_highlight_distance_px: 40.0,
            max_highlight_row_diff_px: 4.0,
            horizontal_max_deg: 25.0,
            template_margin_px: 10,
            search_margin_px: 45,
            max_template_x_diff_px: 12.0,
            min_template_score: 0.3,
            min_pairs: 2,
            min_pair_share: 0.5,
            max_pair_area_ratio: 1.6,
            max_pair_disparity_residual_px: 1.0,
            max_end_face_area_ratio: 1.6,
            max_end_face_row_diff_px: 4.0,
            max_end_face_distance_px: 40.0,
            max_correspondences: 150,
        }
    }
}

impl StereoConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=MAX_CORRESPONDENCES_CAP).contains(&self.max_correspondences) {
            return Err(FieldError {
                field: "max_correspondences".to_owned(),
                problem: format!(
                    "must lie between 1 and {MAX_CORRESPONDENCES_CAP}, got {}",
                    self.max_correspondences
                ),
            });
        }
        Check::positive("median_depth_mm", self.median_depth_mm)?;
        Check::range("max_mean_area_ratio", self.max_mean_area_ratio, 1.0, 1e6)?;
        Check::positive("max_group_distance_px", self.max_group_distance_px)?;
        Check::range(
            "max_direction_diff_deg",
            self.max_direction_diff_deg,
            0.0,
            90.0,
        )?;
        Check::non_negative("max_row_diff_px", self.max_row_diff_px)?;
        Check::positive("max_highlight_distance_px", self.max_highlight_distance_px)?;
        Check::non_negative("max_highlight_row_diff_px", self.max_highlight_row_diff_px)?;
        Check::range("horizontal_max_deg", self.horizontal_max_deg, 0.0, 90.0)?;
        Check::positive("max_template_x_diff_px", self.max_template_x_diff_px)?;
        Check::range("min_template_score", self.min_template_score, -1.0, 1.0)?;
        if self.min_pairs < 1 {
            return Err(FieldError {
                field: "min_pairs".to_owned(),
                problem: "must be at least 1".to_owned(),
            });
        }
        Check::range(
            "max_end_face_area_ratio",
            self.max_end_face_area_ratio,
            1.0,
            1e6,
        )?;
        Check::non_negative("max_end_face_row_diff_px", self.max_end_face_row_diff_px)?;
        Check::positive("max_end_face_distance_px", self.max_end_face_distance_px)?;
        Ok(())
    }
}

/// How a group correspondence was established.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MatchMethod {
    /// III-A: whole groups, one-to-one highlights (conditions 2-1 and 2-2 hold).
    Group,
    /// III-B: highlight by highlight within the groups (conditions 3-1 and 3-2).
    Highlights,
    /// III-C: template matching on the source images, for near-horizontal groups.
    Template,
}

/// A corresponding pair of highlight groups.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupMatch {
    /// Group id in the left image.
    pub left_group: usize,
    /// Group id in the right image.
    pub right_group: usize,
    /// How the correspondence was found.
    pub method: MatchMethod,
    /// Corresponding highlights `(left id, right id)`, in order along the left group.
    pub pairs: Vec<(usize, usize)>,
    /// Corresponding point in the left image: centroid of the corresponding highlights, px.
    pub left_point_px: [f64; 2],
    /// Corresponding point in the right image, px.
    pub right_point_px: [f64; 2],
    /// `g_dis` of equation (4), px.
    pub group_distance_px: f64,
    /// Normalised correlation of the template match (III-C only).
    pub template_score: Option<f64>,
}

impl GroupMatch {
    /// Parallax `d_p` of the corresponding point, px.
    #[must_use]
    pub fn disparity_px(&self) -> f64 {
        self.left_point_px[0] - self.right_point_px[0]
    }
}

/// A corresponding pair of end faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndFaceMatch {
    /// End-face id in the left image.
    pub left: usize,
    /// End-face id in the right image.
    pub right: usize,
}

/// What one image contributes to the correspondence search.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The rectified source image (for template matching).
    pub image: &'a GrayImage,
    /// Its highlights.
    pub highlights: &'a [Highlight],
    /// Its highlight groups.
    pub groups: &'a [HighlightGroup],
    /// Its end faces.
    pub end_faces: &'a [EndFace],
}

/// Finds group correspondences. `expected_disparity_px` is `f T / (L_m P_s)` of equation (5).
///
/// # Errors
/// [`VisionError::OpenCv`] when template matching fails in OpenCV.
pub fn match_groups(
    left: View<'_>,
    right: View<'_>,
    expected_disparity_px: f64,
    config: &StereoConfig,
) -> Result<Vec<GroupMatch>, VisionError> {
    let max_dir = config.max_direction_diff_deg.to_radians();
    // Conditions 1-1 to 1-3 for every pair, then the smallest g_dis first, one-to-one.
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for lg in left.groups {
        let x_tlg = lg.centroid_px[0] - expected_disparity_px;
        for rg in right.groups {
            let (a, b) = (lg.mean_area_px, rg.mean_area_px);
            if a.max(b) > config.max_mean_area_ratio * a.min(b) {
                continue;
            }
            let g_dis = (x_tlg - rg.centroid_px[0]).abs();
            if g_dis > config.max_group_distance_px {
                continue;
            }
            if wrap_half_turn(lg.direction_rad - rg.direction_rad).abs() > max_dir {
                continue;
            }
            // Rank by g_dis, then by how far conditions 2-1 and 2-2 are from holding: of two
            // groups in line with the expectation, the one on the same row with as many
            // highlights is the partner (the inner row of a coil is half a pitch away).
            let rank = g_dis
                + 2.0 * (lg.centroid_px[1] - rg.centroid_px[1]).abs()
                + 4.0 * lg.members.len().abs_diff(rg.members.len()) as f64;
            candidates.push((rank, lg.id, rg.id));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut left_taken = vec![false; left.groups.len()];
    let mut right_taken = vec![false; right.groups.len()];
    let mut matches = Vec::new();
    for (_, l, r) in candidates {
        if matches.len() >= config.max_correspondences {
            break;
        }
        if left_taken[l] || right_taken[r] {
            continue;
        }
        let (lg, rg) = (&left.groups[l], &right.groups[r]);
        let g_dis = (lg.centroid_px[0] - expected_disparity_px - rg.centroid_px[0]).abs();
        let Some(found) = match_pair(left, right, lg, rg, g_dis, expected_disparity_px, config)?
        else {
            continue;
        };
        left_taken[l] = true;
        right_taken[r] = true;
        matches.push(found);
    }
    matches.sort_by_key(|m| m.left_group);
    Ok(matches)
}

/// Matches end faces: similar area, same row, centres close after the expected disparity.
#[must_use]
pub fn match_end_faces(
    left: &[EndFace],
    right: &[EndFace],
    expected_disparity_px: f64,
    config: &StereoConfig,
) -> Vec<EndFaceMatch> {
    let mut options: Vec<(f64, usize, usize)> = Vec::new();
    for l in left {
        for r in right {
            if l.area_px.max(r.area_px) > config.max_end_face_area_ratio * l.area_px.min(r.area_px)
            {
                continue;
            }
            let dy = (l.center_px[1] - r.center_px[1]).abs();
            if dy > config.max_end_face_row_diff_px {
                continue;
            }
            let dist = (l.center_px[0] - expected_disparity_px - r.center_px[0]).hypot(dy);
            if dist <= config.max_end_face_distance_px {
                options.push((dist, l.id, r.id));
            }
        }
    }
    options.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut matches: Vec<EndFaceMatch> = Vec::new();
    for (_, l, r) in options {
        if matches.iter().any(|m| m.left == l || m.right == r) {
            continue;
        }
        matches.push(EndFaceMatch { left: l, right: r });
    }
    matches.sort_by_key(|m| m.left);
    matches
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::grouping::{GroupingConfig, group};
    use crate::vision::highlights::{HighlightConfig, Highlights, extract};

    /// Rows of vertical bars: (first centre x, y, half width, angle of the row in degrees).
    fn scene(rows: &[(f64, f64, f64, f64)]) -> GrayImage {
        GrayImage::from_fn(1296, 964, |x, y| {
            let (x, y) = (f64::from(x), f64::from(y));
            let lit = rows.iter().any(|&(x0, y0, half_width, angle)| {
                let (s, c) = angle.to_radians().sin_cos();
                (0..6).any(|i| {
                    let (cx, cy) = (x0 + 25.0 * c * f64::from(i), y0 + 25.0 * s * f64::from(i));
                    // Bars across the row direction.
                    let (dx, dy) = (x - cx, y - cy);
                    let along = dx * c + dy * s;
                    let across = -dx * s + dy * c;
                    along.abs() <= half_width && across.abs() <= 8.0
                })
            });
            image::Luma([if lit { 255 } else { 20 }])
        })
    }

    fn view<'a>(image: &'a GrayImage, h: &'a Highlights, groups: &'a [HighlightGroup]) -> View<'a> {
        View {
            image,
            highlights: &h.items,
            groups,
            end_faces: &[],
        }
    }

    fn analyse(image: &GrayImage) -> (Highlights, Vec<HighlightGroup>) {
        let (binary, _) = crate::vision::binarize::binarize(
            image,
            &crate::vision::binarize::BinarizeConfig::default(),
        )
        .unwrap();
        let hs = extract(&binary, &HighlightConfig::default()).unwrap();
        let groups = group(&hs, &GroupingConfig::default());
        (hs, groups)
    }

    #[test]
    fn correspondence_picks_the_right_partner_among_distractors() {
        let expected = 317.0;
        let (x0, y0) = (700.0, 300.0);
        let left = scene(&[(x0, y0, 1.0, 60.0)]);
        let right = scene(&[
            (x0 - expected - 5.0, y0, 1.0, 60.0), // the true partner: g_dis 5
            (x0 - expected - 35.0, y0 + 300.0, 1.0, 60.0), // same look, g_dis 35: farther
            (x0 - expected, y0 + 150.0, 4.0, 60.0), // g_dis 0 but 4x the area (1-1)
            (x0 - expected + 2.0, y0 - 200.0, 1.0, 90.0), // g_dis 2 but another direction (1-3)
        ]);
        let (lh, lg) = analyse(&left);
        let (rh, rg) = analyse(&right);
        assert_eq!(lg.len(), 1);
        assert_eq!(rg.len(), 4, "{rg:?}");
        let matches = match_groups(
            view(&left, &lh, &lg),
            view(&right, &rh, &rg),
            expected,
            &StereoConfig::default(),
        )
        .unwrap();
        assert_eq!(matches.len(), 1);
        let m = &matches[0];
        let partner = &rg[m.right_group];
        assert!(
            (partner.centroid_px[1] - lg[0].centroid_px[1]).abs() < 0.5,
            "picked {partner:?}"
        );
        assert_eq!(m.method, MatchMethod::Group);
        assert!((m.disparity_px() - (expected + 5.0)).abs() < 1e-6);
        assert_eq!(m.pairs.len(), 6);
    }

    #[test]
    fn unequal_groups_match_highlight_by_highlight() {
        // The right group lost its first highlight (occlusion): condition 2-1 fails, 3-1/3-2 pair
        // the remaining five at the right disparity.
        let expected = 317.0;
        let left = scene(&[(700.0, 300.0, 1.0, 60.0)]);
        let (s, c) = 60f64.to_radians().sin_cos();
        let right = scene(&[(700.0 - 320.0 + 25.0 * c, 300.0 + 25.0 * s, 1.0, 60.0)]);
        let (lh, lg) = analyse(&left);
        let (rh, mut rg) = analyse(&right);
        // Drop the last right highlight as well so the right group has 5 (the scene draws 6).
        let last = rg[0].members[rg[0].members.len() - 1];
        rg[0] = HighlightGroup::from_members(
            0,
            &rg[0]
                .members
                .iter()
                .copied()
                .filter(|&m| m != last)
                .collect::<Vec<_>>(),
            &rh.items,
        );
        let matches = match_groups(
            view(&left, &lh, &lg),
            view(&right, &rh, &rg),
            expected,
            &StereoConfig::default(),
        )
        .unwrap();
        assert_eq!(matches.len(), 1);
        let m = &matches[0];
        assert_eq!(m.method, MatchMethod::Highlights);
        assert_eq!(m.pairs.len(), 5);
        for &(l, r) in &m.pairs {
            let d = lh.items[l].centroid_px[0] - rh.items[r].centroid_px[0];
            assert!((d - 320.0).abs() < 1e-6, "pair disparity {d}");
        }
        assert!((m.disparity_px() - 320.0).abs() < 1e-6);
    }

    #[test]
    fn horizontal_groups_are_matched_by_template() {
        // A horizontal row: rows do not tell neighbours apart, so a one-pitch error is possible
        // by highlights alone; the template match on the source image finds the true shift.
        let expected = 317.0;
        let true_d = 317.0 + 14.0; // more than half a spacing (25 px / 2) from the expectation
        let left = scene(&[(700.0, 300.0, 1.0, 0.0)]);
        let right = scene(&[(700.0 - true_d, 300.0, 1.0, 0.0)]);
        let (lh, lg) = analyse(&left);
        let (rh, mut rg) = analyse(&right);
        // The right group misses its first highlight (not recognised): 2-1 fails.
        let first = rg[0].members[0];
        rg[0] = HighlightGroup::from_members(
            0,
            &rg[0]
                .members
                .iter()
                .copied()
                .filter(|&m| m != first)
                .collect::<Vec<_>>(),
            &rh.items,
        );
        let config = StereoConfig::default();
        let matches = match_groups(
            view(&left, &lh, &lg),
            view(&right, &rh, &rg),
            expected,
            &config,
        )
        .unwrap();
        assert_eq!(matches.len(), 1);
        let m = &matches[0];
        assert_eq!(m.method, MatchMethod::Template);
        assert!(m.template_score.unwrap() > 0.9);
        for &(l, r) in &m.pairs {
            let d = lh.items[l].centroid_px[0] - rh.items[r].centroid_px[0];
            assert!((d - true_d).abs() < 1e-6, "pair disparity {d}");
        }
        // Highlight-by-highlight matching would pair them one pitch off.
        let off = StereoConfig {
            horizontal_max_deg: 0.0,
            ..config
        };
        let by_highlights = match_groups(
            view(&left, &lh, &lg),
            view(&right, &rh, &rg),
            expected,
            &off,
        )
        .unwrap();
        let wrong = by_highlights[0].pairs.iter().any(|&(l, r)| {
            (lh.items[l].centroid_px[0] - rh.items[r].centroid_px[0] - true_d).abs() > 1.0
        });
        assert!(wrong, "the ambiguity this test relies on did not show");
    }

    fn highlight(id: usize, centroid_px: [f64; 2], area_px: f64) -> Highlight {
        Highlight {
            id,
            label: i32::try_from(id).unwrap() + 1,
            class: crate::vision::highlights::HighlightClass::Side,
            area_px,
            lit_area_px: area_px,
            centroid_px,
            long_axis_rad: 0.0,
            curvature: 0.0,
            major_len_px: 10.0,
            minor_len_px: 3.0,
            bbox_px: [0, 0, 1, 1],
            moments: crate::vision::highlights::CentralMoments::default(),
            boundary_px: Vec::new(),
        }
    }

    #[test]
    fn pairs_cut_differently_or_off_the_disparity_line_are_dropped() {
        // Six pairs along x; disparity grows linearly (an inclined spring) except pair 2,
        // whose right highlight is displaced by 3 px, and pair 4, cut to half its area.
        let left: Vec<Highlight> = (0..6)
            .map(|i| highlight(i, [500.0 + 25.0 * i as f64, 300.0], 60.0))
            .collect();
        let right: Vec<Highlight> = (0..6)
            .map(|i| {
                let d = 310.0 + 0.2 * i as f64 + if i == 2 { 3.0 } else { 0.0 };
                let area = if i == 4 { 30.0 } else { 60.0 };
                highlight(i, [500.0 + 25.0 * i as f64 - d, 300.0], area)
            })
            .collect();
        let pairs: Vec<(usize, usize)> = (0..6).map(|i| (i, i)).collect();
        let kept =
            pair::consistent_pairs(pairs, &left, &right, [1.0, 0.0], &StereoConfig::default());
        assert_eq!(kept, vec![(0, 0), (1, 1), (3, 3), (5, 5)]);
    }
}

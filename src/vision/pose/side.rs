//! The pose of a side group: equation (8) on the corresponding point, equations (6)-(11), the
//! triangulated 3D axis, and, with [`PoseConfig::fit_mirror_points`], the fit to the optics
//! model's mirror points.

use super::mirror_fit::fit_mirror_points;
use super::{Pose, PoseConfig, phi_of, plane_direction};
use crate::calib::RectifiedRig;
use crate::geom::fit_line;
use crate::spring::SpringSpec;
use crate::vision::grouping::HighlightGroup;
use crate::vision::highlights::Highlight;
use crate::vision::optics::axis_center;
use crate::vision::stereo::GroupMatch;
use nalgebra::{Point2, Point3, Vector3};

/// Fits a 3D line to the triangulated highlights, dropping the worst point while it lies
/// farther than `max(4 sigma, 1 mm)` from the line (a highlight paired with the wrong partner is
/// off by millimetres in depth). `None` when fewer than 3 points remain.
fn robust_line(
    mut points: Vec<Point3<f64>>,
    sigma_mm: f64,
) -> Option<(Point3<f64>, Vector3<f64>, f64)> {
    let limit = (4.0 * sigma_mm).max(1.0);
    while points.len() >= 3 {
        let (c, dir, spread) = fit_line(&points)?;
        let (worst, worst_mm) = points
            .iter()
            .map(|p| {
                let d = p - c;
                (d - dir * d.dot(&dir)).norm()
            })
            .enumerate()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if worst_mm <= limit {
            return Some((c, dir, spread));
        }
        points.remove(worst);
    }
    None
}

/// Estimates the pose of a spring seen as a pair of corresponding side-highlight groups. With
/// `config.specular_parallax` the first estimate is refined twice: each corresponding
/// highlight's parallax error is worked out from the optics for the pose found so far
/// ([`crate::vision::specular::disparity_bias_px`]) and added before equation (8), which then corrects
/// only what the optics model leaves.
#[must_use]
#[allow(clippy::too_many_arguments)]
pub fn side_pose(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    left_group: &HighlightGroup,
    left_highlights: &[Highlight],
    right_highlights: &[Highlight],
    found: &GroupMatch,
) -> Option<Pose> {
    let solve = |biases: Option<&SpecularBiases>| {
        solve_side_pose(
            rig,
            spring,
            config,
            left_group,
            left_highlights,
            right_highlights,
            found,
            biases,
        )
    };
    let mut pose = solve(None)?;
    if !config.specular_parallax {
        return Some(pose);
    }
    let light = config.model_light_mm(rig);
    for _ in 0..2 {
        let bias_at = |left_px: [f64; 2]| {
            crate::vision::specular::disparity_bias_px(
                rig,
                spring,
                &pose.center,
                &pose.axis,
                &Point2::from(left_px),
                &light,
            )
        };
        let per_pair: Vec<Option<f64>> = found
            .pairs
            .iter()
            .map(|&(l, _)| bias_at(left_highlights[l].centroid_px))
            .collect();
        let known: Vec<f64> = per_pair.iter().flatten().copied().collect();
        let mean_px = if known.is_empty() {
            bias_at(found.left_point_px)
        } else {
            Some(known.iter().sum::<f64>() / known.len() as f64)
        };
        let Some(mean_px) = mean_px else {
            return Some(pose);
        };
        let biases = SpecularBiases { per_pair, mean_px };
        pose = solve(Some(&biases))?;
    }
    if config.fit_mirror_points {
        // What equation (8) adds on top of the optics model moves the right image's highlights
        // by as much, so that the fit and the coefficients fitted with it agree.
        let raw_px = found.disparity_px();
        let extra_px =
            config.corrected_disparity_tilted_px(raw_px, pose.phi_deg, pose.theta_deg) - raw_px;
        let observed: Vec<([f64; 2], [f64; 2])> = found
            .pairs
            .iter()
            .map(|&(l, r)| {
                let right = right_highlights[r].centroid_px;
                (
                    left_highlights[l].centroid_px,
                    [right[0] - extra_px, right[1]],
                )
            })
            .collect();
        if let Some(fitted) = fit_mirror_points(rig, spring, &pose, &observed, &light) {
            pose.center = fitted.center;
            pose.axis = fitted.axis;
            pose.height_mm = rig.reference_plane.height_mm(&pose.center);
            let n = rig.reference_plane.normal_vector();
            pose.theta_deg = (-fitted.axis.dot(&n))
                .clamp(-1.0, 1.0)
                .asin()
                .abs()
                .to_degrees();
            let horizontal = fitted.axis - n * fitted.axis.dot(&n);
            let (_, x_axis) = plane_direction(rig, 0.0);
            pose.phi_deg = phi_of(&horizontal, &x_axis, &n);
            pose.mirror_fit_rms_px = Some(fitted.rms_after_px);
        }
    }
    Some(pose)
}

/// The optics' parallax errors of a group's corresponding highlights, px: one per pair
/// (`None` where the model found no mirror point) and their mean, for the corresponding point.
struct SpecularBiases {
    per_pair: Vec<Option<f64>>,
    mean_px: f64,
}

/// [`side_pose`] with the optics' parallax errors given (`None`: the paper's equation (8) alone).
#[allow(clippy::too_many_arguments)]
fn solve_side_pose(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    left_group: &HighlightGroup,
    left_highlights: &[Highlight],
    right_highlights: &[Highlight],
    found: &GroupMatch,
    biases: Option<&SpecularBiases>,
) -> Option<Pose> {
    let n = rig.reference_plane.normal_vector();
    let (h_image, x_axis) = plane_direction(rig, left_group.direction_rad);
    let phi_deg = phi_of(&h_image, &x_axis, &n);
    let disparity_px = found.disparity_px();
    let mean_bias_px = biases.map_or(0.0, |b| b.mean_px);
    // The parallax equation (8) corrects: the measured one, plus the optics' error if known.
    let base_px = disparity_px + mean_bias_px;
    // The depth before the tilt terms, which need theta: for the length of equation (11).
    let depth = rig.depth_mm(config.corrected_disparity_px(base_px, phi_deg))?;
    // Equations (10)-(11): theta = acos(d_plane / d_real). `d_real`, the true length of the
    // part of the spring the group spans, is the number of pitches it spans times the pitch,
    // so a group that lost its end highlights to occlusion still gives the right angle.
    let intervals = if left_group.spacing_px > 0.0 {
        (left_group.length_px / left_group.spacing_px)
            .round()
            .max(1.0)
    } else {
        1.0
    };
    let d_real = intervals * spring.pitch_mm;
    let d_plane = depth * left_group.length_px / rig.focal_px;
    let ratio = (d_plane / d_real).min(1.0);
    let theta_acos = ratio.acos();
    let sigma_acos = (config.span_sigma_mm / d_real) / theta_acos.sin().max(0.05);

    // Triangulate every corresponding highlight and fit the 3D axis.
    let points: Vec<Point3<f64>> = found
        .pairs
        .iter()
        .enumerate()
        .filter_map(|(k, &(l, r))| {
            let (pl, pr) = (
                left_highlights[l].centroid_px,
                right_highlights[r].centroid_px,
            );
            let bias = biases
                .and_then(|b| b.per_pair.get(k).copied().flatten())
                .unwrap_or(mean_bias_px);
            let d = config.corrected_disparity_px(pl[0] - pr[0] + bias, phi_deg);
            let z = rig.depth_mm(d)?;
            Some(rig.back_project(Point2::new(pl[0], 0.5 * (pl[1] + pr[1])), z))
        })
        .collect();
    let mut theta_stereo = None;
    let mut sign = 1.0;
    let mut axis_sign_known = false;
    let mut theta = theta_acos;
    if config.use_stereo_axis
        && let Some((_, dir, spread)) = robust_line(points, config.point_sigma_mm)
    {
        let along_h = dir.dot(&h_image);
        let up = -dir.dot(&n);
        let t = up.abs().atan2(along_h.abs());
        let sigma_stereo = config.point_sigma_mm / spread.sqrt().max(1e-6);
        let (wa, ws) = (1.0 / sigma_acos.powi(2), 1.0 / sigma_stereo.powi(2));
        theta = (theta_acos * wa + t * ws) / (wa + ws);
        theta_stereo = Some(t.to_degrees());
        // The higher end lies along +h when height grows with h.
        if up.abs() > 2.0 * sigma_stereo {
            sign = if up * along_h >= 0.0 { 1.0 } else { -1.0 };
            axis_sign_known = true;
        }
    }
    let theta = theta.clamp(0.0, std::f64::consts::FRAC_PI_2);
    let axis = (h_image * (sign * theta.cos()) - n * theta.sin()).normalize();
    // The tilt terms of the correction, now that theta is known.
    let corrected = config.corrected_disparity_tilted_px(base_px, phi_deg, theta.to_degrees());
    let depth = rig.depth_mm(corrected)?;
    let surface = rig.back_project(Point2::from(found.left_point_px), depth);
    let light = config.light_mm.map(Point3::from);
    let center = axis_center(&surface, &axis, spring, light.as_ref());
    Some(Pose {
        height_mm: rig.reference_plane.height_mm(&center),
        center,
        axis,
        theta_deg: theta.to_degrees(),
        phi_deg,
        disparity_px,
        corrected_disparity_px: corrected,
        surface_depth_mm: depth,
        theta_acos_deg: Some(theta_acos.to_degrees()),
        theta_stereo_deg: theta_stereo,
        axis_sign_known,
        ends_shift_mm: None,
        specular_parallax_px: biases.map(|b| b.mean_px),
        mirror_fit_rms_px: None,
        end_turns_shift_mm: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::StereoRig;
    use crate::geom::fit_line;

    #[test]
    fn phi_follows_image_direction_on_a_parallel_rig() {
        let rig = RectifiedRig::new(&StereoRig::paper_env_a()).unwrap();
        let n = rig.reference_plane.normal_vector();
        for deg in [-80.0_f64, -30.0, 0.0, 45.0, 89.0] {
            let (h, x) = plane_direction(&rig, deg.to_radians());
            assert!((phi_of(&h, &x, &n) - deg).abs() < 1e-9);
        }
    }

    #[test]
    fn robust_line_drops_a_mispaired_point() {
        let mut points: Vec<Point3<f64>> = (0..6)
            .map(|i| Point3::new(5.0 * f64::from(i), 0.0, 700.0 - 0.5 * f64::from(i)))
            .collect();
        points[1].z -= 12.0;
        let (_, dir, _) = robust_line(points.clone(), 0.4).unwrap();
        let expected = Vector3::new(5.0, 0.0, -0.5).normalize();
        assert!(dir.dot(&expected).abs() > 0.9999, "{dir:?}");
        let (_, plain, _) = fit_line(&points).unwrap();
        assert!(
            plain.dot(&expected).abs() < 0.999,
            "the outlier should matter to a plain fit"
        );
        // Three points that disagree give no line at all.
        let three = vec![
            Point3::new(0.0, 0.0, 700.0),
            Point3::new(5.0, 0.0, 690.0),
            Point3::new(10.0, 0.0, 700.0),
        ];
        assert!(robust_line(three, 0.4).is_none());
    }
}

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
    let seen = SideSeen {
        rig,
        spring,
        config,
        group: left_group,
        left: left_highlights,
        right: right_highlights,
        found,
    };
    let mut pose = seen.solve(None)?;
    if !config.specular_parallax {
        return Some(pose);
    }
    let light = config.model_light_mm(rig);
    for _ in 0..2 {
        let Some(biases) = seen.specular_biases(&pose, &light) else {
            return Some(pose);
        };
        pose = seen.solve(Some(&biases))?;
    }
    if config.fit_mirror_points {
        seen.fit_to_mirror_points(&mut pose, &light);
    }
    Some(pose)
}

/// The optics' parallax errors of a group's corresponding highlights, px: one per pair
/// (`None` where the model found no mirror point) and their mean, for the corresponding point.
struct SpecularBiases {
    per_pair: Vec<Option<f64>>,
    mean_px: f64,
}

/// A spring seen from the side: the rig and settings, the left group and the correspondence
/// of its highlights with the right image's.
struct SideSeen<'a> {
    rig: &'a RectifiedRig,
    spring: &'a SpringSpec,
    config: &'a PoseConfig,
    /// The spring's group in the left image.
    group: &'a HighlightGroup,
    /// The left image's highlights.
    left: &'a [Highlight],
    /// The right image's highlights.
    right: &'a [Highlight],
    /// The correspondence of the group with its partner.
    found: &'a GroupMatch,
}

/// The axis' inclination with what the triangulated highlights say of it.
struct Inclination {
    /// Inclination from the floor, rad.
    theta: f64,
    /// The inclination of the triangulated axis, degrees, if it was fitted.
    theta_stereo_deg: Option<f64>,
    /// +1 or -1: whether the higher end lies along +h or -h of the image direction.
    sign: f64,
    /// Whether the stereo axis told which end is higher.
    axis_sign_known: bool,
}

impl SideSeen<'_> {
    /// The optics model's parallax errors of the corresponding highlights at `pose`, lit from
    /// `light`; `None` when the model finds no mirror point, neither at a highlight nor at the
    /// corresponding point.
    fn specular_biases(&self, pose: &Pose, light: &Point3<f64>) -> Option<SpecularBiases> {
        let bias_at = |left_px: [f64; 2]| {
            crate::vision::specular::disparity_bias_px(
                self.rig,
                self.spring,
                &pose.center,
                &pose.axis,
                &Point2::from(left_px),
                light,
            )
        };
        let per_pair: Vec<Option<f64>> = self
            .found
            .pairs
            .iter()
            .map(|&(l, _)| bias_at(self.left[l].centroid_px))
            .collect();
        let known: Vec<f64> = per_pair.iter().flatten().copied().collect();
        let mean_px = if known.is_empty() {
            bias_at(self.found.left_point_px)
        } else {
            Some(known.iter().sum::<f64>() / known.len() as f64)
        };
        Some(SpecularBiases {
            per_pair,
            mean_px: mean_px?,
        })
    }

    /// Replaces the centre and axis of `pose` with the fit to the optics model's mirror points,
    /// when that fit is accepted.
    fn fit_to_mirror_points(&self, pose: &mut Pose, light: &Point3<f64>) {
        let (rig, config) = (self.rig, self.config);
        // What equation (8) adds on top of the optics model moves the right image's highlights
        // by as much, so that the fit and the coefficients fitted with it agree.
        let raw_px = self.found.disparity_px();
        let extra_px =
            config.corrected_disparity_tilted_px(raw_px, pose.phi_deg, pose.theta_deg) - raw_px;
        let observed: Vec<([f64; 2], [f64; 2])> = self
            .found
            .pairs
            .iter()
            .map(|&(l, r)| {
                let right = self.right[r].centroid_px;
                (self.left[l].centroid_px, [right[0] - extra_px, right[1]])
            })
            .collect();
        let Some(fitted) = fit_mirror_points(rig, self.spring, pose, &observed, light) else {
            return;
        };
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

    /// [`side_pose`] with the optics' parallax errors given (`None`: the paper's equation (8)
    /// alone).
    fn solve(&self, biases: Option<&SpecularBiases>) -> Option<Pose> {
        let (rig, config) = (self.rig, self.config);
        let n = rig.reference_plane.normal_vector();
        let (h_image, x_axis) = plane_direction(rig, self.group.direction_rad);
        let phi_deg = phi_of(&h_image, &x_axis, &n);
        let disparity_px = self.found.disparity_px();
        let mean_bias_px = biases.map_or(0.0, |b| b.mean_px);
        // The parallax equation (8) corrects: the measured one, plus the optics' error if known.
        let base_px = disparity_px + mean_bias_px;
        // The depth before the tilt terms, which need theta: for the length of equation (11).
        let depth = rig.depth_mm(config.corrected_disparity_px(base_px, phi_deg))?;
        let (theta_acos, sigma_acos) = self.theta_from_span(depth);
        let points = self.triangulated(biases, mean_bias_px, phi_deg);
        let incl = self.inclination(points, theta_acos, sigma_acos, &h_image, &n);
        let theta = incl.theta.clamp(0.0, std::f64::consts::FRAC_PI_2);
        let axis = (h_image * (incl.sign * theta.cos()) - n * theta.sin()).normalize();
        // The tilt terms of the correction, now that theta is known.
        let corrected = config.corrected_disparity_tilted_px(base_px, phi_deg, theta.to_degrees());
        let depth = rig.depth_mm(corrected)?;
        let surface = rig.back_project(Point2::from(self.found.left_point_px), depth);
        let light = config.light_mm.map(Point3::from);
        let center = axis_center(&surface, &axis, self.spring, light.as_ref());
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
            theta_stereo_deg: incl.theta_stereo_deg,
            axis_sign_known: incl.axis_sign_known,
            ends_shift_mm: None,
            specular_parallax_px: biases.map(|b| b.mean_px),
            mirror_fit_rms_px: None,
            end_turns_shift_mm: None,
        })
    }

    /// Equations (10)-(11) at `depth` (mm): theta = acos(d_plane / d_real), rad, and its
    /// uncertainty from `config.span_sigma_mm`. `d_real`, the true length of the part of the
    /// spring the group spans, is the number of pitches it spans times the pitch, so a group
    /// that lost its end highlights to occlusion still gives the right angle.
    fn theta_from_span(&self, depth: f64) -> (f64, f64) {
        let group = self.group;
        let intervals = if group.spacing_px > 0.0 {
            (group.length_px / group.spacing_px).round().max(1.0)
        } else {
            1.0
        };
        let d_real = intervals * self.spring.pitch_mm;
        let d_plane = depth * group.length_px / self.rig.focal_px;
        let ratio = (d_plane / d_real).min(1.0);
        let theta_acos = ratio.acos();
        let sigma_acos = (self.config.span_sigma_mm / d_real) / theta_acos.sin().max(0.05);
        (theta_acos, sigma_acos)
    }

    /// Every corresponding highlight triangulated (left camera frame, mm) with its parallax
    /// corrected: by its own optics error if known, else by `mean_bias_px`.
    fn triangulated(
        &self,
        biases: Option<&SpecularBiases>,
        mean_bias_px: f64,
        phi_deg: f64,
    ) -> Vec<Point3<f64>> {
        self.found
            .pairs
            .iter()
            .enumerate()
            .filter_map(|(k, &(l, r))| {
                let (pl, pr) = (self.left[l].centroid_px, self.right[r].centroid_px);
                let bias = biases
                    .and_then(|b| b.per_pair.get(k).copied().flatten())
                    .unwrap_or(mean_bias_px);
                let d = self
                    .config
                    .corrected_disparity_px(pl[0] - pr[0] + bias, phi_deg);
                let z = self.rig.depth_mm(d)?;
                Some(
                    self.rig
                        .back_project(Point2::new(pl[0], 0.5 * (pl[1] + pr[1])), z),
                )
            })
            .collect()
    }

    /// The inclination: `theta_acos` alone, or with `config.use_stereo_axis` weighted with the
    /// inclination of the 3D line through `points`, which also tells which end is higher when
    /// it rises clearly. `h_image` is the group's direction on the floor, `n` the floor normal.
    fn inclination(
        &self,
        points: Vec<Point3<f64>>,
        theta_acos: f64,
        sigma_acos: f64,
        h_image: &Vector3<f64>,
        n: &Vector3<f64>,
    ) -> Inclination {
        let mut incl = Inclination {
            theta: theta_acos,
            theta_stereo_deg: None,
            sign: 1.0,
            axis_sign_known: false,
        };
        let config = self.config;
        if config.use_stereo_axis
            && let Some((_, dir, spread)) = robust_line(points, config.point_sigma_mm)
        {
            let along_h = dir.dot(h_image);
            let up = -dir.dot(n);
            let t = up.abs().atan2(along_h.abs());
            let sigma_stereo = config.point_sigma_mm / spread.sqrt().max(1e-6);
            let (wa, ws) = (1.0 / sigma_acos.powi(2), 1.0 / sigma_stereo.powi(2));
            incl.theta = (theta_acos * wa + t * ws) / (wa + ws);
            incl.theta_stereo_deg = Some(t.to_degrees());
            // The higher end lies along +h when height grows with h.
            if up.abs() > 2.0 * sigma_stereo {
                incl.sign = if up * along_h >= 0.0 { 1.0 } else { -1.0 };
                incl.axis_sign_known = true;
            }
        }
        incl
    }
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

//! Stage 7: position and orientation of each corresponding spring (paper Sec. IV), with the
//! parallax correction of equation (8) and, beyond the paper, the 3D axis from triangulating
//! the corresponding highlights of a group.

use super::ellipse::EndFace;
use super::grouping::HighlightGroup;
use super::highlights::Highlight;
use super::stereo::GroupMatch;
use crate::calib::RectifiedRig;
use crate::params::{Check, FieldError, SpringSpec};
use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Settings of pose estimation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseConfig {
    /// `a` of equation (8), px per degree of `phi`.
    pub parallax_a_px_per_deg: f64,
    /// `b` of equation (8), dimensionless.
    pub parallax_b: f64,
    /// `c` of equation (8), px.
    pub parallax_c_px: f64,
    /// Beyond the paper: a term `e sin^2(phi)` added to equation (8), px. A polished wire is a
    /// convex mirror whose curvature along the baseline depends on |phi| (the wire's radius at
    /// phi = 0, the coil's at phi = 90), which the linear `a phi` cannot follow. 0 = the paper.
    pub parallax_e_px: f64,
    /// Beyond the paper: a term `g sin^2(theta)` added to equation (8), px. Tilting a spring
    /// tilts the wire at its highlights, and with it the mirror's curvature along the baseline
    /// and the highlight's apparent depth. Applied with the spring's estimated theta, after
    /// theta is found (so it does not change theta). 0 = the paper.
    pub parallax_g_px: f64,
    /// Beyond the paper: a term `h sin^2(theta) sin^2(phi)` added to equation (8), px: how the
    /// tilt's effect differs between springs along and across the baseline. 0 = the paper.
    pub parallax_h_px: f64,
    /// Apply equation (8) to side-highlight groups.
    pub apply_parallax_correction: bool,
    /// Uncertainty of a group's measured length (`d_plane` of equation (11)) in mm, used to
    /// weigh the `acos` estimate of theta against the stereo estimate.
    pub span_sigma_mm: f64,
    /// Uncertainty of one triangulated highlight's height in mm, for the same weighing.
    pub point_sigma_mm: f64,
    /// Use the triangulated 3D axis (needs at least 3 corresponding highlights).
    pub use_stereo_axis: bool,
    /// Drop a side spring that is the inner wall of another seen through it: parallel, about two
    /// coil radii straight behind it across its axis (through the gaps between the turns, or
    /// down the open end of a steep spring).
    pub suppress_see_through: bool,
    /// How far, mm, such an inner-wall spring may sit off the line straight behind the other
    /// (across the axis, sideways to the view) and still be dropped. Real parallel neighbours
    /// lie a coil diameter to the side.
    pub see_through_lateral_mm: f64,
    /// Drop a spring whose body would reach more than this far below the reference plane
    /// (the floor of the box), mm: a false correspondence, since no spring lies in the floor.
    /// Keep it above the depth error before `a, b, c` are fitted: uncorrected highlights read up
    /// to about half the coil radius behind the surface. A large value keeps them all.
    pub max_below_floor_mm: f64,
    /// Beyond the paper: drop a spring whose body would reach higher than this above the
    /// reference plane, mm: a false correspondence, since nothing in the box is stacked that
    /// high (set it from the box: its wall height plus a spring's outer diameter is a safe
    /// bound for a pile that never overflows). `None` (the default) keeps them all.
    pub max_above_floor_mm: Option<f64>,
    /// Beyond the paper: drop a side spring whose highlights curve the wrong way for an outer
    /// surface. Each turn seen from the cameras is an ellipse about the axis, and a highlight is
    /// a piece of it, hollow toward the axis: on the outside of an inclined spring (the side
    /// facing the cameras) the pieces are hollow toward the higher end, on the inside wall seen
    /// down the open end (or through the gaps) toward the lower end. Taken for an outer surface,
    /// such an inner wall gives a spring displaced by about a coil diameter.
    pub reject_inner_wall: bool,
    /// The mean signed `h_cm` (equation (3)) of a group's highlights, positive when hollow toward
    /// the higher end, below which the group counts as an inner wall: set it to minus this.
    /// Only springs inclined by at least `inner_wall_min_theta_deg` are judged.
    pub inner_wall_min_curvature: f64,
    /// Inclination from which the test above applies, degrees: lying springs have almost
    /// straight highlights and no higher end.
    pub inner_wall_min_theta_deg: f64,
    /// Where the light is, mm, in the left camera frame of the detections: a highlight lies where
    /// the surface normal halves the directions to the camera and to the light. `null`: at the
    /// cameras (the paper's assumption; a light 70 mm beside them moves highlights about 0.4 mm).
    pub light_mm: Option<[f64; 3]>,
    /// Beyond the paper: work out each side highlight's parallax error from the optics (the
    /// two cameras' mirror points on its turn, for the light at `light_mm`, or halfway
    /// between the cameras when that is `null`) and add it before equation (8), whose
    /// coefficients then fit only what is left (`vision::specular`).
    pub specular_parallax: bool,
    /// Beyond the paper: move a side spring along its axis to where its silhouette's two ends
    /// are, when both stand out against a uniform background (`vision::ends`). The highlights
    /// alone place the centre only to about half a pitch along the axis.
    pub refine_ends: bool,
    /// How much the band along the axis must differ from the background (mean or spread
    /// across the band, gray levels) to count as steel.
    pub ends_min_contrast: f64,
    /// How far, mm, the two ends (and the two images) may disagree about the centre's shift and
    /// still be used.
    pub ends_tolerance_mm: f64,
    /// How much uniform background, mm along the axis, must lie beyond each end.
    pub ends_clear_mm: f64,
    /// Beyond the paper: an end-face spring that stands on the floor (the face a free length
    /// above it, within `stand_tolerance_mm`) and whose measured tilt from vertical is under
    /// this, degrees, is taken as standing straight up: a ground end on a flat floor holds the
    /// axis vertical (tilted by 3 deg, one side of the bottom ring would float 0.9 mm), while
    /// the rim's triangulation tilts it by 2-4 deg at random. 0: never.
    pub stand_max_tilt_deg: f64,
    /// How far, mm, the end face may be from a free length above the floor for the spring to
    /// count as standing on it.
    pub stand_tolerance_mm: f64,
    /// Beyond the paper, with `specular_parallax`: refine each side pose (across the axis and
    /// the axis' direction) until the optics model's mirror points land on the corresponding
    /// highlights in both images. On steep springs the highlights' image line gives the axis'
    /// direction only to several degrees.
    pub fit_mirror_points: bool,
    /// Beyond the paper: place a side spring along its axis by the pattern of its highlights'
    /// turns, the closed end turns included (`vision::end_turns`), where the silhouette's ends
    /// were not used.
    pub refine_end_turns: bool,
    /// Inclination from which the end turns are used, degrees.
    pub end_turns_min_theta_deg: f64,
    /// How much better, mm^2 (summed squared station distances), the best phase of the
    /// spring's turn must explain the stations than any phase that puts the centre 1 mm or
    /// more elsewhere.
    pub end_turns_min_margin_mm2: f64,
}

impl Default for PoseConfig {
    fn default() -> Self {
        Self {
            parallax_a_px_per_deg: 1.63e-2,
            parallax_b: -1.67e-2,
            parallax_c_px: 5.0,
            parallax_e_px: 0.0,
            parallax_g_px: 0.0,
            parallax_h_px: 0.0,
            apply_parallax_correction: true,
            span_sigma_mm: 0.6,
            point_sigma_mm: 0.4,
            use_stereo_axis: true,
            suppress_see_through: true,
            see_through_lateral_mm: 3.0,
            max_below_floor_mm: 8.0,
            max_above_floor_mm: None,
            reject_inner_wall: true,
            inner_wall_min_curvature: 0.02,
            inner_wall_min_theta_deg: 20.0,
            light_mm: None,
            specular_parallax: false,
            refine_ends: true,
            ends_min_contrast: 12.0,
            ends_tolerance_mm: 0.8,
            ends_clear_mm: 3.0,
            stand_max_tilt_deg: 6.0,
            stand_tolerance_mm: 2.0,
            fit_mirror_points: false,
            refine_end_turns: false,
            end_turns_min_theta_deg: 30.0,
            end_turns_min_margin_mm2: 0.1,
        }
    }
}

impl PoseConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::finite("parallax_a_px_per_deg", self.parallax_a_px_per_deg)?;
        Check::range("parallax_b", self.parallax_b, -0.9, 10.0)?;
        Check::finite("parallax_c_px", self.parallax_c_px)?;
        Check::finite("parallax_e_px", self.parallax_e_px)?;
        Check::finite("parallax_g_px", self.parallax_g_px)?;
        Check::finite("parallax_h_px", self.parallax_h_px)?;
        Check::positive("span_sigma_mm", self.span_sigma_mm)?;
        Check::positive("point_sigma_mm", self.point_sigma_mm)?;
        Check::range(
            "see_through_lateral_mm",
            self.see_through_lateral_mm,
            0.0,
            50.0,
        )?;
        Check::range("max_below_floor_mm", self.max_below_floor_mm, 0.0, 1e6)?;
        if let Some(limit) = self.max_above_floor_mm {
            Check::range("max_above_floor_mm", limit, 0.0, 1e6)?;
        }
        Check::range(
            "inner_wall_min_curvature",
            self.inner_wall_min_curvature,
            0.0,
            10.0,
        )?;
        Check::range("ends_min_contrast", self.ends_min_contrast, 1.0, 255.0)?;
        Check::range("ends_tolerance_mm", self.ends_tolerance_mm, 0.0, 50.0)?;
        Check::range("ends_clear_mm", self.ends_clear_mm, 0.5, 50.0)?;
        Check::range("stand_max_tilt_deg", self.stand_max_tilt_deg, 0.0, 45.0)?;
        Check::range("stand_tolerance_mm", self.stand_tolerance_mm, 0.0, 50.0)?;
        Check::range(
            "end_turns_min_theta_deg",
            self.end_turns_min_theta_deg,
            0.0,
            90.0,
        )?;
        Check::range(
            "end_turns_min_margin_mm2",
            self.end_turns_min_margin_mm2,
            0.0,
            1e3,
        )?;
        Check::range(
            "inner_wall_min_theta_deg",
            self.inner_wall_min_theta_deg,
            0.0,
            90.0,
        )?;
        Ok(())
    }

    /// Where the optics model puts the light: `light_mm`, or halfway between the cameras when
    /// that is `null`.
    #[must_use]
    pub fn model_light_mm(&self, rig: &RectifiedRig) -> Point3<f64> {
        self.light_mm
            .map_or(Point3::new(0.5 * rig.baseline_mm, 0.0, 0.0), Point3::from)
    }

    /// Equation (8): the corrected parallax `d_p + (a phi + b d_p + c)`, plus `e sin^2 phi`.
    #[must_use]
    pub fn corrected_disparity_px(&self, disparity_px: f64, phi_deg: f64) -> f64 {
        if !self.apply_parallax_correction {
            return disparity_px;
        }
        disparity_px
            + self.parallax_a_px_per_deg * phi_deg
            + self.parallax_b * disparity_px
            + self.parallax_c_px
            + self.parallax_e_px * phi_deg.to_radians().sin().powi(2)
    }

    /// [`Self::corrected_disparity_px`] plus the tilt terms `g sin^2(theta) + h sin^2(theta)
    /// sin^2(phi)` for a spring inclined by `theta_deg` (they vanish for a lying spring).
    #[must_use]
    pub fn corrected_disparity_tilted_px(
        &self,
        disparity_px: f64,
        phi_deg: f64,
        theta_deg: f64,
    ) -> f64 {
        let phi_only = self.corrected_disparity_px(disparity_px, phi_deg);
        if !self.apply_parallax_correction {
            return phi_only;
        }
        let tilt = theta_deg.to_radians().sin().powi(2);
        phi_only
            + tilt * (self.parallax_g_px + self.parallax_h_px * phi_deg.to_radians().sin().powi(2))
    }
}

/// The estimated pose of one spring, in the left rectified camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Axis midpoint, mm.
    pub center: Point3<f64>,
    /// Unit axis, toward the end nearer the cameras.
    pub axis: Vector3<f64>,
    /// Height of the centre above the reference plane, mm.
    pub height_mm: f64,
    /// Angle between axis and floor, degrees in [0, 90].
    pub theta_deg: f64,
    /// Angle between the axis' projection on the floor and the camera x axis, degrees in
    /// (-90, 90].
    pub phi_deg: f64,
    /// Measured parallax of the corresponding point, px.
    pub disparity_px: f64,
    /// Parallax after equation (8), px.
    pub corrected_disparity_px: f64,
    /// Depth `L` of the corresponding point (the highlight surface), equation (6), mm.
    pub surface_depth_mm: f64,
    /// Theta from the image alone, degrees: equation (10) for side groups, `asin(minor /
    /// major)` of the ellipse for end faces.
    pub theta_acos_deg: Option<f64>,
    /// Theta from stereo, degrees: the triangulated axis of a side group, or the normal of the
    /// triangulated rim of an end face.
    pub theta_stereo_deg: Option<f64>,
    /// Whether the stereo data told which end of the axis is higher.
    pub axis_sign_known: bool,
    /// How far the silhouette's ends moved the centre along `axis`, mm (`vision::ends`);
    /// `None` when they were not used.
    pub ends_shift_mm: Option<f64>,
    /// The optics' parallax error added to `disparity_px` before equation (8), px
    /// (`PoseConfig::specular_parallax`); `None` when not used.
    pub specular_parallax_px: Option<f64>,
    /// RMS distance of the optics model's mirror points from the corresponding highlights after
    /// [`PoseConfig::fit_mirror_points`], px; `None` when not used.
    pub mirror_fit_rms_px: Option<f64>,
    /// How far the end turns' pattern moved the centre along `axis`, mm
    /// (`vision::end_turns`); `None` when it was not used.
    pub end_turns_shift_mm: Option<f64>,
}

/// A horizontal unit vector in the reference plane for an image direction `angle_rad`, and the
/// plane's own x axis (camera x projected on the plane).
fn plane_direction(rig: &RectifiedRig, angle_rad: f64) -> (Vector3<f64>, Vector3<f64>) {
    let n = rig.reference_plane.normal_vector();
    let x_axis = (Vector3::x() - n * n.x).normalize();
    let (s, c) = angle_rad.sin_cos();
    let d = Vector3::new(c, s, 0.0);
    let h = (d - n * n.dot(&d)).normalize();
    (h, x_axis)
}

/// Signed angle of `h` from the plane's x axis about the plane normal, folded to (-90, 90].
fn phi_of(h: &Vector3<f64>, x_axis: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
    let y_axis = n.cross(x_axis);
    let phi = h.dot(&y_axis).atan2(h.dot(x_axis)).to_degrees();
    let mut folded = phi.rem_euclid(180.0);
    if folded > 90.0 {
        folded -= 180.0;
    }
    folded
}

/// Fits a 3D line to points; returns (centroid, unit direction, sum of squared positions).
fn fit_line(points: &[Point3<f64>]) -> Option<(Point3<f64>, Vector3<f64>, f64)> {
    if points.len() < 2 {
        return None;
    }
    let (c, [dir, _, _]) = principal_axes(points);
    let spread: f64 = points.iter().map(|p| (p - c).dot(&dir).powi(2)).sum();
    Some((c, dir, spread))
}

/// Centroid of `points` and the unit principal directions of their scatter, largest first.
fn principal_axes(points: &[Point3<f64>]) -> (Point3<f64>, [Vector3<f64>; 3]) {
    let n = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords)
        / n;
    let mut cov = nalgebra::Matrix3::zeros();
    for p in points {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axis = |k: usize| eig.eigenvectors.column(order[k]).into_owned();
    (Point3::from(c), [axis(0), axis(1), axis(2)])
}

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
/// ([`super::specular::disparity_bias_px`]) and added before equation (8), which then corrects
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
            super::specular::disparity_bias_px(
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

/// The unit direction of `axis` (through `center`) in the left image, `None` when it points at
/// the camera.
pub(super) fn left_image_axis(
    rig: &RectifiedRig,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
) -> Option<nalgebra::Vector2<f64>> {
    (rig.project_left(&(center + axis)) - rig.project_left(center)).try_normalize(1e-9)
}

/// The part of the image offset `d` across the unit image direction `u`, px (signed).
pub(super) fn across_px(d: &nalgebra::Vector2<f64>, u: &nalgebra::Vector2<f64>) -> f64 {
    d.y * u.x - d.x * u.y
}

/// A side pose refined by [`fit_mirror_points`].
struct MirrorFit {
    center: Point3<f64>,
    axis: Vector3<f64>,
    rms_after_px: f64,
}

/// How far the optics model's mirror points, for a spring at `center` along `axis`, lie from
/// the observed corresponding highlights, px: per pair, across the axis in the left image (along
/// it, [`super::specular::mirror_points`] screws the turn onto the highlight) and in x and y in
/// the right image. `None` where the model finds no mirror point for some pair.
fn mirror_residuals(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    observed: &[([f64; 2], [f64; 2])],
    light: &Point3<f64>,
) -> Option<(Vec<f64>, Vec<Point3<f64>>)> {
    let along = left_image_axis(rig, center, axis);
    let mut residuals = Vec::with_capacity(3 * observed.len());
    let mut mirrors = Vec::with_capacity(observed.len());
    for (left, right) in observed {
        let (ml, mr) =
            super::specular::mirror_points(rig, spring, center, axis, &Point2::from(*left), light)?;
        let dl = Point2::from(*left) - rig.project_left(&ml);
        let across = along.map_or(dl.y, |u| across_px(&dl, &u));
        let dr = Point2::from(*right) - rig.project_right(&mr);
        residuals.extend([across, dr.x, dr.y]);
        mirrors.push(ml);
    }
    Some((residuals, mirrors))
}

/// Root mean square of `values` (0 for none).
fn rms(values: &[f64]) -> f64 {
    (values.iter().map(|v| v * v).sum::<f64>() / values.len().max(1) as f64).sqrt()
}

/// Levenberg-Marquardt on four unknowns with numeric derivatives, from `q` while `residuals`
/// gives values; returns the last accepted unknowns and their residuals.
fn least_squares_4(
    residuals: &dyn Fn(&nalgebra::Vector4<f64>) -> Option<Vec<f64>>,
    mut q: nalgebra::Vector4<f64>,
) -> Option<(nalgebra::Vector4<f64>, Vec<f64>)> {
    let steps = [0.01, 0.01, 2e-4, 2e-4];
    let mut current = residuals(&q)?;
    let mut lambda = 1e-3;
    for _ in 0..MIRROR_FIT_ROUNDS {
        let m = current.len();
        let mut jacobian = nalgebra::DMatrix::<f64>::zeros(m, 4);
        for (k, h) in steps.iter().enumerate() {
            let mut dq = q;
            dq[k] += h;
            let moved = residuals(&dq)?;
            for i in 0..m {
                jacobian[(i, k)] = (moved[i] - current[i]) / h;
            }
        }
        let r = nalgebra::DVector::from_column_slice(&current);
        let jt = jacobian.transpose();
        let mut normal = &jt * &jacobian;
        for k in 0..4 {
            normal[(k, k)] *= 1.0 + lambda;
        }
        let Some(step) = normal.lu().solve(&(-(&jt * r))) else {
            break;
        };
        let trial = q + nalgebra::Vector4::new(step[0], step[1], step[2], step[3]);
        match residuals(&trial) {
            Some(next) if rms(&next) < rms(&current) => {
                let gain = rms(&current) - rms(&next);
                q = trial;
                current = next;
                lambda *= 0.3;
                if gain < 1e-4 {
                    break;
                }
            }
            _ => lambda *= 10.0,
        }
    }
    Some((q, current))
}

/// Largest RMS distance, px, of the kept pairs from their mirror points for the fit to be used.
pub(crate) const MIRROR_FIT_MAX_RMS_PX: f64 = 1.0;
/// Farthest, mm, the fit may move the centre across the axis.
pub(crate) const MIRROR_FIT_MAX_SHIFT_MM: f64 = 3.0;
/// Most, degrees, the fit may turn the axis.
pub(crate) const MIRROR_FIT_MAX_TURN_DEG: f64 = 8.0;
/// Rounds of [`least_squares_4`].
const MIRROR_FIT_ROUNDS: usize = 8;
/// A pair whose mirror points stay farther than this from it, px (and three times the median
/// pair), is left out of the mirror-point fit: the closed end turns' pitch differs from the
/// helix the model assumes.
const MIRROR_OUTLIER_PX: f64 = 1.0;

/// Beyond the paper: moves a side pose across its axis and turns the axis (four unknowns) until
/// the optics model's mirror points of the corresponding highlights land on them in both images
/// (Levenberg-Marquardt, numeric derivatives), leaving out up to two pairs the model does not
/// explain. The highlights' image line says little about a steep spring's axis: on each turn
/// the mirror point sits where the view meets the coil, which perspective shifts from turn to
/// turn. Along the axis the centre keeps what the highlights put there: the mean of all the
/// left mirror points, taken to the axis. `None` when the model fails for some pair, there are
/// fewer than three pairs, or the fit explains the highlights no better, or not to
/// [`MIRROR_FIT_MAX_RMS_PX`], or only beyond [`MIRROR_FIT_MAX_SHIFT_MM`] or
/// [`MIRROR_FIT_MAX_TURN_DEG`] of the first pose.
fn fit_mirror_points(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    pose: &Pose,
    observed: &[([f64; 2], [f64; 2])],
    light: &Point3<f64>,
) -> Option<MirrorFit> {
    if observed.len() < 3 {
        return None;
    }
    let (e1, e2) = across_axis(&pose.axis);
    let at = |q: &nalgebra::Vector4<f64>| {
        let center = pose.center + e1 * q[0] + e2 * q[1];
        let axis = (pose.axis + e1 * q[2] + e2 * q[3]).normalize();
        (center, axis)
    };
    let residuals_of = |q: &nalgebra::Vector4<f64>, pairs: &[([f64; 2], [f64; 2])]| {
        let (center, axis) = at(q);
        mirror_residuals(rig, spring, &center, &axis, pairs, light)
    };
    let (first, _) = residuals_of(&nalgebra::Vector4::zeros(), observed)?;
    let rms_before_px = rms(&first);
    let mut kept: Vec<([f64; 2], [f64; 2])> = observed.to_vec();
    let mut q = nalgebra::Vector4::zeros();
    let mut current;
    let mut dropped = 0;
    loop {
        let residuals = |q: &nalgebra::Vector4<f64>| residuals_of(q, &kept).map(|r| r.0);
        (q, current) = least_squares_4(&residuals, q)?;
        if dropped == 2 || kept.len() <= 4 {
            break;
        }
        let per_pair: Vec<f64> = current.chunks(3).map(rms).collect();
        let mut sorted = per_pair.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let Some((worst, &worst_px)) = per_pair
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
        else {
            break;
        };
        if worst_px <= MIRROR_OUTLIER_PX.max(3.0 * median) {
            break;
        }
        kept.remove(worst);
        dropped += 1;
    }
    let rms_after_px = rms(&current);
    let (all, mirrors) = residuals_of(&q, observed)?;
    let (center, axis) = at(&q);
    // A fit that explains the highlights no better, or only far from where they put the
    // spring, has found something else (a wrong correspondence, another spring's highlights).
    if rms(&all) >= rms_before_px
        || rms_after_px > MIRROR_FIT_MAX_RMS_PX
        || (center - pose.center).norm() > MIRROR_FIT_MAX_SHIFT_MM
        || axis.angle(&pose.axis).to_degrees() > MIRROR_FIT_MAX_TURN_DEG
    {
        return None;
    }
    let mean = mirrors
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords)
        / mirrors.len() as f64;
    let under = axis_center(&Point3::from(mean), &axis, spring, Some(light));
    let center = center + axis * (under - center).dot(&axis);
    Some(MirrorFit {
        center,
        axis,
        rms_after_px,
    })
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

/// Two unit vectors across `axis` and across each other (nalgebra's orthonormal subspace
/// basis); for a zero `axis`, the x and y axes.
#[must_use]
pub fn across_axis(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let mut basis = [Vector3::x(), Vector3::y()];
    if let Some(unit) = axis.try_normalize(1e-12) {
        let mut k = 0;
        Vector3::orthonormal_subspace_basis(&[unit], |v| {
            basis[k] = *v;
            k += 1;
            k < 2
        });
    }
    (basis[0], basis[1])
}

/// The surface normal at a highlight at `surface`: halfway between the directions to the
/// camera (the origin) and to the light (`None`: at the camera, the normal faces the camera).
fn highlight_normal(surface: &Point3<f64>, light_mm: Option<&Point3<f64>>) -> Vector3<f64> {
    let to_camera = -surface.coords.normalize();
    light_mm
        .and_then(|l| half_vector(surface, &Point3::origin(), l))
        .unwrap_or(to_camera)
}

/// The mirror normal at `surface` for `camera` and `light`: the unit vector halving the
/// directions to them. `None` where one of them is at the point or they are opposite.
pub(super) fn half_vector(
    surface: &Point3<f64>,
    camera: &Point3<f64>,
    light: &Point3<f64>,
) -> Option<Vector3<f64>> {
    let to_camera = (camera - surface).try_normalize(1e-9)?;
    let to_light = (light - surface).try_normalize(1e-9)?;
    (to_camera + to_light).try_normalize(1e-9)
}

/// The axis point under a side highlight. A highlight lies where the wire's surface normal `n`
/// halves the directions to the camera and to the light (the mirror condition); with the light
/// at the camera `n` is the reversed view ray. The wire's centre is `r_wire` behind the surface
/// along `n`, and the axis `R_coil` from the wire's centre against the radial direction. The
/// wire's cross-section normals lie in the plane across the wire's own direction, which the
/// helix tilts by its lead angle: the radial direction is `n`'s component across the axis
/// turned about the axis by `asin((n . axis) k / (R_coil |n_across|))`, `k = pitch / 2 pi`
/// (signed by the coil's hand). For a lying spring under the camera that is `R_coil + r_wire`
/// straight down; an inclined one is seen from above its top, so the axis lies a full coil
/// radius across, and the highlight sits off the top by about `k tan theta` sideways.
#[must_use]
pub fn axis_center(
    surface: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Point3<f64> {
    surface - surface_offset(surface, axis, spring, light_mm)
}

/// From the axis to a highlight at `surface`: `R_coil` along the radial direction and `r_wire`
/// along the normal (see [`axis_center`]).
fn surface_offset(
    surface: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Vector3<f64> {
    let n = highlight_normal(surface, light_mm);
    let along = axis.dot(&n);
    let across = n - axis * along;
    let radius = spring.coil_radius_mm();
    let radial = match across.try_normalize(1e-9) {
        Some(u) => {
            let lead_mm = spring.hand.sign() * spring.pitch_mm / std::f64::consts::TAU;
            let sin_turn = (along * lead_mm / (radius * across.norm())).clamp(-1.0, 1.0);
            let cos_turn = (1.0 - sin_turn * sin_turn).sqrt();
            (u * cos_turn + axis.cross(&u) * sin_turn) * radius
        }
        None => Vector3::zeros(),
    };
    radial + n * (0.5 * spring.wire_diameter_mm)
}

/// The highlight point that [`axis_center`] maps back to the axis: the inverse, for drawn
/// scenes and tests.
#[must_use]
pub fn surface_point(
    center: &Point3<f64>,
    axis: &Vector3<f64>,
    spring: &SpringSpec,
    light_mm: Option<&Point3<f64>>,
) -> Point3<f64> {
    // Fixed-point iteration: the normal depends on the surface point itself.
    let mut p = *center;
    for _ in 0..16 {
        p = center + surface_offset(&p, axis, spring, light_mm);
    }
    p
}

/// Where a row `v` cuts an ellipse: the left and right x, if it does.
fn ellipse_row(face: &EndFace, v: f64) -> Option<(f64, f64)> {
    let (s, c) = face.major_axis_rad.sin_cos();
    let (a2, b2) = (face.semi_major_px.powi(2), face.semi_minor_px.powi(2));
    let dy = v - face.center_px[1];
    let qa = c * c / a2 + s * s / b2;
    let qb = 2.0 * dy * c * s * (1.0 / a2 - 1.0 / b2);
    let qc = dy * dy * (s * s / a2 + c * c / b2) - 1.0;
    let disc = qb * qb - 4.0 * qa * qc;
    if disc <= 0.0 || qa <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    Some((
        face.center_px[0] + (-qb - root) / (2.0 * qa),
        face.center_px[0] + (-qb + root) / (2.0 * qa),
    ))
}

/// Triangulates the rims of a corresponding pair of end-face ellipses row by row (in a
/// rectified pair a rim point lies on the same row in both images) and fits a plane: its
/// centroid and unit normal, toward the cameras. `None` when too few rows cut both.
fn rim_plane(
    rig: &RectifiedRig,
    left: &EndFace,
    right: &EndFace,
) -> Option<(Point3<f64>, Vector3<f64>)> {
    let (s, c) = left.major_axis_rad.sin_cos();
    // Vertical half extent of the left ellipse.
    let half_height = ((left.semi_major_px * s).powi(2) + (left.semi_minor_px * c).powi(2)).sqrt();
    let mut points = Vec::new();
    let rows = 24;
    for k in 0..rows {
        let f = -0.85 + 1.7 * f64::from(k) / f64::from(rows - 1);
        let v = left.center_px[1] + f * half_height;
        let (Some((l1, l2)), Some((r1, r2))) = (ellipse_row(left, v), ellipse_row(right, v)) else {
            continue;
        };
        for (xl, xr) in [(l1, r1), (l2, r2)] {
            if let Some(p) = rig.triangulate(Point2::new(xl, v), Point2::new(xr, v)) {
                points.push(p);
            }
        }
    }
    if points.len() < 8 {
        return None;
    }
    let (centroid, [_, _, mut normal]) = principal_axes(&points);
    if normal.z > 0.0 {
        normal = -normal;
    }
    Some((centroid, normal))
}

/// Estimates the pose of an upright or steep spring from a corresponding pair of end faces.
/// The face's normal (the axis) comes from the triangulated rim when the ellipse is nearly a
/// circle (there `asin(minor / major)` is hopelessly sensitive), from the axis ratio otherwise;
/// the face centre from the rim points. A spring standing on the floor within
/// `config.stand_max_tilt_deg` of vertical is taken as vertical ([`PoseConfig`]).
#[must_use]
pub fn end_face_pose(
    rig: &RectifiedRig,
    spring: &SpringSpec,
    config: &PoseConfig,
    left: &EndFace,
    right: &EndFace,
) -> Option<Pose> {
    let n = rig.reference_plane.normal_vector();
    let disparity_px = left.center_px[0] - right.center_px[0];
    let depth = rig.depth_mm(disparity_px)?;
    let mut top = rig.back_project(
        Point2::new(
            left.center_px[0],
            0.5 * (left.center_px[1] + right.center_px[1]),
        ),
        depth,
    );
    let ratio = (left.semi_minor_px / left.semi_major_px).clamp(0.0, 1.0);
    let theta_ellipse = ratio.asin();
    let minor_axis = left.major_axis_rad + std::f64::consts::FRAC_PI_2;
    let (h, x_axis) = plane_direction(rig, minor_axis);
    let mut axis = (h * theta_ellipse.cos() - n * theta_ellipse.sin()).normalize();
    let mut theta_stereo = None;
    if let Some((centroid, normal)) = rim_plane(rig, left, right) {
        top = centroid;
        let t = (-normal.dot(&n)).clamp(-1.0, 1.0).asin();
        theta_stereo = Some(t.to_degrees());
        if ratio > 0.8 {
            axis = normal;
        }
    }
    let tilt_deg = 90.0 - (-axis.dot(&n)).clamp(-1.0, 1.0).asin().to_degrees();
    let face_height_mm = rig.reference_plane.height_mm(&top);
    if tilt_deg < config.stand_max_tilt_deg
        && (face_height_mm - spring.free_length_mm).abs() <= config.stand_tolerance_mm
    {
        axis = -n;
    }
    let theta = (-axis.dot(&n)).clamp(-1.0, 1.0).asin();
    let horizontal = axis + n * axis.dot(&n);
    let phi_deg = if horizontal.norm() > 1e-9 {
        phi_of(&horizontal.normalize(), &x_axis, &n)
    } else {
        0.0
    };
    let center = top - axis * (0.5 * spring.free_length_mm);
    Some(Pose {
        height_mm: rig.reference_plane.height_mm(&center),
        center,
        axis,
        theta_deg: theta.to_degrees(),
        phi_deg,
        disparity_px,
        corrected_disparity_px: disparity_px,
        surface_depth_mm: depth,
        theta_acos_deg: Some(theta_ellipse.to_degrees()),
        theta_stereo_deg: theta_stereo,
        axis_sign_known: theta_stereo.is_some(),
        ends_shift_mm: None,
        specular_parallax_px: None,
        mirror_fit_rms_px: None,
        end_turns_shift_mm: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::StereoRig;

    #[test]
    fn equation_8_is_applied_as_written() {
        let c = PoseConfig::default();
        let d = c.corrected_disparity_px(300.0, 30.0);
        assert!((d - (300.0 + 1.63e-2 * 30.0 - 1.67e-2 * 300.0 + 5.0)).abs() < 1e-12);
        let off = PoseConfig {
            apply_parallax_correction: false,
            ..PoseConfig::default()
        };
        assert_eq!(off.corrected_disparity_px(300.0, 30.0), 300.0);
    }

    #[test]
    fn the_tilt_terms_grow_with_theta_and_vanish_for_a_lying_spring() {
        let c = PoseConfig {
            parallax_g_px: 2.0,
            parallax_h_px: -1.0,
            ..PoseConfig::default()
        };
        let flat = c.corrected_disparity_px(300.0, 30.0);
        assert_eq!(c.corrected_disparity_tilted_px(300.0, 30.0, 0.0), flat);
        // sin^2 45 = 0.5, sin^2 30 = 0.25: 0.5 (2 - 0.25).
        let tilted = c.corrected_disparity_tilted_px(300.0, 30.0, 45.0);
        assert!((tilted - flat - 0.875).abs() < 1e-12, "{}", tilted - flat);
        let off = PoseConfig {
            apply_parallax_correction: false,
            ..c
        };
        assert_eq!(off.corrected_disparity_tilted_px(300.0, 30.0, 45.0), 300.0);
    }

    #[test]
    fn surface_point_inverts_axis_center() {
        let spring = SpringSpec::paper();
        let center = Point3::new(40.0, -20.0, 760.0);
        let axis = Vector3::new(0.8, 0.1, -0.4).normalize();
        for light in [None, Some(Point3::new(25.5, -70.0, 0.0))] {
            let s = surface_point(&center, &axis, &spring, light.as_ref());
            assert!((axis_center(&s, &axis, &spring, light.as_ref()) - center).norm() < 1e-6);
        }
        // A lying spring under the camera: the highlight is one outer radius above the axis.
        let flat = Vector3::x();
        let s = surface_point(&Point3::new(0.0, 0.0, 760.0), &flat, &spring, None);
        assert!((s.z - (760.0 - 9.0)).abs() < 1e-9);
    }

    /// The mirror point on the simulated wire nearest the middle of the spring: where the tube's
    /// normal (across the centreline's tangent) can equal the half-vector `h`, on the side facing
    /// the cameras. Returned in the camera frame, with the spring's pose `(center, rotation)`.
    fn true_highlight(
        spec: &SpringSpec,
        center: &Point3<f64>,
        rotation: &nalgebra::Rotation3<f64>,
        light: Option<&Point3<f64>>,
    ) -> Point3<f64> {
        let line = crate::sim::spring::Centreline::new(spec, 720);
        let r = line.wire_radius_mm;
        let mut best: Option<(f64, Point3<f64>)> = None;
        for i in 0..line.segments() {
            let (p0, p1) = (
                center + rotation * line.points[i].coords,
                center + rotation * line.points[i + 1].coords,
            );
            let (t0, t1) = (rotation * line.tangents[i], rotation * line.tangents[i + 1]);
            // The normal at the surface point is h; iterate since h depends on that point.
            let mut h = highlight_normal(&p0, light);
            let (mut f0, mut f1) = (h.dot(&t0), h.dot(&t1));
            for _ in 0..3 {
                if f0.signum() == f1.signum() {
                    break;
                }
                let w = f0 / (f0 - f1);
                let surface = p0 + (p1 - p0) * w + h * r;
                h = highlight_normal(&surface, light);
                (f0, f1) = (h.dot(&t0), h.dot(&t1));
            }
            if f0.signum() == f1.signum() {
                continue;
            }
            let w = f0 / (f0 - f1);
            let wire = p0 + (p1 - p0) * w;
            // The side facing the cameras: the normal points away from the axis.
            let radial = wire - center;
            if radial.dot(&h) <= 0.0 {
                continue;
            }
            let along = (wire - center).dot(&(rotation * Vector3::z())).abs();
            if best.as_ref().is_none_or(|(a, _)| along < *a) {
                best = Some((along, wire + h * r));
            }
        }
        best.expect("a highlight on the wire").1
    }

    /// The paper's spring wound right- and left-handed.
    fn both_hands() -> [SpringSpec; 2] {
        [
            crate::params::CoilHand::Right,
            crate::params::CoilHand::Left,
        ]
        .map(|hand| SpringSpec {
            hand,
            ..SpringSpec::paper()
        })
    }

    #[test]
    fn axis_center_follows_the_helix_lead_on_inclined_springs() {
        let light = Point3::new(25.5, -70.0, 0.0);
        let center = Point3::new(30.0, 10.0, 760.0);
        for spec in both_hands() {
            let hand = spec.hand;
            for theta_deg in [0.0_f64, 20.0, 45.0, 60.0] {
                // Axis (local z) inclined by theta from the floor (camera z is depth), toward
                // the cameras; the spring turned about its axis by an odd angle.
                let t = theta_deg.to_radians();
                let tilt = nalgebra::Rotation3::rotation_between(
                    &Vector3::z(),
                    &Vector3::new(t.cos() * 0.6, t.cos() * 0.8, -t.sin()),
                )
                .unwrap();
                let rotation = tilt * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
                let axis = rotation * Vector3::z();
                let surface = true_highlight(&spec, &center, &rotation, Some(&light));
                let found = axis_center(&surface, &axis, &spec, Some(&light));
                let off = found - center;
                let off_axis_mm = (off - axis * off.dot(&axis)).norm();
                assert!(
                    off_axis_mm < 0.01,
                    "{hand:?} theta {theta_deg}: {off_axis_mm:.3} mm off the axis"
                );
                // Without the lead the axis point would be about k tan(theta) to the side.
                let lead_free = SpringSpec {
                    pitch_mm: 1e-9,
                    ..spec.clone()
                };
                let plain = axis_center(&surface, &axis, &lead_free, Some(&light)) - center;
                let plain_mm = (plain - axis * plain.dot(&axis)).norm();
                if theta_deg >= 45.0 {
                    assert!(plain_mm > 0.5, "{hand:?} theta {theta_deg}: {plain_mm:.3}");
                }
            }
        }
    }

    /// The optics model of `vision::specular` against the simulator's own wire: for each
    /// camera, its mirror point found on the sampled centreline of `sim::spring` (the right
    /// camera's by moving the scene so that camera sits at the origin) must be where
    /// `mirror_points` puts it, given only the left highlight's pixel and the pose; and the
    /// parallax error it gives must be the difference of the two views.
    #[test]
    fn the_specular_model_finds_the_simulated_wires_mirror_points() {
        let rig = RectifiedRig::new(&StereoRig::paper_env_a()).unwrap();
        let light = Point3::new(25.5, -70.0, 0.0);
        let shift = Vector3::new(rig.baseline_mm, 0.0, 0.0);
        let center = Point3::new(30.0, 10.0, 760.0);
        for spec in both_hands() {
            let hand = spec.hand;
            for (theta_deg, heading_deg) in
                [(0.0_f64, 0.0_f64), (0.0, 90.0), (25.0, 40.0), (50.0, -60.0)]
            {
                let (t, h) = (theta_deg.to_radians(), heading_deg.to_radians());
                let tilt = nalgebra::Rotation3::rotation_between(
                    &Vector3::z(),
                    &Vector3::new(t.cos() * h.cos(), t.cos() * h.sin(), -t.sin()),
                )
                .unwrap();
                let rotation = tilt * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7);
                let axis = rotation * Vector3::z();
                let left = true_highlight(&spec, &center, &rotation, Some(&light));
                let right =
                    true_highlight(&spec, &(center - shift), &rotation, Some(&(light - shift)))
                        + shift;
                let left_px = rig.project_left(&left);
                let (l, r) = crate::vision::specular::mirror_points(
                    &rig, &spec, &center, &axis, &left_px, &light,
                )
                .unwrap();
                let what = format!("{hand:?} theta {theta_deg} heading {heading_deg}");
                assert!((l - left).norm() < 0.02, "{what}: left {l:?} vs {left:?}");
                assert!(
                    (r - right).norm() < 0.02,
                    "{what}: right {r:?} vs {right:?}"
                );
                let bias = crate::vision::specular::disparity_bias_px(
                    &rig, &spec, &center, &axis, &left_px, &light,
                )
                .unwrap();
                let expected = rig.project_right(&right).x - rig.project_right(&left).x;
                assert!(
                    (bias - expected).abs() < 0.05,
                    "{what}: bias {bias} vs {expected}"
                );
            }
        }
    }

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

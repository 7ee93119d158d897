//! Stage 7: position and orientation of each corresponding spring (paper Sec. IV), with the
//! parallax correction of equation (8) and, beyond the paper, the 3D axis from triangulating
//! the corresponding highlights of a group.
//!
//! [`PoseConfig`] and equation (8) are here; the side pose of a group in [`side`], its fit to
//! the optics model's mirror points in [`mirror_fit`], the pose of an end face in [`end_face`].

use crate::calib::RectifiedRig;
use crate::config::{Check, FieldError};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

pub mod end_face;
pub mod mirror_fit;
pub mod side;

pub use end_face::end_face_pose;
pub use side::side_pose;

/// The largest correction a term of equation (8) may add, px (`a` times 90 deg, `c`, `e`, `g`,
/// `h`).
pub const MAX_PARALLAX_TERM_PX: f64 = 500.0;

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
        // Corrections beyond these move the parallax by more than any rig's disparity: a
        // wrong number, not a fit.
        let px = MAX_PARALLAX_TERM_PX;
        Check::range(
            "parallax_a_px_per_deg",
            self.parallax_a_px_per_deg,
            -px / 90.0,
            px / 90.0,
        )?;
        Check::range("parallax_b", self.parallax_b, -0.9, 10.0)?;
        Check::range("parallax_c_px", self.parallax_c_px, -px, px)?;
        Check::range("parallax_e_px", self.parallax_e_px, -px, px)?;
        Check::range("parallax_g_px", self.parallax_g_px, -px, px)?;
        Check::range("parallax_h_px", self.parallax_h_px, -px, px)?;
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
        if let Some(light) = self.light_mm {
            for (i, v) in light.iter().enumerate() {
                Check::range(&format!("light_mm[{i}]"), *v, -1e5, 1e5)?;
            }
        }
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
pub fn plane_direction(rig: &RectifiedRig, angle_rad: f64) -> (Vector3<f64>, Vector3<f64>) {
    let n = rig.reference_plane.normal_vector();
    let x_axis = (Vector3::x() - n * n.x).normalize();
    let (s, c) = angle_rad.sin_cos();
    let d = Vector3::new(c, s, 0.0);
    let h = (d - n * n.dot(&d)).normalize();
    (h, x_axis)
}

/// Signed angle of `h` from the plane's x axis about the plane normal, folded to (-90, 90].
pub fn phi_of(h: &Vector3<f64>, x_axis: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
    let y_axis = n.cross(x_axis);
    let phi = h.dot(&y_axis).atan2(h.dot(x_axis)).to_degrees();
    let mut folded = phi.rem_euclid(180.0);
    if folded > 90.0 {
        folded -= 180.0;
    }
    folded
}

#[cfg(test)]
mod tests {
    use super::*;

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
}

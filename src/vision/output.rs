//! The detection result: the JSON contract of `coilpick detect` (`docs/formats.md`).

use super::SideResult;
use super::grasp::{GraspMode, grasp_point};
use super::highlights::HighlightClass;
use super::pose::{Pose, end_face_pose, side_pose};
use super::stereo::{EndFaceMatch, GroupMatch, MatchMethod};
use crate::calib::RectifiedRig;
use crate::params::Params;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Wall-clock time of each stage, milliseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Rectification of both images.
    pub rectify: f64,
    /// Binarization and highlight extraction, both images in parallel.
    pub highlights: f64,
    /// Grouping and ellipse fits, both images in parallel.
    pub grouping: f64,
    /// Stereo correspondence.
    pub stereo: f64,
    /// Pose, grasp and pick order.
    pub pose: f64,
    /// The whole run.
    pub total: f64,
}

/// How many of each thing each image held.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Side highlights, left and right.
    pub side_highlights: [usize; 2],
    /// End-face highlights, left and right.
    pub end_face_highlights: [usize; 2],
    /// Highlight groups, left and right.
    pub groups: [usize; 2],
    /// Fitted end faces, left and right.
    pub end_faces: [usize; 2],
    /// Corresponding group pairs.
    pub group_matches: usize,
    /// Corresponding end-face pairs.
    pub end_face_matches: usize,
}

impl Counts {
    /// Counts the results of both sides.
    #[must_use]
    pub fn of(
        left: &SideResult,
        right: &SideResult,
        group_matches: usize,
        end_face_matches: usize,
    ) -> Self {
        Self {
            side_highlights: [
                left.highlights.count(HighlightClass::Side),
                right.highlights.count(HighlightClass::Side),
            ],
            end_face_highlights: [
                left.highlights.count(HighlightClass::EndFace),
                right.highlights.count(HighlightClass::EndFace),
            ],
            groups: [left.groups.len(), right.groups.len()],
            end_faces: [left.end_faces.len(), right.end_faces.len()],
            group_matches,
            end_face_matches,
        }
    }
}

/// What a spring was recognised from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpringKind {
    /// A group of side highlights.
    Side,
    /// An ellipse fitted to an end face.
    EndFace,
}

/// Where a spring was seen in one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageRef {
    /// The corresponding point in this image, px.
    pub centroid_px: [f64; 2],
    /// Ids of the highlights used in this image.
    pub highlights: Vec<usize>,
    /// The highlight group (side springs) or end face (end-face springs) in this image.
    pub source_id: usize,
}

/// One detected spring, in the left rectified camera frame (`docs/architecture.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spring {
    /// Position in pick order (0 = pick first).
    pub id: usize,
    /// What the spring was recognised from.
    pub kind: SpringKind,
    /// Axis midpoint, mm.
    pub center_mm: [f64; 3],
    /// Unit axis toward the end nearer the cameras (z <= 0).
    pub axis: [f64; 3],
    /// Height of the centre above the reference plane, mm.
    pub height_mm: f64,
    /// Inclination from the floor, degrees in [0, 90].
    pub theta_deg: f64,
    /// Direction of the axis' projection from the camera x axis, degrees in (-90, 90].
    pub phi_deg: f64,
    /// Where the gripper centre goes, mm.
    pub grasp_mm: [f64; 3],
    /// Which approach of the paper's Fig. 18 the grasp follows.
    pub grasp_mode: GraspMode,
    /// Heuristic trust in the detection, 0 to 1 (share of highlights that corresponded,
    /// times the template score or the end-face fit quality).
    pub confidence: f64,
    /// How the stereo correspondence was found (`group`, `highlights`, `template`), or
    /// `end_face`.
    pub method: String,
    /// Measured parallax of the corresponding point, px.
    pub disparity_px: f64,
    /// Parallax after equation (8), px.
    pub corrected_disparity_px: f64,
    /// Depth of the corresponding point (highlight surface), equation (6), mm.
    pub surface_depth_mm: f64,
    /// Theta from the image alone, degrees: equation (10) for side springs, `asin(minor /
    /// major)` of the ellipse for end faces.
    pub theta_acos_deg: Option<f64>,
    /// Theta from stereo, degrees: the triangulated axis (side springs with 3+ pairs) or the
    /// triangulated rim's normal (end faces).
    pub theta_stereo_deg: Option<f64>,
    /// Whether stereo told which end is higher; otherwise `axis` may point the other way.
    pub axis_sign_known: bool,
    /// How far the silhouette's two ends moved the centre along `axis`, mm
    /// (`pose.refine_ends`); `null` when they were not used.
    #[serde(default)]
    pub ends_shift_mm: Option<f64>,
    /// The optics' parallax error added to `disparity_px` before equation (8), px
    /// (`pose.specular_parallax`); absent when not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specular_parallax_px: Option<f64>,
    /// RMS distance of the optics model's mirror points from the corresponding highlights after
    /// the pose was fitted to them, px (`pose.fit_mirror_points`); absent when not fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror_fit_rms_px: Option<f64>,
    /// How far the pattern of the highlights' turns, the closed end turns included, moved the
    /// centre along `axis`, mm (`pose.refine_end_turns`); absent when not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_turns_shift_mm: Option<f64>,
    /// The spring in the left image.
    pub left: ImageRef,
    /// The spring in the right image.
    pub right: ImageRef,
}

/// The output of one run of the pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detections {
    /// Width and height of the images, px.
    pub image_size: [u32; 2],
    /// Time per stage.
    pub timings_ms: Timings,
    /// Binarization thresholds used, left and right.
    pub thresholds: [u8; 2],
    /// Counts per stage.
    pub counts: Counts,
    /// Springs in pick order: highest grasp point first.
    pub springs: Vec<Spring>,
}

fn to3(p: &nalgebra::Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

fn spring_from(
    params: &Params,
    pose: &Pose,
    kind: SpringKind,
    method: &str,
    confidence: f64,
    left: ImageRef,
    right: ImageRef,
) -> Spring {
    let (grasp, grasp_mode) = grasp_point(
        pose,
        kind == SpringKind::EndFace,
        &params.spring,
        &params.grasp,
    );
    Spring {
        id: 0,
        kind,
        center_mm: to3(&pose.center),
        axis: [pose.axis.x, pose.axis.y, pose.axis.z],
        height_mm: pose.height_mm,
        theta_deg: pose.theta_deg,
        phi_deg: pose.phi_deg,
        grasp_mm: to3(&grasp),
        grasp_mode,
        confidence: confidence.clamp(0.0, 1.0),
        method: method.to_owned(),
        disparity_px: pose.disparity_px,
        corrected_disparity_px: pose.corrected_disparity_px,
        surface_depth_mm: pose.surface_depth_mm,
        theta_acos_deg: pose.theta_acos_deg,
        theta_stereo_deg: pose.theta_stereo_deg,
        axis_sign_known: pose.axis_sign_known,
        ends_shift_mm: pose.ends_shift_mm,
        specular_parallax_px: pose.specular_parallax_px,
        mirror_fit_rms_px: pose.mirror_fit_rms_px,
        end_turns_shift_mm: pose.end_turns_shift_mm,
        left,
        right,
    }
}

/// A correspondence whose spring was dropped by a plausibility test, and why: what the
/// workbench shows when an engineer asks about a group that matched but gave no spring.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The spring as estimated (its `id` is meaningless).
    pub spring: Spring,
    /// Which test dropped it, with its numbers and the preset field that sets the limit.
    pub reason: String,
}

/// Estimates the pose and grasp of every correspondence and sorts the springs highest first;
/// also returns the correspondences dropped as no spring (inner walls, below the floor).
#[must_use]
pub fn springs(
    rig: &RectifiedRig,
    params: &Params,
    sides: (&SideResult, &SideResult),
    group_matches: &[GroupMatch],
    end_face_matches: &[EndFaceMatch],
) -> (Vec<Spring>, Vec<Rejected>) {
    let (left, right) = sides;
    let mut out: Vec<(f64, Spring)> = Vec::new();
    let mut rejected: Vec<Rejected> = Vec::new();
    // The side poses, in parallel: with the optics model each takes a few milliseconds.
    let poses: Vec<Option<Pose>> = group_matches
        .par_iter()
        .map(|m| {
            let mut pose = side_pose(
                rig,
                &params.spring,
                &params.pose,
                &left.groups[m.left_group],
                &left.highlights.items,
                &right.highlights.items,
                m,
            )?;
            pose.ends_shift_mm = super::ends::refine_along_axis(
                rig,
                &params.spring,
                &params.pose,
                (&left.image, &right.image),
                &mut pose,
            );
            pose.end_turns_shift_mm = super::end_turns::refine_along_axis(
                rig,
                &params.spring,
                &params.pose,
                &left.highlights.items,
                &mut pose,
            );
            Some(pose)
        })
        .collect();
    for (m, pose) in group_matches.iter().zip(poses) {
        let lg = &left.groups[m.left_group];
        let rg = &right.groups[m.right_group];
        let Some(pose) = pose else {
            continue;
        };
        // Judged only where it applies: an inclined spring whose higher end stereo told.
        let hollow = (params.pose.reject_inner_wall
            && pose.axis_sign_known
            && pose.theta_deg >= params.pose.inner_wall_min_theta_deg)
            .then(|| hollow_toward_higher_end(rig, &pose, &left.highlights.items, &m.pairs))
            .filter(|h| *h < -params.pose.inner_wall_min_curvature);
        let share = m.pairs.len() as f64 / lg.members.len().max(rg.members.len()).max(1) as f64;
        let confidence = share * m.template_score.unwrap_or(1.0);
        let method = match m.method {
            MatchMethod::Group => "group",
            MatchMethod::Highlights => "highlights",
            MatchMethod::Template => "template",
        };
        let spring = spring_from(
            params,
            &pose,
            SpringKind::Side,
            method,
            confidence,
            ImageRef {
                centroid_px: m.left_point_px,
                highlights: m.pairs.iter().map(|p| p.0).collect(),
                source_id: m.left_group,
            },
            ImageRef {
                centroid_px: m.right_point_px,
                highlights: m.pairs.iter().map(|p| p.1).collect(),
                source_id: m.right_group,
            },
        );
        if let Some(hollow) = hollow {
            rejected.push(Rejected {
                reason: format!(
                    "inner wall: its highlights are hollow toward the lower end (mean signed h_cm \
                     {hollow:.3}, limit -{:.3}, pose.inner_wall_min_curvature)",
                    params.pose.inner_wall_min_curvature
                ),
                spring,
            });
            continue;
        }
        out.push((
            rig.reference_plane
                .height_mm(&nalgebra::Point3::from(spring.grasp_mm)),
            spring,
        ));
    }
    for m in end_face_matches {
        let (lf, rf) = (&left.end_faces[m.left], &right.end_faces[m.right]);
        let Some(pose) = end_face_pose(rig, &params.spring, &params.pose, lf, rf) else {
            continue;
        };
        let area_agreement = lf.area_px.min(rf.area_px) / lf.area_px.max(rf.area_px).max(1e-9);
        let fit = 1.0
            - (lf.residual_px.max(rf.residual_px) / params.ellipse.max_residual_px).min(1.0) * 0.5;
        let spring = spring_from(
            params,
            &pose,
            SpringKind::EndFace,
            "end_face",
            area_agreement * fit,
            ImageRef {
                centroid_px: lf.center_px,
                highlights: vec![lf.highlight],
                source_id: lf.id,
            },
            ImageRef {
                centroid_px: rf.center_px,
                highlights: vec![rf.highlight],
                source_id: rf.id,
            },
        );
        out.push((
            rig.reference_plane
                .height_mm(&nalgebra::Point3::from(spring.grasp_mm)),
            spring,
        ));
    }
    let mut kept = Vec::with_capacity(out.len());
    for (height, spring) in out {
        match implausible_reason(&spring, params) {
            Some(reason) => rejected.push(Rejected { reason, spring }),
            None => kept.push((height, spring)),
        }
    }
    out = kept;
    out.sort_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then(a.1.left.centroid_px[0].total_cmp(&b.1.left.centroid_px[0]))
    });
    if params.pose.suppress_see_through {
        let (kept, ghosts) =
            suppress_see_through(out, &params.spring, params.pose.see_through_lateral_mm);
        out = kept;
        rejected.extend(ghosts);
    }
    let springs = out
        .into_iter()
        .enumerate()
        .map(|(i, (_, mut s))| {
            s.id = i;
            s
        })
        .collect();
    (springs, rejected)
}

/// Mean signed curvature `h_cm` of the left highlights of `pairs`, signed positive where a
/// highlight is hollow toward the image of the spring's higher end (`pose.axis` points there).
/// The hollow side of a highlight is where its ends bend: the sign of `mu'21` along the normal
/// of its long axis.
#[must_use]
pub fn hollow_toward_higher_end(
    rig: &RectifiedRig,
    pose: &Pose,
    highlights: &[super::highlights::Highlight],
    pairs: &[(usize, usize)],
) -> f64 {
    let p0 = rig.project_left(&pose.center);
    let p1 = rig.project_left(&(pose.center + pose.axis * 5.0));
    let Some(up) = (p1 - p0).try_normalize(1e-9) else {
        return 0.0;
    };
    let mut sum = 0.0;
    let mut n = 0.0;
    for &(l, _) in pairs {
        let Some(h) = highlights.get(l) else {
            continue;
        };
        let (s, c) = h.long_axis_rad.sin_cos();
        let normal = nalgebra::Vector2::new(-s, c);
        sum += h.curvature * normal.dot(&up).signum();
        n += 1.0;
    }
    if n > 0.0 { sum / n } else { 0.0 }
}

/// Heights of the lowest and the highest point of a detected spring's body above the reference
/// plane, mm: the centre's height less and plus half the length times the sine of the
/// inclination and the outer radius times its cosine.
fn body_heights_mm(s: &Spring, spring: &crate::params::SpringSpec) -> (f64, f64) {
    let theta = s.theta_deg.to_radians();
    let reach =
        0.5 * spring.free_length_mm * theta.sin() + 0.5 * spring.outer_diameter_mm * theta.cos();
    (s.height_mm - reach, s.height_mm + reach)
}

/// Why a detected spring cannot be one, if it cannot: its body would reach into the floor
/// (`pose.max_below_floor_mm`) or higher than the box allows (`pose.max_above_floor_mm`).
fn implausible_reason(s: &Spring, params: &Params) -> Option<String> {
    let (lowest, highest) = body_heights_mm(s, &params.spring);
    let below = params.pose.max_below_floor_mm;
    if lowest < -below {
        return Some(format!(
            "below the floor: its body would reach {:.1} mm under the reference plane (limit \
             {below:.1} mm, pose.max_below_floor_mm)",
            -lowest
        ));
    }
    match params.pose.max_above_floor_mm {
        Some(limit) if highest > limit => Some(format!(
            "above the box: its body would reach {highest:.1} mm over the reference plane (limit \
             {limit:.1} mm, pose.max_above_floor_mm)"
        )),
        _ => None,
    }
}

/// Drops side springs that are the inside of another one seen through it. Two views of one coil
/// give two rows of highlights: the tops of the turns facing the cameras (the spring) and, through
/// the gaps between the turns or down the open end of a steep spring, the inner wall on the far
/// side of the coil. Taken for an outer surface, the inner row reads as a parallel spring about
/// two coil radii further from the cameras, straight behind the real one across its axis (along
/// the axis it can sit anywhere within the part that can be seen through). A real spring cannot
/// be there: it would fill the coil of the other.
///
/// `s` is such a ghost of `u` when their axes agree within 15 deg, the offset of `s` from `u`
/// across `u`'s axis points away from the cameras (between 0.3 and 1.5 times the expected
/// `R_coil (1 + |v_perp|)`, with `v_perp` the view ray's component across the axis) and deviates
/// from that direction by at most `lateral_mm`, and along the axis it is within half a spring
/// length plus a coil radius. (Two real parallel springs side by side are a diameter apart
/// sideways; nested ones interleave their turns and are not straight behind each other.)
fn suppress_see_through(
    sorted: Vec<(f64, Spring)>,
    spring: &crate::params::SpringSpec,
    lateral_mm: f64,
) -> (Vec<(f64, Spring)>, Vec<Rejected>) {
    use nalgebra::Vector3;
    let rc = spring.coil_radius_mm();
    let max_along = 0.5 * spring.free_length_mm + rc;
    let ghost_of = |s: &Spring, u: &Spring| -> bool {
        if s.kind != SpringKind::Side || u.kind != SpringKind::Side {
            return false;
        }
        let a = Vector3::from(u.axis);
        if a.dot(&Vector3::from(s.axis)).abs() < 15f64.to_radians().cos() {
            return false;
        }
        let cu = Vector3::from(u.center_mm);
        let d = Vector3::from(s.center_mm) - cu;
        let along = d.dot(&a);
        if along.abs() > max_along {
            return false;
        }
        let across = d - a * along;
        let Some(view) = cu.try_normalize(1e-9) else {
            return false;
        };
        let perp = view - a * a.dot(&view);
        let len = perp.norm();
        if len < 1e-6 {
            return false;
        }
        let away = perp / len;
        let depth = across.dot(&away);
        let expected = rc * (1.0 + len);
        (0.3 * expected..=1.5 * expected).contains(&depth)
            && (across - away * depth).norm() <= lateral_mm
    };
    let behind: Vec<Option<usize>> = sorted
        .iter()
        .map(|(_, s)| {
            sorted
                .iter()
                .find(|(_, u)| !std::ptr::eq(s, u) && ghost_of(s, u))
                .map(|(_, u)| u.left.source_id)
        })
        .collect();
    let mut kept = Vec::with_capacity(sorted.len());
    let mut ghosts = Vec::new();
    for (entry, front) in sorted.into_iter().zip(behind) {
        match front {
            Some(group) => ghosts.push(Rejected {
                reason: format!(
                    "seen through: the inner wall of the spring of left group {group}, straight \
                     behind it (pose.suppress_see_through, pose.see_through_lateral_mm)"
                ),
                spring: entry.1,
            }),
            None => kept.push(entry),
        }
    }
    (kept, ghosts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    fn image_ref() -> ImageRef {
        ImageRef {
            centroid_px: [0.0, 0.0],
            highlights: vec![0, 1, 2, 3, 4],
            source_id: 0,
        }
    }

    /// A side spring at `center` (left camera frame, mm) with `axis`, 782 mm reference plane.
    fn side(center: [f64; 3], axis: Vector3<f64>) -> (f64, Spring) {
        let axis = axis.normalize();
        let theta = axis.z.abs().asin().to_degrees();
        let spring = Spring {
            id: 0,
            kind: SpringKind::Side,
            center_mm: center,
            axis: [axis.x, axis.y, axis.z],
            height_mm: 782.0 - center[2],
            theta_deg: theta,
            phi_deg: 0.0,
            grasp_mm: center,
            grasp_mode: GraspMode::Center,
            confidence: 1.0,
            method: "group".to_owned(),
            disparity_px: 0.0,
            corrected_disparity_px: 0.0,
            surface_depth_mm: center[2],
            theta_acos_deg: None,
            theta_stereo_deg: None,
            axis_sign_known: true,
            ends_shift_mm: None,
            specular_parallax_px: None,
            mirror_fit_rms_px: None,
            end_turns_shift_mm: None,
            left: image_ref(),
            right: image_ref(),
        };
        (782.0 - center[2], spring)
    }

    fn kept(springs: Vec<(f64, Spring)>) -> Vec<[f64; 3]> {
        let spec = crate::params::Params::paper().spring;
        suppress_see_through(springs, &spec, 3.0)
            .0
            .into_iter()
            .map(|(_, s)| s.center_mm)
            .collect()
    }

    #[test]
    fn the_inner_row_of_a_lying_spring_is_dropped_and_its_neighbours_kept() {
        // The paper's spring: coil radius 8 mm, so the inner row reads 2 * 8 mm further away.
        let x = Vector3::x();
        let top = side([0.0, 0.0, 760.0], x);
        let ghost = side([1.0, 0.5, 776.0], x);
        let beside = side([0.0, 18.5, 760.5], x);
        let beside_lower = side([0.0, -18.0, 768.0], x);
        let out = kept(vec![
            top.clone(),
            ghost,
            beside.clone(),
            beside_lower.clone(),
        ]);
        assert_eq!(
            out,
            vec![
                top.1.center_mm,
                beside.1.center_mm,
                beside_lower.1.center_mm
            ]
        );
    }

    #[test]
    fn the_inner_wall_of_a_steep_spring_is_dropped_wherever_it_sits_along_the_axis() {
        // Axis 70 deg from the floor, toward the cameras (z < 0) and +x.
        let axis = Vector3::new(70f64.to_radians().cos(), 0.0, -70f64.to_radians().sin());
        let center = Point3::new(0.0, 0.0, 750.0);
        let view = center.coords.normalize();
        let perp = view - axis * axis.dot(&view);
        let away = perp.normalize();
        let rc = crate::params::Params::paper().spring.coil_radius_mm();
        let ghost_at = center + away * rc * (1.0 + perp.norm()) + axis * 12.0;
        let real = side([center.x, center.y, center.z], axis);
        let ghost = side([ghost_at.x, ghost_at.y, ghost_at.z], axis);
        assert_eq!(kept(vec![ghost, real.clone()]), vec![real.1.center_mm]);
        // Beyond half a length along the axis it is another spring end to end with it.
        let far = center + away * rc * (1.0 + perp.norm()) + axis * 30.0;
        let end_to_end = side([far.x, far.y, far.z], axis);
        assert_eq!(kept(vec![end_to_end, real]).len(), 2);
    }

    #[test]
    fn a_spring_reaching_into_the_floor_is_no_spring() {
        let spec = crate::params::Params::paper().spring;
        // Lying on the floor: the centre one outer radius up, the lowest point at 0.
        let (_, lying) = side([0.0, 0.0, 782.0 - 9.0], Vector3::x());
        let (low, high) = body_heights_mm(&lying, &spec);
        assert!(
            low.abs() < 1e-9 && (high - 18.0).abs() < 1e-9,
            "{low} {high}"
        );
        let (_, sunk) = side([0.0, 0.0, 782.0 - 4.0], Vector3::x());
        assert!((body_heights_mm(&sunk, &spec).0 + 5.0).abs() < 1e-9);
        // Upright: half the length under and over the centre.
        let (_, upright) = side([0.0, 0.0, 782.0 - 17.0], -Vector3::z());
        let (low, high) = body_heights_mm(&upright, &spec);
        assert!(
            low.abs() < 1e-9 && (high - 34.0).abs() < 1e-9,
            "{low} {high}"
        );
    }
}

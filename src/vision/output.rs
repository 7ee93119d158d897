//! The detection result: the JSON contract of `coilpick detect` (`docs/formats.md`).

use super::SideResult;
use super::VisionConfig;
use super::grasp::{GraspMode, grasp_point};
use super::highlights::HighlightClass;
use super::plausibility::{self, Rejected};
use super::pose::{Pose, end_face_pose, side_pose};
use super::stereo::{EndFaceMatch, GroupMatch, MatchMethod};
use crate::calib::RectifiedRig;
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
    params: &VisionConfig,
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

/// Estimates the pose and grasp of every correspondence and sorts the springs highest first;
/// also returns the correspondences dropped as no spring ([`super::plausibility`]).
#[must_use]
pub fn springs(
    rig: &RectifiedRig,
    params: &VisionConfig,
    sides: (&SideResult, &SideResult),
    group_matches: &[GroupMatch],
    end_face_matches: &[EndFaceMatch],
) -> (Vec<Spring>, Vec<Rejected>) {
    let (mut out, mut rejected) = side_springs(rig, params, sides, group_matches);
    out.extend(end_face_springs(rig, params, sides, end_face_matches));
    let (mut out, implausible) = plausibility::drop_implausible(out, params);
    rejected.extend(implausible);
    out.sort_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then(a.1.left.centroid_px[0].total_cmp(&b.1.left.centroid_px[0]))
    });
    if params.pose.suppress_see_through {
        let (kept, ghosts) = plausibility::suppress_see_through(
            out,
            &params.spring,
            params.pose.see_through_lateral_mm,
        );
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

/// The pose of one side correspondence, placed along its axis by the silhouette's ends and the
/// end turns where those apply.
fn refined_side_pose(
    rig: &RectifiedRig,
    params: &VisionConfig,
    (left, right): (&SideResult, &SideResult),
    m: &GroupMatch,
) -> Option<Pose> {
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
}

/// The springs of the group correspondences, each with its grasp height; those whose
/// highlights are an inner wall ([`plausibility::inner_wall`]) are returned as rejected.
fn side_springs(
    rig: &RectifiedRig,
    params: &VisionConfig,
    sides: (&SideResult, &SideResult),
    group_matches: &[GroupMatch],
) -> (Vec<(f64, Spring)>, Vec<Rejected>) {
    let (left, right) = sides;
    let mut out = Vec::new();
    let mut rejected = Vec::new();
    // The side poses, in parallel: with the optics model each takes a few milliseconds.
    let poses: Vec<Option<Pose>> = group_matches
        .par_iter()
        .map(|m| refined_side_pose(rig, params, sides, m))
        .collect();
    for (m, pose) in group_matches.iter().zip(poses) {
        let Some(pose) = pose else {
            continue;
        };
        let (lg, rg) = (&left.groups[m.left_group], &right.groups[m.right_group]);
        let share = m.pairs.len() as f64 / lg.members.len().max(rg.members.len()).max(1) as f64;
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
            share * m.template_score.unwrap_or(1.0),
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
        if let Some(reason) =
            plausibility::inner_wall(rig, params, &pose, &left.highlights.items, m)
        {
            rejected.push(Rejected { reason, spring });
            continue;
        }
        out.push((grasp_height_mm(rig, &spring), spring));
    }
    (out, rejected)
}

/// The springs of the end-face correspondences, each with its grasp height.
fn end_face_springs(
    rig: &RectifiedRig,
    params: &VisionConfig,
    (left, right): (&SideResult, &SideResult),
    end_face_matches: &[EndFaceMatch],
) -> Vec<(f64, Spring)> {
    let mut out = Vec::new();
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
        out.push((grasp_height_mm(rig, &spring), spring));
    }
    out
}

/// Height of a spring's grasp point above the reference plane, mm: the pick order's key.
fn grasp_height_mm(rig: &RectifiedRig, spring: &Spring) -> f64 {
    rig.reference_plane
        .height_mm(&nalgebra::Point3::from(spring.grasp_mm))
}

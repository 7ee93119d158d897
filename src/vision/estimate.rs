//! Stage 7 and 8 for every correspondence: the pose of each group and end-face match, placed
//! along its axis by the silhouette's ends and the end turns, its grasp point, the
//! plausibility tests, and the springs in pick order (highest grasp first).

use super::grasp::grasp_point;
use super::output::{ImageRef, Spring, SpringKind};
use super::plausibility::{self, Rejected};
use super::pose::{Pose, end_face_pose, side_pose};
use super::stereo::{EndFaceMatch, GroupMatch, MatchMethod};
use super::{SideResult, VisionConfig};
use crate::calib::RectifiedRig;
use rayon::prelude::*;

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

//! The detection result: the JSON contract of `coilpick detect` (`docs/formats.md`).

use super::SideResult;
use super::grasp::GraspMode;
use super::highlights::HighlightClass;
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
    /// major)` of the ellipse for end faces; absent when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_acos_deg: Option<f64>,
    /// Theta from stereo, degrees: the triangulated axis (side springs with 3+ pairs) or the
    /// triangulated rim's normal (end faces); absent when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_stereo_deg: Option<f64>,
    /// Whether stereo told which end is higher; otherwise `axis` may point the other way.
    pub axis_sign_known: bool,
    /// How far the silhouette's two ends moved the centre along `axis`, mm
    /// (`pose.refine_ends`); absent when they were not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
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

impl Spring {
    /// The names of the fields whose numbers are not finite (a pose the estimation could not
    /// give): such a spring is never reported, but rejected with them named.
    #[must_use]
    pub fn non_finite_fields(&self) -> Vec<&'static str> {
        let scalars = [
            ("height_mm", Some(self.height_mm)),
            ("theta_deg", Some(self.theta_deg)),
            ("phi_deg", Some(self.phi_deg)),
            ("confidence", Some(self.confidence)),
            ("disparity_px", Some(self.disparity_px)),
            ("corrected_disparity_px", Some(self.corrected_disparity_px)),
            ("surface_depth_mm", Some(self.surface_depth_mm)),
            ("theta_acos_deg", self.theta_acos_deg),
            ("theta_stereo_deg", self.theta_stereo_deg),
            ("ends_shift_mm", self.ends_shift_mm),
            ("specular_parallax_px", self.specular_parallax_px),
            ("mirror_fit_rms_px", self.mirror_fit_rms_px),
            ("end_turns_shift_mm", self.end_turns_shift_mm),
        ];
        let vectors = [
            ("center_mm", self.center_mm.to_vec()),
            ("axis", self.axis.to_vec()),
            ("grasp_mm", self.grasp_mm.to_vec()),
            ("left.centroid_px", self.left.centroid_px.to_vec()),
            ("right.centroid_px", self.right.centroid_px.to_vec()),
        ];
        scalars
            .iter()
            .filter(|(_, v)| v.is_some_and(|x| !x.is_finite()))
            .map(|(name, _)| *name)
            .chain(
                vectors
                    .iter()
                    .filter(|(_, v)| v.iter().any(|x| !x.is_finite()))
                    .map(|(name, _)| *name),
            )
            .collect()
    }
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
    /// Limits the pipeline hit on this pair (too many highlights, groups or correspondences
    /// for a pile of springs), in words; absent when none was.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

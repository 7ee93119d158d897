//! The settings of every stage of the pipeline for one spring type: what [`super::Pipeline`]
//! runs with. A preset ([`crate::params::Params`]) holds one, with its name and the gripper.

use super::binarize::BinarizeConfig;
use super::ellipse::EllipseConfig;
use super::grasp::GraspConfig;
use super::grouping::GroupingConfig;
use super::highlights::HighlightConfig;
use super::pose::PoseConfig;
use super::stereo::StereoConfig;
use crate::config::FieldError;
use crate::spring::SpringSpec;

/// The spring and one `Config` per stage.
#[derive(Debug, Clone, PartialEq)]
pub struct VisionConfig {
    /// The spring type.
    pub spring: SpringSpec,
    /// Stage 2: binarisation.
    pub binarize: BinarizeConfig,
    /// Stage 3: highlight extraction and classification.
    pub highlights: HighlightConfig,
    /// Stage 4: grouping of side highlights.
    pub grouping: GroupingConfig,
    /// Stage 5: ellipse fit of end faces.
    pub ellipse: EllipseConfig,
    /// Stage 6: stereo correspondence.
    pub stereo: StereoConfig,
    /// Stage 7: pose estimation with the parallax correction.
    pub pose: PoseConfig,
    /// Stage 8: grasp point and pick order.
    pub grasp: GraspConfig,
}

impl VisionConfig {
    /// The paper's spring with every stage at its default.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            spring: SpringSpec::paper(),
            binarize: BinarizeConfig::default(),
            highlights: HighlightConfig::default(),
            grouping: GroupingConfig::default(),
            ellipse: EllipseConfig::default(),
            stereo: StereoConfig::default(),
            pose: PoseConfig::default(),
            grasp: GraspConfig::default(),
        }
    }

    /// Checks every section.
    ///
    /// # Errors
    /// The first bad field, its path prefixed with the section (`pose.parallax_c_px`).
    pub fn validate(&self) -> Result<(), FieldError> {
        self.spring.validate().map_err(|e| e.within("spring"))?;
        self.binarize.validate().map_err(|e| e.within("binarize"))?;
        self.highlights
            .validate()
            .map_err(|e| e.within("highlights"))?;
        self.grouping.validate().map_err(|e| e.within("grouping"))?;
        self.ellipse.validate().map_err(|e| e.within("ellipse"))?;
        self.stereo.validate().map_err(|e| e.within("stereo"))?;
        self.pose.validate().map_err(|e| e.within("pose"))?;
        self.grasp.validate().map_err(|e| e.within("grasp"))?;
        Ok(())
    }
}

//! Presets: the spring's dimensions and every tunable parameter of every stage, as one serde
//! struct that flows unchanged from a file (or a slider) into the pipeline.

use crate::config::{ConfigFileError, FieldError, load_config, save_config};
use crate::spring::SpringSpec;
use crate::vision::VisionConfig;
use crate::vision::binarize::BinarizeConfig;
use crate::vision::ellipse::EllipseConfig;
use crate::vision::grasp::GraspConfig;
use crate::vision::grouping::GroupingConfig;
use crate::vision::highlights::HighlightConfig;
use crate::vision::pose::PoseConfig;
use crate::vision::stereo::StereoConfig;
use crate::workcell::GripperConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A preset: one spring type with every tunable parameter of every stage, and the gripper. On
/// disk every section is at the top level (`spring`, `binarize`, ..., `gripper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "ParamsFile", into = "ParamsFile")]
pub struct Params {
    /// Short name of the preset.
    pub name: String,
    /// Free text: what the preset is for.
    pub description: String,
    /// The spring and the settings of every stage of the pipeline.
    pub vision: VisionConfig,
    /// The gripper and the search for a collision-free approach (picking).
    pub gripper: GripperConfig,
}

/// The preset file's form: every section at the top level, as `docs/formats.md` documents it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamsFile {
    /// Short name of the preset.
    name: String,
    /// Free text: what the preset is for.
    #[serde(default)]
    description: String,
    /// The spring's dimensions.
    spring: SpringSpec,
    /// Binarization (stage 2).
    #[serde(default)]
    binarize: BinarizeConfig,
    /// Highlight extraction and classification (stage 3).
    #[serde(default)]
    highlights: HighlightConfig,
    /// Grouping of side highlights (stage 4).
    #[serde(default)]
    grouping: GroupingConfig,
    /// Ellipse fit of end faces (stage 5).
    #[serde(default)]
    ellipse: EllipseConfig,
    /// Stereo correspondence (stage 6).
    #[serde(default)]
    stereo: StereoConfig,
    /// Pose estimation with the parallax correction (stage 7).
    #[serde(default)]
    pose: PoseConfig,
    /// Grasp point and pick order (stage 8).
    #[serde(default)]
    grasp: GraspConfig,
    /// The gripper and the search for a collision-free approach (picking).
    #[serde(default)]
    gripper: GripperConfig,
}

impl From<ParamsFile> for Params {
    fn from(f: ParamsFile) -> Self {
        Self {
            name: f.name,
            description: f.description,
            vision: VisionConfig {
                spring: f.spring,
                binarize: f.binarize,
                highlights: f.highlights,
                grouping: f.grouping,
                ellipse: f.ellipse,
                stereo: f.stereo,
                pose: f.pose,
                grasp: f.grasp,
            },
            gripper: f.gripper,
        }
    }
}

impl From<Params> for ParamsFile {
    fn from(p: Params) -> Self {
        let v = p.vision;
        Self {
            name: p.name,
            description: p.description,
            spring: v.spring,
            binarize: v.binarize,
            highlights: v.highlights,
            grouping: v.grouping,
            ellipse: v.ellipse,
            stereo: v.stereo,
            pose: v.pose,
            grasp: v.grasp,
            gripper: p.gripper,
        }
    }
}

/// Errors of loading or saving a preset.
pub type ParamsError = ConfigFileError;

impl Params {
    /// The paper's spring with every stage at its default (`presets/paper-spring.json`).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            name: "paper-spring".to_owned(),
            description: "The spring of the paper (Table II) in Environment A; parallax \
                          correction a, b, c of Sec. V-A"
                .to_owned(),
            vision: VisionConfig::paper(),
            gripper: GripperConfig::default(),
        }
    }

    /// The same spring with the parallax correction fitted to the simulated cell
    /// (`presets/paper-spring-sim.json`, built in): the default of the workbench and the trial.
    ///
    /// # Errors
    /// When the built-in file does not parse (a test keeps it parsing).
    pub fn simulated_cell() -> Result<Self, serde_json::Error> {
        serde_json::from_str(include_str!("../presets/paper-spring-sim.json"))
    }

    /// Checks every value of every stage.
    ///
    /// # Errors
    /// The first bad field, with its dotted path.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.vision.validate()?;
        self.gripper.validate().map_err(|e| e.within("gripper"))?;
        Ok(())
    }

    /// Loads and validates a preset file.
    ///
    /// # Errors
    /// [`ParamsError`] naming the file and, for bad values, the field.
    pub fn load(path: &Path) -> Result<Self, ParamsError> {
        load_config(path, Self::validate)
    }

    /// Saves the preset as pretty JSON, atomically (temporary file, then rename).
    ///
    /// # Errors
    /// [`ParamsError`] when the values are invalid or the file cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), ParamsError> {
        save_config(self, path, Self::validate)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_built_in_simulated_cell_preset_parses_and_is_valid() {
        let p = super::Params::simulated_cell().unwrap();
        p.validate().unwrap();
        assert_eq!(p.name, "paper-spring-sim");
    }

    use super::*;

    #[test]
    fn paper_preset_is_valid_and_round_trips() {
        let params = Params::paper();
        params.validate().unwrap();
        assert!((params.vision.pose.parallax_a_px_per_deg - 1.63e-2).abs() < 1e-12);
        assert!((params.vision.pose.parallax_b + 1.67e-2).abs() < 1e-12);
        assert!((params.vision.pose.parallax_c_px - 5.0).abs() < 1e-12);
        let dir = crate::fsutil::test_dir("params");
        let path = dir.join("p.json");
        params.save(&path).unwrap();
        assert_eq!(Params::load(&path).unwrap(), params);
    }

    #[test]
    fn bad_values_name_file_and_field() {
        let dir = crate::fsutil::test_dir("params-bad");
        let path = dir.join("p.json");
        let mut value = serde_json::to_value(Params::paper()).unwrap();
        value["grouping"]["max_spacing_px"] = serde_json::json!(-3.0);
        std::fs::write(&path, value.to_string()).unwrap();
        let msg = Params::load(&path).unwrap_err().to_string();
        assert!(
            msg.contains("p.json") && msg.contains("grouping.max_spacing_px"),
            "{msg}"
        );

        let mut value = serde_json::to_value(Params::paper()).unwrap();
        value["stereo"]["typo_field"] = serde_json::json!(1);
        std::fs::write(&path, value.to_string()).unwrap();
        let msg = Params::load(&path).unwrap_err().to_string();
        assert!(msg.contains("unknown field `typo_field`"), "{msg}");

        std::fs::write(
            &path,
            "{\"name\": \"x\", \"spring\": {\"outer_diameter_mm\": NaN}}",
        )
        .unwrap();
        let msg = Params::load(&path).unwrap_err().to_string();
        assert!(msg.contains("p.json") && msg.contains("line 1"), "{msg}");

        // A partial preset takes the defaults for what it leaves out.
        let partial = "{\"name\": \"x\", \"spring\": {\"outer_diameter_mm\": 18, \"wire_diameter_mm\": 2, \
                       \"free_length_mm\": 34, \"pitch_mm\": 5, \"end_type\": \"closed_ground\"}, \
                       \"binarize\": {\"threshold\": 150}}";
        std::fs::write(&path, partial).unwrap();
        let params = Params::load(&path).unwrap();
        assert_eq!(params.vision.binarize.threshold, 150);
        assert_eq!(params.vision.grouping, GroupingConfig::default());
    }
}

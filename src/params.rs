//! Presets: the spring's dimensions and every tunable parameter of every stage, as one serde
//! struct that flows unchanged from a file (or a slider) into the pipeline.

use crate::vision::binarize::BinarizeConfig;
use crate::vision::ellipse::EllipseConfig;
use crate::vision::grasp::GraspConfig;
use crate::vision::grouping::GroupingConfig;
use crate::vision::highlights::HighlightConfig;
use crate::vision::pose::PoseConfig;
use crate::vision::stereo::StereoConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A bad value in one field of a configuration struct.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {problem}")]
pub struct FieldError {
    /// Dotted path of the field, e.g. `grouping.max_spacing_px`.
    pub field: String,
    /// What is wrong with the value.
    pub problem: String,
}

impl FieldError {
    /// Prefixes the field path with the name of the enclosing struct.
    #[must_use]
    pub fn within(self, section: &str) -> Self {
        Self {
            field: format!("{section}.{}", self.field),
            problem: self.problem,
        }
    }
}

/// Small validation helpers used by every `Config::validate`.
pub struct Check;

impl Check {
    /// `value` must be finite and strictly positive.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn positive(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be a positive number, got {value}"),
            })
        }
    }

    /// `value` must be finite and zero or positive.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn non_negative(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be zero or a positive number, got {value}"),
            })
        }
    }

    /// `value` must be finite.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn finite(field: &str, value: f64) -> Result<(), FieldError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must be a finite number, got {value}"),
            })
        }
    }

    /// `value` must lie in `[min, max]`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `field`.
    pub fn range(field: &str, value: f64, min: f64, max: f64) -> Result<(), FieldError> {
        if value.is_finite() && (min..=max).contains(&value) {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_owned(),
                problem: format!("must lie between {min} and {max}, got {value}"),
            })
        }
    }

    /// `low` must not exceed `high`.
    ///
    /// # Errors
    /// A [`FieldError`] naming `high_field`.
    pub fn ordered(
        low_field: &str,
        low: f64,
        high_field: &str,
        high: f64,
    ) -> Result<(), FieldError> {
        if low <= high {
            Ok(())
        } else {
            Err(FieldError {
                field: high_field.to_owned(),
                problem: format!("must not be smaller than `{low_field}` ({low}), got {high}"),
            })
        }
    }
}

/// How the ends of the spring are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndType {
    /// Closed end turns, ground flat (the paper's spring).
    ClosedGround,
    /// Closed end turns, not ground.
    Closed,
    /// Open ends.
    Open,
}

/// Which way the coil winds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoilHand {
    /// Right-hand helix: the wire turns counter-clockwise, seen from the end it runs toward
    /// (the usual compression spring).
    #[default]
    Right,
    /// Left-hand helix.
    Left,
}

impl CoilHand {
    /// +1 for a right-hand helix, -1 for a left-hand one.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Self::Right => 1.0,
            Self::Left => -1.0,
        }
    }
}

/// The wire centre's place along the axis of a spring, from one end to the other: at turn
/// `u = i * turns / (heights_mm.len() - 1)` it lies `heights_mm[i]` from the axis midpoint.
/// The simulator winds its wire on it, and the detector reads the end turns' highlights with it.
#[derive(Debug, Clone, PartialEq)]
pub struct WireProfile {
    /// Total turns of the wire.
    pub turns: f64,
    /// Height along the axis at evenly spaced turn angles, mm (first -, last + the half height
    /// of the centreline).
    pub heights_mm: Vec<f64>,
    /// Factor from [`SpringSpec::pitch_at_mm`] to the profile's own pitch (the integral is
    /// scaled to the exact length).
    pub pitch_scale: f64,
}

impl WireProfile {
    /// Turns of closed coil (pitch = wire diameter) at each end before the pitch ramps up.
    pub const DEAD_TURNS: f64 = 0.75;
    /// Turns over which the pitch ramps from the wire diameter to the pitch.
    pub const RAMP_TURNS: f64 = 0.5;

    /// Height of the wire centre at turn `u_turns` (linear between samples), mm; `None`
    /// beyond the wire's ends.
    #[must_use]
    pub fn height_at_mm(&self, u_turns: f64) -> Option<f64> {
        let last = self.heights_mm.len().checked_sub(1)?;
        if !(0.0..=self.turns).contains(&u_turns) || last == 0 {
            return None;
        }
        let x = u_turns / self.turns * last as f64;
        let i = (x.floor() as usize).min(last - 1);
        let f = x - i as f64;
        Some(self.heights_mm[i] * (1.0 - f) + self.heights_mm[i + 1] * f)
    }
}

/// Dimensions of the spring type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// Outer diameter of the coil, in millimetres.
    pub outer_diameter_mm: f64,
    /// Diameter of the wire, in millimetres.
    pub wire_diameter_mm: f64,
    /// Free (unloaded) length, in millimetres.
    pub free_length_mm: f64,
    /// Pitch of the active turns, in millimetres.
    pub pitch_mm: f64,
    /// End shape: closed turns ground flat (end faces), closed turns, or open ends.
    pub end_type: EndType,
    /// Which way the coil winds. The helix tilts each turn's wire by the lead angle, which
    /// moves a highlight around the coil on an inclined spring (`vision::pose::axis_center`).
    #[serde(default)]
    pub hand: CoilHand,
}

impl SpringSpec {
    /// The paper's spring (Table II), with a 2.0 mm wire.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            outer_diameter_mm: 18.0,
            wire_diameter_mm: 2.0,
            free_length_mm: 34.0,
            pitch_mm: 5.0,
            end_type: EndType::ClosedGround,
            hand: CoilHand::Right,
        }
    }

    /// Radius of the helix that the wire centre follows, in millimetres.
    #[must_use]
    pub fn coil_radius_mm(&self) -> f64 {
        0.5 * (self.outer_diameter_mm - self.wire_diameter_mm)
    }

    /// Pitch, mm per turn, at turn `u_turns` of a wire of `total_turns` turns: closed ends
    /// touch (the wire diameter) for [`WireProfile::DEAD_TURNS`], then ramp up to the pitch over
    /// [`WireProfile::RAMP_TURNS`].
    #[must_use]
    pub fn pitch_at_mm(&self, u_turns: f64, total_turns: f64) -> f64 {
        let d = self.wire_diameter_mm;
        let p = self.pitch_mm;
        if self.end_type == EndType::Open {
            return p;
        }
        let from_end = u_turns.min(total_turns - u_turns);
        if from_end < WireProfile::DEAD_TURNS {
            d
        } else if from_end < WireProfile::DEAD_TURNS + WireProfile::RAMP_TURNS {
            d + (p - d) * (from_end - WireProfile::DEAD_TURNS) / WireProfile::RAMP_TURNS
        } else {
            p
        }
    }

    /// Where the wire's centre lies along the axis, turn by turn, from one end to the other
    /// (`segments` straight pieces; see [`WireProfile`]).
    #[must_use]
    pub fn wire_profile(&self, segments_per_turn: usize) -> WireProfile {
        let d = self.wire_diameter_mm;
        let ground = self.end_type == EndType::ClosedGround;
        // Ground ends: the end turn is ground flat over about three quarters of a turn, down
        // to a sliver at its tip, so its centreline starts a quarter wire beyond the end plane
        // (the tube is clipped there). Unground ends rest on the wire.
        let inset = if ground { -0.25 * d } else { 0.5 * d };
        let height = self.free_length_mm - 2.0 * inset;
        let turns = if self.end_type == EndType::Open {
            height / self.pitch_mm
        } else {
            let ends =
                WireProfile::DEAD_TURNS * d + WireProfile::RAMP_TURNS * 0.5 * (d + self.pitch_mm);
            let middle = ((height - 2.0 * ends) / self.pitch_mm).max(0.0);
            middle + 2.0 * (WireProfile::DEAD_TURNS + WireProfile::RAMP_TURNS)
        };
        let n = ((turns * segments_per_turn as f64).ceil() as usize).max(2);
        let du = turns / n as f64;
        // Integrate the pitch profile for z(u), then scale to the exact height.
        let mut z = vec![0.0; n + 1];
        for i in 1..=n {
            let u_mid = (i as f64 - 0.5) * du;
            z[i] = z[i - 1] + self.pitch_at_mm(u_mid, turns) * du;
        }
        let scale = if z[n] > 0.0 { height / z[n] } else { 1.0 };
        WireProfile {
            turns,
            heights_mm: z.iter().map(|zi| -0.5 * height + zi * scale).collect(),
            pitch_scale: scale,
        }
    }

    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::positive("outer_diameter_mm", self.outer_diameter_mm)?;
        Check::positive("wire_diameter_mm", self.wire_diameter_mm)?;
        Check::positive("free_length_mm", self.free_length_mm)?;
        Check::positive("pitch_mm", self.pitch_mm)?;
        if self.wire_diameter_mm * 2.0 >= self.outer_diameter_mm {
            return Err(FieldError {
                field: "wire_diameter_mm".to_owned(),
                problem: "must be less than half of outer_diameter_mm".to_owned(),
            });
        }
        if self.pitch_mm < self.wire_diameter_mm {
            return Err(FieldError {
                field: "pitch_mm".to_owned(),
                problem: "must not be smaller than wire_diameter_mm".to_owned(),
            });
        }
        Ok(())
    }
}

/// A preset: one spring type with every tunable parameter of every stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Short name of the preset.
    pub name: String,
    /// Free text: what the preset is for.
    #[serde(default)]
    pub description: String,
    /// The spring's dimensions.
    pub spring: SpringSpec,
    /// Binarization (stage 2).
    #[serde(default)]
    pub binarize: BinarizeConfig,
    /// Highlight extraction and classification (stage 3).
    #[serde(default)]
    pub highlights: HighlightConfig,
    /// Grouping of side highlights (stage 4).
    #[serde(default)]
    pub grouping: GroupingConfig,
    /// Ellipse fit of end faces (stage 5).
    #[serde(default)]
    pub ellipse: EllipseConfig,
    /// Stereo correspondence (stage 6).
    #[serde(default)]
    pub stereo: StereoConfig,
    /// Pose estimation with the parallax correction (stage 7).
    #[serde(default)]
    pub pose: PoseConfig,
    /// Grasp point and pick order (stage 8).
    #[serde(default)]
    pub grasp: GraspConfig,
    /// The gripper and the search for a collision-free approach (picking).
    #[serde(default)]
    pub gripper: crate::pick::GripperConfig,
}

/// Errors of loading or saving a file of settings (a preset or a cell file).
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the format.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field holds a value that cannot be used.
    #[error("{path}: {error}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field and the problem.
        error: FieldError,
    },
}

/// Errors of loading or saving a preset.
pub type ParamsError = ConfigFileError;

/// Reads a JSON settings file and validates it; errors name the file (and the field).
///
/// # Errors
/// [`ConfigFileError`] when the file cannot be read, parsed or validated.
pub fn load_config<T: serde::de::DeserializeOwned>(
    path: &Path,
    validate: impl Fn(&T) -> Result<(), FieldError>,
) -> Result<T, ConfigFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    let value: T = serde_json::from_str(&text).map_err(|e| ConfigFileError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    validate(&value).map_err(|error| ConfigFileError::Invalid {
        path: path.to_owned(),
        error,
    })?;
    Ok(value)
}

/// Validates and writes a JSON settings file atomically (temporary file, then rename).
///
/// # Errors
/// [`ConfigFileError`] when the values are invalid or the file cannot be written.
pub fn save_config<T: Serialize>(
    value: &T,
    path: &Path,
    validate: impl Fn(&T) -> Result<(), FieldError>,
) -> Result<(), ConfigFileError> {
    validate(value).map_err(|error| ConfigFileError::Invalid {
        path: path.to_owned(),
        error,
    })?;
    let text = crate::fsutil::pretty_json(value).map_err(|e| ConfigFileError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    crate::fsutil::write_atomically(path, format!("{text}\n").as_bytes()).map_err(|source| {
        ConfigFileError::Io {
            path: path.to_owned(),
            source,
        }
    })
}

impl Params {
    /// The paper's spring with every stage at its default (`presets/paper-spring.json`).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            name: "paper-spring".to_owned(),
            description: "The spring of the paper (Table II) in Environment A; parallax \
                          correction a, b, c of Sec. V-A"
                .to_owned(),
            spring: SpringSpec::paper(),
            binarize: BinarizeConfig::default(),
            highlights: HighlightConfig::default(),
            grouping: GroupingConfig::default(),
            ellipse: EllipseConfig::default(),
            stereo: StereoConfig::default(),
            pose: PoseConfig::default(),
            grasp: GraspConfig::default(),
            gripper: crate::pick::GripperConfig::default(),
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
        assert!((params.pose.parallax_a_px_per_deg - 1.63e-2).abs() < 1e-12);
        assert!((params.pose.parallax_b + 1.67e-2).abs() < 1e-12);
        assert!((params.pose.parallax_c_px - 5.0).abs() < 1e-12);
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
        assert_eq!(params.binarize.threshold, 150);
        assert_eq!(params.grouping, GroupingConfig::default());
    }
}

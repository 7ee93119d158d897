//! What a stereo pair of GenICam cameras is set to: which devices, exposure, gain, region,
//! pixel format, trigger and the pair's time limits. Kept in a camera file (JSON) beside the
//! calibration, validated on load; every field but the devices has a default.

use crate::config::{ConfigFileError, FieldError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A region of the sensor, px.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Roi {
    /// Left column, px.
    pub x_px: u32,
    /// Top row, px.
    pub y_px: u32,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
}

/// The pixel formats coilpick asks a camera for; all arrive as 8-bit gray.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PixelFormatChoice {
    /// 8 bits, used as they are.
    Mono8,
    /// 10 bits in 16, scaled to 8 (the top 8 bits).
    Mono10,
    /// 12 bits in 16, scaled to 8 (the top 8 bits).
    Mono12,
    /// 16 bits, scaled to 8 (the top 8 bits).
    Mono16,
}

impl PixelFormatChoice {
    /// The GenICam name (`Mono8`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Mono8 => "Mono8",
            Self::Mono10 => "Mono10",
            Self::Mono12 => "Mono12",
            Self::Mono16 => "Mono16",
        }
    }

    /// The format of a GenICam name, if coilpick takes it.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Mono8, Self::Mono10, Self::Mono12, Self::Mono16]
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(name))
    }

    /// Significant bits per pixel.
    #[must_use]
    pub fn bits(self) -> u32 {
        match self {
            Self::Mono8 => 8,
            Self::Mono10 => 10,
            Self::Mono12 => 12,
            Self::Mono16 => 16,
        }
    }
}

/// One camera of the pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    /// The device: its serial number, its GenICam id (`Vendor-Model-Serial`) or its IP
    /// address.
    pub device: String,
    /// Exposure time, µs; the camera's own when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure_us: Option<f64>,
    /// Gain in the camera's units (usually dB); the camera's own when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// The sensor region read; the camera's own when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roi: Option<Roi>,
    /// The pixel format; the first of Mono8, Mono12, Mono10, Mono16 the camera offers when
    /// absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixel_format: Option<PixelFormatChoice>,
}

impl CameraSettings {
    /// A camera by its device name, everything else as the camera has it.
    #[must_use]
    pub fn device(device: &str) -> Self {
        Self {
            device: device.to_owned(),
            exposure_us: None,
            gain: None,
            roi: None,
            pixel_format: None,
        }
    }

    fn validate(&self, side: &str) -> Result<(), FieldError> {
        let invalid = |field: &str, problem: String| FieldError {
            field: format!("{side}.{field}"),
            problem,
        };
        if self.device.trim().is_empty() {
            return Err(invalid(
                "device",
                "empty: give a serial number, a GenICam id or an IP address (`coilpick cameras` lists them)".to_owned(),
            ));
        }
        if let Some(e) = self.exposure_us
            && !(e.is_finite() && e > 0.0 && e <= MAX_EXPOSURE_US)
        {
            return Err(invalid(
                "exposure_us",
                format!("{e} µs: an exposure is more than 0 and at most {MAX_EXPOSURE_US} µs"),
            ));
        }
        if let Some(g) = self.gain
            && !(g.is_finite() && (-100.0..=100.0).contains(&g))
        {
            return Err(invalid(
                "gain",
                format!("{g}: a gain is between -100 and 100"),
            ));
        }
        if let Some(r) = self.roi {
            let side_ok = |v: u32| (1..=MAX_SIDE_PX).contains(&v);
            if !side_ok(r.width_px)
                || !side_ok(r.height_px)
                || r.x_px > MAX_SIDE_PX
                || r.y_px > MAX_SIDE_PX
            {
                return Err(invalid(
                    "roi",
                    format!(
                        "{}x{} at ({}, {}): width and height 1 to {MAX_SIDE_PX} px, offsets at most {MAX_SIDE_PX} px",
                        r.width_px, r.height_px, r.x_px, r.y_px
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The largest exposure a camera file may ask for, µs (10 s).
pub const MAX_EXPOSURE_US: f64 = 10_000_000.0;
/// The largest region side a camera file may ask for, px (as the largest image read).
pub const MAX_SIDE_PX: u32 = crate::camera::MAX_IMAGE_SIDE_PX;

/// How a pair is started.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerChoice {
    /// coilpick sends `TriggerSoftware` to both cameras, one after the other.
    Software,
    /// An external pulse on the named input line (`Line0`) fires both cameras; coilpick waits
    /// for it.
    Line(String),
    /// The cameras run at their own frame rate; a pair is the next frame of each.
    FreeRun,
}

impl TriggerChoice {
    /// `software`, `free-run` or a line name (`Line0`).
    ///
    /// # Errors
    /// A message when the text is none of them.
    pub fn parse(text: &str) -> Result<Self, String> {
        match text.to_ascii_lowercase().as_str() {
            "software" => Ok(Self::Software),
            "free-run" | "free_run" | "freerun" => Ok(Self::FreeRun),
            t if t.starts_with("line")
                && t[4..].chars().all(|c| c.is_ascii_digit())
                && t.len() > 4 =>
            {
                Ok(Self::Line(format!("Line{}", &t[4..])))
            }
            _ => Err(format!(
                "trigger `{text}`: give `software`, `free-run` or an input line (`Line0`)"
            )),
        }
    }

    /// How it reads in logs and the workbench.
    #[must_use]
    pub fn label(&self) -> String {
        match self {
            Self::Software => "software".to_owned(),
            Self::Line(l) => format!("hardware ({l})"),
            Self::FreeRun => "free-run".to_owned(),
        }
    }
}

/// Which clock the pair's skew is measured on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkewClock {
    /// When each frame reached this computer: right for cameras whose clocks are not
    /// synchronised (most), and it includes the transfer's jitter.
    Host,
    /// Each camera's own timestamp: only meaningful when the cameras' clocks are synchronised
    /// (IEEE 1588 / PTP) or share a clock.
    Device,
}

/// A stereo pair of GenICam cameras: the camera file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoCameraSettings {
    /// The left camera.
    pub left: CameraSettings,
    /// The right camera.
    pub right: CameraSettings,
    /// How a pair is started.
    #[serde(default = "default_trigger")]
    pub trigger: TriggerChoice,
    /// The largest time between the two frames of a pair, ms; a pair further apart is refused.
    #[serde(default = "default_max_skew_ms")]
    pub max_skew_ms: f64,
    /// The clock the skew is measured on.
    #[serde(default = "default_skew_clock")]
    pub skew_clock: SkewClock,
    /// How long to wait for a frame, ms.
    #[serde(default = "default_timeout_ms")]
    pub frame_timeout_ms: u64,
}

fn default_trigger() -> TriggerChoice {
    TriggerChoice::Software
}
fn default_max_skew_ms() -> f64 {
    DEFAULT_MAX_SKEW_MS
}
fn default_skew_clock() -> SkewClock {
    SkewClock::Host
}
fn default_timeout_ms() -> u64 {
    DEFAULT_FRAME_TIMEOUT_MS
}

/// The default limit on a pair's skew, ms: two 1.2 MB frames over one gigabit link arrive
/// about 10 ms apart even when exposed together; more than twice that is not one instant.
pub const DEFAULT_MAX_SKEW_MS: f64 = 25.0;
/// The default wait for a frame, ms.
pub const DEFAULT_FRAME_TIMEOUT_MS: u64 = 3000;
/// The longest wait for a frame a camera file may set, ms.
pub const MAX_FRAME_TIMEOUT_MS: u64 = 60_000;

impl StereoCameraSettings {
    /// Two devices, software trigger, everything else as the cameras have it.
    #[must_use]
    pub fn new(left: &str, right: &str) -> Self {
        Self {
            left: CameraSettings::device(left),
            right: CameraSettings::device(right),
            trigger: default_trigger(),
            max_skew_ms: DEFAULT_MAX_SKEW_MS,
            skew_clock: SkewClock::Host,
            frame_timeout_ms: DEFAULT_FRAME_TIMEOUT_MS,
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// A [`FieldError`] naming the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.left.validate("left")?;
        self.right.validate("right")?;
        if self.left.device == self.right.device {
            return Err(FieldError {
                field: "right.device".to_owned(),
                problem: format!(
                    "`{}` is also the left camera: a stereo pair is two devices",
                    self.right.device
                ),
            });
        }
        if !(self.max_skew_ms.is_finite() && self.max_skew_ms > 0.0 && self.max_skew_ms <= 10_000.0)
        {
            return Err(FieldError {
                field: "max_skew_ms".to_owned(),
                problem: format!("{}: more than 0 and at most 10000 ms", self.max_skew_ms),
            });
        }
        if !(1..=MAX_FRAME_TIMEOUT_MS).contains(&self.frame_timeout_ms) {
            return Err(FieldError {
                field: "frame_timeout_ms".to_owned(),
                problem: format!("{}: 1 to {MAX_FRAME_TIMEOUT_MS} ms", self.frame_timeout_ms),
            });
        }
        if let TriggerChoice::Line(l) = &self.trigger {
            TriggerChoice::parse(l).map_err(|problem| FieldError {
                field: "trigger".to_owned(),
                problem,
            })?;
        }
        Ok(())
    }

    /// Reads and checks a camera file.
    ///
    /// # Errors
    /// [`ConfigFileError`] naming the file (and the field).
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        crate::config::load_config(path, Self::validate)
    }

    /// Checks and writes the camera file whole (a temporary file, then a rename).
    ///
    /// # Errors
    /// [`ConfigFileError`] naming the file.
    pub fn save(&self, path: &Path) -> Result<(), ConfigFileError> {
        crate::config::save_config(self, path, Self::validate)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn trigger_names_parse_and_bad_ones_are_refused() {
        assert_eq!(
            TriggerChoice::parse("Software").unwrap(),
            TriggerChoice::Software
        );
        assert_eq!(
            TriggerChoice::parse("free-run").unwrap(),
            TriggerChoice::FreeRun
        );
        assert_eq!(
            TriggerChoice::parse("line2").unwrap(),
            TriggerChoice::Line("Line2".to_owned())
        );
        for bad in ["", "line", "lineX", "hardware"] {
            assert!(TriggerChoice::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_camera_file_round_trips_and_bad_values_name_the_field() {
        let dir = std::env::temp_dir().join(format!("coilpick-camfile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cameras.json");
        let mut s = StereoCameraSettings::new("A1", "B2");
        s.left.exposure_us = Some(8000.0);
        s.right.roi = Some(Roi {
            x_px: 0,
            y_px: 0,
            width_px: 1296,
            height_px: 964,
        });
        s.save(&path).unwrap();
        assert_eq!(StereoCameraSettings::load(&path).unwrap(), s);

        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("8000.0", "-5.0");
        std::fs::write(&path, text).unwrap();
        let msg = StereoCameraSettings::load(&path).unwrap_err().to_string();
        assert!(
            msg.contains("cameras.json") && msg.contains("left.exposure_us"),
            "{msg}"
        );

        let same = StereoCameraSettings::new("A1", "A1");
        let msg = same.validate().unwrap_err().to_string();
        assert!(msg.contains("two devices"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

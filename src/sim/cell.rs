//! The cell file: part box, spotlight, material, sensor and render settings of the simulated
//! cell (`cells/*.json`, documented in `docs/formats.md`).

use crate::config::{Check, FieldError};
use crate::workcell::PartBox;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The LED spotlight near the cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Position in the left camera frame, mm.
    pub position_mm: [f64; 3],
    /// The point the spot is aimed at, left camera frame, mm.
    pub target_mm: [f64; 3],
    /// Half angle of the fully lit cone, degrees.
    pub cone_half_angle_deg: f64,
    /// Width of the soft edge outside the cone, degrees.
    pub falloff_deg: f64,
    /// Irradiance on a surface facing the light 1 m away on the spot's axis (arbitrary units;
    /// the sensor's exposure converts to gray levels).
    pub intensity: f64,
    /// Light reaching everything from the room and inter-reflections, same units.
    pub ambient: f64,
}

/// The springs' surface: polished steel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Steel {
    /// GGX roughness (alpha) of the specular lobe; small is polished.
    pub roughness: f64,
    /// Reflectance at normal incidence (Schlick's F0).
    pub f0: f64,
    /// Weak diffuse albedo.
    pub diffuse_albedo: f64,
}

/// The camera sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Radiance to linear pixel value (1.0 = saturation).
    pub exposure: f64,
    /// Display gamma of the 8-bit output.
    pub gamma: f64,
    /// Read noise, standard deviation in gray levels.
    pub read_noise: f64,
    /// Shot noise: standard deviation in gray levels at full scale (scales with sqrt(value)).
    pub shot_noise: f64,
    /// Share of the light above saturation spread around as blooming/halation (0 = off).
    pub bloom_strength: f64,
    /// Radius (Gaussian sigma) of the blooming, px.
    pub bloom_sigma_px: f64,
}

/// Render settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSettings {
    /// Straight pieces per turn of the wire for ray tracing (normals are interpolated).
    pub segments_per_turn: usize,
    /// Extra samples per pixel where neighbouring pixels differ (anti-aliasing); 0 = off.
    pub aa_samples: usize,
    /// Gray-level difference to a neighbour that triggers the extra samples.
    pub aa_threshold: f64,
}

/// A simulated cell: box, light, materials, sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cell {
    /// Short name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The part box.
    pub part_box: PartBox,
    /// The spotlight.
    pub light: Light,
    /// Spring material.
    pub steel: Steel,
    /// Camera sensor.
    pub sensor: Sensor,
    /// Ray-tracing settings.
    pub render: RenderSettings,
}

/// Errors of loading a cell file.
pub type CellError = crate::config::ConfigFileError;

impl Cell {
    /// The paper's cell as we model it: a box under Environment A's rig, the spotlight between
    /// the cameras, polished steel springs.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            name: "paper-cell".to_owned(),
            description:
                "Part box under the paper's Environment A, LED spotlight beside the cameras"
                    .to_owned(),
            part_box: PartBox {
                inner_size_mm: [160.0, 140.0],
                wall_height_mm: 60.0,
                wall_thickness_mm: 6.0,
                center_mm: [25.5, 0.0],
                albedo: 0.2,
            },
            light: Light {
                position_mm: [25.5, -70.0, 0.0],
                target_mm: [25.5, 0.0, 782.0],
                cone_half_angle_deg: 12.0,
                falloff_deg: 6.0,
                intensity: 1.5,
                ambient: 0.03,
            },
            steel: Steel {
                roughness: 0.22,
                f0: 0.6,
                diffuse_albedo: 0.05,
            },
            sensor: Sensor {
                exposure: 0.5,
                gamma: 2.2,
                read_noise: 1.0,
                shot_noise: 2.0,
                bloom_strength: 0.0,
                bloom_sigma_px: 3.0,
            },
            render: RenderSettings {
                segments_per_turn: 16,
                aa_samples: 3,
                aa_threshold: 16.0,
            },
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.part_box.validate().map_err(|e| e.within("part_box"))?;
        let l = &self.light;
        for (i, v) in l.position_mm.iter().chain(&l.target_mm).enumerate() {
            Check::range(
                if i < 3 {
                    "light.position_mm"
                } else {
                    "light.target_mm"
                },
                *v,
                -1e5,
                1e5,
            )?;
        }
        if l.position_mm == l.target_mm {
            return Err(FieldError {
                field: "light.target_mm".to_owned(),
                problem: "must differ from light.position_mm".to_owned(),
            });
        }
        Check::range(
            "light.cone_half_angle_deg",
            l.cone_half_angle_deg,
            0.1,
            89.0,
        )?;
        Check::range("light.falloff_deg", l.falloff_deg, 0.0, 89.0)?;
        Check::non_negative_at_most("light.intensity", l.intensity, 1e3)?;
        Check::non_negative_at_most("light.ambient", l.ambient, 1.0)?;
        Check::range("steel.roughness", self.steel.roughness, 0.005, 1.0)?;
        Check::range("steel.f0", self.steel.f0, 0.0, 1.0)?;
        Check::range("steel.diffuse_albedo", self.steel.diffuse_albedo, 0.0, 1.0)?;
        let s = &self.sensor;
        Check::positive_at_most("sensor.exposure", s.exposure, 1e3)?;
        Check::range("sensor.gamma", s.gamma, 0.2, 5.0)?;
        Check::non_negative_at_most("sensor.read_noise", s.read_noise, 255.0)?;
        Check::non_negative_at_most("sensor.shot_noise", s.shot_noise, 255.0)?;
        Check::non_negative_at_most("sensor.bloom_strength", s.bloom_strength, 100.0)?;
        Check::positive_at_most("sensor.bloom_sigma_px", s.bloom_sigma_px, 50.0)?;
        if !(4..=256).contains(&self.render.segments_per_turn) {
            return Err(FieldError {
                field: "render.segments_per_turn".to_owned(),
                problem: "must lie between 4 and 256".to_owned(),
            });
        }
        if self.render.aa_samples > 64 {
            return Err(FieldError {
                field: "render.aa_samples".to_owned(),
                problem: "must be at most 64".to_owned(),
            });
        }
        Check::non_negative("render.aa_threshold", self.render.aa_threshold)?;
        Ok(())
    }

    /// Loads and validates a cell file.
    ///
    /// # Errors
    /// [`CellError`] naming the file and field.
    pub fn load(path: &Path) -> Result<Self, CellError> {
        crate::config::load_config(path, Self::validate)
    }

    /// Saves the cell atomically as pretty JSON.
    ///
    /// # Errors
    /// [`CellError`] when invalid or not writable.
    pub fn save(&self, path: &Path) -> Result<(), CellError> {
        crate::config::save_config(self, path, Self::validate)
    }
}

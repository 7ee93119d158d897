//! Samples as measured, and their CSV file (`docs/formats.md`): what `coilpick fit --samples`
//! reads and `coilpick fit --sim --save-samples` writes.
//!
//! A measured sample is a side-highlight group seen **without** parallax correction: its
//! parallax `d_p`, direction `phi` and inclination `theta`, the height the pipeline gave its
//! axis centre, and the true height of the axis there (over the measured centre, as a
//! touch-off at it measures: an error along the axis is not the parallax's). The parallax
//! that would have given the true height follows:
//! the surface depth `f T / d_p` moved by the height error (depth and height change together
//! for a floor facing the cameras), `target = f T / (f T / d_p + height - true_height)`.

use super::ParallaxSample;
use crate::csvfile::{CsvError, read_numeric, write_numeric};
use std::path::Path;

/// One measured sample, a row of the samples file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasuredSample {
    /// Measured parallax of the group's corresponding point, px, before equation (8) (with
    /// `pose.specular_parallax` on, plus the optics' parallax error: what equation (8) corrects).
    pub disparity_px: f64,
    /// Direction of the group, degrees in [-90, 90].
    pub phi_deg: f64,
    /// Height of the axis centre above the reference plane as measured (no correction), mm.
    pub height_mm: f64,
    /// The true height of the axis over the measured centre, mm.
    pub true_height_mm: f64,
    /// The spring's estimated inclination, degrees in [0, 90] (0 when not recorded).
    pub theta_deg: f64,
    /// `f T` of the rectified rig, px mm.
    pub focal_baseline_px_mm: f64,
}

impl MeasuredSample {
    /// A sample from a detected side-highlight spring and its true height (a jig, a robot
    /// touch-off or the simulator's truth). The detection may have been made with the
    /// correction on: its height is taken back to the uncorrected parallax along the depth
    /// (`height` falls by as much as the depth of the corresponding point grows).
    #[must_use]
    pub fn from_spring(
        spring: &crate::vision::Spring,
        focal_baseline_px_mm: f64,
        true_height_mm: f64,
    ) -> Self {
        let ft = focal_baseline_px_mm;
        // With the optics' parallax model on, equation (8) corrects the modelled parallax.
        let base_px = spring.disparity_px + spring.specular_parallax_px.unwrap_or(0.0);
        let depth_shift_mm = ft / base_px - ft / spring.corrected_disparity_px;
        Self {
            disparity_px: base_px,
            phi_deg: spring.phi_deg,
            height_mm: spring.height_mm - depth_shift_mm,
            true_height_mm,
            theta_deg: spring.theta_deg,
            focal_baseline_px_mm: ft,
        }
    }

    /// The sample the fit uses: the parallax that would have given the true height.
    #[must_use]
    pub fn parallax_sample(&self) -> ParallaxSample {
        let ft = self.focal_baseline_px_mm;
        let target_depth_mm = ft / self.disparity_px + (self.height_mm - self.true_height_mm);
        ParallaxSample {
            disparity_px: self.disparity_px,
            phi_deg: self.phi_deg,
            theta_deg: self.theta_deg,
            target_disparity_px: ft / target_depth_mm,
            focal_baseline_px_mm: ft,
        }
    }
}

/// Required columns of a samples file, in the order written.
pub const SAMPLE_COLUMNS: [&str; 4] = ["disparity_px", "phi_deg", "height_mm", "true_height_mm"];

/// An optional column: `f T` per row; without it the rig's is used.
pub const FOCAL_BASELINE_COLUMN: &str = "focal_baseline_px_mm";

/// An optional column: the spring's estimated inclination, degrees; without it 0 (and the
/// tilt terms cannot be fitted).
pub const THETA_COLUMN: &str = "theta_deg";

/// Reads a samples file. `default_focal_baseline_px_mm` (the rig's `f T`) is used for rows when
/// the file has no `focal_baseline_px_mm` column, and theta is 0 without a `theta_deg` one.
///
/// # Errors
/// [`CsvError`] naming the file, line and column of a missing column, a value that is not a
/// number, or one out of range (parallax and `f T` must be positive, `phi` within
/// [-90, 90] deg, `theta` within [0, 90] deg, the implied true depth positive).
pub fn load_samples(
    path: &Path,
    default_focal_baseline_px_mm: f64,
) -> Result<Vec<MeasuredSample>, CsvError> {
    let table = read_numeric(
        path,
        &SAMPLE_COLUMNS,
        &[FOCAL_BASELINE_COLUMN, THETA_COLUMN],
    )?;
    let mut samples = Vec::with_capacity(table.rows.len());
    for row in &table.rows {
        let v = &row.required;
        let sample = MeasuredSample {
            disparity_px: v[0],
            phi_deg: v[1],
            height_mm: v[2],
            true_height_mm: v[3],
            theta_deg: row.optional[1].unwrap_or(0.0),
            focal_baseline_px_mm: row.optional[0].unwrap_or(default_focal_baseline_px_mm),
        };
        if sample.disparity_px <= 0.0 {
            return Err(table.invalid(row.line, "disparity_px", "must be positive"));
        }
        if !(-90.0..=90.0).contains(&sample.phi_deg) {
            return Err(table.invalid(row.line, "phi_deg", "must be within [-90, 90] degrees"));
        }
        if !(0.0..=90.0).contains(&sample.theta_deg) {
            return Err(table.invalid(row.line, THETA_COLUMN, "must be within [0, 90] degrees"));
        }
        if !(sample.focal_baseline_px_mm.is_finite() && sample.focal_baseline_px_mm > 0.0) {
            return Err(table.invalid(row.line, FOCAL_BASELINE_COLUMN, "must be positive"));
        }
        let target = sample.parallax_sample().target_disparity_px;
        if !(target.is_finite() && target > 0.0) {
            return Err(table.invalid(
                row.line,
                "true_height_mm",
                "puts the spring at or behind the cameras for this parallax",
            ));
        }
        samples.push(sample);
    }
    Ok(samples)
}

/// Writes a samples file (all six columns), atomically, with values that read back exactly.
///
/// # Errors
/// [`CsvError::Io`] when the file cannot be written.
pub fn save_samples(path: &Path, samples: &[MeasuredSample]) -> Result<(), CsvError> {
    let mut header = SAMPLE_COLUMNS.to_vec();
    header.extend([FOCAL_BASELINE_COLUMN, THETA_COLUMN]);
    let rows: Vec<Vec<f64>> = samples
        .iter()
        .map(|s| {
            vec![
                s.disparity_px,
                s.phi_deg,
                s.height_mm,
                s.true_height_mm,
                s.focal_baseline_px_mm,
                s.theta_deg,
            ]
        })
        .collect();
    write_numeric(path, &header, &rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_corrected_detection_gives_back_its_uncorrected_measurement() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let params =
            crate::params::Params::load(&root.join("presets/paper-spring-sim.json")).unwrap();
        assert!(params.vision.pose.apply_parallax_correction);
        // Equation (8) alone.
        assert!(!params.vision.pose.specular_parallax);
        let rig = crate::calib::StereoRig::paper_env_a();
        let (l, r) = crate::camera::load_pair(
            &root.join("assets/scenes/single-inclined/left.png"),
            &root.join("assets/scenes/single-inclined/right.png"),
        )
        .unwrap();
        let pipeline = crate::vision::Pipeline::new(&rig, params.vision.clone()).unwrap();
        let ft = pipeline.rig().focal_px * pipeline.rig().baseline_mm;
        let corrected = &pipeline.run(&l.image, &r.image).unwrap().springs[0];
        assert!((corrected.corrected_disparity_px - corrected.disparity_px).abs() > 0.1);
        // The same scene without the correction: the height from_spring recovers.
        let mut off = params;
        off.vision.pose.apply_parallax_correction = false;
        let raw = &crate::vision::Pipeline::new(&rig, off.vision)
            .unwrap()
            .run(&l.image, &r.image)
            .unwrap()
            .springs[0];
        let sample = MeasuredSample::from_spring(corrected, ft, corrected.height_mm);
        assert!((sample.disparity_px - raw.disparity_px).abs() < 1e-9);
        assert!(
            (sample.height_mm - raw.height_mm).abs() < 0.3,
            "{} vs {}",
            sample.height_mm,
            raw.height_mm
        );
        // Taking the corrected height as the truth asks for the corrected parallax.
        let target = sample.parallax_sample().target_disparity_px;
        assert!(
            (target - corrected.corrected_disparity_px).abs() < 1e-6,
            "{target}"
        );
    }

    /// With the optics model on, equation (8) corrects the measured parallax plus the optics'
    /// error: a sample must start from that sum, so that fitting `a, b, c` to it fits what the
    /// model leaves.
    #[test]
    fn with_the_optics_model_a_sample_starts_from_the_modelled_parallax() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut params =
            crate::params::Params::load(&root.join("presets/paper-spring-sim.json")).unwrap();
        // The optics model with equation (8) adding a constant only.
        params.vision.pose.specular_parallax = true;
        params.vision.pose.parallax_a_px_per_deg = 0.0;
        params.vision.pose.parallax_b = 0.0;
        params.vision.pose.parallax_c_px = 0.7;
        params.vision.pose.parallax_e_px = 0.0;
        params.vision.pose.parallax_g_px = 0.0;
        params.vision.pose.parallax_h_px = 0.0;
        let rig = crate::calib::StereoRig::paper_env_a();
        let (l, r) = crate::camera::load_pair(
            &root.join("assets/scenes/single-inclined/left.png"),
            &root.join("assets/scenes/single-inclined/right.png"),
        )
        .unwrap();
        let pipeline = crate::vision::Pipeline::new(&rig, params.vision).unwrap();
        let ft = pipeline.rig().focal_px * pipeline.rig().baseline_mm;
        let spring = &pipeline.run(&l.image, &r.image).unwrap().springs[0];
        let bias = spring.specular_parallax_px.expect("the optics model ran");
        assert!(bias.abs() > 0.05, "bias {bias}");
        // Equation (8) added exactly c to the modelled parallax.
        assert!(
            (spring.corrected_disparity_px - (spring.disparity_px + bias + 0.7)).abs() < 1e-9,
            "{spring:?}"
        );
        let sample = MeasuredSample::from_spring(spring, ft, spring.height_mm);
        assert!((sample.disparity_px - (spring.disparity_px + bias)).abs() < 1e-9);
        let target = sample.parallax_sample().target_disparity_px;
        assert!(
            (target - spring.corrected_disparity_px).abs() < 1e-6,
            "{target}"
        );
    }

    #[test]
    fn target_parallax_gives_the_true_height() {
        let ft = 4637.68 * 51.0;
        // Measured 3 mm too high: the target parallax puts the surface 3 mm deeper.
        let s = MeasuredSample {
            disparity_px: 320.0,
            phi_deg: 12.0,
            height_mm: 15.0,
            true_height_mm: 12.0,
            theta_deg: 20.0,
            focal_baseline_px_mm: ft,
        };
        let p = s.parallax_sample();
        assert!((ft / p.target_disparity_px - (ft / 320.0 + 3.0)).abs() < 1e-9);
        assert!(p.target_disparity_px < s.disparity_px);
        assert!((p.depth_error_mm([0.0; 6]) + 3.0).abs() < 1e-9);
    }

    #[test]
    fn file_round_trip_default_f_t_and_errors() {
        let dir = crate::fsutil::test_dir("fit-samples");
        let path = dir.join("s.csv");
        let samples = vec![
            MeasuredSample {
                disparity_px: 301.123_456_789,
                phi_deg: -45.5,
                height_mm: 9.87,
                true_height_mm: 9.0,
                theta_deg: 0.0,
                focal_baseline_px_mm: 236_521.68,
            },
            MeasuredSample {
                disparity_px: 330.0,
                phi_deg: 89.9,
                height_mm: 40.1,
                true_height_mm: 41.0 / 3.0,
                theta_deg: 37.25,
                focal_baseline_px_mm: 236_521.68,
            },
        ];
        save_samples(&path, &samples).unwrap();
        assert_eq!(load_samples(&path, 1.0).unwrap(), samples);

        std::fs::write(
            &path,
            "phi_deg,disparity_px,true_height_mm,height_mm\n10,300,5,6\n",
        )
        .unwrap();
        let s = load_samples(&path, 1234.0).unwrap();
        assert_eq!(s[0].focal_baseline_px_mm, 1234.0);
        assert_eq!(s[0].disparity_px, 300.0);
        assert_eq!(s[0].height_mm, 6.0);
        assert_eq!(s[0].theta_deg, 0.0);

        let err = |text: &str| {
            std::fs::write(&path, text).unwrap();
            load_samples(&path, 1e5).unwrap_err().to_string()
        };
        let msg = err("disparity_px,phi_deg,height_mm,true_height_mm\n300,10,5,5\n300,100,5,5\n");
        assert!(
            msg.contains("s.csv: line 3, column 2 (`phi_deg`)") && msg.contains("[-90, 90]"),
            "{msg}"
        );
        let msg = err("disparity_px,phi_deg,height_mm,true_height_mm\n-3,10,5,5\n");
        assert!(msg.contains("line 2, column 1 (`disparity_px`)"), "{msg}");
        let msg = err("disparity_px,phi_deg,height_mm,true_height_mm\n300,10,5,abc\n");
        assert!(msg.contains("line 2, column 4 (`true_height_mm`)"), "{msg}");
        let msg = err("disparity_px,phi_deg,height_mm\n300,10,5\n");
        assert!(msg.contains("no column `true_height_mm`"), "{msg}");
        let msg = err("disparity_px,phi_deg,height_mm,true_height_mm,theta_deg\n300,10,5,5,95\n");
        assert!(
            msg.contains("column 5 (`theta_deg`)") && msg.contains("[0, 90]"),
            "{msg}"
        );
        let msg = err("disparity_px,phi_deg,height_mm,true_height_mm\n300,10,0,1000\n");
        assert!(msg.contains("behind the cameras"), "{msg}");
    }
}

//! A fit as reported (`coilpick fit`): the fit of measured samples, its check against other
//! true heights of the same springs, its check on a samples file it never saw, and the
//! fitted coefficients written into a preset.

use super::{
    FitError, FitTerms, MeasuredSample, ParallaxCheck, ParallaxFit, check_against, check_parallax,
    fit_parallax, load_samples,
};
use crate::csvfile::CsvError;
use crate::params::{Params, ParamsError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A fit with the checks made of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The coefficients and the errors on the fitted samples.
    #[serde(flatten)]
    pub fit: ParallaxFit,
    /// The fit's errors against other true heights of the fitted springs (the simulator's
    /// truth, for a fit to touch-off heights), with leave-one-out predictions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub against_truth: Option<ParallaxCheck>,
    /// The errors the fitted coefficients leave on samples the fit never saw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<ParallaxCheck>,
}

/// Errors of checking a fit on a samples file.
#[derive(Debug, thiserror::Error)]
pub enum CheckFileError {
    /// The file could not be read or holds bad values.
    #[error(transparent)]
    Samples(#[from] CsvError),
    /// The samples could not be checked (the file has none).
    #[error("validating on {path}")]
    Check {
        /// The samples file.
        path: PathBuf,
        /// Why.
        source: FitError,
    },
}

/// Fits `samples` with `terms` and, given `truth` (the same springs, in the same order,
/// with other true heights), checks the fit against those ([`check_against`]).
///
/// # Errors
/// [`FitError`] when the samples are too few or do not vary enough, or `truth` does not
/// match them.
pub fn fit_samples(
    samples: &[MeasuredSample],
    truth: Option<&[MeasuredSample]>,
    terms: FitTerms,
) -> Result<FitReport, FitError> {
    let parallax: Vec<_> = samples
        .iter()
        .map(MeasuredSample::parallax_sample)
        .collect();
    let fit = fit_parallax(&parallax, terms)?;
    let against_truth = match truth {
        Some(truth) => {
            let truth: Vec<_> = truth.iter().map(MeasuredSample::parallax_sample).collect();
            Some(check_against(&parallax, &truth, terms)?)
        }
        None => None,
    };
    Ok(FitReport {
        fit,
        against_truth,
        validation: None,
    })
}

/// Applies `coefficients` (`a, b, c, e, g, h`) to the samples of the file at `path` and
/// measures the errors left ([`check_parallax`]); `default_focal_baseline_px_mm` as
/// [`load_samples`] takes it.
///
/// # Errors
/// [`CheckFileError`] naming the file.
pub fn check_on_file(
    coefficients: [f64; 6],
    path: &Path,
    default_focal_baseline_px_mm: f64,
) -> Result<ParallaxCheck, CheckFileError> {
    let held = load_samples(path, default_focal_baseline_px_mm)?;
    let held: Vec<_> = held.iter().map(MeasuredSample::parallax_sample).collect();
    check_parallax(coefficients, &held).map_err(|source| CheckFileError::Check {
        path: path.to_owned(),
        source,
    })
}

/// Writes the fitted coefficients into the preset file at `path` and switches the correction
/// on ([`ParallaxFit::write_into`]); a missing file is created from `base`.
///
/// # Errors
/// [`ParamsError`] when the preset cannot be read or written.
pub fn apply_to_preset(fit: &ParallaxFit, path: &Path, base: &Params) -> Result<(), ParamsError> {
    let mut preset = if path.is_file() {
        Params::load(path)?
    } else {
        base.clone()
    };
    fit.write_into(&mut preset.vision.pose);
    preset.save(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(ft: f64) -> Vec<MeasuredSample> {
        (0..12)
            .map(|i| {
                let phi = -80.0 + 15.0 * f64::from(i);
                let d = 60.0 + 0.7 * f64::from(i % 5);
                MeasuredSample {
                    disparity_px: d,
                    phi_deg: phi,
                    height_mm: 20.0,
                    // A height error that grows with phi, for the fit to take out.
                    true_height_mm: 20.0 + 0.02 * phi + 0.1 * f64::from(i % 3),
                    theta_deg: 0.0,
                    focal_baseline_px_mm: ft,
                }
            })
            .collect()
    }

    #[test]
    fn a_fit_is_checked_against_the_truth_on_a_file_and_written_into_a_preset() {
        let dir = crate::fsutil::test_dir("fit-report");
        let ft = 60.0 * 900.0;
        let fitted = samples(ft);
        let report = fit_samples(&fitted, Some(&fitted), FitTerms::default()).unwrap();
        let against = report.against_truth.unwrap();
        assert_eq!(against.samples, fitted.len());
        assert!((against.rms_corrected_mm - report.fit.rms_fitted_mm).abs() < 1e-9);
        let json = serde_json::to_value(&report).unwrap();
        assert!(json["a_px_per_deg"].is_f64() && json.get("validation").is_none());

        let file = dir.join("held.csv");
        crate::fit::save_samples(&file, &fitted).unwrap();
        let check = check_on_file(report.fit.coefficients(), &file, ft).unwrap();
        assert!((check.rms_corrected_mm - report.fit.rms_fitted_mm).abs() < 1e-9);
        let err = check_on_file(report.fit.coefficients(), &dir.join("none.csv"), ft);
        assert!(matches!(err, Err(CheckFileError::Samples(_))));

        let preset = dir.join("preset.json");
        apply_to_preset(&report.fit, &preset, &Params::paper()).unwrap();
        let pose = Params::load(&preset).unwrap().vision.pose;
        assert!(pose.apply_parallax_correction);
        assert_eq!(pose.parallax_a_px_per_deg, report.fit.a_px_per_deg);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

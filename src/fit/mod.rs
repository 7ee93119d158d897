//! Fitting the parallax correction `a, b, c` of equation (8) by linear least squares, with
//! leave-one-out errors.
//!
//! A sample is the measured parallax `d_p` and direction `phi` of a side-highlight group and the
//! parallax that would have put the spring's axis centre at its true depth. Equation (8) adds
//! `a phi + b d_p + c`, so the fit solves `target - d_p = a phi + b d_p + c`; optionally also
//! `e sin^2 phi` (beyond the paper, see `PoseConfig::parallax_e_px`).

mod samples;

pub use samples::{
    FOCAL_BASELINE_COLUMN, MeasuredSample, SAMPLE_COLUMNS, load_samples, save_samples,
};

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// One calibration sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParallaxSample {
    /// Measured parallax of the group's corresponding point, px (no correction applied).
    pub disparity_px: f64,
    /// Direction of the group, degrees in (-90, 90].
    pub phi_deg: f64,
    /// The parallax that gives the true depth, px.
    pub target_disparity_px: f64,
    /// `f T` of the rig in px mm, to express errors as depth in mm.
    pub focal_baseline_px_mm: f64,
}

impl ParallaxSample {
    /// Depth error (estimated minus true, mm) with correction `(a, b, c, e)` applied.
    #[must_use]
    pub fn depth_error_mm(&self, abce: [f64; 4]) -> f64 {
        let d = self.disparity_px
            + abce[0] * self.phi_deg
            + abce[1] * self.disparity_px
            + abce[2]
            + abce[3] * self.phi_deg.to_radians().sin().powi(2);
        self.focal_baseline_px_mm / d - self.focal_baseline_px_mm / self.target_disparity_px
    }
}

/// Errors of fitting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer samples than unknowns, or samples that do not pin them down.
    #[error("need at least 4 samples spread in phi and parallax, got {0}")]
    TooFewSamples(usize),
    /// The least-squares problem is degenerate (all samples at one phi, or one parallax).
    #[error("the samples do not vary enough in phi and parallax to fit a, b and c")]
    Degenerate,
}

/// The result of a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParallaxFit {
    /// `a`, px per degree.
    pub a_px_per_deg: f64,
    /// `b`, dimensionless.
    pub b: f64,
    /// `c`, px.
    pub c_px: f64,
    /// `e` of the `e sin^2 phi` term, px (0 when not fitted).
    pub e_px: f64,
    /// Samples used.
    pub samples: usize,
    /// RMS depth error without any correction, mm.
    pub rms_uncorrected_mm: f64,
    /// RMS depth error with the fitted correction, mm.
    pub rms_fitted_mm: f64,
    /// RMS depth error of each sample predicted by a fit without it, mm.
    pub rms_leave_one_out_mm: f64,
    /// Mean |depth error| without correction, mm.
    pub mean_abs_uncorrected_mm: f64,
    /// Mean |depth error| with the fitted correction, mm.
    pub mean_abs_fitted_mm: f64,
}

fn solve(samples: &[ParallaxSample], with_e: bool) -> Result<[f64; 4], FitError> {
    let unknowns = if with_e { 4 } else { 3 };
    if samples.len() <= unknowns {
        return Err(FitError::TooFewSamples(samples.len()));
    }
    let a = DMatrix::from_fn(samples.len(), unknowns, |i, j| match j {
        0 => samples[i].phi_deg,
        1 => samples[i].disparity_px,
        2 => 1.0,
        _ => samples[i].phi_deg.to_radians().sin().powi(2),
    });
    let y = DVector::from_fn(samples.len(), |i, _| {
        samples[i].target_disparity_px - samples[i].disparity_px
    });
    let svd = a.svd(true, true);
    let largest = svd.singular_values.max();
    if svd.singular_values.min() < 1e-9 * largest.max(1.0) {
        return Err(FitError::Degenerate);
    }
    let x = svd.solve(&y, 1e-12).map_err(|_| FitError::Degenerate)?;
    Ok([x[0], x[1], x[2], if with_e { x[3] } else { 0.0 }])
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// Fits `a, b, c` (and `e` when `with_e`) to the samples and measures the result.
///
/// # Errors
/// [`FitError`] when there are too few samples or they do not vary enough.
pub fn fit_parallax(samples: &[ParallaxSample], with_e: bool) -> Result<ParallaxFit, FitError> {
    let abc = solve(samples, with_e)?;
    let loo: Vec<f64> = (0..samples.len())
        .filter_map(|i| {
            let rest: Vec<ParallaxSample> = samples
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, s)| *s)
                .collect();
            solve(&rest, with_e)
                .ok()
                .map(|fit| samples[i].depth_error_mm(fit))
        })
        .collect();
    let mean_abs = |abc: [f64; 4]| {
        samples
            .iter()
            .map(|s| s.depth_error_mm(abc).abs())
            .sum::<f64>()
            / samples.len() as f64
    };
    Ok(ParallaxFit {
        a_px_per_deg: abc[0],
        b: abc[1],
        c_px: abc[2],
        e_px: abc[3],
        samples: samples.len(),
        rms_uncorrected_mm: rms(samples.iter().map(|s| s.depth_error_mm([0.0; 4]))),
        rms_fitted_mm: rms(samples.iter().map(|s| s.depth_error_mm(abc))),
        rms_leave_one_out_mm: rms(loo.into_iter()),
        mean_abs_uncorrected_mm: mean_abs([0.0; 4]),
        mean_abs_fitted_mm: mean_abs(abc),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_known_coefficients_from_noisy_samples() {
        let (a, b, c) = (0.02, -0.015, 4.0);
        let ft = 4637.68 * 51.0;
        let mut samples = Vec::new();
        for k in 0..60 {
            let phi = -85.0 + 170.0 * f64::from(k % 17) / 16.0;
            let d = 300.0 + f64::from(k % 7) * 6.0;
            let noise = 0.05 * ((f64::from(k) * 12.9898).sin() * 43758.5453).fract();
            samples.push(ParallaxSample {
                disparity_px: d,
                phi_deg: phi,
                target_disparity_px: d + a * phi + b * d + c + noise,
                focal_baseline_px_mm: ft,
            });
        }
        let fit = fit_parallax(&samples, false).unwrap();
        assert!((fit.a_px_per_deg - a).abs() < 2e-3, "{fit:?}");
        assert!((fit.b - b).abs() < 3e-3, "{fit:?}");
        assert!((fit.c_px - c).abs() < 1.0, "{fit:?}");
        assert!(
            fit.rms_fitted_mm < 0.1 && fit.rms_uncorrected_mm > 1.0,
            "{fit:?}"
        );
        assert!(fit.rms_leave_one_out_mm < 0.15, "{fit:?}");
    }

    #[test]
    fn the_sin2_term_captures_a_symmetric_phi_dependence() {
        let ft = 4637.68 * 51.0;
        let samples: Vec<ParallaxSample> = (0..40)
            .map(|k| {
                let phi = -88.0 + 4.4 * f64::from(k);
                let d = 300.0 + f64::from(k % 5) * 7.0;
                ParallaxSample {
                    disparity_px: d,
                    phi_deg: phi,
                    target_disparity_px: d + 1.5 * phi.to_radians().sin().powi(2) - 0.4,
                    focal_baseline_px_mm: ft,
                }
            })
            .collect();
        let linear = fit_parallax(&samples, false).unwrap();
        let with_e = fit_parallax(&samples, true).unwrap();
        assert!((with_e.e_px - 1.5).abs() < 1e-6, "{with_e:?}");
        assert!(
            with_e.rms_fitted_mm < 1e-6 && linear.rms_fitted_mm > 0.5,
            "{linear:?}"
        );
    }

    #[test]
    fn refuses_degenerate_samples() {
        let s = ParallaxSample {
            disparity_px: 300.0,
            phi_deg: 10.0,
            target_disparity_px: 301.0,
            focal_baseline_px_mm: 1e5,
        };
        assert_eq!(
            fit_parallax(&[s; 3], false).unwrap_err(),
            FitError::TooFewSamples(3)
        );
        assert_eq!(
            fit_parallax(&[s; 10], false).unwrap_err(),
            FitError::Degenerate
        );
    }
}

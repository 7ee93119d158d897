//! Fitting the parallax correction `a, b, c` of equation (8) by linear least squares, with
//! leave-one-out errors.
//!
//! A sample is the measured parallax `d_p`, direction `phi` and inclination `theta` of a
//! side-highlight group and the parallax that would have put the spring's axis at its true
//! depth. Equation (8) adds `a phi + b d_p + c`, so the fit solves
//! `target - d_p = a phi + b d_p + c`; optionally also `e sin^2 phi` and the tilt terms
//! `g sin^2 theta + h sin^2 theta sin^2 phi` (beyond the paper, see
//! `PoseConfig::parallax_e_px` and `parallax_g_px`). [`report`] fits measured samples and
//! checks the fit as `coilpick fit` reports it; [`simulate`] makes samples in the simulated
//! cell.

pub mod report;
mod samples;
pub mod simulate;

pub use report::{CheckFileError, FitReport, apply_to_preset, check_on_file, fit_samples};
pub use samples::{
    FOCAL_BASELINE_COLUMN, MeasuredSample, SAMPLE_COLUMNS, THETA_COLUMN, load_samples, save_samples,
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
    /// Estimated inclination of the spring, degrees (0 when unknown: the tilt terms cannot
    /// then be fitted).
    pub theta_deg: f64,
    /// The parallax that gives the true depth, px.
    pub target_disparity_px: f64,
    /// `f T` of the rig in px mm, to express errors as depth in mm.
    pub focal_baseline_px_mm: f64,
}

impl ParallaxSample {
    /// The regressors of the correction's terms `a, b, c, e, g, h`: the parallax added is
    /// their dot product with the coefficients.
    #[must_use]
    pub fn terms(&self) -> [f64; 6] {
        let s2_phi = self.phi_deg.to_radians().sin().powi(2);
        let s2_theta = self.theta_deg.to_radians().sin().powi(2);
        [
            self.phi_deg,
            self.disparity_px,
            1.0,
            s2_phi,
            s2_theta,
            s2_theta * s2_phi,
        ]
    }

    /// Depth error (estimated minus true, mm) with the coefficients `a, b, c, e, g, h`
    /// applied.
    #[must_use]
    pub fn depth_error_mm(&self, coefficients: [f64; 6]) -> f64 {
        let added: f64 = self
            .terms()
            .iter()
            .zip(coefficients)
            .map(|(t, k)| t * k)
            .sum();
        let d = self.disparity_px + added;
        self.focal_baseline_px_mm / d - self.focal_baseline_px_mm / self.target_disparity_px
    }
}

/// Which terms beyond the paper's `a, b, c` a fit solves for; the others stay 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FitTerms {
    /// `e sin^2 phi`.
    pub sin2_phi: bool,
    /// `g sin^2 theta` and `h sin^2 theta sin^2 phi`.
    pub tilt: bool,
}

impl FitTerms {
    /// The indices into [`ParallaxSample::terms`] that are fitted.
    fn columns(self) -> Vec<usize> {
        let mut c = vec![0, 1, 2];
        if self.sin2_phi {
            c.push(3);
        }
        if self.tilt {
            c.extend([4, 5]);
        }
        c
    }
}

/// Errors of fitting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer samples than unknowns, or samples that do not pin them down.
    #[error("need at least 4 samples spread in phi and parallax, got {0}")]
    TooFewSamples(usize),
    /// Two lists of the same springs' samples differ in length.
    #[error(
        "{fitted} fitted samples but {reference} reference heights: they must be the same springs"
    )]
    Mismatched {
        /// Samples fitted.
        fitted: usize,
        /// Reference samples.
        reference: usize,
    },
    /// The least-squares problem is degenerate (all samples at one phi, one parallax, or one
    /// theta when the tilt terms are fitted).
    #[error(
        "the samples do not vary enough in phi and parallax (and theta, for the tilt terms) to fit the correction"
    )]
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
    /// `g` of the `g sin^2 theta` term, px (0 when not fitted).
    pub g_px: f64,
    /// `h` of the `h sin^2 theta sin^2 phi` term, px (0 when not fitted).
    pub h_px: f64,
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

fn solve(samples: &[ParallaxSample], terms: FitTerms) -> Result<[f64; 6], FitError> {
    let columns = terms.columns();
    if samples.len() <= columns.len() {
        return Err(FitError::TooFewSamples(samples.len()));
    }
    let terms: Vec<[f64; 6]> = samples.iter().map(ParallaxSample::terms).collect();
    let a = DMatrix::from_fn(samples.len(), columns.len(), |i, j| terms[i][columns[j]]);
    let y = DVector::from_fn(samples.len(), |i, _| {
        samples[i].target_disparity_px - samples[i].disparity_px
    });
    let svd = a.svd(true, true);
    let largest = svd.singular_values.max();
    if svd.singular_values.min() < 1e-9 * largest.max(1.0) {
        return Err(FitError::Degenerate);
    }
    let x = svd.solve(&y, 1e-12).map_err(|_| FitError::Degenerate)?;
    let mut k = [0.0; 6];
    for (j, &c) in columns.iter().enumerate() {
        k[c] = x[j];
    }
    Ok(k)
}

impl ParallaxFit {
    /// The coefficients `a, b, c, e, g, h` (as [`ParallaxSample::depth_error_mm`] takes them).
    #[must_use]
    pub fn coefficients(&self) -> [f64; 6] {
        [
            self.a_px_per_deg,
            self.b,
            self.c_px,
            self.e_px,
            self.g_px,
            self.h_px,
        ]
    }

    /// Writes the fitted coefficients into a pose configuration and switches the correction
    /// on (terms not fitted are written as 0).
    pub fn write_into(&self, pose: &mut crate::vision::pose::PoseConfig) {
        pose.parallax_a_px_per_deg = self.a_px_per_deg;
        pose.parallax_b = self.b;
        pose.parallax_c_px = self.c_px;
        pose.parallax_e_px = self.e_px;
        pose.parallax_g_px = self.g_px;
        pose.parallax_h_px = self.h_px;
        pose.apply_parallax_correction = true;
    }
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// Fits `a, b, c` (and the extra `terms`) to the samples and measures the result.
///
/// # Errors
/// [`FitError`] when there are too few samples or they do not vary enough.
pub fn fit_parallax(samples: &[ParallaxSample], terms: FitTerms) -> Result<ParallaxFit, FitError> {
    let abc = solve(samples, terms)?;
    let loo = leave_one_out_errors_mm(samples, samples, terms);
    // `solve` succeeded, so there are samples.
    let own = check_parallax(abc, samples)?;
    Ok(ParallaxFit {
        a_px_per_deg: abc[0],
        b: abc[1],
        c_px: abc[2],
        e_px: abc[3],
        g_px: abc[4],
        h_px: abc[5],
        samples: samples.len(),
        rms_uncorrected_mm: own.rms_uncorrected_mm,
        rms_fitted_mm: own.rms_corrected_mm,
        rms_leave_one_out_mm: rms(loo.into_iter()),
        mean_abs_uncorrected_mm: own.mean_abs_uncorrected_mm,
        mean_abs_fitted_mm: own.mean_abs_corrected_mm,
    })
}

/// The depth error (mm) of each `reference[i]` under a fit of `fitted` without its sample
/// `i`: leave-one-out prediction errors measured against other heights of the same springs
/// (a fit to touch-off heights judged against the simulator's truth, say). Samples whose
/// fit without them is degenerate are left out.
fn leave_one_out_errors_mm(
    fitted: &[ParallaxSample],
    reference: &[ParallaxSample],
    terms: FitTerms,
) -> Vec<f64> {
    (0..fitted.len().min(reference.len()))
        .filter_map(|i| {
            let rest: Vec<ParallaxSample> = fitted
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, s)| *s)
                .collect();
            solve(&rest, terms)
                .ok()
                .map(|fit| reference[i].depth_error_mm(fit))
        })
        .collect()
}

/// How well a correction predicts heights it was not fitted to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParallaxCheck {
    /// Samples checked.
    pub samples: usize,
    /// RMS depth error without any correction, mm.
    pub rms_uncorrected_mm: f64,
    /// RMS depth error with the correction, mm.
    pub rms_corrected_mm: f64,
    /// Mean |depth error| without correction, mm.
    pub mean_abs_uncorrected_mm: f64,
    /// Mean |depth error| with the correction, mm.
    pub mean_abs_corrected_mm: f64,
    /// Mean depth error with the correction (estimated minus true), mm: a bias left over.
    pub mean_corrected_mm: f64,
    /// RMS, against these samples' heights, of leave-one-out predictions of a fit to other
    /// heights of the same springs (`None` when the samples are not the fitted springs).
    pub rms_leave_one_out_mm: Option<f64>,
}

/// Applies the coefficients `a, b, c, e, g, h` to `samples` it was not fitted to and
/// measures the depth errors left (a validation set, or the true heights of springs whose
/// fit used touch-off heights).
///
/// # Errors
/// [`FitError::TooFewSamples`] when `samples` is empty.
pub fn check_parallax(
    coefficients: [f64; 6],
    samples: &[ParallaxSample],
) -> Result<ParallaxCheck, FitError> {
    if samples.is_empty() {
        return Err(FitError::TooFewSamples(0));
    }
    let n = samples.len() as f64;
    let errors = |k: [f64; 6]| samples.iter().map(move |s| s.depth_error_mm(k));
    Ok(ParallaxCheck {
        samples: samples.len(),
        rms_uncorrected_mm: rms(errors([0.0; 6])),
        rms_corrected_mm: rms(errors(coefficients)),
        mean_abs_uncorrected_mm: errors([0.0; 6]).map(f64::abs).sum::<f64>() / n,
        mean_abs_corrected_mm: errors(coefficients).map(f64::abs).sum::<f64>() / n,
        mean_corrected_mm: errors(coefficients).sum::<f64>() / n,
        rms_leave_one_out_mm: None,
    })
}

/// [`check_parallax`] of a fit to `fitted` against other heights of the same springs
/// (`reference[i]` is `fitted[i]` with another true height), with the leave-one-out RMS:
/// each reference height predicted by a fit without that spring.
///
/// # Errors
/// [`FitError::Mismatched`] when the two lists differ in length; [`FitError`] when the fit
/// fails.
pub fn check_against(
    fitted: &[ParallaxSample],
    reference: &[ParallaxSample],
    terms: FitTerms,
) -> Result<ParallaxCheck, FitError> {
    if fitted.len() != reference.len() {
        return Err(FitError::Mismatched {
            fitted: fitted.len(),
            reference: reference.len(),
        });
    }
    let coefficients = solve(fitted, terms)?;
    let mut check = check_parallax(coefficients, reference)?;
    check.rms_leave_one_out_mm = Some(rms(
        leave_one_out_errors_mm(fitted, reference, terms).into_iter()
    ));
    Ok(check)
}

#[cfg(test)]
mod tests {
    use super::*;

    const E: FitTerms = FitTerms {
        sin2_phi: true,
        tilt: false,
    };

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
                theta_deg: 0.0,
                target_disparity_px: d + a * phi + b * d + c + noise,
                focal_baseline_px_mm: ft,
            });
        }
        let fit = fit_parallax(&samples, FitTerms::default()).unwrap();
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
                    theta_deg: 0.0,
                    target_disparity_px: d + 1.5 * phi.to_radians().sin().powi(2) - 0.4,
                    focal_baseline_px_mm: ft,
                }
            })
            .collect();
        let linear = fit_parallax(&samples, FitTerms::default()).unwrap();
        let with_e = fit_parallax(&samples, E).unwrap();
        assert!((with_e.e_px - 1.5).abs() < 1e-6, "{with_e:?}");
        assert!(
            with_e.rms_fitted_mm < 1e-6 && linear.rms_fitted_mm > 0.5,
            "{linear:?}"
        );
    }

    #[test]
    fn the_tilt_terms_capture_a_dependence_on_theta() {
        let ft = 4637.68 * 51.0;
        let (g, h) = (-1.2, 0.8);
        let samples: Vec<ParallaxSample> = (0..60)
            .map(|k| {
                let phi = -88.0 + 2.9 * f64::from(k);
                let theta = 60.0 * f64::from((k * 7) % 11) / 10.0;
                let d = 300.0 + f64::from(k % 5) * 7.0;
                let (s2p, s2t) = (
                    phi.to_radians().sin().powi(2),
                    theta.to_radians().sin().powi(2),
                );
                ParallaxSample {
                    disparity_px: d,
                    phi_deg: phi,
                    theta_deg: theta,
                    target_disparity_px: d + 0.5 * s2p - 0.4 + s2t * (g + h * s2p),
                    focal_baseline_px_mm: ft,
                }
            })
            .collect();
        let phi_only = fit_parallax(&samples, E).unwrap();
        let tilt = fit_parallax(
            &samples,
            FitTerms {
                sin2_phi: true,
                tilt: true,
            },
        )
        .unwrap();
        assert!(
            (tilt.g_px - g).abs() < 1e-6 && (tilt.h_px - h).abs() < 1e-6,
            "{tilt:?}"
        );
        assert!(
            tilt.rms_leave_one_out_mm < 1e-6 && phi_only.rms_fitted_mm > 0.5,
            "{phi_only:?}"
        );
        // Without a spread in theta the tilt terms are not pinned down.
        let lying: Vec<ParallaxSample> = samples
            .iter()
            .map(|s| ParallaxSample {
                theta_deg: 0.0,
                ..*s
            })
            .collect();
        assert_eq!(
            fit_parallax(
                &lying,
                FitTerms {
                    sin2_phi: false,
                    tilt: true
                }
            )
            .unwrap_err(),
            FitError::Degenerate
        );
    }

    #[test]
    fn a_fit_written_into_a_preset_corrects_as_the_fit_modelled() {
        // The model lives twice: in `ParallaxSample::terms` for the fit and in
        // `PoseConfig::corrected_disparity_tilted_px` for the pipeline. They must agree.
        let fit = ParallaxFit {
            a_px_per_deg: 0.01,
            b: -0.02,
            c_px: 3.0,
            e_px: 1.5,
            g_px: -0.7,
            h_px: 1.1,
            samples: 0,
            rms_uncorrected_mm: 0.0,
            rms_fitted_mm: 0.0,
            rms_leave_one_out_mm: 0.0,
            mean_abs_uncorrected_mm: 0.0,
            mean_abs_fitted_mm: 0.0,
        };
        let mut pose = crate::vision::pose::PoseConfig {
            apply_parallax_correction: false,
            ..Default::default()
        };
        fit.write_into(&mut pose);
        for (d, phi, theta) in [(300.0, 0.0, 0.0), (310.0, -50.0, 30.0), (295.0, 80.0, 55.0)] {
            let s = ParallaxSample {
                disparity_px: d,
                phi_deg: phi,
                theta_deg: theta,
                target_disparity_px: d,
                focal_baseline_px_mm: 1.0,
            };
            let modelled: f64 = d + s
                .terms()
                .iter()
                .zip(fit.coefficients())
                .map(|(t, k)| t * k)
                .sum::<f64>();
            let applied = pose.corrected_disparity_tilted_px(d, phi, theta);
            assert!(
                (modelled - applied).abs() < 1e-12,
                "{modelled} vs {applied}"
            );
        }
    }

    #[test]
    fn refuses_degenerate_samples() {
        let s = ParallaxSample {
            disparity_px: 300.0,
            phi_deg: 10.0,
            theta_deg: 0.0,
            target_disparity_px: 301.0,
            focal_baseline_px_mm: 1e5,
        };
        assert_eq!(
            fit_parallax(&[s; 3], FitTerms::default()).unwrap_err(),
            FitError::TooFewSamples(3)
        );
        assert_eq!(
            fit_parallax(&[s; 10], FitTerms::default()).unwrap_err(),
            FitError::Degenerate
        );
    }

    #[test]
    fn a_fit_to_biased_heights_is_judged_against_the_true_ones() {
        // True heights follow a, b, c exactly; the "touch-off" heights of the same springs
        // read 0.7 mm low plus noise. The check against the truth sees the bias the fit took
        // in, and its leave-one-out error is at least that bias.
        let ft = 4637.68 * 51.0;
        let (a, b, c) = (0.02, -0.015, 4.0);
        let mut truth = Vec::new();
        let mut touched = Vec::new();
        for k in 0..50 {
            let phi = -85.0 + 170.0 * f64::from(k % 13) / 12.0;
            let d = 300.0 + f64::from(k % 7) * 6.0;
            let target = d + a * phi + b * d + c;
            let s = ParallaxSample {
                disparity_px: d,
                phi_deg: phi,
                theta_deg: 0.0,
                target_disparity_px: target,
                focal_baseline_px_mm: ft,
            };
            truth.push(s);
            let true_depth = ft / target;
            let noise = 0.2 * (((f64::from(k) * 12.9898).sin() * 43758.5453).fract() - 0.5);
            // 0.7 mm lower is 0.7 mm deeper.
            let touched_depth = true_depth + 0.7 + noise;
            touched.push(ParallaxSample {
                target_disparity_px: ft / touched_depth,
                ..s
            });
        }
        let check = check_against(&touched, &truth, FitTerms::default()).unwrap();
        assert_eq!(check.samples, 50);
        assert!(
            (check.mean_corrected_mm - 0.7).abs() < 0.1,
            "deeper by the bias: {check:?}"
        );
        let loo = check.rms_leave_one_out_mm.unwrap();
        assert!((0.6..0.9).contains(&loo), "{check:?}");
        // The exact coefficients leave nothing against the truth.
        let exact = check_parallax([a, b, c, 0.0, 0.0, 0.0], &truth).unwrap();
        assert!(exact.rms_corrected_mm < 1e-9 && exact.rms_uncorrected_mm > 1.0);
        assert_eq!(exact.rms_leave_one_out_mm, None);
        assert_eq!(
            check_against(&touched[1..], &truth, FitTerms::default()).unwrap_err(),
            FitError::Mismatched {
                fitted: 49,
                reference: 50
            }
        );
        assert!(check_parallax([a, b, c, 0.0, 0.0, 0.0], &[]).is_err());
    }
}

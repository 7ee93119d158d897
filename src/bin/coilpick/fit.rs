//! `coilpick fit`: the parallax correction of equation (8) fitted to samples of the simulated
//! cell or to measured ones.

use crate::output::write_stdout;
use crate::setup::{RigArgs, load_cell, load_rig_and_params};
use anyhow::Result;
use clap::Args;
use coilpick::fit::simulate::{Heights, SimulatedSamples, Simulation};
use coilpick::fit::{FitReport, FitTerms, ParallaxCheck};
use std::path::PathBuf;

/// `coilpick fit`.
#[derive(Args)]
pub struct FitArgs {
    /// Number of isolated springs to render (random heights, angles and positions: every other
    /// one nearly lying, theta below 8 deg, the rest inclined by 10 to 60 deg: steeper ones scatter
    /// by millimetres, not along a curve the terms can follow).
    #[arg(long, required_unless_present = "samples", conflicts_with = "samples")]
    sim: Option<usize>,
    /// Fit measured samples from a CSV file instead (docs/formats.md).
    #[arg(long, value_name = "FILE.csv")]
    samples: Option<PathBuf>,
    /// Write the simulated samples to a CSV file (readable by --samples).
    #[arg(long, value_name = "FILE.csv", requires = "sim")]
    save_samples: Option<PathBuf>,
    /// Seed of the first spring.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the fitted a, b, c into this preset file (created from the paper's if missing).
    #[arg(long, value_name = "PRESET")]
    apply: Option<PathBuf>,
    /// Also fit the e sin^2(phi) term (beyond the paper's equation (8)).
    #[arg(long)]
    with_e: bool,
    /// Also fit the tilt terms g sin^2(theta) + h sin^2(theta) sin^2(phi) (beyond the paper;
    /// the samples need a spread of theta, and a samples file a theta_deg column).
    #[arg(long)]
    with_theta: bool,
    /// With --sim: take each true height from a simulated robot touch-off instead of the
    /// simulator's truth: the arm's closed gripper, its fingertips' face tilted parallel to
    /// the detected axis, moves in, guarded, onto the detected centre and stops on the turns'
    /// tops; the axis lies a coil radius behind the face. The fit is then also judged
    /// against the simulator's truth.
    #[arg(long, requires = "sim")]
    touch_off: bool,
    /// Apply the fitted coefficients to the samples of another CSV file (a validation set the
    /// fit never saw, e.g. saved with --save-samples from another seed) and report the errors
    /// left there.
    #[arg(long, value_name = "FILE.csv")]
    validate: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    rig: RigArgs,
    /// Cell file; default: the paper's cell.
    #[arg(long)]
    cell: Option<PathBuf>,
}

/// Runs `coilpick fit`.
pub fn run(args: &FitArgs) -> Result<()> {
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = load_cell(args.cell.as_ref())?;
    let simulation = Simulation::new(&rig, &params, &cell)?;
    let focal_baseline = simulation.focal_baseline_px_mm();
    let simulated = match &args.samples {
        Some(path) => SimulatedSamples {
            samples: coilpick::fit::load_samples(path, focal_baseline)?,
            ..SimulatedSamples::default()
        },
        None => {
            let heights = if args.touch_off {
                Heights::TouchOff
            } else {
                Heights::Truth
            };
            simulation.samples(args.sim.unwrap_or(0), args.seed, heights)?
        }
    };
    if args.touch_off {
        eprintln!("coilpick fit: {}", simulated.touch_offs.summary());
    }
    if let Some(path) = &args.save_samples {
        coilpick::fit::save_samples(path, &simulated.samples)?;
    }
    let terms = FitTerms {
        sin2_phi: args.with_e,
        tilt: args.with_theta,
    };
    let truth = args.touch_off.then_some(simulated.truth.as_slice());
    let mut report = coilpick::fit::fit_samples(&simulated.samples, truth, terms)?;
    if let Some(path) = &args.validate {
        let coefficients = report.fit.coefficients();
        report.validation = Some(coilpick::fit::check_on_file(
            coefficients,
            path,
            focal_baseline,
        )?);
    }
    if let Some(path) = &args.apply {
        coilpick::fit::apply_to_preset(&report.fit, path, &params)?;
    }
    if args.json {
        return write_stdout(&serde_json::to_string_pretty(&report)?);
    }
    write_stdout(&text(args, &report))
}

/// The report as text: the coefficients, the errors on the fitted samples, against the
/// truth, on the validation file.
fn text(args: &FitArgs, report: &FitReport) -> String {
    let fit = &report.fit;
    let mut extra = String::new();
    if let Some(c) = &report.against_truth {
        extra.push_str(&format!(
            "\nagainst the simulator's truth (the fit saw only touch-offs): {}",
            errors_left(c)
        ));
    }
    if let (Some(c), Some(path)) = (&report.validation, &args.validate) {
        extra.push_str(&format!(
            "\nvalidation on {} samples in {}: {}",
            c.samples,
            path.display(),
            errors_left(c)
        ));
    }
    if let Some(p) = &args.apply {
        extra.push_str(&format!("\nwritten into {}", p.display()));
    }
    format!(
        "a = {:.4e} px/deg, b = {:.4e}, c = {:.3} px, e = {:.3} px, g = {:.3} px, h = {:.3} px from {}\n\
         depth error RMS: {:.2} mm uncorrected, {:.2} mm fitted, {:.2} mm held out (leave-one-out)\n\
         mean |depth error|: {:.2} mm uncorrected, {:.2} mm fitted{extra}",
        fit.a_px_per_deg,
        fit.b,
        fit.c_px,
        fit.e_px,
        fit.g_px,
        fit.h_px,
        match &args.samples {
            Some(path) => format!("{} samples in {}", fit.samples, path.display()),
            None => format!("{} of {} springs", fit.samples, args.sim.unwrap_or(0)),
        },
        fit.rms_uncorrected_mm,
        fit.rms_fitted_mm,
        fit.rms_leave_one_out_mm,
        fit.mean_abs_uncorrected_mm,
        fit.mean_abs_fitted_mm,
    )
}

/// The errors a check found, on one line.
fn errors_left(c: &ParallaxCheck) -> String {
    format!(
        "RMS {:.2} mm uncorrected, {:.2} mm corrected{}; mean |error| {:.2} -> {:.2} mm, \
         bias {:+.2} mm",
        c.rms_uncorrected_mm,
        c.rms_corrected_mm,
        c.rms_leave_one_out_mm
            .map_or(String::new(), |h| format!(", {h:.2} mm held out")),
        c.mean_abs_uncorrected_mm,
        c.mean_abs_corrected_mm,
        c.mean_corrected_mm
    )
}

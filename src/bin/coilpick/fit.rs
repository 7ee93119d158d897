//! `coilpick fit`: the parallax correction of equation (8) fitted to samples of the simulated
//! cell or to measured ones.

use crate::output::write_stdout;
use crate::setup::{RigArgs, load_cell, load_rig_and_params};
use anyhow::{Context, Result};
use clap::Args;
use coilpick::params::Params;
use coilpick::vision::Pipeline;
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
    use coilpick::fit::{MeasuredSample, fit_parallax};
    use coilpick::sim::scene;
    use rand::{Rng, SeedableRng};
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = load_cell(args.cell.as_ref())?;
    let mut uncorrected = params.clone();
    uncorrected.vision.pose.apply_parallax_correction = false;
    let pipeline = Pipeline::new(&rig, uncorrected.vision)?;
    let rect = pipeline.rig();
    let focal_baseline = rect.focal_px * rect.baseline_mm;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(args.seed);
    let mut samples = match &args.samples {
        Some(path) => coilpick::fit::load_samples(path, focal_baseline)?,
        None => Vec::new(),
    };
    let sim_count = args.sim.unwrap_or(0);
    let cell_frame = coilpick::workcell::CellFrame::new(&rig, &cell.part_box);
    let mut touch_errors: Vec<f64> = Vec::new();
    let mut touch_misses = std::collections::BTreeMap::new();
    // With --touch-off: the same samples with the simulator's truth, to judge the fit by.
    let mut truth_samples: Vec<MeasuredSample> = Vec::new();
    for k in 0..sim_count {
        let theta: f64 = if k % 2 == 0 {
            rng.random_range(0.0..8.0)
        } else {
            rng.random_range(10.0..60.0)
        };
        let phi: f64 = rng.random_range(-90.0..90.0);
        let lift: f64 = rng.random_range(0.0..40.0);
        let [x, y] = scene::random_position(&cell, &params.vision.spring, &mut rng, 12.0);
        let seed = args.seed.wrapping_add(k as u64);
        let (pose, blocks) = scene::single_raised(
            &rig,
            &cell,
            &params.vision.spring,
            [x, y],
            theta,
            phi,
            scene::random_spin(seed),
            lift,
        );
        let r = scene::render_scene(
            &rig,
            &cell,
            &params.vision.spring,
            &[pose],
            &blocks,
            "single",
            seed,
        )?;
        let truth = &r.truth.springs[0];
        let detections = pipeline.run(&r.left, &r.right)?;
        let nearest = detections
            .springs
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == coilpick::vision::SpringKind::Side)
            .map(|(i, s)| {
                let e =
                    nalgebra::Vector3::from(s.center_mm) - nalgebra::Vector3::from(truth.center_mm);
                (e.norm(), i, s)
            })
            .filter(|(d, _, _)| *d <= coilpick::eval::MATCH_RADIUS_MM)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((_, i, s)) = nearest else { continue };
        // The correction moves the highlights' depth; where along its axis the centre
        // landed is another error (the silhouette ends'). So the truth is the true axis'
        // height over the detected centre, as a touch-off there would measure it.
        let truth_height_mm =
            coilpick::eval::axis_height_over_mm(truth, s.center_mm, rect.reference_plane.normal);
        let measured = |true_height_mm| MeasuredSample {
            disparity_px: s.disparity_px,
            phi_deg: s.phi_deg,
            height_mm: s.height_mm,
            true_height_mm,
            theta_deg: s.theta_deg,
            focal_baseline_px_mm: focal_baseline,
        };
        if args.touch_off {
            let targets = coilpick::pick::targets::targets_in_cell(&detections, rect, &cell_frame);
            let arm = coilpick::sim::pick_cell::SimPickCell::new(
                &rig,
                &cell,
                &params.vision.spring,
                &params.gripper,
                vec![pose],
            );
            let Some(target) = targets.get(i) else {
                continue;
            };
            let h = match arm.touch_off_axis_height_mm(target) {
                Ok(h) => h,
                Err(miss) => {
                    *touch_misses.entry(miss.to_string()).or_insert(0usize) += 1;
                    continue;
                }
            };
            touch_errors.push(h - truth_height_mm);
            samples.push(measured(h));
            truth_samples.push(measured(truth_height_mm));
        } else {
            samples.push(measured(truth_height_mm));
        }
    }
    if args.touch_off {
        let n = touch_errors.len().max(1) as f64;
        let mean = touch_errors.iter().sum::<f64>() / n;
        let mean_abs = touch_errors.iter().map(|e| e.abs()).sum::<f64>() / n;
        let missed: Vec<String> = touch_misses
            .iter()
            .map(|(why, n)| format!("{n} where {why}"))
            .collect();
        eprintln!(
            "coilpick fit: {} touch-offs ({}): touched height minus truth {mean:+.2} mm mean, \
             {mean_abs:.2} mm mean absolute",
            touch_errors.len(),
            if missed.is_empty() {
                "every one stopped on its spring".to_owned()
            } else {
                format!("left out: {}", missed.join(", "))
            }
        );
    }
    if let Some(path) = &args.save_samples {
        coilpick::fit::save_samples(path, &samples)?;
    }
    let parallax: Vec<_> = samples
        .iter()
        .map(MeasuredSample::parallax_sample)
        .collect();
    let terms = coilpick::fit::FitTerms {
        sin2_phi: args.with_e,
        tilt: args.with_theta,
    };
    let fit = fit_parallax(&parallax, terms)?;
    let against_truth = if args.touch_off {
        let truth: Vec<_> = truth_samples
            .iter()
            .map(MeasuredSample::parallax_sample)
            .collect();
        Some(coilpick::fit::check_against(&parallax, &truth, terms)?)
    } else {
        None
    };
    let validation = match &args.validate {
        Some(path) => {
            let held = coilpick::fit::load_samples(path, focal_baseline)?;
            let held: Vec<_> = held.iter().map(MeasuredSample::parallax_sample).collect();
            Some(
                coilpick::fit::check_parallax(fit.coefficients(), &held)
                    .with_context(|| format!("validating on {}", path.display()))?,
            )
        }
        None => None,
    };
    if let Some(path) = &args.apply {
        let mut preset = if path.is_file() {
            Params::load(path)?
        } else {
            params.clone()
        };
        fit.write_into(&mut preset.vision.pose);
        preset.save(path)?;
    }
    if args.json {
        #[derive(serde::Serialize)]
        struct Report<'a> {
            #[serde(flatten)]
            fit: &'a coilpick::fit::ParallaxFit,
            #[serde(skip_serializing_if = "Option::is_none")]
            against_truth: Option<coilpick::fit::ParallaxCheck>,
            #[serde(skip_serializing_if = "Option::is_none")]
            validation: Option<coilpick::fit::ParallaxCheck>,
        }
        let report = Report {
            fit: &fit,
            against_truth,
            validation,
        };
        return write_stdout(&serde_json::to_string_pretty(&report)?);
    }
    let errors_left = |c: &coilpick::fit::ParallaxCheck| {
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
    };
    let mut extra = String::new();
    if let Some(c) = &against_truth {
        extra.push_str(&format!(
            "\nagainst the simulator's truth (the fit saw only touch-offs): {}",
            errors_left(c)
        ));
    }
    if let (Some(c), Some(path)) = (&validation, &args.validate) {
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
    write_stdout(&format!(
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
            None => format!("{} of {sim_count} springs", fit.samples),
        },
        fit.rms_uncorrected_mm,
        fit.rms_fitted_mm,
        fit.rms_leave_one_out_mm,
        fit.mean_abs_uncorrected_mm,
        fit.mean_abs_fitted_mm,
    ))
}

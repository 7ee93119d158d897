//! `coilpick fit`: the parallax correction of equation (8) fitted to samples of the simulated
//! cell or to measured ones.
//!
//! The simulated samples are collected here: isolated springs rendered at random heights,
//! angles and positions, detected without the correction, each with the true height of its
//! axis over the detected centre, from the simulator's truth or from a simulated touch-off.
//! (That needs `eval`'s matching and `pick`'s targets, which `fit` may not import.)

use crate::output::write_stdout;
use crate::setup::{RigArgs, load_cell, load_rig_and_params};
use anyhow::Result;
use clap::Args;
use coilpick::calib::StereoRig;
use coilpick::fit::{FitReport, FitTerms, MeasuredSample, ParallaxCheck};
use coilpick::params::Params;
use coilpick::sim::Cell;
use coilpick::sim::pick_cell::{SimPickCell, TouchOffMiss};
use coilpick::sim::render::{Cuboid, SpringPose};
use coilpick::sim::scene;
use coilpick::vision::{Detections, Pipeline, SpringKind};
use coilpick::workcell::CellFrame;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::PathBuf;

/// Every other simulated spring lies nearly flat: theta drawn from this range, degrees.
const NEARLY_LYING_THETA_DEG: Range<f64> = 0.0..8.0;
/// The others are inclined: theta drawn from this range, degrees (steeper ones scatter by
/// millimetres, not along a curve the terms can follow).
const INCLINED_THETA_DEG: Range<f64> = 10.0..60.0;
/// Directions of the simulated springs, degrees.
const PHI_DEG: Range<f64> = -90.0..90.0;
/// Heights the simulated springs are raised by over the floor, mm.
const LIFT_MM: Range<f64> = 0.0..40.0;
/// The simulated springs lie at least this far from the walls beyond half their length, mm.
const WALL_MARGIN_MM: f64 = 12.0;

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
    let mut uncorrected = params.clone();
    uncorrected.vision.pose.apply_parallax_correction = false;
    let pipeline = Pipeline::new(&rig, uncorrected.vision)?;
    let rect = pipeline.rig();
    let focal_baseline = rect.focal_px * rect.baseline_mm;
    let simulated = match &args.samples {
        Some(path) => Simulated {
            samples: coilpick::fit::load_samples(path, focal_baseline)?,
            ..Simulated::default()
        },
        None => {
            let sim = SimCell {
                rig: &rig,
                cell: &cell,
                params: &params,
                pipeline: &pipeline,
                frame: CellFrame::new(&rig, &cell.part_box),
            };
            sim.samples(args.sim.unwrap_or(0), args.seed, args.touch_off)?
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

/// The samples a fit is made of.
#[derive(Default)]
struct Simulated {
    /// The samples fitted.
    samples: Vec<MeasuredSample>,
    /// With touch-off heights: the same springs with the simulator's truth.
    truth: Vec<MeasuredSample>,
    /// With touch-off heights: how the touch-offs went.
    touch_offs: TouchOffs,
}

/// How the touch-offs of a simulation went.
#[derive(Default)]
struct TouchOffs {
    /// Touched height minus the true axis height, mm, one per touch-off that stopped on its
    /// spring.
    errors_mm: Vec<f64>,
    /// The touch-offs left out, counted by why.
    missed: BTreeMap<String, usize>,
}

impl TouchOffs {
    /// One line: how many touch-offs, which were left out and their mean error.
    fn summary(&self) -> String {
        let n = self.errors_mm.len().max(1) as f64;
        let mean = self.errors_mm.iter().sum::<f64>() / n;
        let mean_abs = self.errors_mm.iter().map(|e| e.abs()).sum::<f64>() / n;
        let missed: Vec<String> = self
            .missed
            .iter()
            .map(|(why, n)| format!("{n} where {why}"))
            .collect();
        format!(
            "{} touch-offs ({}): touched height minus truth {mean:+.2} mm mean, \
             {mean_abs:.2} mm mean absolute",
            self.errors_mm.len(),
            if missed.is_empty() {
                "every one stopped on its spring".to_owned()
            } else {
                format!("left out: {}", missed.join(", "))
            }
        )
    }
}

/// A simulated spring found by the pipeline.
struct Found {
    /// Everything detected in its scene.
    detections: Detections,
    /// The detection that is the spring.
    index: usize,
    /// Its sample, with the simulator's true height.
    sample: MeasuredSample,
}

/// The simulated cell as the fit samples it.
struct SimCell<'a> {
    rig: &'a StereoRig,
    cell: &'a Cell,
    params: &'a Params,
    /// The pipeline without the parallax correction.
    pipeline: &'a Pipeline,
    frame: CellFrame,
}

impl SimCell<'_> {
    /// Samples of `count` isolated springs, spring k with seed `seed + k`; their true
    /// heights from the simulator's truth, or with `touch_off` from a simulated touch-off.
    /// Springs the pipeline does not find, and touch-offs that do not stop on their spring,
    /// give no sample.
    fn samples(&self, count: usize, seed: u64, touch_off: bool) -> Result<Simulated> {
        let spec = &self.params.vision.spring;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut out = Simulated::default();
        for k in 0..count {
            let theta: f64 = if k % 2 == 0 {
                rng.random_range(NEARLY_LYING_THETA_DEG)
            } else {
                rng.random_range(INCLINED_THETA_DEG)
            };
            let phi: f64 = rng.random_range(PHI_DEG);
            let lift: f64 = rng.random_range(LIFT_MM);
            let at = scene::random_position(self.cell, spec, &mut rng, WALL_MARGIN_MM);
            let seed = seed.wrapping_add(k as u64);
            let spin = scene::random_spin(seed);
            let (pose, blocks) =
                scene::single_raised(self.rig, self.cell, spec, at, theta, phi, spin, lift);
            let Some(found) = self.find(pose, &blocks, seed)? else {
                continue;
            };
            if !touch_off {
                out.samples.push(found.sample);
                continue;
            }
            match self.touch_off(&found.detections, found.index, pose) {
                None => {}
                Some(Err(miss)) => {
                    *out.touch_offs.missed.entry(miss.to_string()).or_insert(0) += 1;
                }
                Some(Ok(h)) => {
                    let truth = found.sample;
                    out.touch_offs.errors_mm.push(h - truth.true_height_mm);
                    out.samples.push(MeasuredSample {
                        true_height_mm: h,
                        ..truth
                    });
                    out.truth.push(truth);
                }
            }
        }
        Ok(out)
    }

    /// Renders the spring at `pose` alone (with `blocks` under it), detects it and finds it:
    /// the side detection nearest its true centre, within the match radius. Its true height
    /// is the true axis' height over the detected centre, as a touch-off there would measure
    /// it: the correction moves the highlights' depth, and where along its axis the centre
    /// landed is another error (the silhouette ends').
    fn find(&self, pose: SpringPose, blocks: &[Cuboid], seed: u64) -> Result<Option<Found>> {
        let spec = &self.params.vision.spring;
        let r = scene::render_scene(self.rig, self.cell, spec, &[pose], blocks, "single", seed)?;
        let Some(truth) = r.truth.springs.first() else {
            return Ok(None);
        };
        let detections = self.pipeline.run(&r.left, &r.right)?;
        let rect = self.pipeline.rig();
        let nearest = detections
            .springs
            .iter()
            .enumerate()
            .filter(|(_, s)| s.kind == SpringKind::Side)
            .map(|(i, s)| {
                let e =
                    nalgebra::Vector3::from(s.center_mm) - nalgebra::Vector3::from(truth.center_mm);
                (e.norm(), i, s)
            })
            .filter(|(d, _, _)| *d <= coilpick::eval::MATCH_RADIUS_MM)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((_, index, s)) = nearest else {
            return Ok(None);
        };
        let sample = MeasuredSample {
            disparity_px: s.disparity_px,
            phi_deg: s.phi_deg,
            height_mm: s.height_mm,
            true_height_mm: coilpick::eval::axis_height_over_mm(
                truth,
                s.center_mm,
                rect.reference_plane.normal,
            ),
            theta_deg: s.theta_deg,
            focal_baseline_px_mm: rect.focal_px * rect.baseline_mm,
        };
        Ok(Some(Found {
            detections,
            index,
            sample,
        }))
    }

    /// A touch-off on detection `index` of `detections`, the spring at `pose` alone in the
    /// cell: the closed gripper moves in, guarded, onto the detected centre; the height of the
    /// axis it found, or why it did not stop on the spring (`None`: no target for the
    /// detection).
    fn touch_off(
        &self,
        detections: &Detections,
        index: usize,
        pose: SpringPose,
    ) -> Option<Result<f64, TouchOffMiss>> {
        let targets =
            coilpick::pick::targets::targets_in_cell(detections, self.pipeline.rig(), &self.frame);
        let spec = &self.params.vision.spring;
        let arm = SimPickCell::new(self.rig, self.cell, spec, &self.params.gripper, vec![pose]);
        let target = targets.get(index)?;
        Some(arm.touch_off_axis_height_mm(target))
    }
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

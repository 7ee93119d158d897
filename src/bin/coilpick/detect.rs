//! `coilpick detect` (detection JSON, optional overlay) and `coilpick demo` (the bundled
//! sample pair, as a table, judged against its truth).

use crate::output::write_stdout;
use crate::setup::{RigArgs, load_rig_and_params};
use anyhow::{Context, Result, bail};
use clap::Args;
use coilpick::vision::{Detections, Pipeline, PipelineOutput};
use image::GrayImage;
use std::path::{Path, PathBuf};

/// `coilpick detect`.
#[derive(Args)]
pub struct DetectArgs {
    /// Left image (with --live: the left camera's serial, GenICam id or IP address).
    #[arg(long)]
    left: Option<String>,
    /// Right image (with --live: the right camera's serial, GenICam id or IP address).
    #[arg(long)]
    right: Option<String>,
    /// Capture the pair from two GenICam cameras instead of reading files.
    #[cfg(feature = "genicam")]
    #[arg(long)]
    live: bool,
    #[cfg(feature = "genicam")]
    #[command(flatten, next_help_heading = "Live cameras (with --live)")]
    camera: crate::cameras::CameraArgs,
    #[command(flatten)]
    rig: RigArgs,
    /// Also write both images side by side with the results drawn.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Print the JSON on one line.
    #[arg(long)]
    compact: bool,
}

fn run_detection(left: &Path, right: &Path, rig_args: &RigArgs) -> Result<PipelineOutput> {
    let (l, r) = coilpick::camera::load_pair(left, right)?;
    for note in l.conversions.iter().chain(&r.conversions) {
        eprintln!("coilpick: note: {note}");
    }
    detect_pair(&l.image, &r.image, rig_args)
        .with_context(|| format!("{} / {}", left.display(), right.display()))
}

fn detect_pair(left: &GrayImage, right: &GrayImage, rig_args: &RigArgs) -> Result<PipelineOutput> {
    let (rig, params) = load_rig_and_params(rig_args)?;
    let pipeline = Pipeline::new(&rig, params.vision)?;
    Ok(pipeline.run_full(left, right)?)
}

/// The pair `detect` works on: captured live, or the two files.
fn detect_args_output(args: &DetectArgs) -> Result<PipelineOutput> {
    #[cfg(feature = "genicam")]
    if args.live {
        let (l, r) =
            crate::cameras::capture_one(args.left.as_deref(), args.right.as_deref(), &args.camera)?;
        return detect_pair(&l, &r, &args.rig).context("the live pair");
    }
    let (Some(left), Some(right)) = (&args.left, &args.right) else {
        bail!("give the pair: --left L.png --right R.png (or --live with two cameras)");
    };
    run_detection(Path::new(left), Path::new(right), &args.rig)
}

fn write_overlay(output: &PipelineOutput, path: &Path) -> Result<()> {
    let image = coilpick::overlay::render(output)?;
    coilpick::fsutil::write_image_atomically(path, &image)
        .with_context(|| format!("{}: cannot write overlay", path.display()))?;
    Ok(())
}

/// Runs `coilpick detect`.
pub fn run(args: &DetectArgs) -> Result<()> {
    let output = detect_args_output(args)?;
    if let Some(path) = &args.overlay {
        write_overlay(&output, path)?;
    }
    let json = if args.compact {
        serde_json::to_string(&output.detections)?
    } else {
        serde_json::to_string_pretty(&output.detections)?
    };
    write_stdout(&json)
}

fn table(detections: &Detections) -> String {
    let mut s = format!(
        "{:>3}  {:<8} {:<10} {:>8} {:>8} {:>8} {:>8} {:>6} {:>6} {:>5}\n",
        "id", "kind", "method", "x_mm", "y_mm", "z_mm", "h_mm", "theta", "phi", "conf"
    );
    for sp in &detections.springs {
        s.push_str(&format!(
            "{:>3}  {:<8} {:<10} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>6.1} {:>6.1} {:>5.2}\n",
            sp.id,
            match sp.kind {
                coilpick::vision::SpringKind::Side => "side",
                coilpick::vision::SpringKind::EndFace => "end_face",
            },
            sp.method,
            sp.center_mm[0],
            sp.center_mm[1],
            sp.center_mm[2],
            sp.height_mm,
            sp.theta_deg,
            sp.phi_deg,
            sp.confidence
        ));
    }
    let t = &detections.timings_ms;
    s.push_str(&format!(
        "{} springs in {:.1} ms (rectify {:.1}, highlights {:.1}, grouping {:.1}, stereo {:.1}, pose {:.1})",
        detections.springs.len(),
        t.total,
        t.rectify,
        t.highlights,
        t.grouping,
        t.stereo,
        t.pose
    ));
    s
}

fn sample_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sample")
}

/// Runs `coilpick demo`.
pub fn demo() -> Result<()> {
    let dir = sample_dir();
    let (left, right) = (dir.join("left.png"), dir.join("right.png"));
    if !left.is_file() || !right.is_file() {
        bail!("the bundled sample pair is missing from {}", dir.display());
    }
    // The sample is a scene of the simulated cell: use the preset fitted to it, and judge the
    // result against the scene's truth.
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring-sim.json");
    let rig_args = RigArgs {
        calib: None,
        preset: preset.is_file().then_some(preset.clone()),
    };
    let output = run_detection(&left, &right, &rig_args)?;
    write_stdout(&format!(
        "coilpick demo: detect on the bundled sample pair (a rendered 45-spring pile of the simulated cell)\n  {}\n  {}\n  preset {}\n",
        left.display(),
        right.display(),
        preset.display()
    ))?;
    write_stdout(&table(&output.detections))?;
    let truth_path = dir.join("truth.json");
    if let Ok(text) = std::fs::read_to_string(&truth_path) {
        let truth: coilpick::sim::scene::Truth = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a truth file", truth_path.display()))?;
        let rect = coilpick::calib::RectifiedRig::new(&truth.rig)?;
        let score = coilpick::eval::score(
            &output.detections,
            &truth.springs,
            rect.reference_plane.normal,
        );
        let summary = coilpick::eval::Summary::of(std::slice::from_ref(&score));
        write_stdout(&format!(
            "against the scene's truth: {} of {} pickable springs found, precision {}, mean |dH| {}",
            score.pickable_found,
            score.pickable_count,
            summary
                .precision
                .map_or_else(|| "n/a".to_owned(), |p| format!("{:.0} %", 100.0 * p)),
            summary
                .mean_abs_height_mm
                .map_or_else(|| "n/a".to_owned(), |h| format!("{h:.2} mm"))
        ))?;
    }
    let overlay = std::env::temp_dir().join("coilpick-demo-overlay.png");
    write_overlay(&output, &overlay)?;
    write_stdout(&format!("overlay written to {}", overlay.display()))
}

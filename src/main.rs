//! The `coilpick` command line: detection, calibration import, drawn scenes and the demo.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use coilpick::calib::{self, StereoRig};
use coilpick::params::Params;
use coilpick::sim::sketch;
use coilpick::vision::{Detections, Pipeline, PipelineOutput};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod cmd_calib;
mod cmd_robot;
mod cmd_trial;

/// Stereo-vision recognition and picking of coil springs (see README.md).
#[derive(Parser)]
#[command(name = "coilpick", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Detect springs in a stereo pair and print the detection JSON on stdout.
    Detect(DetectArgs),
    /// Calibration files: import from OpenCV, show, fit the robot's pose.
    #[command(subcommand)]
    Calib(CalibCommand),
    /// Calibrate the stereo rig from chessboard pairs (leftNN / rightNN images).
    Calibrate(cmd_calib::CalibrateArgs),
    /// Draw a schematic scene of springs at known poses (for tests; not the physical renderer).
    Sketch(SketchArgs),
    /// Render a scene of the simulated cell: left.png, right.png and truth.json.
    Sim(SimArgs),
    /// Judge detection on simulated scenes: recall, precision, position and angle errors.
    Eval(EvalArgs),
    /// Fit the parallax correction a, b, c of equation (8) to samples of the simulated cell.
    Fit(FitArgs),
    /// The paper's bin-picking experiment in the simulated cell: detect, plan, pick, repeat.
    Trial(cmd_trial::TrialArgs),
    /// Run detection on the bundled sample pair and print the springs found.
    Demo,
    /// Open the workbench (the default without a command).
    Gui(GuiArgs),
    /// Emulate a MELFA controller (R3 protocol over TCP) with the simulated arm.
    RobotEmu(cmd_robot::RobotEmuArgs),
    /// Write the built-in calibration and preset (the paper's) to files, to start editing from.
    Defaults {
        /// Output calibration file.
        #[arg(long, default_value = "calib/paper-env-a.json")]
        calib: PathBuf,
        /// Output preset file.
        #[arg(long, default_value = "presets/paper-spring.json")]
        preset: PathBuf,
        /// Output cell file of the simulated cell.
        #[arg(long, default_value = "cells/paper-cell.json")]
        cell: PathBuf,
    },
}

/// The workbench's renderer on the command line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
enum RendererArg {
    /// OpenGL (glow).
    #[default]
    Glow,
    /// wgpu.
    Wgpu,
}

#[derive(Args, Default)]
struct GuiArgs {
    /// Calibration file (JSON); default: the paper's Environment A.
    #[arg(long)]
    calib: Option<PathBuf>,
    /// Preset file (JSON); default: the preset fitted to the simulated cell.
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Cell file of the simulated cell; default: the paper's cell.
    #[arg(long)]
    cell: Option<PathBuf>,
    /// Open this stereo pair (left then right) instead of the bundled sample.
    #[arg(long, num_args = 2, value_names = ["LEFT", "RIGHT"])]
    pair: Option<Vec<PathBuf>>,
    /// Open a folder of pairs.
    #[arg(long, conflicts_with = "pair")]
    folder: Option<PathBuf>,
    /// Render a new pile of this many springs instead of showing the bundled sample.
    #[arg(long, conflicts_with_all = ["pair", "folder"])]
    pile: Option<usize>,
    /// Seed of the new pile.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Save a screenshot of the window here once the first result is shown, then quit.
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// With --screenshot: select this spring (1 = first in pick order) before the screenshot.
    #[arg(long, requires = "screenshot")]
    select: Option<usize>,
    /// With --screenshot: show the plots tab.
    #[arg(long, requires = "screenshot")]
    plots: bool,
    /// Measure frame time (all layers on) and slider-to-overlay latency, write them as JSON
    /// here, then quit.
    #[arg(long, conflicts_with = "screenshot")]
    measure: Option<PathBuf>,
    /// How the window is painted: glow (OpenGL, the default: far faster on a machine without a
    /// GPU) or wgpu.
    #[arg(long, value_enum, default_value_t = RendererArg::Glow)]
    renderer: RendererArg,
}

#[derive(Args)]
struct RigArgs {
    /// Calibration file (JSON); default: the paper's Environment A.
    #[arg(long)]
    calib: Option<PathBuf>,
    /// Preset file (JSON); default: the paper's spring.
    #[arg(long)]
    preset: Option<PathBuf>,
}

#[derive(Args)]
struct DetectArgs {
    /// Left image.
    #[arg(long)]
    left: PathBuf,
    /// Right image.
    #[arg(long)]
    right: PathBuf,
    #[command(flatten)]
    rig: RigArgs,
    /// Also write both images side by side with the results drawn.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Print the JSON on one line.
    #[arg(long)]
    compact: bool,
}

#[derive(Subcommand)]
enum CalibCommand {
    /// Import OpenCV's stereo_calib output (intrinsics.yml with M1 D1 M2 D2, extrinsics.yml
    /// with R T) into a coilpick calibration file.
    Import(ImportArgs),
    /// Check a calibration file and print its rectified geometry.
    Show {
        /// The calibration file.
        file: PathBuf,
    },
    /// Fit robot_from_camera to points measured in both frames and store it in the file.
    Robot(cmd_calib::RobotArgs),
}

#[derive(Args)]
struct ImportArgs {
    /// intrinsics.yml written by OpenCV.
    #[arg(long)]
    intrinsics: PathBuf,
    /// extrinsics.yml written by OpenCV.
    #[arg(long)]
    extrinsics: PathBuf,
    /// Image size as WIDTHxHEIGHT (OpenCV's files do not store it).
    #[arg(long, value_parser = parse_size)]
    image_size: [u32; 2],
    /// Millimetres per unit of T (the square size stereo_calib was given; its default is 1).
    #[arg(long, default_value_t = 1.0)]
    mm_per_unit: f64,
    /// Distance from the left camera to the bin floor, mm.
    #[arg(long)]
    floor_mm: f64,
    /// Name of the rig.
    #[arg(long, default_value = "imported")]
    name: String,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct SketchArgs {
    /// Number of springs.
    #[arg(long, default_value_t = 45)]
    springs: usize,
    /// Random seed of the pile and the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder for left.png, right.png and truth.json.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    rig: RigArgs,
}

#[derive(Args)]
struct SimArgs {
    /// Number of springs in the pile.
    #[arg(long, default_value_t = 45)]
    springs: usize,
    /// Random seed of the pile, the spin of the springs and the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// One isolated spring instead of a pile.
    #[arg(long)]
    single: bool,
    /// Inclination of the single spring from the floor, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    theta: f64,
    /// Direction of the single spring from the camera x axis, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    phi: f64,
    /// Position of the single spring on the floor, camera x and y, mm (default: box centre).
    #[arg(long, num_args = 2, value_names = ["X", "Y"], allow_hyphen_values = true)]
    at_mm: Option<Vec<f64>>,
    #[command(flatten)]
    rig: RigArgs,
    /// Cell file (JSON); default: the paper's cell.
    #[arg(long)]
    cell: Option<PathBuf>,
}

#[derive(Args)]
struct EvalArgs {
    /// Scene folders written by `coilpick sim` (left.png, right.png, truth.json).
    dirs: Vec<PathBuf>,
    /// Generate this many piles in memory instead of reading folders.
    #[arg(long)]
    generate: Option<usize>,
    /// Generate this many isolated springs (the paper's Table III set-ups), cycling through
    /// lying, inclined and upright.
    #[arg(long)]
    singles: Option<usize>,
    /// Springs per generated pile.
    #[arg(long, default_value_t = 45)]
    springs: usize,
    /// Seed of the first generated scene (the others follow).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Print one line per scene on stderr.
    #[arg(long)]
    verbose: bool,
    /// Also write each generated scene to a folder under this one (`single-000`, `pile-000`,
    /// ...: left.png, right.png, truth.json, as `coilpick sim` writes them), to look at a bad
    /// case in the workbench or run `eval` on it again.
    #[arg(long, value_name = "DIR")]
    save_scenes: Option<PathBuf>,
    #[command(flatten)]
    rig: RigArgs,
    /// Cell file for generated scenes; default: the paper's cell.
    #[arg(long)]
    cell: Option<PathBuf>,
}

#[derive(Args)]
struct FitArgs {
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

fn parse_size(text: &str) -> Result<[u32; 2], String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{text}` is not WIDTHxHEIGHT"))?;
    let w = w
        .trim()
        .parse::<u32>()
        .map_err(|e| format!("width `{w}`: {e}"))?;
    let h = h
        .trim()
        .parse::<u32>()
        .map_err(|e| format!("height `{h}`: {e}"))?;
    if w == 0 || h == 0 {
        return Err("width and height must be positive".to_owned());
    }
    Ok([w, h])
}

fn load_rig_and_params(args: &RigArgs) -> Result<(StereoRig, Params)> {
    let rig = match &args.calib {
        Some(path) => calib::load_rig(path)?,
        None => StereoRig::paper_env_a(),
    };
    let params = match &args.preset {
        Some(path) => Params::load(path)?,
        None => Params::paper(),
    };
    Ok((rig, params))
}

fn write_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.write_all(b"\n")?;
    out.flush()?;
    Ok(())
}

fn run_detection(left: &Path, right: &Path, rig_args: &RigArgs) -> Result<PipelineOutput> {
    let (rig, params) = load_rig_and_params(rig_args)?;
    let (l, r) = coilpick::camera::load_pair(left, right)?;
    for note in l.conversions.iter().chain(&r.conversions) {
        eprintln!("coilpick: note: {note}");
    }
    let pipeline = Pipeline::new(&rig, params.vision)?;
    let output = pipeline
        .run_full(&l.image, &r.image)
        .with_context(|| format!("{} / {}", left.display(), right.display()))?;
    Ok(output)
}

fn write_overlay(output: &PipelineOutput, path: &Path) -> Result<()> {
    let image = coilpick::overlay::render(output)?;
    image
        .save(path)
        .with_context(|| format!("{}: cannot write overlay", path.display()))?;
    Ok(())
}

fn detect(args: &DetectArgs) -> Result<()> {
    let output = run_detection(&args.left, &args.right, &args.rig)?;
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

fn demo() -> Result<()> {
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
            "against the scene's truth: {} of {} pickable springs found, precision {:.0} %, mean |dH| {:.2} mm",
            score.pickable_found,
            score.pickable_count,
            100.0 * summary.precision,
            summary.mean_abs_height_mm
        ))?;
    }
    let overlay = std::env::temp_dir().join("coilpick-demo-overlay.png");
    write_overlay(&output, &overlay)?;
    write_stdout(&format!("overlay written to {}", overlay.display()))
}

fn sketch_scene(args: &SketchArgs) -> Result<()> {
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let springs = sketch::random_pile(&rig, &params.vision.spring, args.springs, args.seed);
    let style = sketch::SketchStyle {
        seed: args.seed,
        ..sketch::SketchStyle::default()
    };
    let (l, r) = sketch::draw_pair(&rig, &params.vision.spring, &springs, &style)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create folder", args.out.display()))?;
    for (name, image) in [("left.png", &l), ("right.png", &r)] {
        let path = args.out.join(name);
        image
            .save(&path)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    let truth: Vec<serde_json::Value> = springs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let h = rig.reference_plane.height_mm(&s.center_mm);
            serde_json::json!({
                "id": i,
                "center_mm": [s.center_mm.x, s.center_mm.y, s.center_mm.z],
                "axis": [s.axis.x, s.axis.y, s.axis.z],
                "height_mm": h,
                "theta_deg": s.theta_deg(),
            })
        })
        .collect();
    let doc = serde_json::json!({ "kind": "sketch", "seed": args.seed, "rig": rig.name, "springs": truth });
    let path = args.out.join("truth.json");
    coilpick::fsutil::write_atomically(&path, serde_json::to_string_pretty(&doc)?.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))?;
    write_stdout(&format!(
        "wrote {} springs to {}",
        springs.len(),
        args.out.display()
    ))
}

/// Writes a rendered scene as `coilpick sim` does: `dir/left.png`, `dir/right.png` and
/// `dir/truth.json`, creating `dir`.
fn write_scene(dir: &Path, rendered: &coilpick::sim::scene::Rendered) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create folder", dir.display()))?;
    for (name, image) in [("left.png", &rendered.left), ("right.png", &rendered.right)] {
        let path = dir.join(name);
        let mut bytes = Vec::new();
        image
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .with_context(|| format!("{}: cannot encode", path.display()))?;
        coilpick::fsutil::write_atomically(&path, &bytes)
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    let path = dir.join("truth.json");
    coilpick::fsutil::write_atomically(
        &path,
        coilpick::fsutil::pretty_json(&rendered.truth)?.as_bytes(),
    )
    .with_context(|| format!("{}: cannot write", path.display()))
}

fn simulate(args: &SimArgs) -> Result<()> {
    use coilpick::sim::{Cell, scene};
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = match &args.cell {
        Some(path) => Cell::load(path)?,
        None => Cell::paper(),
    };
    let mut settle_note = String::new();
    let (poses, blocks, kind) = if args.single {
        let at = args
            .at_mm
            .as_deref()
            .map_or(cell.part_box.center_mm, |v| [v[0], v[1]]);
        let (pose, blocks) = scene::single(
            &rig,
            &cell,
            &params.vision.spring,
            at,
            args.theta,
            args.phi,
            scene::random_spin(args.seed),
        );
        (vec![pose], blocks, "single")
    } else {
        let settings = coilpick::sim::physics::PourSettings::default();
        let (poses, stats) = coilpick::sim::physics::pour(
            &rig,
            &cell,
            &params.vision.spring,
            args.springs,
            args.seed,
            &settings,
        );
        settle_note = format!(
            ", pile settled in {:.2} s ({} steps, {:.2} s simulated{})",
            stats.wall_s,
            stats.steps,
            stats.simulated_s,
            if stats.settled {
                ""
            } else {
                ", time limit reached"
            }
        );
        (poses, Vec::new(), "pile")
    };
    let rendered = scene::render_scene(
        &rig,
        &cell,
        &params.vision.spring,
        &poses,
        &blocks,
        kind,
        args.seed,
    )?;
    write_scene(&args.out, &rendered)?;
    write_stdout(&format!(
        "wrote {} ({} springs): rendered in {:.2} s, truth in {:.2} s{settle_note}",
        args.out.display(),
        rendered.truth.springs.len(),
        rendered.render_s,
        rendered.truth_s
    ))
}

fn evaluate(args: &EvalArgs) -> Result<()> {
    use coilpick::eval::{Summary, score};
    use coilpick::sim::{Cell, scene};
    use rand::{Rng, SeedableRng};
    if args.save_scenes.is_some() && args.singles.is_none() && args.generate.is_none() {
        bail!("--save-scenes writes generated scenes: give --singles K or --generate K");
    }
    let (default_rig, params) = load_rig_and_params(&args.rig)?;
    let cell = match &args.cell {
        Some(path) => Cell::load(path)?,
        None => Cell::paper(),
    };
    let mut scores = Vec::new();
    let judge = |rig: &StereoRig,
                 left: &image::GrayImage,
                 right: &image::GrayImage,
                 truth: &[scene::SpringTruth]|
     -> Result<coilpick::eval::SceneScore> {
        let pipeline = Pipeline::new(rig, params.vision.clone())?;
        let detections = pipeline.run(left, right)?;
        let judged = score(&detections, truth, pipeline.rig().reference_plane.normal);
        if args.verbose {
            let found: Vec<String> = judged
                .matches
                .iter()
                .map(|m| {
                    format!(
                        "#{} dH {:+.2} dxy {:.2} (along {:+.2} across {:+.2}) dtheta {:+.1}{}",
                        m.truth,
                        m.height_mm,
                        m.horizontal_mm,
                        m.along_axis_mm,
                        m.across_axis_mm,
                        m.theta_deg,
                        detections.springs[m.detection]
                            .ends_shift_mm
                            .map_or(String::new(), |s| format!(" ends {s:+.2}"))
                    )
                })
                .collect();
            let truths: Vec<String> = truth
                .iter()
                .map(|t| {
                    format!(
                        "#{} h {:.1} theta {:.1} phi {:.1} vis {:.2}",
                        t.id, t.height_mm, t.theta_deg, t.phi_deg, t.visible_fraction
                    )
                })
                .collect();
            let unmatched: Vec<String> = detections
                .springs
                .iter()
                .enumerate()
                .filter(|(i, _)| judged.matches.iter().all(|m| m.detection != *i))
                .map(|(_, d)| {
                    let nearest = truth
                        .iter()
                        .map(|t| {
                            (nalgebra::Vector3::from(d.center_mm)
                                - nalgebra::Vector3::from(t.center_mm))
                            .norm()
                        })
                        .fold(f64::MAX, f64::min);
                    format!(
                        "{} {} n{} h {:.1} theta {:.1} at ({:.0}, {:.0}) nearest truth {:.1} mm",
                        d.method,
                        match d.kind {
                            coilpick::vision::SpringKind::Side => "side",
                            coilpick::vision::SpringKind::EndFace => "end",
                        },
                        d.left.highlights.len(),
                        d.height_mm,
                        d.theta_deg,
                        d.left.centroid_px[0],
                        d.left.centroid_px[1],
                        nearest
                    )
                })
                .collect();
            eprintln!(
                "scene: {} truth [{}], {} detections, matched [{}], unmatched [{}]",
                truth.len(),
                truths.join("; "),
                detections.springs.len(),
                found.join("; "),
                unmatched.join("; ")
            );
        }
        Ok(judged)
    };
    if let Some(count) = args.singles {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(args.seed);
        for k in 0..count {
            let theta = match k % 3 {
                0 => 0.0,
                1 => rng.random_range(10.0..80.0),
                _ => 90.0,
            };
            let phi: f64 = rng.random_range(-90.0..90.0);
            let [x, y] = scene::random_position(&cell, &params.vision.spring, &mut rng, 10.0);
            let seed = args.seed.wrapping_add(k as u64);
            let (pose, blocks) = scene::single(
                &default_rig,
                &cell,
                &params.vision.spring,
                [x, y],
                theta,
                phi,
                scene::random_spin(seed),
            );
            let r = scene::render_scene(
                &default_rig,
                &cell,
                &params.vision.spring,
                &[pose],
                &blocks,
                "single",
                seed,
            )?;
            if let Some(root) = &args.save_scenes {
                write_scene(&root.join(format!("single-{k:03}")), &r)?;
            }
            scores.push(judge(&default_rig, &r.left, &r.right, &r.truth.springs)?);
        }
    } else if let Some(count) = args.generate {
        let settings = coilpick::sim::physics::PourSettings::default();
        for k in 0..count {
            let seed = args.seed.wrapping_add(k as u64);
            let (poses, _) = coilpick::sim::physics::pour(
                &default_rig,
                &cell,
                &params.vision.spring,
                args.springs,
                seed,
                &settings,
            );
            let r = scene::render_scene(
                &default_rig,
                &cell,
                &params.vision.spring,
                &poses,
                &[],
                "pile",
                seed,
            )?;
            if let Some(root) = &args.save_scenes {
                write_scene(&root.join(format!("pile-{k:03}")), &r)?;
            }
            scores.push(judge(&default_rig, &r.left, &r.right, &r.truth.springs)?);
        }
    } else {
        if args.dirs.is_empty() {
            bail!("give scene folders, --singles K or --generate K");
        }
        for dir in &args.dirs {
            let truth_path = dir.join("truth.json");
            let text = std::fs::read_to_string(&truth_path)
                .with_context(|| format!("{}", truth_path.display()))?;
            let truth: scene::Truth = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a truth file", truth_path.display()))?;
            let rig = if args.rig.calib.is_some() {
                default_rig.clone()
            } else {
                truth.rig.clone()
            };
            let (l, r) =
                coilpick::camera::load_pair(&dir.join("left.png"), &dir.join("right.png"))?;
            scores.push(judge(&rig, &l.image, &r.image, &truth.springs)?);
        }
    }
    let summary = Summary::of(&scores);
    if args.json {
        write_stdout(&serde_json::to_string_pretty(&summary)?)
    } else {
        write_stdout(summary.table().trim_end())
    }
}

fn fit_command(args: &FitArgs) -> Result<()> {
    use coilpick::fit::{MeasuredSample, fit_parallax};
    use coilpick::sim::{Cell, scene};
    use rand::{Rng, SeedableRng};
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = match &args.cell {
        Some(path) => Cell::load(path)?,
        None => Cell::paper(),
    };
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

fn write_defaults(calib_path: &Path, preset_path: &Path, cell_path: &Path) -> Result<()> {
    calib::save_rig(&StereoRig::paper_env_a(), calib_path)?;
    Params::paper().save(preset_path)?;
    coilpick::sim::Cell::paper().save(cell_path)?;
    write_stdout(&format!(
        "wrote {}, {} and {}",
        calib_path.display(),
        preset_path.display(),
        cell_path.display()
    ))
}

fn calib_command(cmd: &CalibCommand) -> Result<()> {
    match cmd {
        CalibCommand::Import(a) => {
            let options = calib::ImportOptions {
                name: a.name.clone(),
                image_size: a.image_size,
                mm_per_unit: a.mm_per_unit,
                floor_distance_mm: a.floor_mm,
            };
            let rig = calib::import_opencv_yaml(&a.intrinsics, &a.extrinsics, &options)?;
            calib::save_rig(&rig, &a.out)?;
            write_stdout(&format!(
                "wrote {} (ideal rig: {})",
                a.out.display(),
                rig.is_ideal()
            ))
        }
        CalibCommand::Show { file } => {
            let rig = calib::load_rig(file)?;
            let rect = calib::RectifiedRig::new(&rig)?;
            write_stdout(&format!(
                "{}: {}x{}, rectified focal {:.2} px, baseline {:.3} mm, floor at {:.1} mm, {}",
                file.display(),
                rig.image_size[0],
                rig.image_size[1],
                rect.focal_px,
                rect.baseline_mm,
                rig.reference_plane.distance_mm,
                if rect.is_identity() {
                    "ideal (no rectification)"
                } else {
                    "rectified with OpenCV"
                }
            ))
        }
        CalibCommand::Robot(a) => cmd_calib::robot(a),
    }
}

/// The chain of causes on one line, leaving out causes that an outer message already quotes.
fn one_line(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string().replace('\n', " ");
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

/// Opens the workbench; without a display, says so and runs the headless demo instead.
fn gui(args: &GuiArgs) -> Result<()> {
    use coilpick::gui::{StartSource, Startup};
    if !coilpick::gui::display_available() {
        eprintln!(
            "coilpick: no display (DISPLAY and WAYLAND_DISPLAY are unset), so the workbench \
             cannot open. Headless, use the CLI: `coilpick demo` (running it now), \
             `coilpick detect --left L --right R`, `coilpick eval --generate 5`; or run the \
             workbench on a virtual display: `xvfb-run -s \"-screen 0 1600x900x24\" coilpick`."
        );
        return demo();
    }
    let mut startup = Startup::embedded();
    if let Some(path) = &args.calib {
        startup.rig = calib::load_rig(path)?;
        startup.calib_path = Some(path.clone());
    }
    if let Some(path) = &args.preset {
        startup.params = Params::load(path)?;
        startup.preset_path = Some(path.clone());
    }
    if let Some(path) = &args.cell {
        startup.cell = coilpick::sim::cell::Cell::load(path)?;
    }
    startup.source = match (&args.pair, &args.folder, args.pile) {
        (Some(p), _, _) if p.len() == 2 => StartSource::Pair(p[0].clone(), p[1].clone()),
        (_, Some(d), _) => StartSource::Folder(d.clone()),
        (_, _, Some(n)) => StartSource::Pile {
            springs: n,
            seed: args.seed,
        },
        _ => StartSource::Sample,
    };
    let shot = args
        .screenshot
        .clone()
        .map(|path| coilpick::gui::ScreenshotPlan {
            path,
            select: args.select.map(|k| k.saturating_sub(1)),
            plots: args.plots,
        });
    let renderer = match args.renderer {
        RendererArg::Glow => coilpick::gui::Renderer::Glow,
        RendererArg::Wgpu => coilpick::gui::Renderer::Wgpu,
    };
    coilpick::gui::run(startup, shot, args.measure.clone(), renderer)?;
    if let Some(path) = &args.measure {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: the measurement was not written", path.display()))?;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{text}")?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Detect(args)) => detect(args),
        Some(Command::Calib(cmd)) => calib_command(cmd),
        Some(Command::Calibrate(args)) => cmd_calib::calibrate(args),
        Some(Command::Sketch(args)) => sketch_scene(args),
        Some(Command::Sim(args)) => simulate(args),
        Some(Command::Eval(args)) => evaluate(args),
        Some(Command::Fit(args)) => fit_command(args),
        Some(Command::Trial(args)) => cmd_trial::run(args),
        Some(Command::Demo) => demo(),
        Some(Command::Gui(args)) => gui(args),
        Some(Command::RobotEmu(args)) => cmd_robot::robot_emu(args),
        None => gui(&GuiArgs::default()),
        Some(Command::Defaults {
            calib,
            preset,
            cell,
        }) => write_defaults(calib, preset, cell),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A closed stdout (`coilpick demo | head`) is not an error of ours.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            eprintln!("coilpick: error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

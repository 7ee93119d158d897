//! `coilpick sim` (a rendered scene of the simulated cell) and `coilpick sketch` (a
//! schematic drawing of springs at known poses).

use crate::output::write_stdout;
use crate::setup::{PILE_SPRINGS, RigArgs, load_cell, load_rig_and_params};
use anyhow::{Context, Result};
use clap::Args;
use coilpick::sim::sketch;
use std::path::PathBuf;

/// `coilpick sketch`.
#[derive(Args)]
pub struct SketchArgs {
    /// Number of springs.
    #[arg(long, default_value_t = PILE_SPRINGS)]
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

/// `coilpick sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Number of springs in the pile.
    #[arg(long, default_value_t = PILE_SPRINGS)]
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

/// Runs `coilpick sketch`.
pub fn sketch(args: &SketchArgs) -> Result<()> {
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
        coilpick::fsutil::write_image_atomically(&path, image)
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

/// Runs `coilpick sim`.
pub fn run(args: &SimArgs) -> Result<()> {
    use coilpick::sim::scene;
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = load_cell(args.cell.as_ref())?;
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
    coilpick::eval::experiment::save_scene(&args.out, &rendered)?;
    write_stdout(&format!(
        "wrote {} ({} springs): rendered in {:.2} s, truth in {:.2} s{settle_note}",
        args.out.display(),
        rendered.truth.springs.len(),
        rendered.render_s,
        rendered.truth_s
    ))
}

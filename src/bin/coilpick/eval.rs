//! `coilpick eval`: detection judged against the truth of simulated scenes.

use crate::output::write_stdout;
use crate::setup::{RigArgs, load_cell, load_rig_and_params};
use crate::sim::write_scene;
use anyhow::{Context, Result, bail};
use clap::Args;
use coilpick::calib::StereoRig;
use coilpick::vision::Pipeline;
use std::path::PathBuf;

/// `coilpick eval`.
#[derive(Args)]
pub struct EvalArgs {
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

/// Runs `coilpick eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    use coilpick::eval::{Summary, score};
    use coilpick::sim::scene;
    use rand::{Rng, SeedableRng};
    if args.save_scenes.is_some() && args.singles.is_none() && args.generate.is_none() {
        bail!("--save-scenes writes generated scenes: give --singles K or --generate K");
    }
    let (default_rig, params) = load_rig_and_params(&args.rig)?;
    let cell = load_cell(args.cell.as_ref())?;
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

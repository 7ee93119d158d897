//! `coilpick eval`: detection judged against the truth of simulated scenes.

use crate::output::write_stdout;
use crate::setup::{PILE_SPRINGS, RigArgs, load_cell, load_rig_and_params};
use anyhow::{Result, bail};
use clap::Args;
use coilpick::eval::experiment::{Experiment, ReadPair, Scenes};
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
    #[arg(long, default_value_t = PILE_SPRINGS)]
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
    if args.save_scenes.is_some() && args.singles.is_none() && args.generate.is_none() {
        bail!("--save-scenes writes generated scenes: give --singles K or --generate K");
    }
    let (rig, params) = load_rig_and_params(&args.rig)?;
    let cell = load_cell(args.cell.as_ref())?;
    let read_pair: &ReadPair = &|left, right| {
        let (l, r) = coilpick::camera::load_pair(left, right)?;
        Ok((l.image, r.image))
    };
    let scenes = match (args.singles, args.generate) {
        (Some(count), _) => Scenes::Singles { count },
        (None, Some(count)) => Scenes::Piles {
            count,
            springs: args.springs,
        },
        (None, None) if args.dirs.is_empty() => {
            bail!("give scene folders, --singles K or --generate K")
        }
        (None, None) => Scenes::Folders {
            dirs: &args.dirs,
            read_pair,
        },
    };
    let experiment = Experiment {
        rig: &rig,
        folders_use_rig: args.rig.calib.is_some(),
        params: &params,
        cell: &cell,
        seed: args.seed,
        save_scenes: args.save_scenes.as_deref(),
    };
    let summary = experiment.run(&scenes, |scene| {
        if args.verbose {
            eprintln!("{}", scene.describe());
        }
    })?;
    if args.json {
        write_stdout(&serde_json::to_string_pretty(&summary)?)
    } else {
        write_stdout(summary.table().trim_end())
    }
}

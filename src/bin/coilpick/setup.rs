//! What several commands load: the rig and the preset (`--calib`, `--preset`) and the cell
//! of the simulated cell (`--cell`), each the paper's when not given.

use anyhow::Result;
use clap::Args;
use coilpick::calib::{self, StereoRig};
use coilpick::params::Params;
use coilpick::pick::trial::TrialOptions;
use coilpick::sim::Cell;
use std::path::PathBuf;

/// Springs in a generated pile unless told otherwise: the paper's pile, as a trial pours it.
pub const PILE_SPRINGS: usize = TrialOptions::DEFAULT.springs;

/// `--calib` and `--preset`.
#[derive(Args)]
pub struct RigArgs {
    /// Calibration file (JSON); default: the paper's Environment A.
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Preset file (JSON); default: the paper's spring.
    #[arg(long)]
    pub preset: Option<PathBuf>,
}

/// The rig of `--calib` and the preset of `--preset`, or the paper's.
pub fn load_rig_and_params(args: &RigArgs) -> Result<(StereoRig, Params)> {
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

/// The cell file of `--cell`, or the paper's cell.
pub fn load_cell(path: Option<&PathBuf>) -> Result<Cell> {
    Ok(match path {
        Some(path) => Cell::load(path)?,
        None => Cell::paper(),
    })
}

//! `coilpick serve`: the vision server a robot program calls (`coilpick::serve`).

use crate::setup::load_cell;
use anyhow::{Context, Result};
use clap::Args;
use coilpick::calib::{self, StereoRig};
use coilpick::camera::live::{CameraSpec, StereoCapture};
use coilpick::camera::source::FolderSource;
use coilpick::params::Params;
use coilpick::pick::arm::CellArm;
use coilpick::pick::trial::TrialOptions;
use coilpick::serve::{Server, Session, Source};
use std::path::PathBuf;

/// Arguments of `coilpick serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// Address to listen on; anything but loopback exposes the server to the network.
    #[arg(long, default_value = "127.0.0.1:5020")]
    bind: String,
    /// Also serve Modbus TCP on this address (`docs/formats.md`, "Modbus TCP"), e.g.
    /// 127.0.0.1:1502 (port 502 needs root).
    #[arg(long, value_name = "ADDR")]
    modbus: Option<String>,
    /// Calibration file (JSON); poses for a real robot need its `robot_from_camera`
    /// (`coilpick calib robot`). Default: the paper's Environment A, which has none, so NEXT
    /// answers "not calibrated" except with --sim.
    #[arg(long)]
    calib: Option<PathBuf>,
    /// Preset file (JSON); default: the preset of the simulated cell.
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Take the pairs from this folder (leftNN/rightNN or scene folders), in order: a dry run.
    #[arg(long, conflicts_with = "sim")]
    folder: Option<PathBuf>,
    /// Capture each pair from two live cameras (left then right): a device index, a GStreamer
    /// pipeline or a video file each, as the workbench's cameras.
    #[arg(long, num_args = 2, value_names = ["LEFT", "RIGHT"], conflicts_with_all = ["sim", "folder"])]
    cameras: Option<Vec<String>>,
    /// Capture each pair from two GenICam cameras (GigE Vision, USB3 Vision) set up by this
    /// camera file (devices, exposure, trigger, skew limit; docs/cameras.md).
    #[cfg(feature = "genicam")]
    #[arg(long, value_name = "cameras.json", conflicts_with_all = ["sim", "folder", "cameras"])]
    camera_file: Option<PathBuf>,
    /// Serve the simulated cell: a poured pile, and its simulated arm for `EXECUTE`.
    #[arg(long)]
    sim: bool,
    /// With --sim: springs poured.
    #[arg(long, default_value_t = TrialOptions::DEFAULT.springs, requires = "sim")]
    springs: usize,
    /// With --sim: the pile's seed.
    #[arg(long, default_value_t = TrialOptions::DEFAULT.seed, requires = "sim")]
    seed: u64,
    /// With --sim: cell file; default: the paper's cell.
    #[arg(long, requires = "sim")]
    cell: Option<PathBuf>,
    /// How poses are written: melfa (also fanuc, yaskawa: X,Y,Z fixed angles), kuka (A about
    /// Z first), abb (quaternion), ur (metres and a rotation vector).
    #[arg(long, default_value = "melfa", value_parser = coilpick::serve::protocol::PoseConvention::parse)]
    convention: coilpick::serve::protocol::PoseConvention,
    /// The folder `PRESET name` takes `name.json` from.
    #[arg(long, value_name = "DIR", default_value = "presets")]
    presets: PathBuf,
    /// A file whose first line is the token `CONTROL` must carry.
    #[arg(long, value_name = "FILE")]
    token_file: Option<PathBuf>,
}

/// Runs `coilpick serve` until the process is ended.
pub fn run(args: &ServeArgs) -> Result<()> {
    let rig = match &args.calib {
        Some(path) => calib::load_rig(path)?,
        None => StereoRig::paper_env_a(),
    };
    let params = match &args.preset {
        Some(path) => Params::load(path)?,
        None => {
            Params::simulated_cell().context("the built-in preset presets/paper-spring-sim.json")?
        }
    };
    let cell = load_cell(args.cell.as_ref())?;
    let token = match &args.token_file {
        Some(path) => Some(read_token(path)?),
        None => None,
    };
    let options = TrialOptions {
        springs: args.springs,
        seed: args.seed,
        ..TrialOptions::DEFAULT
    };
    let source = open_source(args, &rig, &cell, &params)?;
    let session = Session::new(&rig, params, cell.part_box.clone(), options, source)?
        .with_convention(args.convention)
        .with_presets(args.presets.clone());
    let server = Server::start(&args.bind, session, token, |line| {
        eprintln!("coilpick serve: {line}");
    })
    .with_context(|| format!("cannot listen on {}", args.bind))?;
    let server = match &args.modbus {
        Some(bind) => server
            .with_modbus(bind)
            .with_context(|| format!("cannot listen for Modbus TCP on {bind}"))?,
        None => server,
    };
    let addrs = std::iter::once(server.addr()).chain(server.modbus_addr());
    for addr in addrs.filter(|a| !a.ip().is_loopback()) {
        eprintln!(
            "coilpick serve: warning: {addr} is reachable from the network; give the \
             controlling client a token (--token-file) and keep the cell's network closed"
        );
    }
    if !args.sim && rig.robot_from_camera.is_none() {
        eprintln!(
            "coilpick serve: warning: the calibration has no robot_from_camera: TRIGGER \
             detects, but NEXT answers \"not calibrated\" (fit it with `coilpick calib robot` \
             and give it with --calib)"
        );
    }
    if let Some(addr) = server.modbus_addr() {
        eprintln!("coilpick serve: modbus on {addr}");
    }
    // The one line a script waits for before it connects (after the Modbus line).
    eprintln!("coilpick serve: listening on {}", server.addr());
    server.wait();
    Ok(())
}

/// Where the pairs come from: the simulated cell, a folder of pairs or two live cameras.
fn open_source(
    args: &ServeArgs,
    rig: &StereoRig,
    cell: &coilpick::sim::Cell,
    params: &Params,
) -> Result<Source> {
    if args.sim {
        let (world, _) = coilpick::sim::pick_cell::pour(rig, cell, params, args.springs, args.seed);
        let offset = coilpick::pick::geometry::RobotFromCell::simulated().translation_mm;
        let arm =
            CellArm::simulated(&cell.part_box, &offset, 100.0).context("the simulated arm")?;
        Ok(Source::Simulated {
            world: Some(Box::new(world)),
            arm: Box::new(arm),
            seed: args.seed,
        })
    } else if let Some(dir) = &args.folder {
        Ok(Source::Pairs(Box::new(
            FolderSource::open(dir).map_err(anyhow::Error::msg)?,
        )))
    } else if let Some([left, right]) = args.cameras.as_deref() {
        let capture = StereoCapture::open(CameraSpec(left.clone()), CameraSpec(right.clone()))
            .context("the cameras")?;
        Ok(Source::Pairs(Box::new(capture)))
    } else {
        #[cfg(feature = "genicam")]
        if let Some(path) = &args.camera_file {
            let settings = coilpick::camera::genicam::StereoCameraSettings::load(path)?;
            let mut cams = coilpick::camera::genicam::GenicamStereo::open(settings)?;
            for line in cams.take_log() {
                eprintln!("coilpick serve: {line}");
            }
            return Ok(Source::Pairs(Box::new(cams)));
        }
        anyhow::bail!(
            "give a source: --camera-file F (GenICam cameras), --cameras LEFT RIGHT (OpenCV \
             cameras), --folder DIR (recorded pairs) or --sim (the simulated cell)"
        );
    }
}

/// The token: the first line of `path`, which must not be empty.
fn read_token(path: &PathBuf) -> Result<String> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the token file", path.display()))?;
    let token = text.lines().next().unwrap_or("").trim().to_owned();
    anyhow::ensure!(
        !token.is_empty() && token.len() <= 64 && !token.contains(char::is_whitespace),
        "{}: the token must be one word of 1 to 64 characters on the first line",
        path.display()
    );
    Ok(token)
}

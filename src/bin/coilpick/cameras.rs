//! `coilpick cameras` (the GenICam devices reachable now), `coilpick capture` (triggered pairs
//! into a folder of `leftNN`/`rightNN` images) and the camera options `detect --live` shares.

use crate::output::write_stdout;
use anyhow::{Context, Result, bail};
use clap::Args;
use coilpick::camera::genicam::{
    self, GenicamStereo, PixelFormatChoice, StereoCameraSettings, TriggerChoice,
};
use std::path::PathBuf;

/// `coilpick cameras`.
#[derive(Args)]
pub struct CamerasArgs {
    /// Print the list as JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `coilpick cameras`.
pub fn list(args: &CamerasArgs) -> Result<()> {
    let devices = genicam::discover();
    if args.json {
        return write_stdout(&serde_json::to_string_pretty(&devices)?);
    }
    if devices.is_empty() {
        return write_stdout(&format!(
            "coilpick cameras: {}",
            genicam::found_sentence(&devices)
        ));
    }
    let mut s = format!(
        "{:<16} {:<14} {:<20} {:<16} {:<10} id\n",
        "serial", "vendor", "model", "address", "protocol"
    );
    for d in &devices {
        s.push_str(&format!(
            "{:<16} {:<14} {:<20} {:<16} {:<10} {}\n",
            d.serial, d.vendor, d.model, d.address, d.protocol, d.id
        ));
    }
    write_stdout(s.trim_end())
}

/// Which two cameras and how they are set: a camera file, the options on top of it.
#[derive(Args, Clone, Default)]
pub struct CameraArgs {
    /// The camera file (JSON: devices, exposure, gain, region, pixel format, trigger, skew
    /// limit); the options below override it.
    #[arg(long, value_name = "cameras.json")]
    pub camera_file: Option<PathBuf>,
    /// Exposure of both cameras, µs.
    #[arg(long)]
    pub exposure_us: Option<f64>,
    /// Gain of both cameras (the camera's units, usually dB).
    #[arg(long)]
    pub gain: Option<f64>,
    /// `software` (the default), `free-run` or an input line (`Line0`).
    #[arg(long)]
    pub trigger: Option<String>,
    /// Mono8, Mono10, Mono12 or Mono16 (all arrive as 8-bit gray).
    #[arg(long)]
    pub pixel_format: Option<String>,
    /// The largest time between a pair's frames, ms.
    #[arg(long)]
    pub max_skew_ms: Option<f64>,
}

impl CameraArgs {
    /// The camera file's settings with `left`/`right` and the options applied.
    pub fn settings(
        &self,
        left: Option<&str>,
        right: Option<&str>,
    ) -> Result<StereoCameraSettings> {
        let mut s = match (&self.camera_file, left, right) {
            (Some(path), _, _) => StereoCameraSettings::load(path)?,
            (None, Some(l), Some(r)) => StereoCameraSettings::new(l, r),
            (None, _, _) => bail!(
                "give the cameras: --left and --right (serial, GenICam id or IP address; \
                 `coilpick cameras` lists them) or --camera-file"
            ),
        };
        if let Some(l) = left {
            l.clone_into(&mut s.left.device);
        }
        if let Some(r) = right {
            r.clone_into(&mut s.right.device);
        }
        for cam in [&mut s.left, &mut s.right] {
            if let Some(e) = self.exposure_us {
                cam.exposure_us = Some(e);
            }
            if let Some(g) = self.gain {
                cam.gain = Some(g);
            }
            if let Some(f) = &self.pixel_format {
                cam.pixel_format = Some(PixelFormatChoice::from_name(f).with_context(|| {
                    format!("--pixel-format {f}: give Mono8, Mono10, Mono12 or Mono16")
                })?);
            }
        }
        if let Some(t) = &self.trigger {
            s.trigger = TriggerChoice::parse(t).map_err(anyhow::Error::msg)?;
        }
        if let Some(m) = self.max_skew_ms {
            s.max_skew_ms = m;
        }
        s.validate().context("the camera settings")?;
        Ok(s)
    }
}

/// `coilpick capture`.
#[derive(Args)]
pub struct CaptureArgs {
    /// Left camera: serial, GenICam id or IP address.
    #[arg(long)]
    left: Option<String>,
    /// Right camera: serial, GenICam id or IP address.
    #[arg(long)]
    right: Option<String>,
    #[command(flatten)]
    camera: CameraArgs,
    /// The folder the pairs go to (created if needed); numbering goes on after the pairs
    /// already there.
    #[arg(long)]
    out: PathBuf,
    /// How many pairs.
    #[arg(long, default_value_t = 1)]
    count: u32,
    /// Time between pairs, ms.
    #[arg(long, default_value_t = 0)]
    interval_ms: u64,
    /// Also write the settings used as a camera file.
    #[arg(long, value_name = "cameras.json")]
    save_camera_file: Option<PathBuf>,
}

/// Runs `coilpick capture`.
pub fn capture(args: &CaptureArgs) -> Result<()> {
    if !(1..=100_000).contains(&args.count) {
        bail!("--count {}: 1 to 100000 pairs", args.count);
    }
    let settings = args
        .camera
        .settings(args.left.as_deref(), args.right.as_deref())?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    let mut cams = GenicamStereo::open(settings)?;
    for line in cams.take_log() {
        eprintln!("coilpick capture: {line}");
    }
    let first = coilpick::camera::folder::next_pair_number(&args.out);
    let digits = (first + args.count - 1).to_string().len().max(2);
    for k in 0..args.count {
        if k > 0 && args.interval_ms > 0 {
            std::thread::sleep(std::time::Duration::from_millis(args.interval_ms));
        }
        let frame = cams
            .capture()
            .with_context(|| format!("pair {} of {}", k + 1, args.count))?;
        let n = first + k;
        coilpick::camera::folder::save_pair(&args.out, n, digits, &frame.left, &frame.right)
            .map_err(anyhow::Error::msg)?;
        eprintln!(
            "coilpick capture: pair {n:0digits$}: {}x{}, skew {:.2} ms, frames {} / {}",
            frame.left.width(),
            frame.left.height(),
            frame.skew_ms,
            frame.left_frame_id,
            frame.right_frame_id
        );
        for line in cams.take_log() {
            eprintln!("coilpick capture: {line}");
        }
    }
    if let Some(path) = &args.save_camera_file {
        cams.settings().save(path)?;
    }
    let st = cams.stats();
    write_stdout(&format!(
        "coilpick capture: {} pairs into {}; largest skew {:.2} ms; {} incomplete frames, {} stale frames discarded, {} reconnects",
        st.pairs,
        args.out.display(),
        st.max_skew_ms,
        st.incomplete_frames,
        st.stale_frames,
        st.reconnects
    ))
}

/// One pair from the cameras, for `detect --live`.
pub fn capture_one(
    left: Option<&str>,
    right: Option<&str>,
    camera: &CameraArgs,
) -> Result<(image::GrayImage, image::GrayImage)> {
    let settings = camera.settings(left, right)?;
    let mut cams = GenicamStereo::open(settings)?;
    let frame = cams.capture()?;
    eprintln!(
        "coilpick: note: captured a {}x{} pair from {} (skew {:.2} ms)",
        frame.left.width(),
        frame.left.height(),
        cams.describe(),
        frame.skew_ms
    );
    Ok((frame.left, frame.right))
}

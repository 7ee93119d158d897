//! The calibration commands: `coilpick calib import | show | robot` (OpenCV files, a rig's
//! rectified geometry, camera to robot from point pairs), `coilpick calibrate` (stereo, from
//! chessboard pairs) and `coilpick defaults` (the built-in files written out).

use crate::output::write_stdout;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use coilpick::calib::chessboard::{Board, CalibrationOptions, CalibrationReport, calibrate_pairs};
use coilpick::calib::{self, StereoRig, hand_eye};
use coilpick::params::Params;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `coilpick calib`.
#[derive(Subcommand)]
pub enum CalibCommand {
    /// Import OpenCV's stereo_calib output (intrinsics.yml with M1 D1 M2 D2, extrinsics.yml
    /// with R T) into a coilpick calibration file.
    Import(ImportArgs),
    /// Check a calibration file and print its rectified geometry.
    Show {
        /// The calibration file.
        file: PathBuf,
    },
    /// Fit robot_from_camera to points measured in both frames and store it in the file.
    Robot(RobotArgs),
}

/// `coilpick calib import`.
#[derive(Args)]
pub struct ImportArgs {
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
    #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
    mm_per_unit: f64,
    /// Distance from the left camera to the bin floor, mm.
    #[arg(long, allow_negative_numbers = true)]
    floor_mm: f64,
    /// Name of the rig.
    #[arg(long, default_value = "imported")]
    name: String,
    /// Output calibration file.
    #[arg(long)]
    out: PathBuf,
}

/// `coilpick defaults`.
#[derive(Args)]
pub struct DefaultsArgs {
    /// Output calibration file.
    #[arg(long, default_value = "calib/paper-env-a.json")]
    calib: PathBuf,
    /// Output preset file.
    #[arg(long, default_value = "presets/paper-spring.json")]
    preset: PathBuf,
    /// Output cell file of the simulated cell.
    #[arg(long, default_value = "cells/paper-cell.json")]
    cell: PathBuf,
}

/// `coilpick calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Folder of chessboard pairs: leftNN.png/jpg with rightNN.png/jpg (same NN).
    #[arg(long, value_name = "DIR")]
    pairs: PathBuf,
    /// Inner corners of the board, COLUMNSxROWS (9x6 for a board of 10x7 squares).
    #[arg(long, value_parser = parse_board, value_name = "COLSxROWS")]
    board: [u32; 2],
    /// Side of one square, mm.
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    square: f64,
    /// Output calibration file (JSON).
    #[arg(long, value_name = "calib/NAME.json")]
    out: PathBuf,
    /// Also export OpenCV YAML: a folder (existing, or ending in /) gets intrinsics.yml and
    /// extrinsics.yml; anything else is a prefix (calib/lab- gives calib/lab-intrinsics.yml,
    /// and so does calib/lab.yml).
    #[arg(long, value_name = "OUT_DIR_OR_PREFIX")]
    yaml: Option<PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
    /// Image file names to leave out (comma-separated); leaving out one image leaves out its pair.
    #[arg(long, value_delimiter = ',', value_name = "left03.jpg,...")]
    exclude: Vec<String>,
    /// Distance of the bin floor from the left camera, mm (default: the farthest board).
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    floor_mm: Option<f64>,
    /// Name of the rig (default: the output file's stem).
    #[arg(long)]
    name: Option<String>,
}

/// `coilpick calib robot`.
#[derive(Args)]
pub struct RobotArgs {
    /// Point pairs, CSV: cam_x_mm,cam_y_mm,cam_z_mm,robot_x_mm,robot_y_mm,robot_z_mm.
    #[arg(long, value_name = "FILE.csv")]
    points: PathBuf,
    /// The calibration file the camera points were measured with; the fit is written into it.
    #[arg(long, value_name = "calib/X.json")]
    calib: PathBuf,
    /// Write the updated calibration here instead of back into --calib.
    #[arg(long, value_name = "OUT.json")]
    out: Option<PathBuf>,
    /// Print the fit as JSON.
    #[arg(long)]
    json: bool,
    /// Refuse the fit (write nothing) when its RMS residual passes this, mm: a pair measured
    /// wrongly, or points given in the wrong frame, must not reach the robot.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "MM",
        default_value_t = 3.0
    )]
    max_rms_mm: f64,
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

/// Runs `coilpick defaults`.
pub fn write_defaults(args: &DefaultsArgs) -> Result<()> {
    calib::save_rig(&StereoRig::paper_env_a(), &args.calib)?;
    Params::paper().save(&args.preset)?;
    coilpick::sim::Cell::paper().save(&args.cell)?;
    write_stdout(&format!(
        "wrote {}, {} and {}",
        args.calib.display(),
        args.preset.display(),
        args.cell.display()
    ))
}

/// Runs `coilpick calib import`, `show` or `robot`.
pub fn run(cmd: &CalibCommand) -> Result<()> {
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
        CalibCommand::Robot(a) => robot(a),
    }
}

fn parse_board(text: &str) -> Result<[u32; 2], String> {
    let bad = || format!("`{text}` is not COLUMNSxROWS of inner corners, e.g. 9x6");
    let (c, r) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let c = c.trim().parse::<u32>().map_err(|_| bad())?;
    let r = r.trim().parse::<u32>().map_err(|_| bad())?;
    if c < 2 || r < 2 {
        return Err(format!(
            "`{text}`: a board needs at least 2x2 inner corners"
        ));
    }
    Ok([c, r])
}

/// Where `--yaml` puts the two files.
fn yaml_paths(arg: &Path) -> Result<(PathBuf, PathBuf)> {
    let text = arg.to_string_lossy();
    if arg.is_dir() || text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) {
        std::fs::create_dir_all(arg)
            .with_context(|| format!("{}: cannot create folder", arg.display()))?;
        return Ok((arg.join("intrinsics.yml"), arg.join("extrinsics.yml")));
    }
    // A file name given as if for one file (`calib/lab.yml`) is a stem: calib/lab-intrinsics.yml.
    let prefix = match text
        .strip_suffix(".yml")
        .or_else(|| text.strip_suffix(".yaml"))
    {
        Some(stem) => format!("{stem}-"),
        None => text.into_owned(),
    };
    Ok((
        PathBuf::from(format!("{prefix}intrinsics.yml")),
        PathBuf::from(format!("{prefix}extrinsics.yml")),
    ))
}

fn create_parent(path: &Path) -> Result<()> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create folder", parent.display()))?;
    }
    Ok(())
}

fn report_text(r: &CalibrationReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "calibrated from {} of {} pairs in {} ({}x{} inner corners, {} mm squares, {}x{} px)",
        r.pairs_used,
        r.pairs_found,
        r.pairs_dir.display(),
        r.board.columns,
        r.board.rows,
        r.board.square_mm,
        r.image_size[0],
        r.image_size[1]
    );
    let _ = writeln!(
        s,
        "RMS reprojection error {:.3} px (stereoCalibrate; each camera alone: left {:.3}, right {:.3})",
        r.rms_px, r.mono_rms_left_px, r.mono_rms_right_px
    );
    let _ = writeln!(
        s,
        "mean epipolar error after rectification {:.3} px (max {:.3} px)",
        r.mean_epipolar_px, r.max_epipolar_px
    );
    let _ = writeln!(
        s,
        "baseline {:.2} mm, rectified focal length {:.1} px; squares triangulated: {:.3} mm mean (RMS error {:.3} mm)",
        r.baseline_mm, r.rectified_focal_px, r.mean_square_mm, r.square_rms_error_mm
    );
    let _ = writeln!(
        s,
        "{:<6} {:<14} {:<14} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "pair", "left", "right", "rms_L_px", "rms_R_px", "epi_px", "square_mm", "depth_mm"
    );
    for p in &r.pairs {
        let _ = writeln!(
            s,
            "{:<6} {:<14} {:<14} {:>8.3} {:>9.3} {:>9.3} {:>9.3} {:>9.1}",
            p.id,
            p.left,
            p.right,
            p.rms_left_px,
            p.rms_right_px,
            p.epipolar_px,
            p.square_mm,
            p.board_depth_mm
        );
    }
    for k in &r.skipped {
        let _ = writeln!(
            s,
            "skipped {} ({} / {}): {}",
            k.id, k.left, k.right, k.reason
        );
    }
    for u in &r.unpaired {
        let _ = writeln!(s, "unpaired (ignored): {u}");
    }
    for e in &r.excluded {
        let _ = writeln!(s, "excluded: {e}");
    }
    for n in &r.notes {
        let _ = writeln!(s, "note: {n}");
    }
    let _ = write!(
        s,
        "reference plane: z = {:.1} mm in the left camera frame ({})",
        r.floor_distance_mm, r.floor_source
    );
    s
}

/// Runs `coilpick calibrate`.
pub fn calibrate(args: &CalibrateArgs) -> Result<()> {
    let name = args.name.clone().unwrap_or_else(|| {
        args.out.file_stem().map_or_else(
            || "calibrated".to_owned(),
            |s| s.to_string_lossy().into_owned(),
        )
    });
    let options = CalibrationOptions {
        board: Board {
            columns: args.board[0],
            rows: args.board[1],
            square_mm: args.square,
        },
        name,
        floor_distance_mm: args.floor_mm,
    };
    let cal = calibrate_pairs(&args.pairs, &args.exclude, &options)?;
    let dropped_robot = args.out.is_file()
        && calib::load_rig(&args.out).is_ok_and(|old| old.robot_from_camera.is_some());
    create_parent(&args.out)?;
    calib::save_rig(&cal.rig, &args.out)?;
    let yaml = match &args.yaml {
        Some(arg) => {
            let (i, e) = yaml_paths(arg)?;
            calib::export_opencv_yaml(&cal.rig, &i, &e)?;
            Some([i, e])
        }
        None => None,
    };
    if dropped_robot {
        eprintln!(
            "coilpick: note: {} held a robot_from_camera fit for the old camera frame; it is \
             dropped: run `coilpick calib robot` again",
            args.out.display()
        );
    }
    if args.json {
        #[derive(serde::Serialize)]
        struct Output<'a> {
            calib: &'a Path,
            yaml: Option<[PathBuf; 2]>,
            #[serde(flatten)]
            report: &'a CalibrationReport,
        }
        let out = Output {
            calib: &args.out,
            yaml,
            report: &cal.report,
        };
        return write_stdout(&serde_json::to_string_pretty(&out)?);
    }
    let mut text = report_text(&cal.report);
    let _ = write!(text, "\nwrote {}", args.out.display());
    if let Some([i, e]) = &yaml {
        let _ = write!(text, ", {} and {}", i.display(), e.display());
    }
    write_stdout(&text)
}

/// Runs `coilpick calib robot`.
fn robot(args: &RobotArgs) -> Result<()> {
    anyhow::ensure!(
        args.max_rms_mm.is_finite() && args.max_rms_mm > 0.0,
        "--max-rms-mm must be a positive number of mm, not {}",
        args.max_rms_mm
    );
    let mut rig = calib::load_rig(&args.calib)?;
    let pairs = hand_eye::load_point_pairs(&args.points)?;
    let fit = hand_eye::fit_robot_from_camera(&pairs)
        .with_context(|| format!("{}", args.points.display()))?;
    let worst = fit
        .residuals_mm
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i + 1);
    let table = residual_table(&pairs, &fit);
    if fit.rms_mm > args.max_rms_mm {
        eprint!("{table}");
    }
    anyhow::ensure!(
        fit.rms_mm <= args.max_rms_mm,
        "{}: the fit's RMS residual {:.2} mm passes --max-rms-mm {:.2} mm (worst: point {worst}, \
         {:.2} mm); nothing written. Check that both columns hold the same points, in mm",
        args.points.display(),
        fit.rms_mm,
        args.max_rms_mm,
        fit.max_mm
    );
    rig.robot_from_camera = Some(fit.transform.clone());
    let out = args.out.as_ref().unwrap_or(&args.calib);
    calib::save_rig(&rig, out)?;
    if args.json {
        let value = serde_json::json!({
            "calib": out,
            "points": args.points,
            "robot_from_camera": fit.transform,
            "rms_mm": fit.rms_mm,
            "max_mm": fit.max_mm,
        });
        return write_stdout(&serde_json::to_string_pretty(&value)?);
    }
    let t = fit.transform.translation_mm;
    let r = fit.transform.rotation_matrix();
    let angle_deg = ((r.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    write_stdout(&format!(
        "{table}robot_from_camera from {} points: rotation {:.3} deg, translation [{:.2}, {:.2}, {:.2}] mm\n\
         residuals: RMS {:.3} mm, max {:.3} mm (point {worst})\nwritten into {}",
        pairs.len(),
        angle_deg,
        t[0],
        t[1],
        t[2],
        fit.rms_mm,
        fit.max_mm,
        out.display()
    ))
}

/// The point pairs and each one's residual after the fit, one line each.
fn residual_table(pairs: &[hand_eye::PointPair], fit: &hand_eye::RigidFit) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>5} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>11}",
        "point", "cam_x", "cam_y", "cam_z", "robot_x", "robot_y", "robot_z", "residual_mm"
    );
    for (i, (p, r)) in pairs.iter().zip(&fit.residuals_mm).enumerate() {
        let _ = writeln!(
            s,
            "{:>5} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>10.2} {:>10.2} {:>11.3}",
            i + 1,
            p.camera_mm.x,
            p.camera_mm.y,
            p.camera_mm.z,
            p.robot_mm.x,
            p.robot_mm.y,
            p.robot_mm.z,
            r
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_paths_take_a_folder_a_prefix_or_a_file_name_as_a_stem() {
        let dir = std::env::temp_dir().join(format!("coilpick-yaml-{}", std::process::id()));
        let (i, e) = yaml_paths(&dir.join("out/")).unwrap();
        assert_eq!(i, dir.join("out").join("intrinsics.yml"));
        assert_eq!(e, dir.join("out").join("extrinsics.yml"));
        assert!(dir.join("out").is_dir());
        let (i, _) = yaml_paths(Path::new("calib/lab-")).unwrap();
        assert_eq!(i, PathBuf::from("calib/lab-intrinsics.yml"));
        let (i, e) = yaml_paths(Path::new("calib/lab.yml")).unwrap();
        assert_eq!(i, PathBuf::from("calib/lab-intrinsics.yml"));
        assert_eq!(e, PathBuf::from("calib/lab-extrinsics.yml"));
        let (i, _) = yaml_paths(Path::new("calib/lab.yaml")).unwrap();
        assert_eq!(i, PathBuf::from("calib/lab-intrinsics.yml"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! Stereo calibration on real chessboard pairs (`tests/data/opencv-stereo-chessboard/`, 13
//! pairs, 9x6 inner corners, 30 mm squares), checked through the written calibration file.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::calib::chessboard::{
    Board, CalibrationOptions, StereoCalibration, calibrate_pairs, pair_geometry,
};
use coilpick::calib::{RectifiedRig, load_rig, save_rig};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv-stereo-chessboard")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "coilpick-calibration-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const BOARD: Board = Board {
    columns: 9,
    rows: 6,
    square_mm: 30.0,
};

fn options() -> CalibrationOptions {
    CalibrationOptions {
        board: BOARD,
        name: "opencv-sample".to_owned(),
        floor_distance_mm: None,
    }
}

/// One calibration of the real pairs, shared by the tests.
fn calibration() -> &'static StereoCalibration {
    static CAL: OnceLock<StereoCalibration> = OnceLock::new();
    CAL.get_or_init(|| calibrate_pairs(&data_dir(), &[], &options()).unwrap())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn all_thirteen_pairs_calibrate_below_one_pixel() {
    let cal = calibration();
    let r = &cal.report;
    assert_eq!(r.pairs_found, 13);
    assert_eq!(r.pairs_used, 13, "skipped: {:?}", r.skipped);
    assert!(r.skipped.is_empty());
    assert!(r.rms_px < 1.0, "RMS {} px", r.rms_px);
    assert_eq!(r.pairs.len(), 13);
    for p in &r.pairs {
        assert!(p.rms_left_px < 1.5 && p.rms_right_px < 1.5, "{p:?}");
    }
    assert_eq!(cal.rig.image_size, [640, 480]);
    // A side-by-side rig: the right camera along -x of the left.
    let t = cal.rig.right_from_left.translation_mm;
    assert!(
        t[0] < 0.0 && t[0].abs() > 5.0 * t[1].abs().max(t[2].abs()),
        "{t:?}"
    );
    // The reference plane defaults to the farthest board.
    let farthest = r.pairs.iter().map(|p| p.board_depth_mm).fold(0.0, f64::max);
    assert_eq!(cal.rig.reference_plane.distance_mm, farthest);
}

#[test]
fn rectified_corners_share_rows_and_triangulate_to_30_mm_squares() {
    let cal = calibration();
    // Through the file, as detection would use it.
    let dir = scratch("rows");
    let path = dir.join("rig.json");
    save_rig(&cal.rig, &path).unwrap();
    let rig = load_rig(&path).unwrap();
    let rect = RectifiedRig::new(&rig).unwrap();
    assert!(!rect.is_identity());
    let (mut rows, mut squares, mut raw_rows) = (Vec::new(), Vec::new(), Vec::new());
    for c in &cal.corners {
        assert_eq!(c.left_px.len(), 54);
        let g = pair_geometry(&rect, &BOARD, c);
        rows.extend(g.row_diff_px);
        squares.extend(g.neighbour_mm);
        raw_rows.extend(
            c.left_px
                .iter()
                .zip(&c.right_px)
                .map(|(l, r)| (l.y - r.y).abs()),
        );
    }
    let mean_row = mean(&rows);
    assert!(mean_row < 0.3, "mean row difference {mean_row} px");
    // Rectification is what brings them onto one row.
    assert!(mean(&raw_rows) > 3.0 * mean_row, "raw {}", mean(&raw_rows));
    assert!((mean_row - cal.report.mean_epipolar_px).abs() < 1e-6);
    let mean_square = mean(&squares);
    assert!(
        (mean_square - 30.0).abs() < 0.5,
        "mean square {mean_square} mm"
    );
    assert_eq!(squares.len(), 13 * (8 * 6 + 9 * 5));
}

#[test]
fn yaml_export_imports_back_to_the_same_rig() {
    let cal = calibration();
    let dir = scratch("yaml");
    let (i, e) = (dir.join("intrinsics.yml"), dir.join("extrinsics.yml"));
    coilpick::calib::export_opencv_yaml(&cal.rig, &i, &e).unwrap();
    let options = coilpick::calib::ImportOptions {
        name: cal.rig.name.clone(),
        image_size: cal.rig.image_size,
        mm_per_unit: 1.0,
        floor_distance_mm: cal.rig.reference_plane.distance_mm,
    };
    let mut back = coilpick::calib::import_opencv_yaml(&i, &e, &options).unwrap();
    back.description.clone_from(&cal.rig.description);
    assert_eq!(back, cal.rig);
}

fn copy_pairs(dir: &Path, ids: &[&str]) {
    for id in ids {
        for side in ["left", "right"] {
            let name = format!("{side}{id}.jpg");
            std::fs::copy(data_dir().join(&name), dir.join(&name)).unwrap();
        }
    }
}

#[test]
fn a_pair_without_a_board_is_skipped_and_listed() {
    let dir = scratch("blank");
    copy_pairs(&dir, &["01", "02", "03", "04"]);
    // A blank left image for pair 99, a real right one.
    image::GrayImage::from_pixel(640, 480, image::Luma([128]))
        .save(dir.join("left99.png"))
        .unwrap();
    std::fs::copy(data_dir().join("right05.jpg"), dir.join("right99.jpg")).unwrap();
    let cal = calibrate_pairs(&dir, &[], &options()).unwrap();
    assert_eq!(cal.report.pairs_found, 5);
    assert_eq!(cal.report.pairs_used, 4);
    assert_eq!(cal.report.skipped.len(), 1);
    let s = &cal.report.skipped[0];
    assert_eq!(s.id, "99");
    assert_eq!(s.left, "left99.png");
    assert!(s.reason.contains("left"), "{}", s.reason);
    assert!(cal.report.pairs.iter().all(|p| p.id != "99"));

    // Excluding two pairs leaves two usable ones: too few, and the error says why.
    let msg = calibrate_pairs(
        &dir,
        &["left01.jpg".to_owned(), "right02.jpg".to_owned()],
        &options(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        msg.contains("only 2 pair(s)") && msg.contains("99 (board not found"),
        "{msg}"
    );
}

#[test]
fn a_corrupt_image_is_an_error_naming_the_file() {
    let dir = scratch("corrupt");
    copy_pairs(&dir, &["01", "02", "03"]);
    std::fs::write(
        dir.join("right02.jpg"),
        b"\xff\xd8\xff\xe0 not really a jpeg",
    )
    .unwrap();
    let msg = calibrate_pairs(&dir, &[], &options())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("right02.jpg"), "{msg}");
}

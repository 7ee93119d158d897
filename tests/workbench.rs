//! The workbench driven through its real UI with egui_kittest: loading a pair, tuning, layers,
//! selection and details, presets through the (scripted) file dialogs, snapshots.

#![cfg(feature = "gui")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::gui::dialogs::{Ask, ScriptedDialogs};
use coilpick::gui::view::Selection;
use coilpick::gui::{StartSource, Startup, WorkbenchApp};

mod workbench_support;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use std::time::{Duration, Instant};
use workbench_support::{
    click_at, harness, harness_sized, repo, sample_startup, settle, spring_count, temp_dir,
};

#[test]
fn moving_the_threshold_changes_the_springs_found_and_undo_restores_them() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let before = spring_count(&h);
    assert!(before >= 10, "{before} springs on the sample pile");
    assert!(!h.state().unsaved());

    // The binarization threshold, edited in the tuning panel like an operator would.
    h.get_by_role_and_label(egui::accesskit::Role::SpinButton, "threshold")
        .set_value_accesskit(252.0);
    settle(&mut h);
    let after = spring_count(&h);
    assert_eq!(h.state().params().vision.binarize.threshold, 252);
    assert!(
        after < before,
        "threshold 252: {after} springs, threshold 200: {before}"
    );
    assert!(h.state().unsaved());
    assert!(
        h.query_by_label_contains("(unsaved)").is_some(),
        "no unsaved mark"
    );

    h.get_by_label("Undo").click();
    settle(&mut h);
    assert_eq!(h.state().params().vision.binarize.threshold, 200);
    assert_eq!(spring_count(&h), before);
    h.get_by_label("Redo").click();
    settle(&mut h);
    assert_eq!(h.state().params().vision.binarize.threshold, 252);
}

#[test]
fn invalid_values_are_reported_and_not_run() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let before = spring_count(&h);
    h.get_by_role_and_label(egui::accesskit::Role::SpinButton, "max_side_area_px")
        .set_value_accesskit(3.0);
    settle(&mut h);
    // max_side_area_px below min_area_px is refused with the field named; the old result stays.
    assert!(
        h.query_by_label_contains("invalid parameters").is_some(),
        "no error shown"
    );
    assert_eq!(spring_count(&h), before);
}

#[test]
fn layers_toggle_and_a_selected_spring_explains_itself() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    assert!(!h.state().layers().binary);
    h.get_by_label("binary").click();
    h.run_steps(2);
    assert!(h.state().layers().binary);
    h.get_by_label("correspondences").click();
    h.run_steps(2);
    assert!(h.state().layers().correspondences);

    // Click the first spring in the image: its left-image point, mapped to the screen.
    let r = h.state().result().unwrap();
    let at = r.detections.springs[0].left.centroid_px;
    let pos = h.state().image_to_screen(0, at).expect("view laid out");
    click_at(&mut h, pos);
    h.run_steps(2);
    let (selection, sections) = h.state().selection();
    assert_eq!(selection, Some(Selection::Spring(0)), "{sections:?}");
    assert!(sections.len() >= 2, "{sections:?}");
    // The detail panel names the conditions with their limits.
    for text in ["1-2 g_dis", "highlights in the group", "height"] {
        assert!(
            h.query_all_by_label_contains(text).next().is_some(),
            "the detail panel does not show {text:?}"
        );
    }
}

#[test]
fn presets_save_and_load_through_the_dialogs() {
    let dir = temp_dir("preset");
    let path = dir.join("tuned.json");
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.state_mut().params_mut().vision.grouping.min_highlights = 4;
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::SavePreset, &path);
    d.answer(Ask::OpenPreset, &path);
    h.state_mut().set_dialogs(Box::new(d));
    h.run_steps(1); // the unsaved mark widens the preset label: lay the bar out again
    h.get_by_label("Save as…").click();
    h.run_steps(2);
    assert!(path.is_file(), "{:?}", h.state().log_lines());
    assert!(!h.state().unsaved());
    let saved = coilpick::Params::load(&path).unwrap();
    assert_eq!(saved.vision.grouping.min_highlights, 4);

    h.state_mut().params_mut().vision.grouping.min_highlights = 7;
    h.run_steps(2);
    assert!(h.state().unsaved());
    h.get_by_label("Load…").click();
    settle(&mut h);
    assert_eq!(h.state().params().vision.grouping.min_highlights, 4);
    assert!(!h.state().unsaved());

    // A malformed preset is refused with the file named; the preset in use stays.
    std::fs::write(&path, "{ not json").unwrap();
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::OpenPreset, &path);
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Load…").click();
    h.run_steps(2);
    let log = h.state().log_lines();
    assert!(
        log.iter().any(|(err, l)| *err && l.contains("tuned.json")),
        "{log:?}"
    );
    assert_eq!(h.state().params().vision.grouping.min_highlights, 4);
}

#[test]
fn a_folder_of_pairs_steps_and_a_bad_pair_is_logged() {
    let dir = temp_dir("folder");
    for scene in ["a", "b"] {
        std::fs::create_dir_all(dir.join(scene)).unwrap();
        for side in ["left", "right"] {
            std::fs::copy(
                repo(&format!("assets/scenes/single-flat/{side}.png")),
                dir.join(scene).join(format!("{side}.png")),
            )
            .unwrap();
        }
    }
    let mut startup = Startup::embedded();
    startup.source = StartSource::Folder(dir.clone());
    let mut h = harness(startup);
    settle(&mut h);
    assert!(h.query_by_label_contains("(1/2)").is_some());
    assert_eq!(spring_count(&h), 1);
    h.get_by_label("Next >").click();
    settle(&mut h);
    assert!(h.query_by_label_contains("(2/2)").is_some());

    std::fs::write(dir.join("b/right.png"), b"garbage").unwrap();
    h.get_by_label("< Prev").click();
    h.run_steps(1);
    h.get_by_label("Next >").click();
    h.run_steps(2);
    let log = h.state().log_lines();
    assert!(
        log.iter().any(|(err, l)| *err && l.contains("right.png")),
        "{log:?}"
    );
}

#[test]
fn live_cameras_from_video_files_feed_the_pipeline() {
    use opencv::core::{Mat, Scalar, Size};
    use opencv::prelude::*;
    use opencv::videoio::VideoWriter;
    let dir = temp_dir("live");
    let left = coilpick::camera::load_gray(&repo("assets/scenes/single-flat/left.png")).unwrap();
    let right = coilpick::camera::load_gray(&repo("assets/scenes/single-flat/right.png")).unwrap();
    for (name, img) in [("left.avi", &left.image), ("right.avi", &right.image)] {
        let (w, hgt) = (img.width() as i32, img.height() as i32);
        let mut writer = VideoWriter::new(
            dir.join(name).to_str().unwrap(),
            VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap(),
            5.0,
            Size::new(w, hgt),
            false,
        )
        .unwrap();
        let mut m =
            Mat::new_rows_cols_with_default(hgt, w, opencv::core::CV_8UC1, Scalar::all(0.0))
                .unwrap();
        m.data_bytes_mut().unwrap().copy_from_slice(img.as_raw());
        for _ in 0..3 {
            writer.write(&m).unwrap();
        }
        writer.release().unwrap();
    }
    let mut h = harness(Startup::embedded());
    settle(&mut h);
    h.state_mut().start_cameras(
        &dir.join("left.avi").display().to_string(),
        &dir.join("right.avi").display().to_string(),
    );
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(30) {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
        if h.state().log_lines().iter().any(|(err, _)| *err) {
            break;
        }
    }
    settle(&mut h);
    // The single flat spring was found in the video frames, and the end of the files is
    // reported as a camera that dropped out.
    assert_eq!(spring_count(&h), 1);
    let log = h.state().log_lines();
    assert!(
        log.iter().any(|(err, l)| *err && l.contains("dropped out")),
        "{log:?}"
    );
}

/// Bright pixels of the left image as shown (the binary layer's white), counted on a render.
fn bright_pixels_in_left_image(h: &mut Harness<'static, WorkbenchApp>) -> usize {
    let size = h
        .state()
        .result()
        .map(|r| r.left.image.dimensions())
        .unwrap();
    let a = h.state().image_to_screen(0, [0.0, 0.0]).unwrap();
    let b = h
        .state()
        .image_to_screen(0, [f64::from(size.0), f64::from(size.1)])
        .unwrap();
    let shot = h.render().unwrap();
    let mut n = 0;
    for y in a.y.max(0.0) as u32..(b.y as u32).min(shot.height()) {
        for x in a.x.max(0.0) as u32..(b.x as u32).min(shot.width()) {
            n += usize::from(shot.get_pixel(x, y).0[..3].iter().all(|&c| c > 200));
        }
    }
    n
}

#[test]
fn the_binary_layer_shows_the_newest_result_though_it_was_off_when_that_came() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.get_by_label("highlights").click();
    h.get_by_label("binary").click();
    h.run_steps(2);
    let at_200 = bright_pixels_in_left_image(&mut h);
    assert!(at_200 > 1000, "{at_200} white pixels at threshold 200");
    // Off while the threshold moves: the new binary images are held back, not uploaded.
    h.get_by_label("binary").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::SpinButton, "threshold")
        .set_value_accesskit(252.0);
    settle(&mut h);
    h.get_by_label("binary").click();
    h.run_steps(2);
    let at_252 = bright_pixels_in_left_image(&mut h);
    assert!(
        at_252 * 10 < at_200 * 8,
        "{at_252} white pixels at threshold 252 against {at_200} at 200"
    );
}

#[test]
fn snapshots_of_the_main_screen_and_the_detail_panel() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    // The sample pile has matched groups that are no spring (inner walls, below the floor):
    // the status bar counts them.
    assert!(h.query_by_label_contains("dropped as no spring").is_some());
    h.snapshot("main_screen");
    h.state_mut().select(Some(Selection::Spring(0)));
    h.run_steps(3);
    h.snapshot("detail_panel");
}

#[test]
fn snapshot_of_the_detail_panel_at_1280x720() {
    let mut h = harness_sized(sample_startup(), [1280.0, 720.0]);
    settle(&mut h);
    h.state_mut().select(Some(Selection::Spring(0)));
    h.run_steps(3);
    h.snapshot("detail_panel_1280x720");
}

#[test]
fn the_parallax_fit_window_collects_fits_and_applies_a_b_c() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.get_by_label("Fit a, b, c…").click();
    h.run_steps(2);
    h.get_by_label("Add from truth").click();
    h.run_steps(2);
    let n = h.state_mut().fit_panel_mut().samples.len();
    assert!(n >= 8, "{n} samples from the sample pile's truth");
    h.get_by_label("Run fit").click();
    h.run_steps(2);
    let fit = h.state_mut().fit_panel_mut().fit.clone().expect("fitted");
    assert_eq!(fit.samples, n);
    assert!(fit.rms_fitted_mm <= fit.rms_uncorrected_mm, "{fit:?}");
    h.get_by_label("Apply to the preset").click();
    settle(&mut h);
    let pose = &h.state().params().vision.pose;
    assert_eq!(pose.parallax_a_px_per_deg, fit.a_px_per_deg);
    assert_eq!(pose.parallax_c_px, fit.c_px);
    assert!(h.state().unsaved());

    // With the tilt terms of theta: g and h are fitted, plotted over theta and applied too.
    h.get_by_label("fit g, h of theta too").click();
    h.run_steps(2);
    h.get_by_label("Run fit").click();
    h.run_steps(2);
    let tilted = h
        .state_mut()
        .fit_panel_mut()
        .fit
        .clone()
        .expect("fitted with theta");
    assert!(tilted.g_px != 0.0 && tilted.h_px != 0.0, "{tilted:?}");
    h.get_by_label("plot over theta").click();
    h.run_steps(2);
    h.get_by_label("Apply to the preset").click();
    settle(&mut h);
    let pose = &h.state().params().vision.pose;
    assert_eq!(pose.parallax_g_px, tilted.g_px);
    assert_eq!(pose.parallax_h_px, tilted.h_px);

    // The samples round-trip through a CSV file.
    let path = temp_dir("fit").join("samples.csv");
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::SaveSamples, &path);
    d.answer(Ask::OpenSamples, &path);
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Save CSV…").click();
    h.run_steps(2);
    h.get_by_label("Clear").click();
    h.run_steps(2);
    assert!(h.state_mut().fit_panel_mut().samples.is_empty());
    h.get_by_label("Load CSV…").click();
    h.run_steps(2);
    assert_eq!(h.state_mut().fit_panel_mut().samples.len(), n);
}

#[test]
fn the_calibration_window_calibrates_drops_a_pair_and_recalibrates() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let mut d = ScriptedDialogs::default();
    d.answer(
        Ask::OpenChessboards,
        repo("tests/data/opencv-stereo-chessboard"),
    );
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Calibrate…").click();
    h.run_steps(2);
    h.get_by_label("Pairs folder…").click();
    h.run_steps(2);
    h.get_by_label("Calibrate").click();
    settle(&mut h);
    let msg = h.state_mut().calib_panel_mut().message.clone();
    assert!(msg.starts_with("13 of 13 pairs"), "{msg}");
    let rms = h
        .state_mut()
        .calib_panel_mut()
        .result
        .as_ref()
        .unwrap()
        .report
        .rms_px;
    assert!(rms < 1.0, "{rms}");
    // Corners of the first pair are drawn; drop it and recalibrate.
    assert!(h.query_by_label_contains("54 corners found").is_some());
    h.get_all_by_label("drop").next().unwrap().click();
    h.run_steps(2);
    h.get_by_label("Recalibrate").click();
    settle(&mut h);
    let msg = h.state_mut().calib_panel_mut().message.clone();
    assert!(
        msg.starts_with("12 of 13 pairs") || msg.starts_with("12 of 12 pairs"),
        "{msg}"
    );
}

#[test]
fn the_camera_to_robot_window_fits_points_and_stores_the_transform() {
    let dir = temp_dir("robot");
    let calib = dir.join("rig.json");
    std::fs::copy(repo("calib/paper-env-a.json"), &calib).unwrap();
    // Six touched points under a known transform: 30 deg about z, then a shift.
    let (s, c) = 30f64.to_radians().sin_cos();
    let mut csv = String::from("cam_x_mm,cam_y_mm,cam_z_mm,robot_x_mm,robot_y_mm,robot_z_mm\n");
    for p in [
        [0.0, 0.0, 700.0],
        [60.0, 0.0, 720.0],
        [0.0, 50.0, 760.0],
        [-40.0, 30.0, 740.0],
        [30.0, -45.0, 700.0],
        [10.0, 10.0, 780.0],
    ] {
        let r = [
            c * p[0] - s * p[1] + 400.0,
            s * p[0] + c * p[1] - 20.0,
            p[2] - 900.0,
        ];
        csv.push_str(&format!(
            "{},{},{},{},{},{}\n",
            p[0], p[1], p[2], r[0], r[1], r[2]
        ));
    }
    let points = dir.join("points.csv");
    std::fs::write(&points, csv).unwrap();
    let mut startup = sample_startup();
    startup.rig = coilpick::calib::load_rig(&calib).unwrap();
    startup.calib_path = Some(calib.clone());
    let mut h = harness(startup);
    settle(&mut h);
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::OpenRobotPoints, &points);
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Camera to robot…").click();
    h.run_steps(2);
    h.get_by_label("Load points…").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("RMS 0.000 mm").is_some());
    h.get_by_label("Store in the calibration").click();
    h.run_steps(2);
    let stored = coilpick::calib::load_rig(&calib).unwrap();
    let t = stored.robot_from_camera.expect("stored in the file");
    assert!((t.translation_mm[0] - 400.0).abs() < 1e-6, "{t:?}");
    assert!((t.rotation[1][0] - s).abs() < 1e-9, "{t:?}");

    // Points on one line are refused with a message, nothing is stored.
    std::fs::write(
        &points,
        "cam_x_mm,cam_y_mm,cam_z_mm,robot_x_mm,robot_y_mm,robot_z_mm\n0,0,700,1,1,1\n10,0,700,2,1,1\n20,0,700,3,1,1\n",
    )
    .unwrap();
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::OpenRobotPoints, &points);
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Load points…").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("collinear").is_some());
    assert!(h.query_by_label("Store in the calibration").is_none());
}

/// Steps until the robot window's commands are done and a fresh state has been read.
fn settle_robot(h: &mut Harness<'static, WorkbenchApp>) {
    let start = Instant::now();
    while h.state_mut().robot_mut().busy() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "robot command hangs"
        );
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    for _ in 0..40 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn the_robot_window_jogs_the_simulated_arm_within_the_limits() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.get_by_label("Robot…").click();
    h.run_steps(2);
    // The workspace ends 6 mm above the home pose (z 400 mm).
    h.state_mut().robot_mut().safety.workspace_max_mm[2] = 406.0;
    h.get_by_label("Connect").click();
    h.run_steps(1);
    settle_robot(&mut h);
    assert!(h.state_mut().robot_mut().connected());
    let z0 = h
        .state_mut()
        .robot_mut()
        .state()
        .expect("state read")
        .pose
        .z_mm;
    h.get_by_label("+x").click();
    h.run_steps(1);
    settle_robot(&mut h);
    let s = h.state_mut().robot_mut().state().unwrap().clone();
    assert!((s.pose.x_mm - 405.0).abs() < 0.01, "{}", s.pose);
    assert!(s.servo_on);
    // Two 5 mm steps up: the first fits, the second would leave the workspace and is refused.
    h.get_by_label("+z").click();
    h.run_steps(1);
    settle_robot(&mut h);
    h.get_by_label("+z").click();
    h.run_steps(1);
    settle_robot(&mut h);
    let z = h.state_mut().robot_mut().state().unwrap().pose.z_mm;
    assert!((z - (z0 + 5.0)).abs() < 0.01, "z {z}, started at {z0}");
    let refused = h
        .state_mut()
        .robot_mut()
        .messages
        .iter()
        .any(|(err, m)| *err && m.contains("z") && m.contains("406"));
    assert!(refused, "{:?}", h.state_mut().robot_mut().messages);
    h.get_by_label("Close gripper").click();
    h.run_steps(1);
    settle_robot(&mut h);
    assert_eq!(
        h.state_mut().robot_mut().state().unwrap().gripper,
        coilpick::robot::Gripper::Closed
    );
    h.get_by_label("STOP").click();
    h.run_steps(1);
    settle_robot(&mut h);
}

#[test]
fn a_new_pile_is_rendered_in_the_background_and_detected() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let sample_label_springs = spring_count(&h);
    // A small pile so the render is quick (the top bar's spring count and seed).
    h.state_mut().set_new_pile(4, 1);
    h.run_steps(2);
    h.get_by_label("New pile").click();
    h.run_steps(2);
    assert!(h.state().busy(), "the render runs in the background");
    settle(&mut h);
    let log = h.state().log_lines();
    assert!(
        log.iter()
            .any(|(e, l)| !e && l.contains("4 springs, seed 1 rendered")),
        "{log:?}"
    );
    assert!(
        h.query_by_label_contains("simulated cell: 4 springs, seed 1")
            .is_some()
    );
    let found = spring_count(&h);
    assert!(
        (1..=4).contains(&found),
        "{found} springs in a pile of 4 (sample had {sample_label_springs})"
    );
}

#[test]
fn a_new_pile_can_be_cancelled_and_the_images_stay() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let before = spring_count(&h);
    // A large pile: pouring it takes many seconds, so Cancel comes while it pours.
    h.state_mut().set_new_pile(90, 3);
    h.run_steps(2);
    h.get_by_label("New pile").click();
    h.run_steps(2);
    assert!(h.state().busy());
    let start = Instant::now();
    h.get_by_label("Cancel pile").click();
    settle(&mut h);
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "cancelled within seconds, not after the pour: {:?}",
        start.elapsed()
    );
    let log = h.state().log_lines();
    assert!(
        log.iter()
            .any(|(e, l)| !e && l.contains("the new pile was cancelled")),
        "{log:?}"
    );
    assert!(
        h.query_by_label_contains("simulated cell: 90 springs")
            .is_none()
    );
    assert_eq!(spring_count(&h), before, "the images shown stay");
}

#[test]
fn picking_cycles_run_in_the_background_are_shown_recorded_and_replayed() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    let root = std::env::temp_dir().join(format!("coilpick-wb-picking-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let session = root.join("session");
    let mut d = ScriptedDialogs::default();
    d.answer(Ask::RecordFolder, &session);
    h.state_mut().set_dialogs(Box::new(d));
    h.get_by_label("Picking…").click();
    h.run_steps(2);
    {
        let p = h.state_mut().picking_mut();
        p.springs = 4;
        p.runs = 1;
        p.seed = 7;
    }
    h.get_by_label("Choose…").click();
    h.run_steps(2);
    assert_eq!(
        h.state_mut().picking_mut().record_dir.as_deref(),
        Some(session.as_path())
    );
    h.get_by_label("Run cycles").click();
    h.run_steps(2);
    assert!(h.state_mut().picking_mut().running());
    let start = Instant::now();
    while h.state_mut().picking_mut().running() {
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "the trial never ended"
        );
        h.step();
        std::thread::sleep(Duration::from_millis(20));
    }
    settle(&mut h);
    let p = h.state_mut().picking_mut();
    assert!(p.error.is_none(), "{:?}", p.error);
    let attempts = p.attempts.len();
    assert!(attempts >= 1);
    let report = p.report.clone().expect("a report");
    assert_eq!(report.runs[0].attempts.len(), attempts);
    assert_eq!(p.per_run().len(), 1);
    // The last cycle's pair is in the main view.
    assert!(
        h.query_by_label_contains("picking run 1, attempt")
            .is_some()
    );
    // Every cycle (each attempt and each stir) was recorded; replay opens the session and
    // shows the recorded decision of the first: a pick, or a stir when the run began with one.
    let stirs = &report.runs[0].stirs;
    assert_eq!(
        coilpick::pick::session::cycles_in(&session).unwrap().len(),
        attempts + stirs.len()
    );
    h.get_by_label("Replay session").click();
    h.run_steps(2);
    settle(&mut h);
    let first = if stirs.first().is_some_and(|s| s.after_attempts == 0) {
        "recorded: run 1 cycle 1: stirred the pile"
    } else {
        "recorded: run 1 cycle 1: detection #"
    };
    assert!(h.query_by_label_contains(first).is_some(), "{first}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn go_to_grasp_plans_the_selected_spring_shows_the_path_and_moves_after_confirmation() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.get_by_label("Robot…").click();
    h.run_steps(2);
    h.state_mut().robot_mut().override_percent = 30.0;
    h.get_by_label("Connect").click();
    h.run_steps(1);
    settle_robot(&mut h);
    // The highest spring whose approach is free.
    let mut planned = None;
    let mut drawn_refusals = 0;
    for k in 0..10 {
        h.state_mut().select(Some(Selection::Spring(k)));
        h.run_steps(1);
        h.get_by_label("Go to grasp of the selected spring…")
            .click();
        // The plan is made on the planning thread; settle waits until it is back.
        settle(&mut h);
        if h.state_mut().robot_mut().pending.is_some() {
            planned = Some(k);
            break;
        }
        let msgs = &h.state_mut().robot_mut().messages;
        assert!(
            msgs.last()
                .is_some_and(|(e, m)| *e && m.starts_with(&format!("spring #{}:", k + 1))),
            "{msgs:?}"
        );
        // A blocked grasp is drawn: the gripper's three boxes at its best approach.
        let blocked = msgs
            .last()
            .is_some_and(|(_, m)| m.contains("approaches blocked"));
        let refused = h.state().refused_pick();
        if blocked {
            let (spring, drawing) = refused.expect("a blocked grasp is drawn");
            assert_eq!(spring, k);
            drawn_refusals += 1;
            assert_eq!(drawing.edges_px.len(), 36);
            assert_eq!(drawing.edges_top_mm.len(), 36);
            assert!(drawing.label.starts_with("refused: best approach keeps"));
            assert!(
                drawing
                    .edges_px
                    .iter()
                    .flatten()
                    .flatten()
                    .flatten()
                    .all(|v| v.is_finite())
            );
        }
    }
    // Selecting another spring takes the drawing away with the plan.
    assert!(
        h.state()
            .refused_pick()
            .is_none_or(|(spring, _)| Some(Selection::Spring(spring)) == h.state().selection().0)
    );
    // The sample pile's highest spring lies against a wall: at least one refusal was drawn.
    assert!(
        drawn_refusals > 0,
        "no blocked grasp among the springs tried"
    );
    let k = planned.expect("one of the ten highest springs can be picked");
    assert!(
        h.query_by_label(&format!("Pick spring #{}?", k + 1))
            .is_some()
    );
    let lift = h
        .state_mut()
        .robot_mut()
        .pending
        .clone()
        .unwrap()
        .path
        .poses[2];
    // Nothing moves before the confirmation.
    let before = h.state_mut().robot_mut().state().unwrap().pose;
    h.run_steps(5);
    assert_eq!(h.state_mut().robot_mut().state().unwrap().pose, before);
    h.get_by_label("Move: approach, grasp, close, lift").click();
    h.run_steps(1);
    settle_robot(&mut h);
    let s = h.state_mut().robot_mut().state().unwrap().clone();
    assert!(s.pose.distance_mm(&lift) < 0.01, "{} vs {lift}", s.pose);
    assert_eq!(s.gripper, coilpick::robot::Gripper::Closed);
    assert!(h.state_mut().robot_mut().pending.is_none());
    let msgs = &h.state_mut().robot_mut().messages;
    assert!(
        msgs.iter()
            .any(|(e, m)| !e && m == &format!("pick spring #{}: done", k + 1)),
        "{msgs:?}"
    );
}

#[test]
fn a_pair_that_cannot_be_detected_in_is_shown_without_the_last_result() {
    let mut h = harness(sample_startup());
    settle(&mut h);
    assert!(spring_count(&h) > 10);
    // A 640x480 chessboard pair on the 1296x964 rig: detection fails.
    let data = repo("tests/data/opencv-stereo-chessboard");
    h.state_mut()
        .load_pair(&data.join("left01.jpg"), &data.join("right01.jpg"));
    settle(&mut h);
    assert!(
        h.state().result().is_none(),
        "the last pair's result is still shown"
    );
    let log = h.state().log_lines();
    assert!(
        log.iter().any(|(err, l)| *err && l.contains("640x480")),
        "{log:?}"
    );
    assert!(
        h.state()
            .frame_label()
            .is_some_and(|l| l.contains("left01.jpg"))
    );
}

//! The `coilpick` binary as a user runs it: output contract, exit codes, error messages.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn coilpick(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coilpick"))
        .args(args)
        .output()
        .unwrap()
}

fn sample(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/sample")
        .join(name)
        .display()
        .to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coilpick-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_one_line_error(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "stderr: {}", stderr(o));
    let err = stderr(o);
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("coilpick: error: "), "{err}");
    assert!(err.contains(needle), "`{needle}` not in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn detect_prints_the_json_contract_and_an_overlay() {
    let dir = scratch("detect");
    let overlay = dir.join("o.png");
    let o = coilpick(&[
        "detect",
        "--left",
        &sample("left.png"),
        "--right",
        &sample("right.png"),
        "--overlay",
        overlay.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["image_size"], serde_json::json!([1296, 964]));
    for key in [
        "rectify",
        "highlights",
        "grouping",
        "stereo",
        "pose",
        "total",
    ] {
        assert!(v["timings_ms"][key].is_f64(), "timings_ms.{key}");
    }
    let springs = v["springs"].as_array().unwrap();
    assert!(springs.len() >= 15, "only {} springs", springs.len());
    let mut last_height = f64::MAX;
    for (i, s) in springs.iter().enumerate() {
        assert_eq!(s["id"], i);
        assert!(matches!(s["kind"].as_str(), Some("side" | "end_face")));
        let axis: Vec<f64> = s["axis"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((axis.iter().map(|a| a * a).sum::<f64>() - 1.0).abs() < 1e-9);
        assert!(axis[2] <= 1e-12, "axis must point toward the cameras");
        let theta = s["theta_deg"].as_f64().unwrap();
        assert!((0.0..=90.0).contains(&theta));
        let phi = s["phi_deg"].as_f64().unwrap();
        assert!((-90.0..=90.0).contains(&phi));
        for key in ["center_mm", "grasp_mm"] {
            assert_eq!(s[key].as_array().unwrap().len(), 3);
        }
        assert!(s["left"]["centroid_px"].is_array() && s["right"]["highlights"].is_array());
        // Pick order: highest grasp point first.
        let grasp_z = s["grasp_mm"][2].as_f64().unwrap();
        let grasp_height = 782.0 - grasp_z;
        assert!(grasp_height <= last_height + 1e-9);
        last_height = grasp_height;
    }
    let image = image::open(&overlay).unwrap();
    assert_eq!((image.width(), image.height()), (2592, 964));
}

#[test]
fn bad_inputs_give_one_line_errors_and_exit_2() {
    let dir = scratch("bad");
    let missing = dir.join("nope.png");
    let o = coilpick(&[
        "detect",
        "--left",
        missing.to_str().unwrap(),
        "--right",
        &sample("right.png"),
    ]);
    assert_one_line_error(&o, "nope.png");

    let small = dir.join("small.png");
    image::GrayImage::new(640, 480).save(&small).unwrap();
    let o = coilpick(&[
        "detect",
        "--left",
        &sample("left.png"),
        "--right",
        small.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "640x480");

    // A pair of the right kind but not the calibration's size.
    let o = coilpick(&[
        "detect",
        "--left",
        small.to_str().unwrap(),
        "--right",
        small.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "calibration is for 1296x964");

    let corrupt = dir.join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nbroken").unwrap();
    let o = coilpick(&[
        "detect",
        "--left",
        corrupt.to_str().unwrap(),
        "--right",
        &sample("right.png"),
    ]);
    assert_one_line_error(&o, "corrupt.png");

    let calib = dir.join("calib.json");
    std::fs::write(&calib, "{ \"name\": \"x\", ").unwrap();
    let o = coilpick(&[
        "detect",
        "--left",
        &sample("left.png"),
        "--right",
        &sample("right.png"),
        "--calib",
        calib.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "calib.json");

    let preset = dir.join("preset.json");
    let mut value: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring.json"),
        )
        .unwrap(),
    )
    .unwrap();
    value["highlights"]["connectivity"] = serde_json::json!(6);
    std::fs::write(&preset, value.to_string()).unwrap();
    let o = coilpick(&[
        "detect",
        "--left",
        &sample("left.png"),
        "--right",
        &sample("right.png"),
        "--preset",
        preset.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "highlights.connectivity");
}

#[test]
fn empty_scene_and_colour_images() {
    let dir = scratch("empty");
    let dark = dir.join("dark.png");
    image::RgbImage::from_pixel(1296, 964, image::Rgb([20, 30, 25]))
        .save(&dark)
        .unwrap();
    let o = coilpick(&[
        "detect",
        "--left",
        dark.to_str().unwrap(),
        "--right",
        dark.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["springs"], serde_json::json!([]));
    assert!(
        stderr(&o).contains("colour image converted to grayscale"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_scene_without_springs_has_no_recall_rather_than_a_perfect_one() {
    let dir = scratch("no-springs");
    let scene = dir.join("scene");
    let o = coilpick(&["sim", "--springs", "0", "--out", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = coilpick(&["eval", "--json", scene.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["scenes"], 1);
    for figure in [
        "recall_all",
        "recall_pickable",
        "precision",
        "mean_abs_height_mm",
    ] {
        assert!(v.get(figure).is_none(), "{figure} given without data: {v}");
    }
    let o = coilpick(&["eval", scene.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("recall (all)          n/a"), "{table}");
}

#[test]
fn demo_prints_a_table() {
    let o = coilpick(&["demo"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("springs in"), "{text}");
    assert!(text.contains("theta"), "{text}");
}

#[test]
fn calib_import_writes_a_rig_that_detect_accepts() {
    let dir = scratch("import");
    let intrinsics = dir.join("intrinsics.yml");
    let extrinsics = dir.join("extrinsics.yml");
    let matrix = |name: &str, rows: u32, cols: u32, data: &str| {
        format!(
            "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]\n"
        )
    };
    std::fs::write(
        &intrinsics,
        format!(
            "%YAML:1.0\n---\n{}{}{}{}",
            matrix("M1", 3, 3, "4600., 0., 650., 0., 4600., 480., 0., 0., 1."),
            matrix("D1", 1, 5, "-0.05, 0.01, 0., 0., 0."),
            matrix("M2", 3, 3, "4610., 0., 640., 0., 4610., 484., 0., 0., 1."),
            matrix("D2", 1, 5, "-0.04, 0.01, 0., 0., 0.")
        ),
    )
    .unwrap();
    std::fs::write(
        &extrinsics,
        format!(
            "%YAML:1.0\n---\n{}{}",
            matrix(
                "R",
                3,
                3,
                "0.99998, 0., 0.006, 0., 1., 0., -0.006, 0., 0.99998"
            ),
            matrix("T", 3, 1, "-1.7, 0.01, 0.02")
        ),
    )
    .unwrap();
    let out = dir.join("lab.json");
    let o = coilpick(&[
        "calib",
        "import",
        "--intrinsics",
        intrinsics.to_str().unwrap(),
        "--extrinsics",
        extrinsics.to_str().unwrap(),
        "--image-size",
        "1296x964",
        "--mm-per-unit",
        "30",
        "--floor-mm",
        "782",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = coilpick(&["calib", "show", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("rectified with OpenCV") && text.contains("baseline 51.0"),
        "{text}"
    );
    // Detection runs through rectification with the imported rig.
    let o = coilpick(&[
        "detect",
        "--left",
        &sample("left.png"),
        "--right",
        &sample("right.png"),
        "--calib",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A negative scale reaches the check (not clap's "unexpected argument") and is refused.
    let o = coilpick(&[
        "calib",
        "import",
        "--intrinsics",
        intrinsics.to_str().unwrap(),
        "--extrinsics",
        extrinsics.to_str().unwrap(),
        "--image-size",
        "1296x964",
        "--mm-per-unit",
        "-30",
        "--floor-mm",
        "782",
        "--out",
        dir.join("negative.json").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("positive number, got -30"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("negative.json").exists());

    // A rotation that is not one is refused, naming the file and the key.
    std::fs::write(
        &extrinsics,
        format!(
            "%YAML:1.0\n---\n{}{}",
            matrix("R", 3, 3, "1., 0.5, 0., 0., 1., 0., 0., 0., 1."),
            matrix("T", 3, 1, "-1.7, 0., 0.")
        ),
    )
    .unwrap();
    let o = coilpick(&[
        "calib",
        "import",
        "--intrinsics",
        intrinsics.to_str().unwrap(),
        "--extrinsics",
        extrinsics.to_str().unwrap(),
        "--image-size",
        "1296x964",
        "--floor-mm",
        "782",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "right_from_left.rotation");
    assert!(stderr(&o).contains("extrinsics.yml"));
}

#[test]
fn sim_writes_a_scene_that_eval_judges() {
    let dir = scratch("sim");
    let scene = dir.join("one");
    let o = coilpick(&[
        "sim",
        "--single",
        "--theta",
        "0",
        "--phi",
        "-30",
        "--seed",
        "3",
        "--out",
        scene.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["left.png", "right.png", "truth.json"] {
        assert!(scene.join(name).is_file(), "{name} missing");
    }
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scene.join("truth.json")).unwrap()).unwrap();
    let spring = &truth["springs"][0];
    assert!((spring["theta_deg"].as_f64().unwrap()).abs() < 1e-6);
    assert!((spring["phi_deg"].as_f64().unwrap() + 30.0).abs() < 1e-6);
    assert!((spring["height_mm"].as_f64().unwrap() - 9.0).abs() < 1e-6);
    assert_eq!(spring["visible_fraction"], 1.0);
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring-sim.json");
    let o = coilpick(&[
        "eval",
        scene.to_str().unwrap(),
        "--json",
        "--preset",
        preset.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["scenes"], 1);
    assert_eq!(summary["recall_all"], 1.0, "{summary}");
    assert!(
        summary["flat"]["mean_abs_height_mm"].as_f64().unwrap() < 1.5,
        "{summary}"
    );

    // A cell file with a bad value is refused, naming the file and the field.
    let cell = dir.join("cell.json");
    let mut value: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper-cell.json"),
        )
        .unwrap(),
    )
    .unwrap();
    value["steel"]["roughness"] = serde_json::json!(-1.0);
    std::fs::write(&cell, value.to_string()).unwrap();
    let o = coilpick(&[
        "sim",
        "--single",
        "--out",
        dir.join("x").to_str().unwrap(),
        "--cell",
        cell.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "steel.roughness");
    assert!(stderr(&o).contains("cell.json"));
}

/// Whether two JSON values have the same shape and numbers equal to 1e-9.
fn same_numbers(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() <= 1e-9
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_numbers(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_numbers(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn eval_saves_the_scenes_it_generates_and_judges_them_the_same_when_read_back() {
    let dir = scratch("eval-save");
    let saved = dir.join("scenes");
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring-sim.json");
    let preset = preset.to_str().unwrap();
    let o = coilpick(&[
        "eval",
        "--singles",
        "2",
        "--seed",
        "5",
        "--json",
        "--preset",
        preset,
        "--save-scenes",
        saved.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let generated: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let folders: Vec<PathBuf> = ["single-000", "single-001"]
        .iter()
        .map(|name| saved.join(name))
        .collect();
    for folder in &folders {
        for name in ["left.png", "right.png", "truth.json"] {
            assert!(
                folder.join(name).is_file(),
                "{}/{name} missing",
                folder.display()
            );
        }
    }
    let mut args = vec!["eval", "--json", "--preset", preset];
    args.extend(folders.iter().map(|f| f.to_str().unwrap()));
    let o = coilpick(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let read_back: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The same figures (the truth's numbers pass through JSON text: equal to 1e-9).
    assert!(
        same_numbers(&generated, &read_back),
        "{generated}\n{read_back}"
    );
    assert_eq!(read_back["scenes"], 2);

    // Saving needs generated scenes.
    let o = coilpick(&[
        "eval",
        folders[0].to_str().unwrap(),
        "--save-scenes",
        saved.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "--save-scenes");
}

#[test]
fn eval_judges_the_committed_sample_scenes() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
    let mut args = vec![
        "eval".to_owned(),
        "--json".to_owned(),
        "--preset".to_owned(),
    ];
    args.push(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("presets/paper-spring-sim.json")
            .display()
            .to_string(),
    );
    for name in ["single-flat", "single-inclined", "single-upright"] {
        args.push(scenes.join(name).display().to_string());
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = coilpick(&refs);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["scenes"], 3);
    assert_eq!(summary["recall_all"], 1.0, "{summary}");
    assert_eq!(summary["precision"], 1.0, "{summary}");
    assert!(
        summary["mean_abs_height_mm"].as_f64().unwrap() < 3.0,
        "{summary}"
    );
}

#[test]
fn the_workbench_renderer_is_glow_or_wgpu_and_anything_else_is_refused() {
    let o = coilpick(&["gui", "--renderer", "vulkan"]);
    assert_eq!(o.status.code(), Some(2), "stderr: {}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("vulkan") && err.contains("glow") && err.contains("wgpu"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let help = String::from_utf8_lossy(&coilpick(&["gui", "--help"]).stdout).into_owned();
    assert!(help.contains("--renderer"), "{help}");
}

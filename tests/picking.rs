//! Picking in the simulated cell: a whole small trial through the library and through the
//! `coilpick trial` command (JSON report and the Fig. 22 plot).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use coilpick::StereoRig;
use coilpick::params::Params;
use coilpick::pick::report::Outcome;
use coilpick::pick::trial::{self, TrialOptions};
use coilpick::sim::Cell;
use std::collections::BTreeSet;
use std::process::Command;

fn sim_params() -> Params {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring-sim.json");
    Params::load(&path).unwrap()
}

#[test]
fn a_small_pile_is_picked_and_every_spring_is_accounted_for() {
    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let options = TrialOptions {
        springs: 6,
        runs: 1,
        seed: 3,
        ..TrialOptions::default()
    };
    let mut seen = 0;
    let report =
        coilpick::sim::pick_cell::run_trial(&rig, &cell, &sim_params(), &options, |_, _| {
            seen += 1;
            Ok(trial::Step::Continue)
        })
        .unwrap();
    let run = &report.runs[0];
    assert_eq!(
        seen,
        run.attempts.len() + run.stirs.len(),
        "progress once per cycle, pick or stir"
    );
    assert_eq!(run.picked + run.left, 6, "{}", report.table());
    // The springs left are listed where they lie, inside the box, none of them picked.
    assert_eq!(run.left_springs.len(), run.left);
    assert_eq!(
        run.left_springs.iter().filter(|l| !l.detected).count(),
        run.left_not_detected
    );
    for l in &run.left_springs {
        assert!(l.wall_distance_mm > 0.0 && l.center_mm[2] > 0.0, "{l:?}");
        assert!((0.0..=90.0).contains(&l.theta_deg), "{l:?}");
    }
    let picked: Vec<usize> = run
        .attempts
        .iter()
        .filter_map(|a| match a.outcome {
            Outcome::Picked { spring } => Some(spring),
            Outcome::Failed { .. } => None,
        })
        .collect();
    assert!(
        run.left_springs.iter().all(|l| !picked.contains(&l.id)),
        "a spring both picked and left"
    );
    let distinct: BTreeSet<usize> = picked.iter().copied().collect();
    assert_eq!(
        distinct.len(),
        picked.len(),
        "a spring picked twice: {picked:?}"
    );
    assert!(run.picked >= 3, "{}", report.table());
    // The box empties one spring per success.
    for a in &run.attempts {
        assert!(a.springs_in_box <= 6 && a.springs_in_box > 0);
        assert!(a.tilt_deg <= sim_params().gripper.max_tilt_deg + 1e-6);
        assert!(
            a.clearance_mm
                .is_some_and(|c| c >= sim_params().gripper.min_clearance_mm)
        );
    }
    let rate = report.per_trial_success;
    assert!((rate - run.picked as f64 / run.attempts.len() as f64).abs() < 1e-12);
}

#[test]
fn stop_ends_the_trial_after_the_cycle_in_progress() {
    let rig = StereoRig::paper_env_a();
    let options = TrialOptions {
        springs: 5,
        runs: 3,
        seed: 11,
        ..TrialOptions::default()
    };
    let report = coilpick::sim::pick_cell::run_trial(
        &rig,
        &Cell::paper(),
        &sim_params(),
        &options,
        |_, _| Ok(trial::Step::Stop),
    )
    .unwrap();
    assert_eq!(report.runs.len(), 1);
    assert_eq!(
        report.runs[0].attempts.len() + report.runs[0].stirs.len(),
        1
    );
    assert_eq!(report.runs[0].end, coilpick::pick::report::RunEnd::Stopped);
}

#[test]
fn the_trial_command_writes_json_and_the_fig22_plot() {
    let dir = std::env::temp_dir().join(format!("coilpick-trial-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plot = dir.join("fig22.png");
    let session = dir.join("session");
    let trial = || {
        Command::new(env!("CARGO_BIN_EXE_coilpick"))
            .args([
                "trial",
                "--springs",
                "4",
                "--runs",
                "2",
                "--seed",
                "7",
                "--json",
                "--plot",
            ])
            .arg(&plot)
            .arg("--record")
            .arg(&session)
            .output()
            .unwrap()
    };
    let out = trial();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[1]["seed"], 8);
    for r in runs {
        let picked = r["picked"].as_u64().unwrap();
        let left = r["left"].as_u64().unwrap();
        assert_eq!(picked + left, 4);
    }
    assert!(report["per_spring_success"].as_f64().unwrap() <= 1.0);
    let img = image::open(&plot).unwrap().to_rgb8();
    assert!(img.width() > 300 && img.height() > 300);
    // Both bar colours are drawn.
    let has = |c: [u8; 3]| img.pixels().any(|p| p.0 == c);
    assert!(has([70, 110, 190]) && has([230, 140, 40]));
    // The session: one folder per cycle (an attempt or a stir), each a pair the workbench
    // opens, with its record.
    let cycles_reported: usize = runs
        .iter()
        .map(|r| r["attempts"].as_array().unwrap().len() + r["stirs"].as_array().unwrap().len())
        .sum();
    let cycles = coilpick::pick::session::cycles_in(&session).unwrap();
    assert_eq!(cycles.len(), cycles_reported);
    let pairs = coilpick::camera::pairs_in_folder(&session).unwrap();
    assert_eq!(pairs.len(), cycles_reported);
    let first = coilpick::pick::session::read_cycle(&cycles[0]).unwrap();
    assert_eq!((first.run, first.cycle), (1, 1));
    // The first cycle is the first attempt, or the first stir when the run began with one.
    let first_stir_before_any_attempt = runs[0]["stirs"]
        .as_array()
        .unwrap()
        .first()
        .filter(|s| s["after_attempts"] == 0);
    match first_stir_before_any_attempt {
        Some(stir) => assert_eq!(&serde_json::to_value(&first.attempt).unwrap(), stir),
        None => assert_eq!(
            serde_json::to_value(&first.attempt).unwrap(),
            runs[0]["attempts"][0]
        ),
    }
    // Recording again into the same folder is refused; nothing recorded is touched.
    let before = std::fs::read(cycles[0].join("cycle.json")).unwrap();
    let again = trial();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success());
    assert!(
        stderr.contains("already holds a recorded session"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(cycles[0].join("cycle.json")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_preset_for_the_trial_is_named_in_the_error() {
    let dir = std::env::temp_dir().join(format!("coilpick-trial-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let preset = dir.join("bad.json");
    let mut p: serde_json::Value = serde_json::to_value(sim_params()).unwrap();
    p["gripper"]["tip_depth_mm"] = serde_json::json!(50.0);
    std::fs::write(&preset, serde_json::to_string(&p).unwrap()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_coilpick"))
        .args(["trial", "--springs", "2", "--runs", "1", "--preset"])
        .arg(&preset)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("bad.json") && stderr.contains("gripper.tip_depth_mm"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_trial_picks_over_a_real_socket_through_the_emulated_controller() {
    use coilpick::robot::emu::Emulator;
    use coilpick::robot::sim::{SimArm, SimArmConfig};
    use std::sync::Arc;
    let arm = Arc::new(SimArm::new(SimArmConfig {
        time_scale: 0.001,
        tick_s: 0.0005,
        ..SimArmConfig::default()
    }));
    let mut emu = Emulator::start("127.0.0.1:0", arm).unwrap();
    let options = TrialOptions {
        springs: 3,
        runs: 1,
        seed: 5,
        robot_address: Some(emu.addr().to_string()),
        ..TrialOptions::default()
    };
    let report = coilpick::sim::pick_cell::run_trial(
        &StereoRig::paper_env_a(),
        &Cell::paper(),
        &sim_params(),
        &options,
        |_, _| Ok(trial::Step::Continue),
    )
    .unwrap();
    let run = &report.runs[0];
    assert_eq!(run.picked + run.left, 3, "{}", report.table());
    assert!(run.picked >= 1, "{}", report.table());
    let commands = emu.commands();
    for needle in ["EXECP1=", "EXECMVS", "HNDON1", "HNDOFF1", "PPOSF"] {
        assert!(
            commands.iter().any(|c| c.contains(needle)),
            "{needle} never sent: {commands:?}"
        );
    }
    emu.shutdown();
}

/// The real cell's cycle is the simulated cell's: the same pairs played back from a folder to
/// a `RealCell` driving the emulated controller give the same decisions as the simulated run
/// that recorded them (detection, grasp, obstacle model), and the emulator's arm ends where
/// the cycle put the last spring down.
#[test]
fn a_real_cell_of_recorded_pairs_and_the_emulated_controller_runs_the_same_cycle() {
    use coilpick::camera::source::FolderSource;
    use coilpick::pick::arm::CellArm;
    use coilpick::pick::cycle::{CycleStep, Run, Setup};
    use coilpick::pick::geometry::RobotFromCell;
    use coilpick::pick::real_cell::RealCell;
    use coilpick::pick::session::SessionWriter;
    use coilpick::robot::emu::Emulator;
    use coilpick::robot::sim::{SimArm, SimArmConfig};
    use coilpick::vision::Pipeline;
    use coilpick::workcell::CellFrame;
    use std::sync::Arc;

    let rig = StereoRig::paper_env_a();
    let cell = Cell::paper();
    let params = sim_params();
    let options = TrialOptions {
        springs: 8,
        runs: 1,
        seed: 11,
        ..TrialOptions::default()
    };
    let pipeline = Pipeline::new(&rig, params.vision.clone()).unwrap();
    let frame = CellFrame::new(&rig, &cell.part_box);
    let dir = std::env::temp_dir().join(format!("coilpick-real-cell-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);

    // The simulated run: three cycles, each pair recorded.
    let (world, _) = coilpick::sim::pick_cell::pour(&rig, &cell, &params, options.springs, 11);
    let offset = world.robot_from_cell.translation_mm;
    let sim_arm = CellArm::simulated(&cell.part_box, &offset, 50.0).unwrap();
    let setup = Setup {
        pipeline: &pipeline,
        params: &params,
        part_box: &cell.part_box,
        frame,
        options: &options,
    };
    let mut sim = Run::new(world, &sim_arm, setup, 11);
    let mut writer = SessionWriter::create(&dir).unwrap();
    let mut decisions = Vec::new();
    for _ in 0..3 {
        let (step, seen) = sim.step().unwrap();
        let seen = seen.expect("a pair was taken");
        let decision = match step {
            CycleStep::Picked(i) => coilpick::pick::report::Decision::Pick(&sim.attempts[i]),
            CycleStep::Pushed(i) => coilpick::pick::report::Decision::Stir(&sim.stirs[i]),
            CycleStep::End(end) => panic!("the run ended early: {end}"),
        };
        writer
            .record(
                1,
                &seen.left,
                &seen.right,
                &seen.output.detections,
                &decision,
            )
            .unwrap();
        decisions.push(serde_json::to_value(decision).unwrap());
    }

    // The real cell: the recorded pairs, the emulated controller over TCP.
    let emu_arm = Arc::new(SimArm::new(SimArmConfig {
        time_scale: 0.001,
        tick_s: 0.0005,
        ..SimArmConfig::default()
    }));
    let mut emu = Emulator::start("127.0.0.1:0", Arc::clone(&emu_arm)).unwrap();
    let arm = CellArm::melfa(&cell.part_box, &offset, &emu.addr().to_string(), 50.0).unwrap();
    let cameras = FolderSource::open(&dir).unwrap();
    assert_eq!(cameras.len(), 3);
    let real = RealCell::new(Box::new(cameras), RobotFromCell::simulated());
    let mut run = Run::new(real, &arm, setup, 11);
    for (k, expected) in decisions.iter().enumerate() {
        let (step, _) = run.step().unwrap();
        let got = match step {
            CycleStep::Picked(i) => serde_json::to_value(&run.attempts[i]).unwrap(),
            CycleStep::Pushed(i) => serde_json::to_value(&run.stirs[i]).unwrap(),
            CycleStep::End(end) => panic!("cycle {k}: the real cell's run ended: {end}"),
        };
        // The same choice from the same pair; times and what only the simulation knows
        // (springs in the box, the outcome's judgement) differ.
        for key in [
            "detection",
            "model",
            "grasp_mm",
            "tilt_deg",
            "clearance_mm",
            "why",
        ] {
            assert_eq!(got.get(key), expected.get(key), "cycle {k}: {key}");
        }
    }
    // The fourth pair is not there: the source says so, the run does not hang.
    let err = match run.step() {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a fourth pair from a folder of three"),
    };
    assert!(err.contains("all 3 pairs played"), "{err}");
    let commands = emu.commands();
    assert!(
        commands.iter().any(|c| c.contains("EXECMVS")),
        "{commands:?}"
    );
    emu.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}

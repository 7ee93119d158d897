//! GenICam cameras end to end: two GigE Vision cameras (`coilpick-fake-camera`, libaravis'
//! fake camera serving the bundled rendered pile pair, left to one and right to the other) in a
//! network namespace of their own, so no discovery broadcast leaves the machine. The test runs
//! itself again inside `unshare -n` (or `unshare -rn` without root); only where neither can make
//! a namespace does it say so and skip.
#![cfg(feature = "genicam")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod serve_support;
mod workbench_support;

use coilpick::camera::genicam::{
    self, GenicamError, GenicamStereo, PixelFormatChoice, Roi, Side, StereoCameraSettings,
};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Set in the environment of the run inside the namespace.
const INSIDE: &str = "COILPICK_GENICAM_NETNS";
const TEST: &str = "genicam_cameras_in_a_network_namespace";

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/sample")
        .join(name)
}

/// A running `coilpick-fake-camera`; killed when dropped.
struct FakeCamera {
    child: Child,
}

impl FakeCamera {
    fn start(address: &str, serial: &str, image: &Path) -> Self {
        Self::start_many(address, serial, &[image.to_owned()])
    }

    fn start_many(address: &str, serial: &str, images: &[PathBuf]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_coilpick-fake-camera"))
            .args(["--address", address, "--serial", serial, "--image"])
            .args(images)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert!(line.contains("serving"), "fake camera {serial}: {line}");
        Self { child }
    }

    fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for FakeCamera {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn gray(path: &Path) -> image::GrayImage {
    coilpick::camera::load_gray(path).unwrap().image
}

fn coilpick(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_coilpick"))
        .args(args)
        .output()
        .unwrap()
}

/// `coilpick detect --compact` on the bundled pair's files, with `extra` options.
fn detect_files(extra: &[&str]) -> std::process::Output {
    let (l, r) = (sample("left.png"), sample("right.png"));
    let mut args = vec![
        "detect",
        "--left",
        l.to_str().unwrap(),
        "--right",
        r.to_str().unwrap(),
        "--compact",
    ];
    args.extend_from_slice(extra);
    coilpick_ok(&args)
}

/// `coilpick ARGS`, which must succeed.
fn coilpick_ok(args: &[&str]) -> std::process::Output {
    let out = coilpick(args);
    assert!(
        out.status.success(),
        "coilpick {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn ip(args: &[&str]) {
    let st = Command::new("ip").args(args).status().unwrap();
    assert!(st.success(), "ip {args:?}");
}

#[test]
fn genicam_cameras_in_a_network_namespace() {
    if std::env::var_os(INSIDE).is_some() {
        inside_the_namespace();
        return;
    }
    let works = |flag: &str| {
        Command::new("unshare")
            .args([flag, "true"])
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    let Some(flag) = ["-n", "-rn"].into_iter().find(|f| works(f)) else {
        eprintln!(
            "SKIPPED {TEST}: `unshare -n` and `unshare -rn` cannot make a network namespace here \
             (no root, no user namespaces); the GenICam cameras are not tested on this machine"
        );
        return;
    };
    let out = Command::new("unshare")
        .arg(flag)
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", TEST, "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(out.status.success() && text.contains("1 passed"), "{text}");
}

fn inside_the_namespace() {
    ip(&["link", "set", "lo", "up"]);
    ip(&["addr", "add", "127.0.0.2/8", "dev", "lo"]);
    let (left_png, right_png) = (sample("left.png"), sample("right.png"));
    let (want_l, want_r) = (gray(&left_png), gray(&right_png));
    let left_cam = FakeCamera::start("127.0.0.1", "LEFT1", &left_png);
    let right_cam = FakeCamera::start("127.0.0.2", "RIGHT1", &right_png);

    // Discovery finds both, with their addresses.
    let found = genicam::discover();
    for (serial, address) in [("LEFT1", "127.0.0.1"), ("RIGHT1", "127.0.0.2")] {
        assert!(
            found
                .iter()
                .any(|d| d.serial == serial && d.address == address),
            "{serial} at {address} not in {found:?}"
        );
    }

    // Triggered pairs arrive whole and intact, by serial and by address.
    let mut settings = StereoCameraSettings::new("LEFT1", "127.0.0.2");
    settings.max_skew_ms = 1000.0;
    let mut cams = GenicamStereo::open(settings.clone()).unwrap();
    for _ in 0..3 {
        let f = cams.capture().unwrap();
        assert!(
            f.left == want_l && f.right == want_r,
            "pixels changed on the way"
        );
        assert!(f.skew_ms < 1000.0);
    }
    let st = cams.stats().clone();
    assert_eq!(
        (st.pairs, st.incomplete_frames, st.reconnects),
        (3, 0, 0),
        "{st:?}"
    );

    // Exposure outside the camera's limits is refused, naming the feature.
    let (_, max_us) = cams
        .camera(Side::Left)
        .unwrap()
        .exposure_bounds_us()
        .unwrap();
    let msg = cams
        .set_exposure_us(Side::Left, max_us * 2.0)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("left camera") && msg.contains("ExposureTime"),
        "{msg}"
    );
    cams.set_exposure_us(Side::Left, max_us.min(5000.0))
        .unwrap();

    // A camera that disappears is named, not waited on for ever; it is opened again once back.
    right_cam.kill();
    let t = Instant::now();
    let e = cams.capture().unwrap_err();
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    let msg = e.to_string();
    assert!(
        msg.contains("right camera") && msg.contains("127.0.0.2"),
        "{msg}"
    );
    let log = cams.take_log().join("\n");
    assert!(log.contains("right camera"), "{log}");
    let right_cam = FakeCamera::start("127.0.0.2", "RIGHT1", &right_png);
    let f = cams.capture().unwrap();
    assert!(f.left == want_l && f.right == want_r);
    assert_eq!(cams.stats().reconnects, 1);
    assert!(cams.take_log().join("\n").contains("reconnected"));
    drop(cams);

    // A 16-bit format arrives as the same 8-bit values, the conversion named; a format the
    // camera does not have is refused with the ones it has.
    let mut s = settings.clone();
    s.left.pixel_format = Some(PixelFormatChoice::Mono16);
    let mut cams = GenicamStereo::open(s.clone()).unwrap();
    let described = cams.camera(Side::Left).unwrap().describe();
    assert!(described.contains("Mono16 scaled to 8 bits"), "{described}");
    assert!(
        cams.capture().unwrap().left == want_l,
        "Mono16 pixels differ"
    );
    drop(cams);
    s.left.pixel_format = Some(PixelFormatChoice::Mono12);
    let msg = GenicamStereo::open(s).unwrap_err().to_string();
    assert!(
        msg.contains("Mono12 is not offered") && msg.contains("Mono8"),
        "{msg}"
    );

    // A pair further apart than the limit is refused, taken again, and counted.
    let mut tight = settings.clone();
    tight.max_skew_ms = 1e-6;
    let mut cams = GenicamStereo::open(tight).unwrap();
    let e = cams.capture().unwrap_err();
    assert!(matches!(e, GenicamError::Skew { .. }), "{e}");
    assert_eq!(
        cams.stats().refused_skew,
        u64::from(genicam::stereo::SKEW_TRIES)
    );
    drop(cams);

    // A region the sensor does not have is refused, naming it.
    let mut big = settings.clone();
    big.right.roi = Some(Roi {
        x_px: 0,
        y_px: 0,
        width_px: 4000,
        height_px: 964,
    });
    let msg = GenicamStereo::open(big).unwrap_err().to_string();
    assert!(
        msg.contains("right camera") && msg.contains("Region"),
        "{msg}"
    );

    // A bad serial is named, with what was found.
    let msg = GenicamStereo::open(StereoCameraSettings::new("LEFT1", "NOPE"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("NOPE") && msg.contains("RIGHT1"), "{msg}");

    cli(&want_l, &want_r);
    server();
    // The server was killed with the cameras acquiring: the workbench must take them over.
    workbench(&want_l);
    drop((left_cam, right_cam));
    gstreamer(&left_png, &right_png, &want_l, &want_r);
}

/// The other route to a GenICam camera: libaravis' `aravissrc` GStreamer element as the
/// pipeline of an OpenCV camera (free-running only: its 0.8 element has no software trigger).
fn gstreamer(
    left_png: &Path,
    right_png: &Path,
    want_l: &image::GrayImage,
    want_r: &image::GrayImage,
) {
    ip(&["addr", "add", "127.0.0.3/8", "dev", "lo"]);
    ip(&["addr", "add", "127.0.0.4/8", "dev", "lo"]);
    let _l = FakeCamera::start("127.0.0.3", "GSTL", left_png);
    let _r = FakeCamera::start("127.0.0.4", "GSTR", right_png);
    let pipeline = |address: &str| {
        coilpick::camera::live::CameraSpec(format!(
            "aravissrc camera-name={address} ! video/x-raw,format=GRAY8 ! appsink"
        ))
    };
    let mut cap =
        coilpick::camera::live::StereoCapture::open(pipeline("127.0.0.3"), pipeline("127.0.0.4"))
            .unwrap();
    let (l, r) = cap.grab().unwrap();
    assert!(l == *want_l && r == *want_r, "aravissrc pixels differ");
}

/// The command line: `cameras` lists both, `capture` writes the pairs intact, and `detect
/// --live` finds what `detect` finds in the files.
fn cli(want_l: &image::GrayImage, want_r: &image::GrayImage) {
    let out = coilpick(&["cameras"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    assert!(
        text.contains("LEFT1") && text.contains("127.0.0.2"),
        "{text}"
    );

    let dir = std::env::temp_dir().join(format!("coilpick-genicam-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let skew = "--max-skew-ms=1000";
    coilpick_ok(&[
        "capture", "--left", "LEFT1", "--right", "RIGHT1", "--out", d, "--count", "2", skew,
    ]);
    let pairs = coilpick::camera::pairs_in_folder(&dir).unwrap();
    assert_eq!(pairs.len(), 2);
    for p in &pairs {
        assert!(gray(&p.left) == *want_l && gray(&p.right) == *want_r);
    }

    let live = coilpick_ok(&[
        "detect",
        "--live",
        "--left",
        "LEFT1",
        "--right",
        "RIGHT1",
        "--compact",
        skew,
    ]);
    let files = detect_files(&[]);
    let springs = |o: &std::process::Output| {
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["springs"].clone()
    };
    let live_springs = springs(&live);
    assert!(
        live_springs.as_array().is_some_and(|a| a.len() > 10),
        "{live_springs}"
    );
    assert_eq!(live_springs, springs(&files));

    let bad = coilpick(&["capture", "--left", "LEFT1", "--right", "NOPE", "--out", d]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("right camera `NOPE`: no such device"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The workbench's cameras window: discover, open, capture a pair into the workbench (detected
/// there), record pairs into a folder, with the figures shown.
fn workbench(want_l: &image::GrayImage) {
    use egui_kittest::kittest::Queryable;
    use workbench_support::{harness, sample_startup, settle};
    let mut h = harness(sample_startup());
    settle(&mut h);
    h.state_mut().open_cameras_window();
    let wait =
        |h: &mut egui_kittest::Harness<'static, coilpick::gui::WorkbenchApp>,
         what: &str,
         done: &dyn Fn(&coilpick::gui::cameras_window::CamerasPanel) -> bool| {
            let start = Instant::now();
            loop {
                h.step();
                if done(h.state_mut().cameras_mut()) {
                    break;
                }
                assert!(
                    start.elapsed() < Duration::from_secs(30),
                    "never {what}: {:?}",
                    h.state_mut().cameras_mut().log()
                );
                std::thread::sleep(Duration::from_millis(20));
            }
        };
    wait(&mut h, "discovered", &|p| {
        p.log()
            .iter()
            .any(|l| l.contains("discovery: found") && l.contains("RIGHT1"))
    });
    let panel = h.state_mut().cameras_mut();
    panel.settings.left.device = "LEFT1".to_owned();
    panel.settings.right.device = "RIGHT1".to_owned();
    panel.settings.max_skew_ms = 1000.0;
    h.step();
    h.get_by_label("Open cameras").click();
    wait(&mut h, "opened", &|p| p.limits().is_some());
    h.state_mut().cameras_mut().capture();
    wait(&mut h, "captured", &|p| p.last_pair().is_some());
    settle(&mut h);
    let label = h.state().frame_label().unwrap().to_owned();
    assert!(label.contains("GenICam LEFT1 / RIGHT1"), "{label}");
    let pair = h.state_mut().cameras_mut().last_pair().unwrap().clone();
    let n = want_l.as_raw().iter().filter(|&&v| v == 255).count();
    let total = f64::from(want_l.width() * want_l.height());
    assert!((pair.saturated[0] - n as f64 / total).abs() < 1e-12);
    assert_eq!(
        pair.histogram[0].iter().sum::<u64>(),
        u64::from(want_l.width() * want_l.height())
    );
    assert!(
        h.state()
            .result()
            .is_some_and(|r| r.detections.springs.len() > 10)
    );

    let dir = std::env::temp_dir().join(format!("coilpick-genicam-rec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let panel = h.state_mut().cameras_mut();
    panel.record_dir = dir.display().to_string();
    panel.record();
    wait(&mut h, "recorded", &|p| {
        p.log().iter().any(|l| l.contains("recorded 10 pairs"))
    });
    assert_eq!(coilpick::camera::pairs_in_folder(&dir).unwrap().len(), 10);
    boards(&mut h, &wait);
    if std::env::var_os("COILPICK_GENICAM_SCREENSHOT").is_some() {
        h.run_steps(3);
        h.render()
            .unwrap()
            .save("/tmp/genicam-window-1600.png")
            .unwrap();
        h.set_size(egui::vec2(1280.0, 720.0));
        h.run_steps(5);
        h.render()
            .unwrap()
            .save("/tmp/genicam-window-1280.png")
            .unwrap();
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

type Wait = dyn Fn(
    &mut egui_kittest::Harness<'static, coilpick::gui::WorkbenchApp>,
    &str,
    &dyn Fn(&coilpick::gui::cameras_window::CamerasPanel) -> bool,
);

/// Chessboard pairs from the live cameras: two more cameras serving the 13 chessboard pairs
/// in turn, the board found in both images of each live pair, the pairs kept into a folder,
/// the last dropped, and the rig calibrated from the kept ones.
fn boards(h: &mut egui_kittest::Harness<'static, coilpick::gui::WorkbenchApp>, wait: &Wait) {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv-stereo-chessboard");
    let pairs = coilpick::camera::pairs_in_folder(&data).unwrap();
    assert_eq!(pairs.len(), 13);
    ip(&["addr", "add", "127.0.0.5/8", "dev", "lo"]);
    ip(&["addr", "add", "127.0.0.6/8", "dev", "lo"]);
    let lefts: Vec<PathBuf> = pairs.iter().map(|p| p.left.clone()).collect();
    let rights: Vec<PathBuf> = pairs.iter().map(|p| p.right.clone()).collect();
    let _l = FakeCamera::start_many("127.0.0.5", "BOARDL", &lefts);
    let _r = FakeCamera::start_many("127.0.0.6", "BOARDR", &rights);
    let dir = std::env::temp_dir().join(format!("coilpick-genicam-boards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ctx = h.ctx.clone();
    let panel = h.state_mut().cameras_mut();
    panel.close_cameras();
    panel.settings.left.device = "127.0.0.5".to_owned();
    panel.settings.right.device = "127.0.0.6".to_owned();
    panel.open_cameras(move || ctx.request_repaint());
    wait(h, "opened the board cameras", &|p| p.limits().is_some());
    let panel = h.state_mut().cameras_mut();
    panel.boards.dir = dir.display().to_string();
    panel.look_for_board(true);
    for (k, pair) in pairs.iter().enumerate() {
        let before = h
            .state_mut()
            .cameras_mut()
            .last_pair()
            .map_or(0, |p| p.stats.pairs);
        h.state_mut().cameras_mut().capture();
        wait(h, "captured a board pair", &|p| {
            p.last_pair()
                .is_some_and(|l| l.stats.pairs > before && l.corners.is_some())
        });
        let corners = h
            .state_mut()
            .cameras_mut()
            .last_pair()
            .unwrap()
            .corners
            .clone()
            .unwrap();
        assert!(
            corners
                .iter()
                .all(|c| c.as_ref().is_some_and(|v| v.len() == 54)),
            "pair {k}: {corners:?}"
        );
        h.state_mut().cameras_mut().keep_pair();
        wait(h, "kept the pair", &|p| p.boards.kept.len() == k + 1);
        let kept = coilpick::camera::pairs_in_folder(&dir).unwrap();
        assert!(
            gray(&kept[k].left) == gray(&pair.left),
            "pair {k} is not {}",
            pair.left.display()
        );
    }
    h.state_mut().cameras_mut().drop_last_kept();
    assert_eq!(coilpick::camera::pairs_in_folder(&dir).unwrap().len(), 12);
    let board = h.state_mut().cameras_mut().boards.board;
    h.state_mut().calibrate_folder(dir.clone(), board);
    workbench_support::settle(h);
    let r = h
        .state_mut()
        .calib_panel_mut()
        .result
        .clone()
        .expect("a calibration");
    let r = &r.report;
    assert_eq!(r.pairs_used, 12, "skipped: {:?}", r.skipped);
    assert!(r.rms_px < 1.0, "RMS {} px", r.rms_px);
    eprintln!(
        "calibrated from {} pairs kept from the live cameras: RMS {:.3} px",
        r.pairs_used, r.rms_px
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The vision server with the GenICam cameras as its source: a `TRIGGER` captures a live pair
/// and detects in it what `detect` finds in the files.
fn server() {
    use std::io::Write;
    let dir = std::env::temp_dir().join(format!("coilpick-genicam-serve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("cameras.json");
    let mut settings = StereoCameraSettings::new("LEFT1", "RIGHT1");
    settings.max_skew_ms = 1000.0;
    settings.save(&file).unwrap();
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/paper-spring.json");
    let served = serve_support::serve(&[
        "--camera-file",
        file.to_str().unwrap(),
        "--preset",
        preset.to_str().unwrap(),
        "--bind",
        "127.0.0.1:0",
    ]);
    let stream = std::net::TcpStream::connect(served.text).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut writer = stream.try_clone().unwrap();
    let mut reader = BufReader::new(stream);
    let mut ask = |request: &str| {
        writer
            .write_all(format!("{request}\r\n").as_bytes())
            .unwrap();
        let mut l = String::new();
        reader.read_line(&mut l).unwrap();
        l.trim().to_owned()
    };
    assert!(ask("CONTROL").starts_with("OK"));
    let t = ask("TRIGGER");
    let files = detect_files(&["--preset", preset.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_slice(&files.stdout).unwrap();
    let n = v["springs"].as_array().unwrap().len();
    assert!(
        t.starts_with(&format!("OK id=1 detected={n} ")),
        "{t} (detect on the files: {n})"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

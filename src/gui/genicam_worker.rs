//! The GenICam cameras' thread: it owns the [`GenicamStereo`], takes the Cameras window's
//! commands (capture, live, exposure, gain, record) and sends back pairs with their skew,
//! statistics and gray-level histograms. The UI thread never waits on a camera.

use crate::calib::chessboard::{Board, find_corners};
use crate::camera::genicam::{
    CaptureStats, GenicamStereo, Side, StereoCameraSettings, StereoFrame,
};
use crate::gui::worker::Frame;
use image::GrayImage;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::Duration;

/// Bins of a gray-level histogram (8 levels each; the last holds 248-255).
pub const HISTOGRAM_BINS: usize = 32;

/// What the window asks the thread to do.
#[derive(Debug, Clone)]
pub enum CamCommand {
    /// Take one pair.
    Capture,
    /// Take pairs continuously (true) or stop (false).
    Live(bool),
    /// Set one camera's exposure, µs.
    Exposure(Side, f64),
    /// Set one camera's gain.
    Gain(Side, f64),
    /// Look for this chessboard in every pair (or stop looking, `None`).
    Chessboard(Option<Board>),
    /// Write the last pair into `dir` as a chessboard pair for calibration.
    Keep(PathBuf),
    /// Take `count` pairs into `dir` (numbered after the pairs already there).
    Record {
        /// The folder.
        dir: PathBuf,
        /// How many pairs.
        count: u32,
    },
}

/// One camera's limits and values, as opened.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CamLimits {
    /// Exposure limits, µs, when the camera has exposure control.
    pub exposure_bounds_us: Option<(f64, f64)>,
    /// Gain limits, when the camera has gain control.
    pub gain_bounds: Option<(f64, f64)>,
    /// The exposure the camera has when opened, µs.
    pub exposure_us: Option<f64>,
    /// The gain the camera has when opened.
    pub gain: Option<f64>,
    /// What the camera is (side, serial, model, format).
    pub description: String,
}

/// What the window shows of a pair (its images go to the workbench).
#[derive(Debug, Clone)]
pub struct CamPair {
    /// The capture's figures so far.
    pub stats: CaptureStats,
    /// Time between the two frames, ms.
    pub skew_ms: f64,
    /// Fraction of saturated pixels (255), left and right.
    pub saturated: [f64; 2],
    /// Gray-level histograms, left and right.
    pub histogram: [[u64; HISTOGRAM_BINS]; 2],
    /// The chessboard's inner corners in the left and right image, px, when one is looked for
    /// (`None` inside: not found).
    pub corners: Option<[Option<Vec<[f64; 2]>>; 2]>,
    /// The images' size, px.
    pub frame_size: [u32; 2],
}

/// What the thread sends back.
#[derive(Debug, Clone)]
pub enum CamEvent {
    /// Both cameras are open.
    Opened([CamLimits; 2]),
    /// Opening failed; the thread has stopped.
    OpenFailed(String),
    /// A pair arrived: its images and what the window shows of it.
    Pair(Frame, Box<CamPair>),
    /// A recorded pair was written (its number, how many of how many).
    Recorded {
        /// Pairs written so far.
        done: u32,
        /// Pairs asked for.
        of: u32,
        /// The left file.
        left: PathBuf,
    },
    /// The last pair was kept as a chessboard pair (its left file).
    Kept(PathBuf),
    /// A line for the window's log (opened, lost, reconnected, refused).
    Log(String),
    /// A capture or a setting failed; the cameras stay open.
    Failed(String),
}

/// The cameras' thread.
pub struct GenicamWorker {
    tx: Sender<CamCommand>,
    rx: Receiver<CamEvent>,
}

impl std::fmt::Debug for GenicamWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GenicamWorker").finish_non_exhaustive()
    }
}

impl GenicamWorker {
    /// Opens the cameras of `settings` on a new thread; `wake` repaints the window on news.
    #[must_use]
    pub fn start(settings: StereoCameraSettings, wake: impl Fn() + Send + 'static) -> Self {
        let (tx, commands) = channel();
        let (events, rx) = channel();
        // Not joined: dropping the worker closes the command channel, which ends the thread
        // after the capture under way (bounded by the frame timeout); the UI does not wait.
        // A thread that cannot be spawned leaves the channels closed: sends then fail.
        let _ = std::thread::Builder::new()
            .name("coilpick-genicam".to_owned())
            .spawn(move || run(settings, &commands, &events, &wake));
        Self { tx, rx }
    }

    /// Sends a command; false when the thread has stopped.
    pub fn send(&self, command: CamCommand) -> bool {
        self.tx.send(command).is_ok()
    }

    /// Everything that arrived since the last call, only the newest pair kept.
    pub fn poll(&self) -> Vec<CamEvent> {
        let mut pair = None;
        let mut out = Vec::new();
        while let Ok(ev) = self.rx.try_recv() {
            match ev {
                CamEvent::Pair(..) => pair = Some(ev),
                other => out.push(other),
            }
        }
        out.extend(pair);
        out
    }
}

/// The thread's loop: commands when there are any, pairs while live.
fn run(
    settings: StereoCameraSettings,
    commands: &Receiver<CamCommand>,
    events: &Sender<CamEvent>,
    wake: &dyn Fn(),
) {
    let send = |ev: CamEvent| {
        let ok = events.send(ev).is_ok();
        wake();
        ok
    };
    let mut cams = match GenicamStereo::open(settings) {
        Ok(c) => c,
        Err(e) => {
            send(CamEvent::OpenFailed(e.to_string()));
            return;
        }
    };
    let limits = [Side::Left, Side::Right].map(|side| {
        cams.camera(side)
            .map_or_else(CamLimits::default, |c| CamLimits {
                exposure_bounds_us: c.exposure_bounds_us().ok(),
                gain_bounds: c.gain_bounds().ok(),
                exposure_us: c.exposure_us().ok(),
                gain: c.gain().ok(),
                description: c.describe(),
            })
    });
    send(CamEvent::Opened(limits));
    let mut state = Looking::default();
    let mut live = false;
    loop {
        let command = if live {
            match commands.try_recv() {
                Ok(c) => Some(c),
                Err(std::sync::mpsc::TryRecvError::Empty) => None,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => return,
            }
        } else {
            match commands.recv_timeout(Duration::from_millis(200)) {
                Ok(c) => Some(c),
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => return,
            }
        };
        let keep_going = match command {
            Some(CamCommand::Live(on)) => {
                live = on;
                true
            }
            Some(CamCommand::Capture) | None => capture(&mut cams, &mut state, &send),
            Some(CamCommand::Chessboard(board)) => {
                state.board = board;
                true
            }
            Some(CamCommand::Keep(dir)) => keep(&state, &dir, &send),
            Some(CamCommand::Exposure(side, us)) => settle(
                cams.set_exposure_us(side, us).map_err(|e| e.to_string()),
                &send,
            ),
            Some(CamCommand::Gain(side, g)) => {
                settle(cams.set_gain(side, g).map_err(|e| e.to_string()), &send)
            }
            Some(CamCommand::Record { dir, count }) => {
                record(&mut cams, &mut state, &dir, count, &send)
            }
        };
        for line in cams.take_log() {
            send(CamEvent::Log(line));
        }
        if !keep_going {
            return;
        }
    }
}

/// Passes a failure on as [`CamEvent::Failed`]; false when the window is gone.
fn settle(result: Result<(), String>, send: &dyn Fn(CamEvent) -> bool) -> bool {
    match result {
        Ok(()) => true,
        Err(e) => send(CamEvent::Failed(e)),
    }
}

/// What the thread remembers between commands: the chessboard looked for and the last pair.
#[derive(Default)]
struct Looking {
    board: Option<Board>,
    last: Option<(GrayImage, GrayImage)>,
}

/// One pair, sent with its figures; false when the window is gone.
fn capture(cams: &mut GenicamStereo, state: &mut Looking, send: &dyn Fn(CamEvent) -> bool) -> bool {
    match cams.capture() {
        Ok(f) => send(pair_event(cams, state, f)),
        Err(e) => send(CamEvent::Failed(e.to_string())),
    }
}

/// Writes the last pair into `dir` as the next chessboard pair.
fn keep(state: &Looking, dir: &std::path::Path, send: &dyn Fn(CamEvent) -> bool) -> bool {
    let Some((left, right)) = &state.last else {
        return send(CamEvent::Failed("no pair to keep yet".to_owned()));
    };
    if let Err(e) = std::fs::create_dir_all(dir) {
        return send(CamEvent::Failed(format!(
            "{}: cannot create the folder: {e}",
            dir.display()
        )));
    }
    let n = crate::camera::folder::next_pair_number(dir);
    match crate::camera::folder::save_pair(dir, n, 2, left, right) {
        Ok((l, _)) => send(CamEvent::Kept(l)),
        Err(e) => send(CamEvent::Failed(e)),
    }
}

/// The chessboard's corners in one image; `None` when it is not found (or OpenCV fails).
fn corners_of(image: &GrayImage, board: &Board) -> Option<Vec<[f64; 2]>> {
    let found = find_corners(image, board).ok().flatten()?;
    Some(found.iter().map(|p| [p.x, p.y]).collect())
}

/// A captured pair with its figures, as the window shows it; the pair is remembered for
/// [`CamCommand::Keep`].
fn pair_event(cams: &GenicamStereo, state: &mut Looking, f: StereoFrame) -> CamEvent {
    let corners = state
        .board
        .as_ref()
        .map(|b| [corners_of(&f.left, b), corners_of(&f.right, b)]);
    // Only a chessboard pair may be kept: other pairs are not copied.
    state.last = corners.is_some().then(|| (f.left.clone(), f.right.clone()));
    let [(hl, sl), (hr, sr)] = [gray_levels(&f.left), gray_levels(&f.right)];
    let figures = CamPair {
        corners,
        frame_size: [f.left.width(), f.left.height()],
        saturated: [sl, sr],
        histogram: [hl, hr],
        skew_ms: f.skew_ms,
        stats: cams.stats().clone(),
    };
    CamEvent::Pair(
        Frame {
            label: format!(
                "{} · frames {} / {}",
                cams.describe(),
                f.left_frame_id,
                f.right_frame_id
            ),
            left: f.left,
            right: f.right,
            truth: None,
        },
        Box::new(figures),
    )
}

/// `count` pairs into `dir`, each sent on as it is written; stops at the first failure.
fn record(
    cams: &mut GenicamStereo,
    state: &mut Looking,
    dir: &std::path::Path,
    count: u32,
    send: &dyn Fn(CamEvent) -> bool,
) -> bool {
    if let Err(e) = std::fs::create_dir_all(dir) {
        return send(CamEvent::Failed(format!(
            "{}: cannot create the folder: {e}",
            dir.display()
        )));
    }
    let first = crate::camera::folder::next_pair_number(dir);
    let digits = (first + count.saturating_sub(1)).to_string().len().max(2);
    for k in 0..count {
        let frame = match cams.capture() {
            Ok(f) => f,
            Err(e) => {
                return send(CamEvent::Failed(format!(
                    "recording, pair {} of {count}: {e}",
                    k + 1
                )));
            }
        };
        match crate::camera::folder::save_pair(dir, first + k, digits, &frame.left, &frame.right) {
            Ok((left, _)) => {
                // The pair is shown as it is recorded.
                let recorded = CamEvent::Recorded {
                    done: k + 1,
                    of: count,
                    left,
                };
                if !send(pair_event(cams, state, frame)) || !send(recorded) {
                    return false;
                }
            }
            Err(e) => return send(CamEvent::Failed(e)),
        }
    }
    true
}

/// The gray-level histogram in [`HISTOGRAM_BINS`] bins and the fraction of saturated pixels
/// (255), from one pass over the image.
#[must_use]
pub fn gray_levels(image: &GrayImage) -> ([u64; HISTOGRAM_BINS], f64) {
    let mut levels = [0u64; 256];
    for &v in image.as_raw() {
        levels[usize::from(v)] += 1;
    }
    let mut bins = [0u64; HISTOGRAM_BINS];
    for (v, n) in levels.iter().enumerate() {
        bins[v * HISTOGRAM_BINS / 256] += n;
    }
    let total = levels.iter().sum::<u64>().max(1);
    (bins, levels[255] as f64 / total as f64)
}

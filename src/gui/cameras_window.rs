//! The "GenICam cameras" window: choose the two devices from the discovered list, the trigger
//! and the skew limit; open them; set exposure and gain with the gray-level histogram and the
//! share of saturated pixels beside them (the method lives on the highlights' saturation); take
//! one pair or run live; record pairs into a folder of `leftNN`/`rightNN` images that the
//! workbench, `eval` and `calibrate` read; save the settings as a camera file.

use crate::calib::chessboard::Board;
use crate::camera::genicam::{
    DeviceInfo, Side, StereoCameraSettings, TriggerChoice, discover, found_sentence,
};
use crate::gui::genicam_worker::{
    CamCommand, CamEvent, CamLimits, CamPair, GenicamWorker, HISTOGRAM_BINS,
};
use crate::gui::worker::Frame;
use egui::Color32;
use egui_plot::{Bar, BarChart, Plot};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, channel};

mod boards;

pub use boards::BoardCapture;

/// Lines of the window's log kept.
const LOG_LINES: usize = 200;

/// The window's state.
pub struct CamerasPanel {
    /// Whether the window is shown.
    pub open: bool,
    /// The settings the cameras are opened with (devices, trigger, skew limit, exposure, gain).
    pub settings: StereoCameraSettings,
    /// The last discovery's devices.
    devices: Option<Vec<DeviceInfo>>,
    /// A discovery under way.
    discovering: Option<Receiver<Vec<DeviceInfo>>>,
    /// The cameras' thread while they are open.
    worker: Option<GenicamWorker>,
    /// The open cameras' limits.
    limits: Option<[CamLimits; 2]>,
    /// Both cameras get one exposure and one gain.
    linked: bool,
    /// Taking pairs continuously.
    live: bool,
    /// The newest pair's figures (its images are in the workbench).
    last: Option<Box<CamPair>>,
    /// The folder pairs are recorded into.
    pub record_dir: String,
    /// How many pairs "Record" takes.
    record_count: u32,
    /// A recording under way: pairs written, pairs asked for.
    recording: Option<(u32, u32)>,
    /// Opened, lost, reconnected, refused, failed.
    log: Vec<String>,
    /// Chessboard pairs for the stereo calibration.
    pub boards: BoardCapture,
}

impl Default for CamerasPanel {
    fn default() -> Self {
        Self {
            open: false,
            settings: StereoCameraSettings::new("", ""),
            devices: None,
            discovering: None,
            worker: None,
            limits: None,
            linked: true,
            live: false,
            last: None,
            record_dir: String::new(),
            record_count: 10,
            recording: None,
            log: Vec::new(),
            boards: BoardCapture::default(),
        }
    }
}

/// What the window asks of the workbench.
pub enum CamerasAction {
    /// Ask where to save the camera file.
    SaveCameraFile,
    /// Ask for a camera file to load.
    LoadCameraFile,
    /// Ask for the folder to record into.
    PickRecordFolder,
    /// Calibrate from the kept chessboard pairs: their folder and the board.
    CalibrateKept(PathBuf, Board),
}

impl CamerasPanel {
    /// Whether the cameras are open.
    #[must_use]
    pub fn is_open(&self) -> bool {
        self.worker.is_some()
    }

    /// Whether pairs arrive on their own (live or recording): the workbench's busy state.
    #[must_use]
    pub fn streaming(&self) -> bool {
        self.worker.is_some() && (self.live || self.recording.is_some())
    }

    fn note(&mut self, line: String) {
        self.log.push(line);
        if self.log.len() > LOG_LINES {
            self.log.remove(0);
        }
    }

    /// Starts a discovery on its own thread (a broadcast of about a second).
    pub fn start_discovery(&mut self, wake: impl Fn() + Send + 'static) {
        let (tx, rx) = channel();
        let spawned = std::thread::Builder::new()
            .name("coilpick-discover".to_owned())
            .spawn(move || {
                let _ = tx.send(discover());
                wake();
            });
        if spawned.is_ok() {
            self.discovering = Some(rx);
        }
    }

    /// Opens the cameras of [`Self::settings`].
    pub fn open_cameras(&mut self, wake: impl Fn() + Send + 'static) {
        if let Err(e) = self.settings.validate() {
            self.note(format!("cannot open: {e}"));
            return;
        }
        self.note(format!(
            "opening {} / {} ...",
            self.settings.left.device, self.settings.right.device
        ));
        self.worker = Some(GenicamWorker::start(self.settings.clone(), wake));
        self.limits = None;
        self.last = None;
        self.live = false;
        self.recording = None;
    }

    /// Closes the cameras.
    pub fn close_cameras(&mut self) {
        if self.worker.take().is_some() {
            self.note("cameras closed".to_owned());
        }
        self.limits = None;
        self.live = false;
        self.recording = None;
    }

    /// Takes one pair (shown and detected when it arrives).
    pub fn capture(&mut self) {
        self.send(CamCommand::Capture);
    }

    /// The newest pair's figures.
    #[must_use]
    pub fn last_pair(&self) -> Option<&CamPair> {
        self.last.as_deref()
    }

    /// The window's log, oldest first.
    #[must_use]
    pub fn log(&self) -> &[String] {
        &self.log
    }

    /// The open cameras' limits, once they are open.
    #[must_use]
    pub fn limits(&self) -> Option<&[CamLimits; 2]> {
        self.limits.as_ref()
    }

    /// Starts recording into [`Self::record_dir`].
    pub fn record(&mut self) {
        let dir = PathBuf::from(self.record_dir.trim());
        if dir.as_os_str().is_empty() {
            self.note("choose a folder to record into".to_owned());
            return;
        }
        let count = self.record_count;
        if self.send(CamCommand::Record { dir, count }) {
            self.recording = Some((0, count));
        }
    }

    /// Sends the sliders' commands, to both cameras when they are linked.
    fn apply(&mut self, commands: Vec<CamCommand>) {
        for c in commands {
            self.send(c.clone());
            if self.linked {
                match c {
                    CamCommand::Exposure(_, us) => {
                        self.settings.right.exposure_us = Some(us);
                        self.send(CamCommand::Exposure(Side::Right, us));
                    }
                    CamCommand::Gain(_, g) => {
                        self.settings.right.gain = Some(g);
                        self.send(CamCommand::Gain(Side::Right, g));
                    }
                    _ => {}
                }
            }
        }
    }

    fn send(&mut self, command: CamCommand) -> bool {
        let sent = self.worker.as_ref().is_some_and(|w| w.send(command));
        if !sent {
            self.note("the cameras are not open".to_owned());
        }
        sent
    }

    /// Takes what the discovery and the cameras' thread sent; the newest pair, if any.
    pub fn poll(&mut self) -> Option<Frame> {
        if let Some(rx) = &self.discovering
            && let Ok(devices) = rx.try_recv()
        {
            self.discovering = None;
            self.note(format!("discovery: {}", found_sentence(&devices)));
            self.devices = Some(devices);
        }
        let events = self
            .worker
            .as_ref()
            .map(GenicamWorker::poll)
            .unwrap_or_default();
        let mut frame = None;
        for ev in events {
            match ev {
                CamEvent::Opened(limits) => {
                    for l in &limits {
                        self.note(format!("opened {}", l.description));
                    }
                    self.limits = Some(limits);
                }
                CamEvent::OpenFailed(e) => {
                    self.note(e);
                    self.worker = None;
                }
                CamEvent::Pair(pair, figures) => {
                    frame = Some(pair);
                    self.last = Some(figures);
                }
                CamEvent::Recorded { done, of, left } => {
                    self.recording = (done < of).then_some((done, of));
                    if done == of {
                        self.note(format!("recorded {of} pairs, the last {}", left.display()));
                    }
                }
                CamEvent::Kept(left) => self.kept(left),
                CamEvent::Log(line) => self.note(line),
                CamEvent::Failed(e) => {
                    self.recording = None;
                    self.note(e);
                }
            }
        }
        frame
    }
}

/// Shows the window (when open); what the operator asked for.
pub fn cameras_window_ui(ctx: &egui::Context, panel: &mut CamerasPanel) -> Option<CamerasAction> {
    let mut action = None;
    let mut open = panel.open;
    let height_pt = 0.8 * ctx.content_rect().height();
    crate::gui::tool_window("GenICam cameras", ctx, 520.0, &mut open)
        .default_height(height_pt)
        .show(ctx, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                devices_ui(ui, panel, &mut action);
                if panel.is_open() {
                    ui.separator();
                    controls_ui(ui, panel);
                    ui.separator();
                    figures_ui(ui, panel);
                    ui.separator();
                    record_ui(ui, panel, &mut action);
                    ui.separator();
                    boards::boards_ui(ui, panel, &mut action);
                }
                ui.separator();
                ui.label(egui::RichText::new("log").strong());
                for line in panel.log.iter().rev().take(8) {
                    ui.label(egui::RichText::new(line).small());
                }
            });
        });
    panel.open = open;
    action
}

/// The devices, trigger and skew limit; open and close.
fn devices_ui(ui: &mut egui::Ui, panel: &mut CamerasPanel, action: &mut Option<CamerasAction>) {
    let open = panel.is_open();
    ui.horizontal(|ui| {
        let label = if panel.discovering.is_some() {
            "Discovering…"
        } else {
            "Discover"
        };
        if ui
            .add_enabled(panel.discovering.is_none(), egui::Button::new(label))
            .on_hover_text("GigE Vision on every network interface, and USB3 Vision")
            .clicked()
        {
            let ctx = ui.ctx().clone();
            panel.start_discovery(move || ctx.request_repaint());
        }
        match &panel.devices {
            Some(d) => ui.label(format!("{} found", d.len())),
            None => ui.label("serial, GenICam id or IP address"),
        };
    });
    let devices = panel.devices.clone().unwrap_or_default();
    ui.add_enabled_ui(!open, |ui| {
        device_grid_ui(ui, &mut panel.settings, &devices);
    });
    ui.horizontal(|ui| {
        if open {
            if ui.button("Close cameras").clicked() {
                panel.close_cameras();
            }
        } else if ui.button("Open cameras").clicked() {
            let ctx = ui.ctx().clone();
            panel.open_cameras(move || ctx.request_repaint());
        }
        if ui
            .add_enabled(!open, egui::Button::new("Load camera file…"))
            .clicked()
        {
            *action = Some(CamerasAction::LoadCameraFile);
        }
        if ui.button("Save camera file…").clicked() {
            *action = Some(CamerasAction::SaveCameraFile);
        }
    });
}

/// The two devices (typed, or chosen from the discovered ones), the trigger and the skew limit.
fn device_grid_ui(ui: &mut egui::Ui, settings: &mut StereoCameraSettings, devices: &[DeviceInfo]) {
    egui::Grid::new("genicam-devices")
        .num_columns(2)
        .show(ui, |ui| {
            for (side, device) in [
                ("left", &mut settings.left.device),
                ("right", &mut settings.right.device),
            ] {
                ui.label(side);
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(device).desired_width(170.0));
                    egui::ComboBox::from_id_salt(("genicam-pick", side))
                        .selected_text("choose")
                        .show_ui(ui, |ui| {
                            for d in devices {
                                let text = format!(
                                    "{} · {} {} · {}",
                                    d.serial, d.vendor, d.model, d.address
                                );
                                if ui.selectable_label(*device == d.serial, text).clicked() {
                                    device.clone_from(&d.serial);
                                }
                            }
                        });
                });
                ui.end_row();
            }
            ui.label("trigger");
            egui::ComboBox::from_id_salt("genicam-trigger")
                .selected_text(settings.trigger.label())
                .show_ui(ui, |ui| {
                    let choices = [
                        TriggerChoice::Software,
                        TriggerChoice::Line("Line0".to_owned()),
                        TriggerChoice::Line("Line1".to_owned()),
                        TriggerChoice::FreeRun,
                    ];
                    for c in choices {
                        let label = c.label();
                        ui.selectable_value(&mut settings.trigger, c, label);
                    }
                });
            ui.end_row();
            ui.label("skew limit");
            ui.add(
                egui::DragValue::new(&mut settings.max_skew_ms)
                    .range(0.1..=1000.0)
                    .suffix(" ms")
                    .speed(0.5),
            )
            .on_hover_text("a pair whose frames are further apart is refused (and taken again)");
            ui.end_row();
        });
}

/// Exposure and gain of each camera, capture and live.
fn controls_ui(ui: &mut egui::Ui, panel: &mut CamerasPanel) {
    let Some(limits) = panel.limits.clone() else {
        ui.label("opening the cameras…");
        return;
    };
    ui.checkbox(&mut panel.linked, "one exposure and gain for both cameras");
    let sides: &[Side] = if panel.linked {
        &[Side::Left]
    } else {
        &[Side::Left, Side::Right]
    };
    for &side in sides {
        let k = usize::from(side == Side::Right);
        let settings = if side == Side::Left {
            &mut panel.settings.left
        } else {
            &mut panel.settings.right
        };
        let name = if panel.linked { "both" } else { side.name() };
        let commands = side_controls_ui(ui, settings, &limits[k], side, name);
        panel.apply(commands);
    }
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!panel.live, egui::Button::new("Capture pair"))
            .clicked()
        {
            panel.send(CamCommand::Capture);
        }
        let label = if panel.live { "Stop live" } else { "Live" };
        if ui
            .button(label)
            .on_hover_text("take pairs continuously; each is detected when the last is done")
            .clicked()
        {
            let on = !panel.live;
            if panel.send(CamCommand::Live(on)) {
                panel.live = on;
            }
        }
    });
}

/// One camera's exposure and gain sliders; the commands for the settings changed.
fn side_controls_ui(
    ui: &mut egui::Ui,
    settings: &mut crate::camera::genicam::CameraSettings,
    limits: &CamLimits,
    side: Side,
    name: &str,
) -> Vec<CamCommand> {
    let mut commands = Vec::new();
    ui.horizontal(|ui| {
        ui.label(format!("{name}: exposure"));
        let exposure = limits
            .exposure_bounds_us
            .map(|(lo, hi)| (lo.max(1.0), hi.min(1_000_000.0)));
        if let Some(us) = setting_slider(
            ui,
            &mut settings.exposure_us,
            limits.exposure_us,
            exposure,
            " µs",
        ) {
            commands.push(CamCommand::Exposure(side, us));
        }
        ui.label("gain");
        if let Some(g) = setting_slider(ui, &mut settings.gain, limits.gain, limits.gain_bounds, "")
        {
            commands.push(CamCommand::Gain(side, g));
        }
    });
    commands
}

/// A slider over `bounds` for a camera setting (the camera's own value until one is set;
/// logarithmic for a range over two decades); the value to send when the drag ends or a typed
/// value is committed, not on every step of a drag.
fn setting_slider(
    ui: &mut egui::Ui,
    value: &mut Option<f64>,
    camera_value: Option<f64>,
    bounds: Option<(f64, f64)>,
    suffix: &str,
) -> Option<f64> {
    let Some((lo, hi)) = bounds else {
        ui.label("not adjustable");
        return None;
    };
    let mut v = value.or(camera_value).unwrap_or(lo).clamp(lo, hi);
    let r = ui.add(
        egui::Slider::new(&mut v, lo..=hi)
            .logarithmic(lo > 0.0 && hi / lo > 100.0)
            .suffix(suffix),
    );
    if r.changed() {
        *value = Some(v);
    }
    (r.drag_stopped() || (r.changed() && !r.dragged())).then_some(v)
}

/// The newest pair's skew, rate, counters, saturation and histograms.
fn figures_ui(ui: &mut egui::Ui, panel: &CamerasPanel) {
    let Some(last) = &panel.last else {
        ui.label("no pair yet: Capture pair or Live");
        return;
    };
    let st = &last.stats;
    ui.label(format!(
        "skew {:.2} ms (largest {:.2}) · {:.1} pairs/s · {} pairs",
        last.skew_ms, st.max_skew_ms, st.pair_rate_hz, st.pairs
    ));
    ui.label(format!(
        "incomplete frames {} · stale frames {} · timeouts {} · refused for skew {} · reconnects {}",
        st.incomplete_frames, st.stale_frames, st.timeouts, st.refused_skew, st.reconnects
    ));
    ui.columns(2, |cols| {
        for (k, col) in cols.iter_mut().enumerate() {
            let side = if k == 0 { "left" } else { "right" };
            col.label(format!(
                "{side}: {:.2} % saturated",
                100.0 * last.saturated[k]
            ));
            histogram_plot(col, &format!("genicam-hist-{side}"), &last.histogram[k]);
        }
    });
}

/// A gray-level histogram on a log scale, the saturated bin in red.
fn histogram_plot(ui: &mut egui::Ui, id: &str, bins: &[u64; HISTOGRAM_BINS]) {
    let bars: Vec<Bar> = bins
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let x = (i as f64 + 0.5) * 256.0 / HISTOGRAM_BINS as f64;
            let color = if i + 1 == HISTOGRAM_BINS {
                Color32::from_rgb(220, 60, 50)
            } else {
                Color32::from_rgb(120, 140, 170)
            };
            Bar::new(x, (n as f64 + 1.0).log10())
                .width(256.0 / HISTOGRAM_BINS as f64 * 0.9)
                .fill(color)
        })
        .collect();
    Plot::new(id)
        .height(90.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .show_y(false)
        .include_x(0.0)
        .include_x(256.0)
        .include_y(0.0)
        .y_axis_label("log10 px")
        .show(ui, |plot| {
            plot.bar_chart(BarChart::new("gray levels", bars));
        });
}

/// Recording into a folder.
fn record_ui(ui: &mut egui::Ui, panel: &mut CamerasPanel, action: &mut Option<CamerasAction>) {
    ui.horizontal(|ui| {
        ui.label("record into");
        ui.add(
            egui::TextEdit::singleline(&mut panel.record_dir)
                .desired_width(200.0)
                .hint_text("folder"),
        );
        if ui.button("Browse…").clicked() {
            *action = Some(CamerasAction::PickRecordFolder);
        }
    });
    ui.horizontal(|ui| {
        ui.add(
            egui::DragValue::new(&mut panel.record_count)
                .range(1..=10_000)
                .suffix(" pairs"),
        );
        match panel.recording {
            Some((done, of)) => {
                let share = f64::from(done) / f64::from(of.max(1));
                ui.add(
                    egui::ProgressBar::new(share as f32)
                        .desired_width(140.0)
                        .text(format!("{done} of {of}")),
                );
            }
            None => {
                if ui
                    .add_enabled(!panel.live, egui::Button::new("Record"))
                    .on_hover_text(
                        "leftNN/rightNN pairs, numbered after those already in the folder",
                    )
                    .clicked()
                {
                    panel.record();
                }
            }
        }
    });
}

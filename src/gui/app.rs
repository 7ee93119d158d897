//! The workbench's state (sources, preset with its undo history, results, selection, log,
//! windows) and how a frame is laid out. What each part does is in a child module of its own:
//! `startup`, `measure` (self-measurement and screenshots), `sources`, `detection`,
//! `history`, `planning`, `top_bar`, `status_bar`, `right_panel`, `central_panel`,
//! `windows`, `workflow_bar`.

mod central_panel;
mod detection;
mod history;
mod measure;
mod planning;
mod right_panel;
mod sources;
mod startup;
mod status_bar;
mod top_bar;
mod tour;
mod windows;
mod workflow_bar;

pub use measure::{PerfReport, ScreenshotPlan};
pub use startup::{SAMPLE_LEFT_PNG, SAMPLE_RIGHT_PNG, SAMPLE_TRUTH_JSON, StartSource, Startup};

use super::dialogs::{FileDialogs, NativeDialogs};
use super::panels::{CalibPanel, FitPanel, RobotCalibPanel};
use super::supervised::PlanWorker;
use super::view::{Layers, ResultTextures, Selection, ViewState};
use super::worker::{DetectWorker, Frame, RenderWorker};
use crate::calib::StereoRig;
use crate::camera::PairPaths;
use crate::params::Params;
use crate::params_docs::FieldDoc;
use crate::sim::cell::Cell;
use crate::vision::PipelineOutput;
use crate::vision::explain::Section;
use egui::Color32;
use history::History;
use measure::{MeasureState, ScreenshotState};
use right_panel::RightTab;
use sources::LiveSettings;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// One line of the log.
#[derive(Debug, Clone)]
struct LogLine {
    /// Whether it reports an error (shown in red).
    error: bool,
    /// What happened.
    text: String,
}

/// The workbench.
pub struct WorkbenchApp {
    /// The camera rig detections are made with.
    rig: StereoRig,
    /// The file the rig came from (`None`: built in or calibrated here, not saved).
    calib_path: Option<PathBuf>,
    /// The preset being edited.
    params: Params,
    /// The file the preset came from or was saved to.
    preset_path: Option<PathBuf>,
    /// The preset as loaded or saved last (what "unsaved" and "Reset" compare with).
    saved_params: Params,
    /// Undo and redo of preset edits.
    history: History,
    /// The preset before the edit under way (a drag), committed as one undo step.
    undo_base: Option<Params>,
    /// The simulated cell new piles are rendered in.
    cell: Cell,
    /// The documentation of every preset field, for the tuning panel's tooltips.
    docs: BTreeMap<String, FieldDoc>,
    /// The file dialogs (native, or scripted in tests).
    dialogs: Box<dyn FileDialogs>,

    /// The pair shown and detected.
    frame: Option<Arc<Frame>>,
    /// The pairs of the open folder.
    folder: Vec<PairPaths>,
    /// Which of them is shown.
    folder_index: usize,
    /// The left image chosen in "Open pair…", waiting for the right one.
    pending_left: Option<PathBuf>,
    /// Springs of the next new pile.
    sim_springs: usize,
    /// Seed of the next new pile.
    sim_seed: u64,
    /// The render of a new pile, until its frame is taken.
    render: Option<RenderWorker>,
    /// The last pile's springs and render time, s: what the next one's time left is
    /// estimated from.
    last_pile: Option<(usize, f64)>,
    /// The live cameras.
    live: LiveSettings,

    /// The pipeline thread.
    detector: DetectWorker,
    /// Generation of the newest detection requested.
    requested: u64,
    /// Generation of the newest detection received.
    received: u64,
    /// When the newest detection was requested.
    request_sent: Option<Instant>,
    /// The newest result.
    result: Option<Arc<PipelineOutput>>,
    /// The preset the newest result was made with (what its explanations refer to).
    result_params: Option<Params>,
    /// The images of the newest result, on the GPU.
    textures: Option<ResultTextures>,
    /// Each spring's grasp point in the left and right rectified images, px.
    grasp_px: Vec<[[f64; 2]; 2]>,
    /// The planned pick's approach, grasp and lift in both images, px (empty without one).
    path_px: Vec<[[f64; 2]; 2]>,
    /// Why the pick of a spring (pick order) was refused, drawn while it stays selected.
    refused: Option<(usize, crate::gui::view::RefusedPick)>,
    /// Latency of the newest result from its request, ms.
    last_latency_ms: f64,
    /// Why the newest request gave no result (invalid parameters, a failed run).
    run_error: Option<String>,

    /// Zoom and pan of the images.
    view: ViewState,
    /// The layers shown.
    layers: Layers,
    /// What is selected in the images.
    selection: Option<Selection>,
    /// The selection's explanation.
    sections: Vec<Section>,
    /// The tuning panel's field filter.
    filter: String,
    /// Whether the tuning panel (left) is shown.
    show_tuning: bool,
    /// Whether the details panel (right) is shown.
    show_details: bool,
    /// What the right panel shows.
    right_tab: RightTab,
    /// The log, oldest first.
    log: Vec<LogLine>,
    /// Intervals between the last frames, ms.
    frame_times_ms: Vec<f32>,
    /// When the last frame began.
    last_frame: Option<Instant>,
    /// A screenshot to take of the workbench.
    screenshot: Option<ScreenshotState>,
    /// The tour under way (`gui --tour`).
    tour: Option<tour::TourState>,
    /// Hide what changes from run to run (timings), for snapshot tests.
    stable: bool,
    /// The UI's context, to wake it from worker threads.
    ctx: egui::Context,
    /// A measurement of the workbench under way.
    measure: Option<MeasureState>,
    /// Whether the window is cleared to the panels' colour, so that they need not paint it.
    clear_paints_panels: bool,
    /// The newest binary images not yet uploaded: they are uploaded when the binary layer is
    /// shown, not with every result (two full-size textures a slider step).
    binary_pending: Option<[egui::ColorImage; 2]>,
    /// `f T` of the newest result's rectified rig, px mm (depth = f T / parallax).
    focal_baseline_px_mm: f64,
    /// The reference plane's normal of the last result (for the fit's truth heights).
    plane_normal: [f64; 3],
    /// The parallax-correction window.
    fit_panel: FitPanel,
    /// The stereo-calibration window.
    calib_panel: CalibPanel,
    /// The camera-to-robot window.
    robot_panel: RobotCalibPanel,
    /// The robot window.
    robot: super::robot_panel::RobotPanel,
    /// Plans the pick of the selected spring for the robot window.
    planner: PlanWorker,
    /// The plan request whose answer is awaited (older answers are dropped).
    plan_awaited: Option<u64>,
    /// The picking window.
    picking: super::picking_panel::PickingPanel,
    /// The vision-server window.
    server: super::server_window::ServerPanel,
    /// The GenICam cameras window.
    #[cfg(feature = "genicam")]
    cameras: super::cameras_window::CamerasPanel,
}

impl std::fmt::Debug for WorkbenchApp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkbenchApp")
            .field("preset", &self.params.name)
            .field("requested", &self.requested)
            .field("received", &self.received)
            .finish_non_exhaustive()
    }
}

impl WorkbenchApp {
    /// Builds the workbench; `ctx` is used to wake the UI when background work finishes.
    #[must_use]
    pub fn new(ctx: &egui::Context, startup: Startup) -> Self {
        let wake_ctx = ctx.clone();
        let detector = DetectWorker::start(move || wake_ctx.request_repaint());
        let wake_ctx = ctx.clone();
        let planner = PlanWorker::start(move || wake_ctx.request_repaint());
        let mut app = Self {
            rig: startup.rig,
            calib_path: startup.calib_path,
            saved_params: startup.params.clone(),
            params: startup.params,
            preset_path: startup.preset_path,
            history: History::default(),
            undo_base: None,
            cell: startup.cell,
            docs: crate::params_docs::field_docs(),
            dialogs: Box::new(NativeDialogs::default()),
            frame: None,
            folder: Vec::new(),
            folder_index: 0,
            pending_left: None,
            sim_springs: 45,
            sim_seed: 1,
            render: None,
            last_pile: None,
            live: LiveSettings {
                left: "0".to_owned(),
                right: "1".to_owned(),
                worker: None,
                frame_rate_hz: 0.0,
            },
            detector,
            requested: 0,
            received: 0,
            request_sent: None,
            result: None,
            result_params: None,
            textures: None,
            grasp_px: Vec::new(),
            path_px: Vec::new(),
            refused: None,
            last_latency_ms: 0.0,
            run_error: None,
            view: ViewState::default(),
            layers: Layers::default(),
            selection: None,
            sections: Vec::new(),
            filter: String::new(),
            show_tuning: true,
            show_details: true,
            right_tab: RightTab::Details,
            log: Vec::new(),
            frame_times_ms: Vec::new(),
            last_frame: None,
            screenshot: None,
            tour: None,
            stable: false,
            ctx: ctx.clone(),
            measure: None,
            clear_paints_panels: false,
            binary_pending: None,
            focal_baseline_px_mm: 0.0,
            plane_normal: [0.0, 0.0, 1.0],
            fit_panel: FitPanel::default(),
            calib_panel: CalibPanel::default(),
            robot_panel: RobotCalibPanel::default(),
            robot: super::robot_panel::RobotPanel::default(),
            planner,
            plan_awaited: None,
            picking: super::picking_panel::PickingPanel::default(),
            server: super::server_window::ServerPanel::default(),
            #[cfg(feature = "genicam")]
            cameras: super::cameras_window::CamerasPanel::default(),
        };
        app.open_start_source(ctx, startup.source);
        if let Some(addr) = &startup.attach {
            app.attach_server(addr);
        }
        app
    }

    /// Leaves the panels' background to the window's clear colour ([`eframe::App::clear_color`]
    /// is the panels' fill). A software rasteriser clears for free but fills a full-window
    /// panel at about 9 ms a frame (1600 x 900, llvmpipe); on a GPU either is free. Only
    /// where the window really is cleared that way: egui_kittest clears to transparent.
    pub fn let_clear_paint_panels(&mut self) {
        self.clear_paints_panels = true;
    }

    /// A panel's frame: without its fill where the clear colour paints it.
    fn panel_frame(&self, frame: egui::Frame) -> egui::Frame {
        if self.clear_paints_panels {
            frame.fill(Color32::TRANSPARENT)
        } else {
            frame
        }
    }

    /// Where image point `p` of image `index` (0 left, 1 right) is on the screen.
    #[must_use]
    pub fn image_to_screen(&self, index: usize, p: [f64; 2]) -> Option<egui::Pos2> {
        self.view.image_to_screen(index, p)
    }

    /// The image panes as last laid out (left, right; `None` for an image not shown).
    #[must_use]
    pub fn image_panes(&self) -> [Option<egui::Rect>; 2] {
        self.view.last_panes
    }

    /// Why the selected spring's pick was refused, as drawn over the images (pick order and
    /// drawing), while it is.
    #[must_use]
    pub fn refused_pick(&self) -> Option<(usize, &crate::gui::view::RefusedPick)> {
        self.refused.as_ref().map(|(k, r)| (*k, r))
    }

    /// Replaces the file dialogs (tests answer them with paths).
    pub fn set_dialogs(&mut self, dialogs: Box<dyn FileDialogs>) {
        self.dialogs = dialogs;
    }

    /// Whether a detection, render, calibration or pick plan is still running.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.received < self.requested
            // Until its frame is taken and sent to detection, not only while it renders:
            // between the two the workbench would look idle with the old result up.
            || self.render.is_some()
            || self.calib_panel.busy()
            || self.plan_awaited.is_some()
    }

    /// The parallax-correction window's state.
    pub fn fit_panel_mut(&mut self) -> &mut FitPanel {
        &mut self.fit_panel
    }

    /// The robot window's state.
    pub fn picking_mut(&mut self) -> &mut super::picking_panel::PickingPanel {
        &mut self.picking
    }

    /// The robot window's state (for tests and scripting).
    pub fn robot_mut(&mut self) -> &mut super::robot_panel::RobotPanel {
        &mut self.robot
    }

    /// The rig in use.
    #[must_use]
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// The GenICam cameras window's state.
    #[cfg(feature = "genicam")]
    pub fn cameras_mut(&mut self) -> &mut super::cameras_window::CamerasPanel {
        &mut self.cameras
    }

    /// The label of the pair shown (where it came from).
    #[must_use]
    pub fn frame_label(&self) -> Option<&str> {
        self.frame.as_deref().map(|f| f.label.as_str())
    }

    /// The stereo-calibration window's state.
    pub fn calib_panel_mut(&mut self) -> &mut CalibPanel {
        &mut self.calib_panel
    }

    /// The current result.
    #[must_use]
    pub fn result(&self) -> Option<&PipelineOutput> {
        self.result.as_deref()
    }

    /// The preset being edited.
    #[must_use]
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Mutable access to the preset being edited (as if typed in the tuning panel).
    pub fn params_mut(&mut self) -> &mut Params {
        &mut self.params
    }

    /// The layers shown.
    #[must_use]
    pub fn layers(&self) -> Layers {
        self.layers
    }

    /// Latency of the last result from its request, ms.
    #[must_use]
    pub fn last_latency_ms(&self) -> f64 {
        self.last_latency_ms
    }

    /// The log lines (errors first flagged).
    #[must_use]
    pub fn log_lines(&self) -> Vec<(bool, String)> {
        self.log.iter().map(|l| (l.error, l.text.clone())).collect()
    }

    /// Adds a line to the log.
    fn info(&mut self, text: impl Into<String>) {
        self.log.push(LogLine {
            error: false,
            text: text.into(),
        });
    }

    /// Adds an error to the log.
    fn error(&mut self, text: impl Into<String>) {
        self.log.push(LogLine {
            error: true,
            text: text.into(),
        });
    }

    /// Takes what the background threads finished since the last frame.
    fn poll_workers(&mut self, ctx: &egui::Context) {
        self.poll_picking_pair();
        self.poll_detection(ctx);
        self.poll_render();
        self.poll_live();
        self.poll_genicam();
        self.poll_planning();
    }

    /// Whether GenICam pairs arrive on their own (live or recording).
    fn cameras_streaming(&self) -> bool {
        #[cfg(feature = "genicam")]
        return self.cameras.streaming();
        #[cfg(not(feature = "genicam"))]
        false
    }

    /// Keeps the intervals between the last 60 frames (pauses of a second or more left out).
    fn record_frame_time(&mut self, now: Instant) {
        if let Some(last) = self.last_frame {
            let ms = (now - last).as_secs_f32() * 1e3;
            if ms < 1000.0 {
                self.frame_times_ms.push(ms);
                if self.frame_times_ms.len() > 60 {
                    self.frame_times_ms.remove(0);
                }
            }
        }
    }

    /// The panels: top bar, status bar, tuning on the left, details or plots on the right and
    /// the images in the middle.
    fn panels_ui(&mut self, ui: &mut egui::Ui) {
        let side = self.panel_frame(egui::Frame::side_top_panel(ui.style()));
        let central = self.panel_frame(egui::Frame::central_panel(ui.style()));
        egui::Panel::top("top-bar")
            .frame(side)
            .show(ui, |ui| self.top_bar_ui(ui));
        egui::Panel::bottom("status")
            .frame(side)
            .show(ui, |ui| self.status_ui(ui));
        // The side panels keep the width they are given (their content scrolls rather than
        // widening them), so a selection never shrinks the images; each one folds away.
        let width = ui.available_width();
        if self.show_tuning {
            egui::Panel::left("tuning")
                .frame(side)
                .resizable(true)
                .default_size(side_panel_width(width, 320.0))
                .size_range(200.0..=0.4 * width)
                .show(ui, |ui| self.tuning_ui(ui));
        }
        if self.show_details {
            egui::Panel::right("details")
                .frame(side)
                .resizable(true)
                .default_size(side_panel_width(width, 360.0))
                .size_range(220.0..=0.4 * width)
                .show(ui, |ui| self.right_panel_ui(ui));
        }
        egui::CentralPanel::default()
            .frame(central)
            .show(ui, |ui| self.central_ui(ui));
    }
}

/// A side panel's opening width in a window `window_width` points wide: `wide` on a wide
/// screen, less on a small one, so the images keep about half the window.
fn side_panel_width(window_width: f32, wide: f32) -> f32 {
    wide.min(0.22 * window_width).max(200.0)
}

impl eframe::App for WorkbenchApp {
    /// The panels' colour: see [`WorkbenchApp::let_clear_paint_panels`].
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let now = Instant::now();
        self.record_frame_time(now);
        let ctx = ui.ctx().clone();
        let before = self.received;
        self.poll_workers(&ctx);
        let got_result = self.received != before;
        self.handle_dropped_files(&ctx);
        self.history_input(&ctx);
        self.panels_ui(ui);
        if self.busy() || self.live.worker.is_some() || self.cameras_streaming() {
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
        self.tool_windows(&ctx);
        self.screenshot_step(&ctx);
        self.tour_caption_ui(&ctx);
        self.tour_step(&ctx);
        self.measure_step(&ctx, now, got_result, frame.info().cpu_usage);
        self.last_frame = Some(now);
    }
}

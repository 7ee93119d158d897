//! The workbench application: sources, tuning, views, details and plots.

use super::detail::{detail_ui, sections_for};
use super::dialogs::{Ask, FileDialogs, NativeDialogs};
use super::panels::{
    CalibAction, CalibPanel, FitAction, FitPanel, RobotCalibAction, RobotCalibPanel,
    calib_window_ui, fit_window_ui, robot_calib_window_ui,
};
use super::params_ui::params_ui;
use super::plots::{area_histogram_ui, direction_curvature_ui, springs_views_ui};
use super::view::{Layers, ResultTextures, Selection, ViewState, stereo_view_ui};
use super::worker::{DetectWorker, Frame, LiveEvent, LiveWorker, RenderRequest, RenderWorker};
use crate::calib::StereoRig;
use crate::camera::PairPaths;
use crate::params::Params;
use crate::params_docs::FieldDoc;
use crate::sim::cell::Cell;
use crate::vision::PipelineOutput;
use crate::vision::explain::{Section, Side, group_of_highlight};
use egui::{Color32, TextureOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Where the first frame comes from.
#[derive(Debug, Clone)]
pub enum StartSource {
    /// The pre-rendered sample pile bundled in the program (45 springs of the paper's cell).
    Sample,
    /// A new pile rendered in the simulated cell.
    Pile {
        /// Springs in the pile.
        springs: usize,
        /// Seed of the pile.
        seed: u64,
    },
    /// A stereo pair from files.
    Pair(PathBuf, PathBuf),
    /// A folder of pairs.
    Folder(PathBuf),
}

/// Everything the workbench starts with.
#[derive(Debug, Clone)]
pub struct Startup {
    /// The camera rig.
    pub rig: StereoRig,
    /// The file it came from.
    pub calib_path: Option<PathBuf>,
    /// The preset.
    pub params: Params,
    /// The file it came from.
    pub preset_path: Option<PathBuf>,
    /// The simulated cell.
    pub cell: Cell,
    /// The first frame.
    pub source: StartSource,
}

impl Startup {
    /// The built-in defaults: the paper's rig and cell, the preset fitted to the simulated
    /// cell, and the bundled sample pile.
    #[must_use]
    pub fn embedded() -> Self {
        let params = Params::simulated_cell().unwrap_or_else(|_| Params::paper());
        Self {
            rig: StereoRig::paper_env_a(),
            calib_path: None,
            params,
            preset_path: None,
            cell: Cell::paper(),
            source: StartSource::Sample,
        }
    }
}

/// A screenshot the workbench takes of itself once the first result is shown, then quits.
#[derive(Debug, Clone)]
pub struct ScreenshotPlan {
    /// Where the PNG goes.
    pub path: PathBuf,
    /// Spring to select first (index in pick order).
    pub select: Option<usize>,
    /// Show the plots instead of the details on the right.
    pub plots: bool,
}

/// Measurements the workbench makes of itself (frame time, slider-to-overlay latency).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct PerfReport {
    /// Frames measured with every layer on.
    pub frames: usize,
    /// Mean time from one frame to the next under continuous repaint, ms.
    pub mean_frame_interval_ms: f64,
    /// 95th percentile of the frame interval, ms.
    pub p95_frame_interval_ms: f64,
    /// Mean time spent building the UI (inside `App::ui`), ms.
    pub mean_ui_ms: f64,
    /// Mean CPU time of a whole frame as eframe reports it (UI, tessellation, rendering
    /// commands; no vsync wait), ms.
    pub mean_frame_cpu_ms: f64,
    /// Parameter changes measured.
    pub changes: usize,
    /// Mean latency from a parameter change to the frame that shows its result, ms.
    pub mean_change_latency_ms: f64,
    /// Largest such latency, ms.
    pub max_change_latency_ms: f64,
    /// Mean latency from a parameter change to its result being ready for display (pipeline
    /// run and textures prepared on the worker thread), ms.
    pub mean_result_latency_ms: f64,
    /// Image size, px.
    pub image_size: [u32; 2],
    /// Springs in the result.
    pub springs: usize,
}

#[derive(Debug)]
struct MeasureState {
    path: PathBuf,
    intervals_ms: Vec<f64>,
    ui_ms: Vec<f64>,
    cpu_ms: Vec<f64>,
    latencies_ms: Vec<f64>,
    result_latencies_ms: Vec<f64>,
    change_at: Option<Instant>,
    frames_left: usize,
}

#[derive(Debug)]
struct ScreenshotState {
    plan: ScreenshotPlan,
    settled_frames: u32,
    requested: bool,
    tx: std::sync::mpsc::Sender<Arc<egui::ColorImage>>,
    rx: std::sync::mpsc::Receiver<Arc<egui::ColorImage>>,
}

/// Undo and redo of preset edits.
#[derive(Debug, Default)]
struct History {
    past: Vec<Params>,
    future: Vec<Params>,
}

/// One line of the log.
#[derive(Debug, Clone)]
struct LogLine {
    error: bool,
    text: String,
}

/// The live-camera settings.
#[derive(Debug)]
struct LiveSettings {
    left: String,
    right: String,
    worker: Option<LiveWorker>,
    frame_rate_hz: f64,
}

/// The workbench.
pub struct WorkbenchApp {
    rig: StereoRig,
    calib_path: Option<PathBuf>,
    params: Params,
    preset_path: Option<PathBuf>,
    saved_params: Params,
    history: History,
    undo_base: Option<Params>,
    cell: Cell,
    docs: BTreeMap<String, FieldDoc>,
    dialogs: Box<dyn FileDialogs>,

    frame: Option<Arc<Frame>>,
    folder: Vec<PairPaths>,
    folder_index: usize,
    pending_left: Option<PathBuf>,
    sim_springs: usize,
    sim_seed: u64,
    render: Option<RenderWorker>,
    live: LiveSettings,

    detector: DetectWorker,
    requested: u64,
    received: u64,
    request_sent: Option<Instant>,
    result: Option<Arc<PipelineOutput>>,
    result_params: Option<Params>,
    textures: Option<ResultTextures>,
    grasp_px: Vec<[[f64; 2]; 2]>,
    path_px: Vec<[[f64; 2]; 2]>,
    last_latency_ms: f64,
    run_error: Option<String>,

    view: ViewState,
    layers: Layers,
    selection: Option<Selection>,
    sections: Vec<Section>,
    filter: String,
    right_tab: RightTab,
    log: Vec<LogLine>,
    frame_times_ms: Vec<f32>,
    last_frame: Option<Instant>,
    screenshot: Option<ScreenshotState>,
    stable: bool,
    ctx: egui::Context,
    measure: Option<MeasureState>,
    /// Whether the window is cleared to the panels' colour, so that they need not paint it.
    clear_paints_panels: bool,
    /// The newest binary images not yet uploaded: they are uploaded when the binary layer is
    /// shown, not with every result (two full-size textures a slider step).
    binary_pending: Option<[egui::ColorImage; 2]>,
    focal_baseline_px_mm: f64,
    /// The reference plane's normal of the last result (for the fit's truth heights).
    plane_normal: [f64; 3],
    fit_panel: FitPanel,
    calib_panel: CalibPanel,
    robot_panel: RobotCalibPanel,
    robot: super::robot_panel::RobotPanel,
    picking: super::picking_panel::PickingPanel,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RightTab {
    Details,
    Plots,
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

fn decode_embedded(bytes: &[u8]) -> Option<image::GrayImage> {
    image::load_from_memory(bytes).ok().map(|i| i.to_luma8())
}

impl WorkbenchApp {
    /// Builds the workbench; `ctx` is used to wake the UI when background work finishes.
    #[must_use]
    pub fn new(ctx: &egui::Context, startup: Startup) -> Self {
        let wake_ctx = ctx.clone();
        let detector = DetectWorker::start(move || wake_ctx.request_repaint());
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
            last_latency_ms: 0.0,
            run_error: None,
            view: ViewState::default(),
            layers: Layers::default(),
            selection: None,
            sections: Vec::new(),
            filter: String::new(),
            right_tab: RightTab::Details,
            log: Vec::new(),
            frame_times_ms: Vec::new(),
            last_frame: None,
            screenshot: None,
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
            picking: super::picking_panel::PickingPanel::default(),
        };
        match startup.source {
            StartSource::Sample => app.load_sample(),
            StartSource::Pile { springs, seed } => {
                app.sim_springs = springs;
                app.sim_seed = seed;
                app.new_pile(ctx);
            }
            StartSource::Pair(l, r) => app.load_pair(&l, &r),
            StartSource::Folder(d) => app.open_folder(&d),
        }
        app
    }

    /// Takes a screenshot once the first result is on screen, saves it and closes the window.
    pub fn plan_screenshot(&mut self, plan: ScreenshotPlan) {
        let (tx, rx) = std::sync::mpsc::channel();
        self.screenshot = Some(ScreenshotState {
            plan,
            settled_frames: 0,
            requested: false,
            tx,
            rx,
        });
    }

    fn screenshot_step(&mut self, ctx: &egui::Context) {
        let Some(shot) = &mut self.screenshot else {
            return;
        };
        if let Ok(img) = shot.rx.try_recv() {
            let [w, h] = img.size;
            let bytes: Vec<u8> = img
                .pixels
                .iter()
                .flat_map(egui::Color32::to_array)
                .collect();
            let path = shot.plan.path.clone();
            let saved = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
                .ok_or_else(|| "screenshot has the wrong size".to_owned())
                .and_then(|rgba| {
                    let mut png = Vec::new();
                    image::DynamicImage::ImageRgba8(rgba)
                        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                        .map_err(|e| e.to_string())?;
                    crate::fsutil::write_atomically(&path, &png).map_err(|e| e.to_string())
                });
            match saved {
                Ok(()) => self.info(format!("screenshot saved to {}", path.display())),
                Err(e) => self.error(format!("{}: {e}", path.display())),
            }
            self.screenshot = None;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        if self.result.is_none() || self.received < self.requested || shot.requested {
            ctx.request_repaint();
            return;
        }
        shot.settled_frames += 1;
        if shot.settled_frames == 2 {
            if shot.plan.plots {
                self.right_tab = RightTab::Plots;
            }
            if let Some(k) = shot.plan.select {
                self.select(Some(Selection::Spring(k)));
            }
        }
        let Some(shot) = &mut self.screenshot else {
            return;
        };
        if shot.settled_frames >= 8 {
            shot.requested = true;
            let (tx, wake) = (shot.tx.clone(), ctx.clone());
            ctx.request_screenshot(move |img| {
                let _ = tx.send(img);
                wake.request_repaint();
            });
        }
        ctx.request_repaint();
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

    /// Measures frame time (all layers on) and slider-to-overlay latency once the first result
    /// is shown, writes a [`PerfReport`] as JSON to `path` and closes the window.
    pub fn plan_measurement(&mut self, path: PathBuf) {
        self.layers = Layers {
            binary: false,
            highlights: true,
            groups: true,
            axes: true,
            ellipses: true,
            correspondences: true,
            labels: true,
            grasps: true,
        };
        self.measure = Some(MeasureState {
            path,
            intervals_ms: Vec::new(),
            ui_ms: Vec::new(),
            cpu_ms: Vec::new(),
            latencies_ms: Vec::new(),
            result_latencies_ms: Vec::new(),
            change_at: None,
            frames_left: 200,
        });
    }

    fn measure_step(
        &mut self,
        ctx: &egui::Context,
        frame_start: Instant,
        got_result: bool,
        cpu_s: Option<f32>,
    ) {
        let Some(m) = &mut self.measure else {
            return;
        };
        ctx.request_repaint();
        if self.result.is_none() {
            return;
        }
        if m.frames_left > 0 {
            if let Some(last) = self.last_frame {
                m.intervals_ms
                    .push((frame_start - last).as_secs_f64() * 1e3);
            }
            m.ui_ms.push(frame_start.elapsed().as_secs_f64() * 1e3);
            m.cpu_ms.extend(cpu_s.map(|s| f64::from(s) * 1e3));
            m.frames_left -= 1;
            return;
        }
        if let Some(at) = m.change_at
            && got_result
            && self.received >= self.requested
        {
            m.latencies_ms.push(at.elapsed().as_secs_f64() * 1e3);
            m.result_latencies_ms.push(self.last_latency_ms);
            m.change_at = None;
        }
        if m.change_at.is_none() {
            if m.latencies_ms.len() < 30 {
                // As a slider would: the threshold one step up or down.
                let t = &mut self.params.vision.binarize.threshold;
                *t = if m.latencies_ms.len() % 2 == 0 {
                    t.saturating_add(1)
                } else {
                    t.saturating_sub(1)
                };
                m.change_at = Some(Instant::now());
                self.request_detection();
            } else {
                self.finish_measurement(ctx);
            }
        }
    }

    fn finish_measurement(&mut self, ctx: &egui::Context) {
        let Some(m) = self.measure.take() else {
            return;
        };
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let mut sorted = m.intervals_ms.clone();
        sorted.sort_by(f64::total_cmp);
        let p95 = sorted
            .get((sorted.len() as f64 * 0.95) as usize)
            .copied()
            .unwrap_or(0.0);
        let report = PerfReport {
            frames: m.intervals_ms.len(),
            mean_frame_interval_ms: mean(&m.intervals_ms),
            p95_frame_interval_ms: p95,
            mean_ui_ms: mean(&m.ui_ms),
            mean_frame_cpu_ms: mean(&m.cpu_ms),
            changes: m.latencies_ms.len(),
            mean_change_latency_ms: mean(&m.latencies_ms),
            max_change_latency_ms: m.latencies_ms.iter().copied().fold(0.0, f64::max),
            mean_result_latency_ms: mean(&m.result_latencies_ms),
            image_size: self
                .frame
                .as_ref()
                .map_or([0, 0], |f| [f.left.width(), f.left.height()]),
            springs: self
                .result
                .as_ref()
                .map_or(0, |r| r.detections.springs.len()),
        };
        let written = crate::fsutil::pretty_json(&report)
            .map_err(|e| e.to_string())
            .and_then(|j| {
                crate::fsutil::write_atomically(&m.path, j.as_bytes()).map_err(|e| e.to_string())
            });
        if let Err(e) = written {
            self.error(format!("{}: {e}", m.path.display()));
        }
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }

    /// Hides the numbers that change from run to run (timings), for snapshot tests.
    pub fn set_stable_for_snapshots(&mut self, stable: bool) {
        self.stable = stable;
    }

    /// Where image point `p` of image `index` (0 left, 1 right) is on the screen.
    #[must_use]
    pub fn image_to_screen(&self, index: usize, p: [f64; 2]) -> Option<egui::Pos2> {
        self.view.image_to_screen(index, p)
    }

    /// Starts grabbing two cameras (device index, GStreamer pipeline or video file each).
    pub fn start_cameras(&mut self, left: &str, right: &str) {
        self.live.left = left.to_owned();
        self.live.right = right.to_owned();
        let ctx = self.ctx.clone();
        self.live.worker = Some(LiveWorker::start(
            left.to_owned(),
            right.to_owned(),
            move || ctx.request_repaint(),
        ));
        self.info(format!("cameras {left} / {right} started"));
    }

    /// Replaces the file dialogs (tests answer them with paths).
    pub fn set_dialogs(&mut self, dialogs: Box<dyn FileDialogs>) {
        self.dialogs = dialogs;
    }

    /// Whether a detection, render or calibration is still running.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.received < self.requested
            // Until its frame is taken and sent to detection, not only while it renders:
            // between the two the workbench would look idle with the old result up.
            || self.render.is_some()
            || self.calib_panel.busy()
    }

    /// The parallax-correction window's state.
    pub fn fit_panel_mut(&mut self) -> &mut FitPanel {
        &mut self.fit_panel
    }

    /// The spring count and seed that "New pile" uses next.
    pub fn set_new_pile(&mut self, springs: usize, seed: u64) {
        self.sim_springs = springs;
        self.sim_seed = seed;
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

    /// Whether the preset differs from the file it was loaded from or saved to.
    #[must_use]
    pub fn unsaved(&self) -> bool {
        self.params != self.saved_params
    }

    /// The selection and its explanation.
    #[must_use]
    pub fn selection(&self) -> (Option<Selection>, &[Section]) {
        (self.selection, &self.sections)
    }

    /// Selects something in the images.
    pub fn select(&mut self, selection: Option<Selection>) {
        self.selection = selection;
        self.refresh_sections();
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

    fn info(&mut self, text: impl Into<String>) {
        self.log.push(LogLine {
            error: false,
            text: text.into(),
        });
    }

    fn error(&mut self, text: impl Into<String>) {
        self.log.push(LogLine {
            error: true,
            text: text.into(),
        });
    }

    fn set_frame(&mut self, frame: Frame) {
        let size_changed = self
            .frame
            .as_ref()
            .is_none_or(|f| f.left.dimensions() != frame.left.dimensions());
        if size_changed {
            self.view.fit_pending = true;
        }
        self.frame = Some(Arc::new(frame));
        self.selection = None;
        // A pick planned on the previous images no longer applies.
        if self.robot.pending.take().is_some() {
            self.info("the planned pick was cancelled: new images");
        }
        self.path_px.clear();
        self.sections.clear();
        self.request_detection();
    }

    fn request_detection(&mut self) {
        if let Some(frame) = &self.frame {
            self.requested = self.detector.request(&self.rig, &self.params, frame);
            self.request_sent = Some(Instant::now());
        }
    }

    fn load_sample(&mut self) {
        let (Some(left), Some(right)) = (
            decode_embedded(super::SAMPLE_LEFT_PNG),
            decode_embedded(super::SAMPLE_RIGHT_PNG),
        ) else {
            self.error("the bundled sample pair cannot be decoded");
            return;
        };
        let truth = serde_json::from_str::<crate::sim::scene::Truth>(super::SAMPLE_TRUTH_JSON)
            .ok()
            .map(|t| t.springs);
        self.set_frame(Frame {
            left,
            right,
            label: "bundled sample: simulated 45-spring pile, seed 1".to_owned(),
            truth,
        });
    }

    fn new_pile(&mut self, ctx: &egui::Context) {
        if self.render.as_ref().is_some_and(RenderWorker::busy) {
            return;
        }
        let wake = ctx.clone();
        self.info(format!(
            "rendering a pile of {} springs, seed {}…",
            self.sim_springs, self.sim_seed
        ));
        self.render = Some(RenderWorker::start(
            RenderRequest {
                rig: self.rig.clone(),
                cell: self.cell.clone(),
                params: self.params.clone(),
                springs: self.sim_springs,
                seed: self.sim_seed,
            },
            move || wake.request_repaint(),
        ));
    }

    /// Plans the pick of the selected spring for the robot window: the path is drawn on the
    /// images and waits there for the operator's confirmation.
    pub fn plan_selected_pick(&mut self) {
        let (Some(Selection::Spring(k)), Some(result)) = (self.selection, self.result.clone())
        else {
            self.robot
                .messages
                .push((true, "select a spring in the images first".to_owned()));
            return;
        };
        let rect = match crate::calib::RectifiedRig::new(&self.rig) {
            Ok(r) => r,
            Err(e) => {
                self.robot.messages.push((true, format!("rig: {e}")));
                return;
            }
        };
        let frame = crate::workcell::CellFrame::new(&self.rig, &self.cell.part_box);
        let robot =
            crate::pick::geometry::RobotFromCell::of_rig(&self.rig, &rect, &self.cell.part_box);
        // The pile's surface, as the trial plans with it (about 0.1 s, once per request).
        let surface = match crate::pick::surface::DenseSurface::measure(
            &result,
            &rect,
            &frame,
            &self.cell.part_box,
            &self.params.vision.spring,
        ) {
            Ok(s) => Some(s),
            Err(e) => {
                self.robot
                    .messages
                    .push((true, format!("dense surface: {e}; planning without it")));
                None
            }
        };
        match crate::pick::planner::plan_detection(
            &result,
            &rect,
            &frame,
            &self.cell.part_box,
            &self.params.vision.spring,
            &self.params.gripper,
            self.params.vision.stereo.max_highlight_row_diff_px,
            surface.as_ref(),
            k,
            true,
        ) {
            Ok((plan, model)) => {
                let path = crate::pick::path::PickPath::of(&plan, &self.params.gripper, &robot);
                let left_from_cell = |p: &nalgebra::Point3<f64>| {
                    nalgebra::Point3::from(rect.rect_from_left * frame.to_camera(p).coords)
                };
                self.path_px = path
                    .points
                    .iter()
                    .map(|p| {
                        let q = left_from_cell(p);
                        let (l, r) = (rect.project_left(&q), rect.project_right(&q));
                        [[l.x, l.y], [r.x, r.y]]
                    })
                    .collect();
                let clearance = if plan.clearance_mm.is_finite() {
                    format!("{:.1} mm", plan.clearance_mm)
                } else {
                    "unchecked".to_owned()
                };
                let summary = format!(
                    "tilt {:.0}° · clearance {clearance} · obstacle model {model:?} · {} · robot frame: {}",
                    plan.frame.tilt_deg(),
                    plan.closest.map_or_else(
                        || "nothing near".to_owned(),
                        |c| format!("closest: {}", c.1)
                    ),
                    robot.source
                );
                self.robot.pending = Some(super::robot_panel::PendingPick {
                    spring: k,
                    path,
                    summary,
                });
            }
            Err(e) => {
                self.path_px.clear();
                self.robot
                    .messages
                    .push((true, format!("spring {}: {e}", k + 1)));
            }
        }
    }

    /// Loads a stereo pair from files; errors go to the log.
    pub fn load_pair(&mut self, left: &Path, right: &Path) {
        match crate::camera::load_pair(left, right) {
            Ok((l, r)) => {
                for note in l.conversions.iter().chain(&r.conversions) {
                    self.info(note.clone());
                }
                let mut label = pair_label(left, right);
                if let Some(recorded) = recorded_cycle_beside(left) {
                    label.push_str(" · recorded: ");
                    label.push_str(&recorded);
                    self.info(format!("{}: {recorded}", pair_label(left, right)));
                }
                self.set_frame(Frame {
                    left: l.image,
                    right: r.image,
                    label,
                    truth: load_truth_beside(left),
                });
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Opens a folder of pairs and shows the first.
    pub fn open_folder(&mut self, dir: &Path) {
        match crate::camera::pairs_in_folder(dir) {
            Ok(pairs) if pairs.is_empty() => self.error(format!(
                "{}: no stereo pairs (leftNN/rightNN images or scene folders with left/right)",
                dir.display()
            )),
            Ok(pairs) => {
                self.info(format!("{}: {} pairs", dir.display(), pairs.len()));
                self.folder = pairs;
                self.folder_index = 0;
                self.show_folder_pair();
            }
            Err(e) => self.error(format!("{}: {e}", dir.display())),
        }
    }

    fn show_folder_pair(&mut self) {
        if let Some(p) = self.folder.get(self.folder_index).cloned() {
            self.load_pair(&p.left, &p.right);
        }
    }

    /// Loads a preset file (the current one stays on error).
    pub fn load_preset(&mut self, path: &Path) {
        match crate::params::Params::load(path) {
            Ok(p) => {
                self.push_undo(self.params.clone());
                self.params = p.clone();
                self.saved_params = p;
                self.preset_path = Some(path.to_owned());
                self.info(format!("preset loaded from {}", path.display()));
                self.request_detection();
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Saves the preset to `path` (atomically).
    pub fn save_preset(&mut self, path: &Path) {
        match self.params.save(path) {
            Ok(()) => {
                self.saved_params = self.params.clone();
                self.preset_path = Some(path.to_owned());
                self.info(format!("preset saved to {}", path.display()));
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    /// Loads a calibration file.
    pub fn load_calib(&mut self, path: &Path) {
        match crate::calib::load_rig(path) {
            Ok(rig) => {
                self.rig = rig;
                self.calib_path = Some(path.to_owned());
                self.info(format!("calibration loaded from {}", path.display()));
                self.request_detection();
            }
            Err(e) => self.error(e.to_string()),
        }
    }

    fn push_undo(&mut self, previous: Params) {
        if self.history.past.last() != Some(&previous) {
            self.history.past.push(previous);
            if self.history.past.len() > 200 {
                self.history.past.remove(0);
            }
        }
        self.history.future.clear();
    }

    /// Takes back the last preset edit.
    pub fn undo(&mut self) {
        if let Some(p) = self.history.past.pop() {
            self.history
                .future
                .push(std::mem::replace(&mut self.params, p));
            self.request_detection();
        }
    }

    /// Does again what undo took back.
    pub fn redo(&mut self) {
        if let Some(p) = self.history.future.pop() {
            self.history
                .past
                .push(std::mem::replace(&mut self.params, p));
            self.request_detection();
        }
    }

    /// Called after the tuning panel (or a plot) changed `params`.
    fn params_changed(&mut self, before: Params) {
        if self.undo_base.is_none() {
            self.undo_base = Some(before);
        }
        match self.params.validate() {
            Ok(()) => {
                self.run_error = None;
                self.request_detection();
            }
            Err(e) => self.run_error = Some(format!("invalid parameters: {e}")),
        }
    }

    fn refresh_sections(&mut self) {
        self.sections = match (&self.result, self.selection, &self.result_params) {
            (Some(r), Some(s), Some(p)) => sections_for(r, p, s),
            _ => Vec::new(),
        };
    }

    /// Replaces the images of the textures in place (new textures only the first time, or
    /// when a new frame's source images arrive with no textures to put them in).
    fn upload_textures(
        &mut self,
        ctx: &egui::Context,
        source: Option<[egui::ColorImage; 2]>,
        binary: [egui::ColorImage; 2],
        classes: [egui::ColorImage; 2],
        class_tiles: [Vec<[u32; 4]>; 2],
    ) {
        let opts = TextureOptions::NEAREST;
        match (&mut self.textures, source) {
            (Some(t), source) => {
                if let Some(source) = source {
                    for (tex, img) in t.image.iter_mut().zip(source) {
                        tex.set(img, opts);
                    }
                }
                // Uploaded by `upload_pending_binary`, when the binary layer is shown.
                self.binary_pending = Some(binary);
                for (tex, img) in t.classes.iter_mut().zip(classes) {
                    tex.set(img, opts);
                }
                t.class_tiles = class_tiles;
            }
            (None, Some([l, r])) => {
                let [bl, br] = binary;
                let [cl, cr] = classes;
                self.textures = Some(ResultTextures {
                    image: [
                        ctx.load_texture("left", l, opts),
                        ctx.load_texture("right", r, opts),
                    ],
                    binary: [
                        ctx.load_texture("left-binary", bl, opts),
                        ctx.load_texture("right-binary", br, opts),
                    ],
                    classes: [
                        ctx.load_texture("left-classes", cl, opts),
                        ctx.load_texture("right-classes", cr, opts),
                    ],
                    class_tiles,
                });
            }
            // Cannot happen: the worker sends source images with its first result.
            (None, None) => {}
        }
    }

    /// Uploads the newest binary images, if not yet done, while the binary layer is shown.
    fn upload_pending_binary(&mut self) {
        if !self.layers.binary {
            return;
        }
        if let (Some(t), Some(binary)) = (&mut self.textures, self.binary_pending.take()) {
            for (tex, img) in t.binary.iter_mut().zip(binary) {
                tex.set(img, TextureOptions::NEAREST);
            }
        }
    }

    fn poll_workers(&mut self, ctx: &egui::Context) {
        if let Some(pair) = self.picking.poll() {
            self.set_frame(Frame {
                left: pair.left,
                right: pair.right,
                label: pair.label,
                truth: None,
            });
        }
        if let Some(outcome) = self.detector.poll() {
            self.received = outcome.generation;
            self.last_latency_ms = outcome.latency_ms;
            match outcome.result {
                Ok(prepared) => {
                    self.upload_textures(
                        ctx,
                        prepared.source,
                        prepared.binary,
                        prepared.classes,
                        prepared.class_tiles,
                    );
                    self.grasp_px = prepared.grasp_px;
                    self.focal_baseline_px_mm = prepared.focal_baseline_px_mm;
                    self.plane_normal = prepared.plane_normal;
                    self.result = Some(prepared.output);
                    self.result_params = Some(outcome.params);
                    self.run_error = None;
                    // A selection that no longer exists is dropped.
                    if let (Some(Selection::Spring(k)), Some(r)) = (self.selection, &self.result)
                        && k >= r.detections.springs.len()
                    {
                        self.selection = None;
                    }
                    self.refresh_sections();
                }
                Err(e) => {
                    self.run_error = Some(e.clone());
                    self.error(e);
                }
            }
        }
        if let Some(render) = &self.render
            && let Some(done) = render.poll()
        {
            self.render = None;
            match done {
                Ok((frame, seconds)) => {
                    self.info(format!("{} rendered in {seconds:.1} s", frame.label));
                    self.set_frame(frame);
                }
                Err(e) => self.error(format!("render failed: {e}")),
            }
        }
        let events = self
            .live
            .worker
            .as_ref()
            .map(LiveWorker::poll)
            .unwrap_or_default();
        for ev in events {
            match ev {
                LiveEvent::Frame(frame, hz) => {
                    self.live.frame_rate_hz = hz;
                    // Keep up with the cameras: a new pair only when the last one is done.
                    if self.received >= self.requested {
                        self.set_frame(frame);
                    }
                }
                LiveEvent::Failed(e) => {
                    self.error(e);
                    self.live.worker = None;
                }
            }
        }
    }

    fn handle_dropped_files(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .collect()
        });
        match dropped.as_slice() {
            [] => {}
            [one] if one.is_dir() => self.open_folder(one),
            [one] if one.extension().is_some_and(|e| e == "json") => self.load_preset(one),
            [a, b] => {
                // The one named left (or sorting first) is the left image.
                let mut pair = [a.clone(), b.clone()];
                pair.sort_by_key(|p| {
                    let n = p.file_name().map(|n| n.to_string_lossy().to_lowercase());
                    (!n.as_deref().is_some_and(|n| n.contains("left")), p.clone())
                });
                self.load_pair(&pair[0], &pair[1]);
            }
            _ => self.error("drop two images (a pair), a folder of pairs or a preset"),
        }
    }

    fn top_bar_ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        ui.horizontal_wrapped(|ui| {
            ui.strong("coilpick");
            ui.separator();
            if ui
                .button("Sample")
                .on_hover_text("the bundled pre-rendered pile")
                .clicked()
            {
                self.load_sample();
            }
            let rendering = self.render.as_ref().is_some_and(RenderWorker::busy);
            if ui
                .add_enabled(!rendering, egui::Button::new("New pile"))
                .on_hover_text("pour and render a new pile in the simulated cell")
                .clicked()
            {
                self.new_pile(&ctx);
            }
            ui.add(
                egui::DragValue::new(&mut self.sim_springs)
                    .range(1..=120)
                    .suffix(" springs"),
            );
            ui.add(egui::DragValue::new(&mut self.sim_seed).prefix("seed "));
            ui.menu_button("Cell", |ui| self.cell_ui(ui));
            if rendering {
                ui.spinner();
            }
            ui.separator();
            if ui.button("Open pair…").clicked() {
                if let Some(l) = self.dialogs.ask(Ask::OpenLeft) {
                    self.pending_left = Some(l);
                }
                if let (Some(l), Some(r)) =
                    (self.pending_left.take(), self.dialogs.ask(Ask::OpenRight))
                {
                    self.load_pair(&l, &r);
                }
            }
            if ui.button("Open folder…").clicked()
                && let Some(d) = self.dialogs.ask(Ask::OpenFolder)
            {
                self.open_folder(&d);
            }
            if !self.folder.is_empty() {
                if ui
                    .add_enabled(self.folder_index > 0, egui::Button::new("< Prev"))
                    .clicked()
                {
                    self.folder_index -= 1;
                    self.show_folder_pair();
                }
                ui.label(format!(
                    "{} ({}/{})",
                    self.folder[self.folder_index].name,
                    self.folder_index + 1,
                    self.folder.len()
                ));
                if ui
                    .add_enabled(
                        self.folder_index + 1 < self.folder.len(),
                        egui::Button::new("Next >"),
                    )
                    .clicked()
                {
                    self.folder_index += 1;
                    self.show_folder_pair();
                }
            }
            ui.separator();
            ui.menu_button("Cameras", |ui| {
                ui.label("device index, GStreamer pipeline or video file");
                ui.horizontal(|ui| {
                    ui.label("left");
                    ui.text_edit_singleline(&mut self.live.left);
                });
                ui.horizontal(|ui| {
                    ui.label("right");
                    ui.text_edit_singleline(&mut self.live.right);
                });
                if self.live.worker.is_some() {
                    if ui.button("Stop").clicked() {
                        self.live.worker = None;
                    }
                } else if ui.button("Start").clicked() {
                    let (l, r) = (self.live.left.clone(), self.live.right.clone());
                    self.start_cameras(&l, &r);
                }
            });
            if self.live.worker.is_some() {
                ui.label(format!("live {:.1} Hz", self.live.frame_rate_hz));
            }
            ui.separator();
            if ui
                .button("Calibrate…")
                .on_hover_text("stereo calibration from chessboard pairs")
                .clicked()
            {
                self.calib_panel.open = true;
            }
            if ui
                .button("Fit a, b, c…")
                .on_hover_text("the parallax correction of equation (8)")
                .clicked()
            {
                self.fit_panel.open = true;
            }
            if ui
                .button("Robot…")
                .on_hover_text("connect, jog, gripper, stop")
                .clicked()
            {
                self.robot.open = true;
            }
            if ui
                .button("Picking…")
                .on_hover_text("run bin-picking cycles in the simulated cell, Fig. 22, record")
                .clicked()
            {
                self.picking.open = true;
            }
            if ui
                .button("Camera to robot…")
                .on_hover_text("fit robot_from_camera to points touched by the robot")
                .clicked()
            {
                self.robot_panel.open = true;
            }
        });
        ui.horizontal_wrapped(|ui| {
            let name = format!(
                "preset {}{}",
                self.preset_path
                    .as_ref()
                    .map_or_else(|| self.params.name.clone(), |p| p.display().to_string()),
                if self.unsaved() { " (unsaved)" } else { "" }
            );
            ui.label(name)
                .on_hover_text("(unsaved) = changes not saved to the file");
            if ui.button("Load…").clicked()
                && let Some(p) = self.dialogs.ask(Ask::OpenPreset)
            {
                self.load_preset(&p);
            }
            if ui
                .add_enabled(self.preset_path.is_some(), egui::Button::new("Save"))
                .clicked()
                && let Some(p) = self.preset_path.clone()
            {
                self.save_preset(&p);
            }
            if ui.button("Save as…").clicked()
                && let Some(p) = self.dialogs.ask(Ask::SavePreset)
            {
                self.save_preset(&p);
            }
            if ui
                .add_enabled(self.unsaved(), egui::Button::new("Reset"))
                .on_hover_text("back to the preset as loaded or saved")
                .clicked()
            {
                let before = self.params.clone();
                self.push_undo(before);
                self.params = self.saved_params.clone();
                self.request_detection();
            }
            if ui
                .add_enabled(!self.history.past.is_empty(), egui::Button::new("Undo"))
                .clicked()
            {
                self.undo();
            }
            if ui
                .add_enabled(!self.history.future.is_empty(), egui::Button::new("Redo"))
                .clicked()
            {
                self.redo();
            }
            ui.separator();
            let calib = self.calib_path.as_ref().map_or_else(
                || "built-in paper-env-a".to_owned(),
                |p| {
                    p.file_name().map_or_else(
                        || p.display().to_string(),
                        |n| n.to_string_lossy().into_owned(),
                    )
                },
            );
            ui.label(format!("calibration {calib}"))
                .on_hover_text(format!(
                    "{}: baseline {:.1} mm, focal {:.1} px, {}x{} px",
                    self.rig.name,
                    self.rig.right_from_left.translation().norm(),
                    self.rig.left.fx_px,
                    self.rig.image_size[0],
                    self.rig.image_size[1]
                ));
            if ui.button("Load calibration…").clicked()
                && let Some(p) = self.dialogs.ask(Ask::OpenCalib)
            {
                self.load_calib(&p);
            }
        });
    }

    /// The simulated cell's light and sensor, used by the next "New pile".
    fn cell_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(format!("{} (applies to the next new pile)", self.cell.name));
        let intensity_speed = self.cell.light.intensity * 0.01;
        let exposure_speed = self.cell.sensor.exposure * 0.01;
        egui::Grid::new("cell-grid").num_columns(2).show(ui, |ui| {
            let l = &mut self.cell.light;
            ui.label("light intensity");
            ui.add(
                egui::DragValue::new(&mut l.intensity)
                    .speed(intensity_speed)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("ambient");
            ui.add(
                egui::DragValue::new(&mut l.ambient)
                    .speed(0.001)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("cone half angle");
            ui.add(
                egui::DragValue::new(&mut l.cone_half_angle_deg)
                    .speed(0.2)
                    .range(1.0..=89.0)
                    .suffix(" deg"),
            );
            ui.end_row();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                ui.label(format!("light {axis}"));
                ui.add(
                    egui::DragValue::new(&mut l.position_mm[i])
                        .speed(1.0)
                        .suffix(" mm"),
                );
                ui.end_row();
            }
            ui.label("exposure");
            let e = &mut self.cell.sensor.exposure;
            ui.add(
                egui::DragValue::new(e)
                    .speed(exposure_speed)
                    .range(0.0..=f64::MAX),
            );
            ui.end_row();
            ui.label("steel roughness");
            ui.add(
                egui::DragValue::new(&mut self.cell.steel.roughness)
                    .speed(0.005)
                    .range(0.01..=1.0),
            );
            ui.end_row();
        });
        if ui.button("Back to the paper's cell").clicked() {
            self.cell = Cell::paper();
        }
    }

    fn calibration_windows(&mut self, ctx: &egui::Context) {
        if self.fit_panel.open {
            let selected = match self.selection {
                Some(Selection::Spring(k)) => Some(k),
                _ => None,
            };
            let truth = self.frame.as_ref().and_then(|f| f.truth.clone());
            let action = fit_window_ui(
                ctx,
                &mut self.fit_panel,
                self.result.as_deref(),
                truth.as_deref(),
                selected,
                self.focal_baseline_px_mm,
                self.plane_normal,
                &self.params,
            );
            match action {
                Some(FitAction::Apply(fit)) => {
                    let before = self.params.clone();
                    self.push_undo(before);
                    fit.write_into(&mut self.params.vision.pose);
                    self.info("fitted a, b, c applied to the preset (save it to keep them)");
                    self.request_detection();
                }
                Some(FitAction::Save) => {
                    if let Some(path) = self.dialogs.ask(Ask::SaveSamples) {
                        match crate::fit::save_samples(&path, &self.fit_panel.samples) {
                            Ok(()) => self.info(format!("samples saved to {}", path.display())),
                            Err(e) => self.error(e.to_string()),
                        }
                    }
                }
                Some(FitAction::Load) => {
                    if let Some(path) = self.dialogs.ask(Ask::OpenSamples) {
                        match crate::fit::load_samples(&path, self.focal_baseline_px_mm) {
                            Ok(s) => {
                                self.info(format!("{} samples from {}", s.len(), path.display()));
                                self.fit_panel.samples = s;
                                self.fit_panel.fit = None;
                            }
                            Err(e) => self.error(e.to_string()),
                        }
                    }
                }
                None => {}
            }
        }
        if self.robot.open
            && super::robot_panel::robot_window_ui(ctx, &mut self.robot)
                == Some(super::robot_panel::RobotAction::PlanSelected)
        {
            self.plan_selected_pick();
        }
        if self.robot.pending.is_none() {
            self.path_px.clear();
        }
        if self.picking.open {
            use super::picking_panel::{PickingAction, picking_window_ui};
            match picking_window_ui(ctx, &mut self.picking, &self.rig, &self.params, &self.cell) {
                Some(PickingAction::ChooseRecordFolder) => {
                    if let Some(dir) = self.dialogs.ask(Ask::RecordFolder) {
                        self.picking.record_dir = Some(dir);
                    }
                }
                Some(PickingAction::Replay(dir)) => self.open_folder(&dir),
                None => {}
            }
        }
        if self.robot_panel.open {
            let current = self.rig.robot_from_camera.clone();
            match robot_calib_window_ui(ctx, &mut self.robot_panel, current.as_ref()) {
                Some(RobotCalibAction::LoadPoints) => {
                    if let Some(path) = self.dialogs.ask(Ask::OpenRobotPoints) {
                        match crate::calib::hand_eye::load_point_pairs(&path) {
                            Ok(pairs) => {
                                self.robot_panel.pairs = pairs;
                                self.robot_panel.source = format!("from {}", path.display());
                                self.robot_panel.run_fit();
                            }
                            Err(e) => self.error(e.to_string()),
                        }
                    }
                }
                Some(RobotCalibAction::Store) => {
                    if let Some(Ok(fit)) = &self.robot_panel.fit {
                        self.rig.robot_from_camera = Some(fit.transform.clone());
                        match self.calib_path.clone() {
                            Some(path) => match crate::calib::save_rig(&self.rig, &path) {
                                Ok(()) => self.info(format!(
                                    "robot_from_camera stored in {}",
                                    path.display()
                                )),
                                Err(e) => self.error(e.to_string()),
                            },
                            None => self.info(
                                "robot_from_camera set on the built-in rig (not saved: load or save a calibration file)",
                            ),
                        }
                    }
                }
                None => {}
            }
        }
        if self.calib_panel.open {
            match calib_window_ui(ctx, &mut self.calib_panel) {
                Some(CalibAction::ChooseFolder) => {
                    if let Some(d) = self.dialogs.ask(Ask::OpenChessboards) {
                        self.calib_panel.dir = Some(d);
                        self.calib_panel.excluded.clear();
                        self.calib_panel.result = None;
                    }
                }
                Some(CalibAction::Save) => {
                    let rig = self.calib_panel.result.as_ref().map(|c| c.rig.clone());
                    if let Some(rig) = rig
                        && let Some(path) = self.dialogs.ask(Ask::SaveCalib)
                    {
                        match crate::calib::save_rig(&rig, &path) {
                            Ok(()) => {
                                self.info(format!("calibration saved to {}", path.display()));
                                self.calib_path = Some(path);
                            }
                            Err(e) => self.error(e.to_string()),
                        }
                    }
                }
                Some(CalibAction::Use) => {
                    if let Some(c) = &self.calib_panel.result {
                        self.rig = c.rig.clone();
                        self.calib_path = None;
                        self.info(format!("using the new calibration {}", self.rig.name));
                        self.request_detection();
                    }
                }
                None => {}
            }
            if self.calib_panel.busy() {
                ctx.request_repaint_after(std::time::Duration::from_millis(100));
            }
        }
    }

    fn layers_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            let l = &mut self.layers;
            ui.toggle_value(&mut l.binary, "binary");
            ui.toggle_value(&mut l.highlights, "highlights");
            ui.toggle_value(&mut l.groups, "groups");
            ui.toggle_value(&mut l.axes, "axes");
            ui.toggle_value(&mut l.ellipses, "ellipses");
            ui.toggle_value(&mut l.correspondences, "correspondences");
            ui.toggle_value(&mut l.labels, "pose labels");
            ui.toggle_value(&mut l.grasps, "grasps");
            ui.separator();
            if ui.button("Fit").clicked() {
                self.view.fit_pending = true;
            }
            if ui.button("1:1").clicked() {
                self.view.zoom = 1.0;
            }
            ui.label(format!("{:.0} %", self.view.zoom * 100.0));
        });
    }

    fn status_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            match &self.frame {
                Some(f) => ui.label(&f.label),
                None => ui.label("no images"),
            };
            ui.separator();
            if let Some(r) = &self.result {
                let t = &r.detections.timings_ms;
                let c = &r.detections.counts;
                ui.label(format!(
                    "{} springs · highlights {}/{} · groups {}/{} · matches {}+{}",
                    r.detections.springs.len(),
                    c.side_highlights[0] + c.end_face_highlights[0],
                    c.side_highlights[1] + c.end_face_highlights[1],
                    c.groups[0],
                    c.groups[1],
                    c.group_matches,
                    c.end_face_matches
                ));
                if !r.rejected.is_empty() {
                    // The reasons are formatted only while the label is hovered, not every frame.
                    ui.label(format!("· {} dropped as no spring", r.rejected.len()))
                        .on_hover_ui(|ui| {
                            for x in &r.rejected {
                                let source = match x.spring.kind {
                                    crate::vision::SpringKind::Side => "group",
                                    crate::vision::SpringKind::EndFace => "end face",
                                };
                                ui.label(format!(
                                    "left {source} {} (h {:.1} mm, theta {:.0} deg): {}",
                                    x.spring.left.source_id,
                                    x.spring.height_mm,
                                    x.spring.theta_deg,
                                    x.reason
                                ));
                            }
                        });
                }
                ui.separator();
                if self.stable {
                    ui.label("timings hidden (snapshot test)");
                } else {
                    ui.label(format!(
                        "rectify {:.1} · highlights {:.1} · grouping {:.1} · stereo {:.1} · pose {:.1} · total {:.1} ms",
                        t.rectify, t.highlights, t.grouping, t.stereo, t.pose, t.total
                    ));
                    ui.separator();
                    ui.label(format!("result {:.0} ms after the change", self.last_latency_ms));
                }
            }
            if self.busy() {
                ui.spinner();
            }
            let mean_frame = if self.frame_times_ms.is_empty() {
                0.0
            } else {
                self.frame_times_ms.iter().sum::<f32>() / self.frame_times_ms.len() as f32
            };
            if !self.stable {
                ui.separator();
                ui.label(format!("frame {mean_frame:.1} ms"));
            }
        });
        if let Some(e) = &self.run_error {
            ui.colored_label(Color32::from_rgb(230, 90, 90), e);
        }
        egui::CollapsingHeader::new(format!("Log ({})", self.log.len()))
            .id_salt("log")
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .max_height(100.0)
                    .stick_to_bottom(true)
                    .show(ui, |ui| {
                        for l in &self.log {
                            if l.error {
                                ui.colored_label(Color32::from_rgb(230, 90, 90), &l.text);
                            } else {
                                ui.label(&l.text);
                            }
                        }
                    });
            });
    }

    fn tuning_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label("Tuning");
            ui.add(
                egui::TextEdit::singleline(&mut self.filter)
                    .hint_text("filter fields")
                    .desired_width(120.0),
            );
            if !self.filter.is_empty() && ui.small_button("×").clicked() {
                self.filter.clear();
            }
        });
        egui::ScrollArea::vertical().show(ui, |ui| {
            let before = self.params.clone();
            if params_ui(ui, &mut self.params, &self.docs, &self.filter) {
                self.params_changed(before);
            }
        });
    }

    fn right_panel_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.right_tab, RightTab::Details, "Details");
            ui.selectable_value(&mut self.right_tab, RightTab::Plots, "Plots");
        });
        ui.separator();
        egui::ScrollArea::vertical().show(ui, |ui| match self.right_tab {
            RightTab::Details => {
                if self.sections.is_empty() {
                    ui.label("Click a spring, group or highlight in the images to see its numbers and the conditions it passed or failed.");
                    if let Some(r) = &self.result {
                        ui.separator();
                        let mut clicked = None;
                        for (k, s) in r.detections.springs.iter().enumerate() {
                            let text = format!(
                                "#{} {:?} {:.1} mm θ {:.0}° φ {:.0}°",
                                k + 1,
                                s.kind,
                                s.height_mm,
                                s.theta_deg,
                                s.phi_deg
                            );
                            if ui.selectable_label(false, text).clicked() {
                                clicked = Some(k);
                            }
                        }
                        if let Some(k) = clicked {
                            self.select(Some(Selection::Spring(k)));
                        }
                    }
                } else {
                    if ui.button("Clear selection").clicked() {
                        self.select(None);
                        return;
                    }
                    if let Some(field) = detail_ui(ui, &self.sections) {
                        self.filter = field;
                    }
                }
            }
            RightTab::Plots => {
                let Some(r) = self.result.clone() else {
                    ui.label("no result yet");
                    return;
                };
                ui.label("Highlight areas (drag a threshold line)");
                let before = self.params.clone();
                if area_histogram_ui(ui, &r, &mut self.params) {
                    self.params_changed(before);
                }
                ui.label("Direction and curvature of side highlights");
                direction_curvature_ui(ui, &r);
                springs_views_ui(ui, &r, self.frame.as_deref(), &self.cell.part_box, &self.params);
            }
        });
    }

    fn hover_and_click(&mut self, ui: &egui::Ui, resp: super::view::ViewResponse) {
        let Some(r) = self.result.clone() else {
            return;
        };
        let side_of = |s: Side| if s == Side::Left { &r.left } else { &r.right };
        if let Some(h) = resp.hover {
            let at = side_of(h.side)
                .highlights
                .at(h.image_px[0] as i32, h.image_px[1] as i32);
            if let Some(id) = at
                && let Some(hl) = side_of(h.side).highlights.items.get(id)
            {
                egui::Tooltip::always_open(
                    ui.ctx().clone(),
                    ui.layer_id(),
                    egui::Id::unique("highlight-tip"),
                    egui::PopupAnchor::Pointer,
                )
                .show(|ui| {
                    ui.label(format!(
                        "{} highlight {id} ({:?})\nh_area {:.0} px\nh_laxis {:.1}°\nh_cm {:.3}",
                        h.side.name(),
                        hl.class,
                        hl.area_px,
                        hl.long_axis_rad.to_degrees(),
                        hl.curvature
                    ));
                });
            }
        }
        if let Some(c) = resp.clicked {
            let hit = side_of(c.side)
                .highlights
                .at(c.image_px[0] as i32, c.image_px[1] as i32);
            let selection = self.pick_at(&r, c.side, c.image_px, hit);
            self.select(selection);
            self.right_tab = RightTab::Details;
        }
    }

    /// What a click at `p` selects: the spring the highlight belongs to, else its group, else
    /// the highlight; without a highlight, the nearest spring within 20 px.
    fn pick_at(
        &self,
        r: &PipelineOutput,
        side: Side,
        p: [f64; 2],
        hit: Option<usize>,
    ) -> Option<Selection> {
        let springs = &r.detections.springs;
        let image_ref = |s: &crate::vision::Spring| {
            if side == Side::Left {
                s.left.clone()
            } else {
                s.right.clone()
            }
        };
        if let Some(h) = hit {
            if let Some(k) = springs
                .iter()
                .position(|s| image_ref(s).highlights.contains(&h))
            {
                return Some(Selection::Spring(k));
            }
            if let Some(g) = group_of_highlight(r, side, h) {
                if let Some(k) = springs.iter().position(|s| {
                    s.kind == crate::vision::SpringKind::Side && image_ref(s).source_id == g
                }) {
                    return Some(Selection::Spring(k));
                }
                return Some(Selection::Group(side, g));
            }
            return Some(Selection::Highlight(side, h));
        }
        springs
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let c = image_ref(s).centroid_px;
                (k, (c[0] - p[0]).hypot(c[1] - p[1]))
            })
            .filter(|(_, d)| *d < 20.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| Selection::Spring(k))
    }
}

/// `folder/left.png + right.png`: short enough for the status bar, and the same on every
/// machine (snapshot tests).
fn pair_label(left: &Path, right: &Path) -> String {
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let folder = left
        .parent()
        .and_then(Path::file_name)
        .map(|n| format!("{}/", n.to_string_lossy()))
        .unwrap_or_default();
    format!("{folder}{} + {}", name(left), name(right))
}

/// The decision and outcome of a recorded picking cycle whose folder holds `left`.
fn recorded_cycle_beside(left: &Path) -> Option<String> {
    let dir = left.parent()?;
    if !dir.join("cycle.json").is_file() {
        return None;
    }
    match crate::pick::session::read_cycle(dir) {
        Ok(rec) => Some(match &rec.attempt {
            crate::pick::report::Recorded::Stir(stir) => format!(
                "run {} cycle {}: stirred the pile ({})",
                rec.run, rec.cycle, stir.why
            ),
            crate::pick::report::Recorded::Pick(a) => {
                let outcome = match &a.outcome {
                    crate::pick::report::Outcome::Picked { spring } => {
                        format!("picked spring {spring}")
                    }
                    crate::pick::report::Outcome::Failed { cause, detail } => {
                        format!("failed ({}): {detail}", cause.key())
                    }
                };
                format!(
                    "run {} cycle {}: detection #{} tilt {:.0}° ({}): {outcome}",
                    rec.run,
                    rec.cycle,
                    a.detection,
                    a.tilt_deg,
                    a.model.key(),
                )
            }
        }),
        Err(e) => Some(format!("unreadable record: {e}")),
    }
}

fn load_truth_beside(left: &Path) -> Option<Vec<crate::sim::scene::SpringTruth>> {
    let path = left.parent()?.join("truth.json");
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<crate::sim::scene::Truth>(&text)
        .ok()
        .map(|t| t.springs)
}

impl eframe::App for WorkbenchApp {
    /// The panels' colour: see [`WorkbenchApp::let_clear_paint_panels`].
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            let ms = (now - last).as_secs_f32() * 1e3;
            if ms < 1000.0 {
                self.frame_times_ms.push(ms);
                if self.frame_times_ms.len() > 60 {
                    self.frame_times_ms.remove(0);
                }
            }
        }
        let ctx = ui.ctx().clone();
        let before = self.received;
        self.poll_workers(&ctx);
        let got_result = self.received != before;
        self.handle_dropped_files(&ctx);
        // One undo step per drag: commit when the pointer is released.
        if self.undo_base.is_some()
            && !ctx.input(|i| i.pointer.any_down())
            && let Some(base) = self.undo_base.take()
            && base != self.params
        {
            self.push_undo(base);
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z)) {
            self.undo();
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::Y)) {
            self.redo();
        }
        let side = self.panel_frame(egui::Frame::side_top_panel(ui.style()));
        let central = self.panel_frame(egui::Frame::central_panel(ui.style()));
        egui::Panel::top("top-bar")
            .frame(side)
            .show(ui, |ui| self.top_bar_ui(ui));
        egui::Panel::bottom("status")
            .frame(side)
            .show(ui, |ui| self.status_ui(ui));
        egui::Panel::left("tuning")
            .frame(side)
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| self.tuning_ui(ui));
        egui::Panel::right("details")
            .frame(side)
            .resizable(true)
            .default_size(380.0)
            .show(ui, |ui| self.right_panel_ui(ui));
        egui::CentralPanel::default().frame(central).show(ui, |ui| {
            self.layers_ui(ui);
            self.upload_pending_binary();
            let resp = stereo_view_ui(
                ui,
                &mut self.view,
                &self.layers,
                self.frame.as_deref(),
                self.result.as_deref(),
                self.textures.as_ref(),
                &self.grasp_px,
                &self.path_px,
                self.selection,
            );
            self.hover_and_click(ui, resp);
        });
        if self.busy() || self.live.worker.is_some() {
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
        self.calibration_windows(&ctx);
        self.screenshot_step(&ctx);
        self.measure_step(&ctx, now, got_result, frame.info().cpu_usage);
        self.last_frame = Some(now);
    }
}

//! The calibration windows: the parallax correction a, b, c (samples from the current
//! detection, the fit, residual plots, apply) and the stereo calibration from chessboard pairs
//! (run on a thread, per-pair errors, corners drawn, drop pairs and recalibrate, save).

use crate::calib::chessboard::{
    Board, CalibrationOptions, CalibrationReport, StereoCalibration, calibrate_pairs,
};
use crate::eval::{axis_height_over_mm, match_to_truth};
use crate::fit::{FitTerms, MeasuredSample, ParallaxFit, fit_parallax};
use crate::params::Params;
use crate::sim::scene::SpringTruth;
use crate::vision::{PipelineOutput, SpringKind};
use egui::Color32;
use egui_plot::{Bar, BarChart, Legend, Plot, PlotPoints, Points};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, channel};

/// State of the parallax-correction window.
#[derive(Debug, Default)]
pub struct FitPanel {
    /// Whether the window is open.
    pub open: bool,
    /// Samples collected so far.
    pub samples: Vec<MeasuredSample>,
    /// Fit the `e sin^2(phi)` term too.
    pub with_e: bool,
    /// Fit the tilt terms `g sin^2(theta) + h sin^2(theta) sin^2(phi)` too.
    pub with_theta: bool,
    /// Plot the residuals over theta instead of phi.
    pub plot_over_theta: bool,
    /// The last fit.
    pub fit: Option<ParallaxFit>,
    /// Height typed in for the jig under the selected spring, mm.
    pub jig_height_mm: f64,
    /// What happened last (shown under the buttons).
    pub message: String,
}

/// What the fit window asks of the workbench.
#[derive(Debug, Clone, PartialEq)]
pub enum FitAction {
    /// Write the fitted a, b, c (and e, g, h) into the preset.
    Apply(Box<ParallaxFit>),
    /// Save the samples (ask for a path).
    Save,
    /// Load samples (ask for a path).
    Load,
}

impl FitPanel {
    /// Adds every side-highlight spring matched to the truth (within the evaluation's radius).
    pub fn collect_from_truth(
        &mut self,
        result: &PipelineOutput,
        truth: &[SpringTruth],
        focal_baseline_px_mm: f64,
        plane_normal: [f64; 3],
    ) {
        let springs = &result.detections.springs;
        let mut added = 0;
        for (ti, di) in match_to_truth(springs, truth) {
            let s = &springs[di];
            if s.kind == SpringKind::Side {
                self.samples.push(MeasuredSample::from_spring(
                    s,
                    focal_baseline_px_mm,
                    axis_height_over_mm(&truth[ti], s.center_mm, plane_normal),
                ));
                added += 1;
            }
        }
        self.message = format!("{added} samples from the simulator's truth");
        self.fit = None;
    }

    /// Adds the selected spring with the jig height typed in.
    pub fn collect_selected(
        &mut self,
        result: &PipelineOutput,
        index: usize,
        focal_baseline_px_mm: f64,
    ) {
        match result.detections.springs.get(index) {
            Some(s) if s.kind == SpringKind::Side => {
                self.samples.push(MeasuredSample::from_spring(
                    s,
                    focal_baseline_px_mm,
                    self.jig_height_mm,
                ));
                self.message = format!(
                    "spring #{} added with a true height of {:.1} mm",
                    index + 1,
                    self.jig_height_mm
                );
                self.fit = None;
            }
            Some(_) => {
                self.message = "end-face springs are not corrected by a, b, c".to_owned();
            }
            None => self.message = "select a spring first".to_owned(),
        }
    }

    /// Fits a, b, c (and e).
    pub fn run_fit(&mut self) {
        let samples: Vec<_> = self
            .samples
            .iter()
            .map(MeasuredSample::parallax_sample)
            .collect();
        let terms = FitTerms {
            sin2_phi: self.with_e,
            tilt: self.with_theta,
        };
        match fit_parallax(&samples, terms) {
            Ok(f) => {
                self.message = format!(
                    "RMS {:.2} mm -> {:.2} mm (held out {:.2} mm)",
                    f.rms_uncorrected_mm, f.rms_fitted_mm, f.rms_leave_one_out_mm
                );
                self.fit = Some(f);
            }
            Err(e) => {
                self.message = e.to_string();
                self.fit = None;
            }
        }
    }
}

/// What the parallax-correction window works from: the current result, the frame's truth and
/// the preset.
#[derive(Debug, Clone, Copy)]
pub struct FitInputs<'a> {
    /// The current result.
    pub result: Option<&'a PipelineOutput>,
    /// The frame's ground truth, for a render of the simulated cell.
    pub truth: Option<&'a [SpringTruth]>,
    /// The selected spring (index in pick order).
    pub selected_spring: Option<usize>,
    /// `f T` of the rectified rig, px mm (depth = f T / parallax).
    pub focal_baseline_px_mm: f64,
    /// The reference plane's unit normal in the detections' frame.
    pub plane_normal: [f64; 3],
    /// The preset, whose a, b, c are in use.
    pub params: &'a Params,
}

/// The parallax-correction window.
pub fn fit_window_ui(
    ctx: &egui::Context,
    panel: &mut FitPanel,
    inputs: &FitInputs<'_>,
) -> Option<FitAction> {
    let mut action = None;
    let mut open = panel.open;
    egui::Window::new("Parallax correction a, b, c")
        .open(&mut open)
        .default_width(420.0)
        .show(ctx, |ui| {
            let pose = &inputs.params.vision.pose;
            ui.label(format!(
                "in use: a = {:.3e} px/deg, b = {:.3e}, c = {:.3} px, e = {:.3} px, g = {:.3} px, h = {:.3} px",
                pose.parallax_a_px_per_deg,
                pose.parallax_b,
                pose.parallax_c_px,
                pose.parallax_e_px,
                pose.parallax_g_px,
                pose.parallax_h_px
            ));
            ui.separator();
            ui.label(format!("{} samples", panel.samples.len()));
            collect_ui(ui, panel, inputs);
            if let Some(a) = samples_and_fit_ui(ui, panel) {
                action = Some(a);
            }
            if !panel.message.is_empty() {
                ui.label(&panel.message);
            }
            if let Some(a) = fit_result_ui(ui, panel) {
                action = Some(a);
            }
        });
    panel.open = open;
    action
}

/// Samples from the frame's truth or from the selected spring on a jig of known height, and
/// clearing them.
fn collect_ui(ui: &mut egui::Ui, panel: &mut FitPanel, inputs: &FitInputs<'_>) {
    let (result, truth, selected_spring) = (inputs.result, inputs.truth, inputs.selected_spring);
    ui.horizontal_wrapped(|ui| {
        if ui
            .add_enabled(
                result.is_some() && truth.is_some(),
                egui::Button::new("Add from truth"),
            )
            .on_hover_text(
                "every side-highlight spring of this simulated frame, with its true height",
            )
            .clicked()
            && let (Some(r), Some(t)) = (result, truth)
        {
            panel.collect_from_truth(r, t, inputs.focal_baseline_px_mm, inputs.plane_normal);
        }
        ui.add(
            egui::DragValue::new(&mut panel.jig_height_mm)
                .speed(0.1)
                .suffix(" mm"),
        )
        .on_hover_text("the known height of the jig the selected spring lies on");
        if ui
            .add_enabled(
                result.is_some() && selected_spring.is_some(),
                egui::Button::new("Add selected (jig)"),
            )
            .clicked()
            && let (Some(r), Some(k)) = (result, selected_spring)
        {
            panel.collect_selected(r, k, inputs.focal_baseline_px_mm);
        }
        if ui.button("Clear").clicked() {
            panel.samples.clear();
            panel.fit = None;
        }
    });
}

/// Loading and saving the samples, the terms to fit, and running the fit.
fn samples_and_fit_ui(ui: &mut egui::Ui, panel: &mut FitPanel) -> Option<FitAction> {
    let mut action = None;
    ui.horizontal(|ui| {
        if ui.button("Load CSV…").clicked() {
            action = Some(FitAction::Load);
        }
        if ui
            .add_enabled(!panel.samples.is_empty(), egui::Button::new("Save CSV…"))
            .clicked()
        {
            action = Some(FitAction::Save);
        }
        ui.checkbox(&mut panel.with_e, "fit e sin²(phi) too");
        ui.checkbox(&mut panel.with_theta, "fit g, h of theta too")
            .on_hover_text("g sin²(theta) + h sin²(theta) sin²(phi): the tilt of an inclined spring's wire changes its highlights' apparent depth");
        if ui
            .add_enabled(panel.samples.len() >= 4, egui::Button::new("Run fit"))
            .clicked()
        {
            panel.run_fit();
        }
    });
    action
}

/// The last fit: its coefficients and errors, the residuals before and after, and applying
/// it to the preset.
fn fit_result_ui(ui: &mut egui::Ui, panel: &mut FitPanel) -> Option<FitAction> {
    let f = panel.fit.as_ref()?;
    ui.label(format!(
        "a = {:.4e} px/deg, b = {:.4e}, c = {:.4} px, e = {:.4} px, g = {:.4} px, h = {:.4} px\nmean |error| {:.2} -> {:.2} mm",
        f.a_px_per_deg, f.b, f.c_px, f.e_px, f.g_px, f.h_px, f.mean_abs_uncorrected_mm, f.mean_abs_fitted_mm
    ));
    ui.checkbox(&mut panel.plot_over_theta, "plot over theta");
    residuals_plot(ui, &panel.samples, f.coefficients(), panel.plot_over_theta);
    ui.button("Apply to the preset")
        .clicked()
        .then(|| FitAction::Apply(Box::new(f.clone())))
}

/// The samples' depth errors without correction and with `coefficients`, over theta or phi.
fn residuals_plot(
    ui: &mut egui::Ui,
    samples: &[MeasuredSample],
    coefficients: [f64; 6],
    over_theta: bool,
) {
    let x = |s: &MeasuredSample| if over_theta { s.theta_deg } else { s.phi_deg };
    let before: Vec<[f64; 2]> = samples
        .iter()
        .map(|s| [x(s), s.parallax_sample().depth_error_mm([0.0; 6])])
        .collect();
    let after: Vec<[f64; 2]> = samples
        .iter()
        .map(|s| [x(s), s.parallax_sample().depth_error_mm(coefficients)])
        .collect();
    Plot::new("fit-residuals")
        .height(180.0)
        .legend(Legend::default())
        .x_axis_label(if over_theta {
            "theta (deg)"
        } else {
            "phi (deg)"
        })
        .y_axis_label("depth error (mm)")
        .show(ui, |plot| {
            plot.points(
                Points::new("no correction", PlotPoints::from(before))
                    .color(Color32::from_rgb(230, 120, 60))
                    .radius(2.5),
            );
            plot.points(
                Points::new("fitted", PlotPoints::from(after))
                    .color(Color32::from_rgb(80, 200, 120))
                    .radius(2.5),
            );
        });
}

/// State of the stereo-calibration window.
pub struct CalibPanel {
    /// Whether the window is open.
    pub open: bool,
    /// Folder of chessboard pairs.
    pub dir: Option<PathBuf>,
    /// Inner corners per row.
    pub columns: u32,
    /// Inner corners per column.
    pub rows: u32,
    /// Square size, mm.
    pub square_mm: f64,
    /// Pair ids left out.
    pub excluded: Vec<String>,
    /// The last result.
    pub result: Option<StereoCalibration>,
    /// Which pair's corners are drawn.
    pub shown_pair: usize,
    /// Texture of the shown pair's left image.
    pub texture: Option<(usize, egui::TextureHandle)>,
    /// What happened last.
    pub message: String,
    running: Option<Receiver<Result<StereoCalibration, String>>>,
}

impl std::fmt::Debug for CalibPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CalibPanel")
            .field("dir", &self.dir)
            .field("excluded", &self.excluded)
            .field("message", &self.message)
            .finish_non_exhaustive()
    }
}

impl Default for CalibPanel {
    fn default() -> Self {
        Self {
            open: false,
            dir: None,
            columns: 9,
            rows: 6,
            square_mm: 30.0,
            excluded: Vec::new(),
            result: None,
            shown_pair: 0,
            texture: None,
            message: String::new(),
            running: None,
        }
    }
}

/// What the calibration window asks of the workbench.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibAction {
    /// Ask for the folder of pairs.
    ChooseFolder,
    /// Ask where to save the rig.
    Save,
    /// Use the new rig in the workbench.
    Use,
}

impl CalibPanel {
    /// Starts calibrating on a thread.
    pub fn start(&mut self, wake: impl Fn() + Send + 'static) {
        let Some(dir) = self.dir.clone() else {
            self.message = "choose a folder of chessboard pairs first".to_owned();
            return;
        };
        let options = CalibrationOptions {
            board: Board {
                columns: self.columns,
                rows: self.rows,
                square_mm: self.square_mm,
            },
            name: dir.file_name().map_or_else(
                || "calibrated".to_owned(),
                |n| n.to_string_lossy().into_owned(),
            ),
            floor_distance_mm: None,
        };
        let exclude = self.excluded.clone();
        let (tx, rx) = channel();
        let spawned = std::thread::Builder::new()
            .name("coilpick-calibrate".to_owned())
            .spawn(move || {
                let r = calibrate_pairs(&dir, &exclude, &options).map_err(|e| e.to_string());
                let _ = tx.send(r);
                wake();
            });
        match spawned {
            Ok(_) => {
                self.running = Some(rx);
                self.message = "finding corners and calibrating…".to_owned();
            }
            Err(e) => self.message = format!("cannot start: {e}"),
        }
    }

    /// Whether a calibration is running.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.running.is_some()
    }

    /// Picks up a finished calibration.
    pub fn poll(&mut self) {
        let Some(rx) = &self.running else {
            return;
        };
        if let Ok(r) = rx.try_recv() {
            self.running = None;
            self.texture = None;
            match r {
                Ok(c) => {
                    let rep = &c.report;
                    self.message = format!(
                        "{} of {} pairs: RMS {:.3} px, epipolar {:.3} px, squares {:.2} mm, baseline {:.1} mm",
                        rep.pairs_used,
                        rep.pairs_found,
                        rep.rms_px,
                        rep.mean_epipolar_px,
                        rep.mean_square_mm,
                        rep.baseline_mm
                    );
                    self.shown_pair = 0;
                    self.result = Some(c);
                }
                Err(e) => self.message = e,
            }
        }
    }
}

/// The stereo-calibration window.
pub fn calib_window_ui(ctx: &egui::Context, panel: &mut CalibPanel) -> Option<CalibAction> {
    panel.poll();
    let mut action = None;
    let mut open = panel.open;
    egui::Window::new("Stereo calibration")
        .open(&mut open)
        .default_width(520.0)
        .show(ctx, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Pairs folder…").clicked() {
                    action = Some(CalibAction::ChooseFolder);
                }
                ui.label(
                    panel
                        .dir
                        .as_ref()
                        .map_or_else(|| "no folder".to_owned(), |d| d.display().to_string()),
                );
            });
            board_ui(ui, ctx, panel);
            if !panel.message.is_empty() {
                ui.label(&panel.message);
            }
            if panel.result.is_none() {
                return;
            }
            report_ui(ui, panel);
            ui.horizontal(|ui| {
                if ui.button("Save rig…").clicked() {
                    action = Some(CalibAction::Save);
                }
                if ui.button("Use in the workbench").clicked() {
                    action = Some(CalibAction::Use);
                }
            });
            corners_ui(ui, panel);
        });
    panel.open = open;
    action
}

/// The chessboard (inner corners, square size) and the button that calibrates with it.
fn board_ui(ui: &mut egui::Ui, ctx: &egui::Context, panel: &mut CalibPanel) {
    ui.horizontal(|ui| {
        ui.label("board");
        ui.add(egui::DragValue::new(&mut panel.columns).range(2..=40));
        ui.label("x");
        ui.add(egui::DragValue::new(&mut panel.rows).range(2..=40));
        ui.label("inner corners,");
        ui.add(
            egui::DragValue::new(&mut panel.square_mm)
                .speed(0.1)
                .range(0.1..=1000.0)
                .suffix(" mm"),
        );
        let label = if panel.result.is_some() {
            "Recalibrate"
        } else {
            "Calibrate"
        };
        if ui
            .add_enabled(
                !panel.busy() && panel.dir.is_some(),
                egui::Button::new(label),
            )
            .clicked()
        {
            let wake = ctx.clone();
            panel.start(move || wake.request_repaint());
        }
        if panel.busy() {
            ui.spinner();
        }
    });
}

/// The calibration's errors pair by pair (a chart, then a table to show or drop a pair), the
/// pairs skipped and those left out.
fn report_ui(ui: &mut egui::Ui, panel: &mut CalibPanel) {
    let Some(c) = &panel.result else {
        return;
    };
    let rep = &c.report;
    pair_errors_plot(ui, rep);
    pairs_table_ui(ui, rep, &mut panel.shown_pair, &mut panel.excluded);
    for s in &rep.skipped {
        ui.colored_label(
            Color32::from_rgb(230, 160, 60),
            format!("skipped {}: {}", s.id, s.reason),
        );
    }
    if !panel.excluded.is_empty() {
        ui.horizontal(|ui| {
            ui.label(format!("left out: {}", panel.excluded.join(", ")));
            if ui.small_button("take all back").clicked() {
                panel.excluded.clear();
            }
        });
    }
}

/// RMS reprojection error of each pair, left and right.
fn pair_errors_plot(ui: &mut egui::Ui, rep: &CalibrationReport) {
    let bars_l: Vec<Bar> = rep
        .pairs
        .iter()
        .enumerate()
        .map(|(i, p)| Bar::new(i as f64 - 0.18, p.rms_left_px).width(0.34))
        .collect();
    let bars_r: Vec<Bar> = rep
        .pairs
        .iter()
        .enumerate()
        .map(|(i, p)| Bar::new(i as f64 + 0.18, p.rms_right_px).width(0.34))
        .collect();
    Plot::new("calib-pair-errors")
        .height(140.0)
        .legend(Legend::default())
        .x_axis_label("pair")
        .y_axis_label("RMS reprojection (px)")
        .show(ui, |plot| {
            plot.bar_chart(BarChart::new("left", bars_l).color(Color32::LIGHT_BLUE));
            plot.bar_chart(BarChart::new("right", bars_r).color(Color32::LIGHT_GREEN));
        });
}

/// Each pair's errors; clicking a pair shows its corners, "drop" leaves it out.
fn pairs_table_ui(
    ui: &mut egui::Ui,
    rep: &CalibrationReport,
    shown_pair: &mut usize,
    excluded: &mut Vec<String>,
) {
    egui::Grid::new("calib-pairs").striped(true).show(ui, |ui| {
        ui.strong("pair");
        ui.strong("left px");
        ui.strong("right px");
        ui.strong("epipolar px");
        ui.strong("square mm");
        ui.strong("");
        ui.end_row();
        for (i, p) in rep.pairs.iter().enumerate() {
            if ui.selectable_label(*shown_pair == i, &p.id).clicked() {
                *shown_pair = i;
            }
            ui.label(format!("{:.3}", p.rms_left_px));
            ui.label(format!("{:.3}", p.rms_right_px));
            ui.label(format!("{:.3}", p.epipolar_px));
            ui.label(format!("{:.2}", p.square_mm));
            if ui
                .small_button("drop")
                .on_hover_text("leave this pair out and recalibrate")
                .clicked()
            {
                excluded.push(p.left.clone());
            }
            ui.end_row();
        }
    });
}

/// The shown pair's left image with its detected corners.
fn corners_ui(ui: &mut egui::Ui, panel: &mut CalibPanel) {
    let Some(c) = &panel.result else {
        return;
    };
    let Some(pair) = c.corners.get(panel.shown_pair) else {
        return;
    };
    if panel
        .texture
        .as_ref()
        .is_none_or(|(i, _)| *i != panel.shown_pair)
    {
        panel.texture = crate::camera::load_gray(&pair.files.left).ok().map(|img| {
            let size = [img.image.width() as usize, img.image.height() as usize];
            let color = egui::ColorImage::from_gray(size, img.image.as_raw());
            (
                panel.shown_pair,
                ui.ctx()
                    .load_texture("calib-pair", color, egui::TextureOptions::LINEAR),
            )
        });
    }
    let Some((_, tex)) = &panel.texture else {
        ui.label("the image cannot be shown");
        return;
    };
    let [w, h] = tex.size();
    let scale = (ui.available_width() / w as f32).min(1.0);
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(w as f32 * scale, h as f32 * scale),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.image(
        tex.id(),
        rect,
        egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
        Color32::WHITE,
    );
    let to_screen =
        |p: &nalgebra::Point2<f64>| rect.min + egui::vec2(p.x as f32, p.y as f32) * scale;
    let pts: Vec<egui::Pos2> = pair.left_px.iter().map(to_screen).collect();
    painter.add(egui::Shape::line(
        pts.clone(),
        egui::Stroke::new(1.0, Color32::from_rgb(255, 200, 0)),
    ));
    for p in pts {
        painter.circle_stroke(
            p,
            3.0,
            egui::Stroke::new(1.5, Color32::from_rgb(0, 230, 120)),
        );
    }
    ui.label(format!(
        "{}: {} corners found (left image)",
        pair.files.id,
        pair.left_px.len()
    ));
}

/// State of the camera-to-robot window.
#[derive(Debug, Default)]
pub struct RobotCalibPanel {
    /// Whether the window is open.
    pub open: bool,
    /// The measured point pairs (camera and robot, mm).
    pub pairs: Vec<crate::calib::hand_eye::PointPair>,
    /// The last fit, or why it failed.
    pub fit: Option<Result<crate::calib::hand_eye::RigidFit, String>>,
    /// Where the points came from.
    pub source: String,
}

/// What the camera-to-robot window asks of the workbench.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotCalibAction {
    /// Ask for a points file (CSV).
    LoadPoints,
    /// Put the fitted transform into the rig in use (and its file, when it has one).
    Store,
}

impl RobotCalibPanel {
    /// Fits `robot_from_camera` to the points.
    pub fn run_fit(&mut self) {
        self.fit = Some(
            crate::calib::hand_eye::fit_robot_from_camera(&self.pairs).map_err(|e| e.to_string()),
        );
    }
}

/// The camera-to-robot window: points touched by the robot tip and measured by the rig, the
/// rigid fit with per-point residuals, store.
pub fn robot_calib_window_ui(
    ctx: &egui::Context,
    panel: &mut RobotCalibPanel,
    current: Option<&crate::calib::hand_eye::RobotFromCamera>,
) -> Option<RobotCalibAction> {
    let mut action = None;
    let mut open = panel.open;
    egui::Window::new("Camera to robot")
        .open(&mut open)
        .default_width(460.0)
        .show(ctx, |ui| {
            ui.label(match current.and_then(|c| c.fit.as_ref()) {
                Some(f) => format!(
                    "in the calibration: fitted to {} points, RMS {:.2} mm, max {:.2} mm",
                    f.points, f.rms_mm, f.max_mm
                ),
                None if current.is_some() => "in the calibration: set, no fit record".to_owned(),
                None => "the calibration has no robot_from_camera yet".to_owned(),
            });
            ui.label(
                "Touch 3 or more (6+ recommended) points with the robot tip, spread over the \
                 working volume, not on one line; CSV columns cam_x_mm, cam_y_mm, cam_z_mm, \
                 robot_x_mm, robot_y_mm, robot_z_mm.",
            );
            ui.horizontal(|ui| {
                if ui.button("Load points…").clicked() {
                    action = Some(RobotCalibAction::LoadPoints);
                }
                ui.label(format!("{} points {}", panel.pairs.len(), panel.source));
                if ui
                    .add_enabled(!panel.pairs.is_empty(), egui::Button::new("Fit transform"))
                    .clicked()
                {
                    panel.run_fit();
                }
            });
            match &panel.fit {
                Some(Ok(fit)) => {
                    ui.label(format!(
                        "RMS {:.3} mm, max {:.3} mm; translation ({:.1}, {:.1}, {:.1}) mm",
                        fit.rms_mm,
                        fit.max_mm,
                        fit.transform.translation_mm[0],
                        fit.transform.translation_mm[1],
                        fit.transform.translation_mm[2]
                    ));
                    residuals_ui(ui, &panel.pairs, fit);
                    if ui.button("Store in the calibration").clicked() {
                        action = Some(RobotCalibAction::Store);
                    }
                }
                Some(Err(e)) => {
                    ui.colored_label(Color32::from_rgb(230, 90, 90), e);
                }
                None => {}
            }
        });
    panel.open = open;
    action
}

/// Each point pair with its residual after the fit, mm.
fn residuals_ui(
    ui: &mut egui::Ui,
    pairs: &[crate::calib::hand_eye::PointPair],
    fit: &crate::calib::hand_eye::RigidFit,
) {
    egui::Grid::new("robot-residuals")
        .striped(true)
        .show(ui, |ui| {
            ui.strong("point");
            ui.strong("camera (mm)");
            ui.strong("robot (mm)");
            ui.strong("residual (mm)");
            ui.end_row();
            for (i, (p, r)) in pairs.iter().zip(&fit.residuals_mm).enumerate() {
                ui.label(format!("{}", i + 1));
                ui.label(format!(
                    "{:.1} {:.1} {:.1}",
                    p.camera_mm.x, p.camera_mm.y, p.camera_mm.z
                ));
                ui.label(format!(
                    "{:.1} {:.1} {:.1}",
                    p.robot_mm.x, p.robot_mm.y, p.robot_mm.z
                ));
                ui.label(format!("{r:.3}"));
                ui.end_row();
            }
        });
}
